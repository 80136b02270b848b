"""Offscreen rendering of policy rollouts: frames, videos (media.py's writers), training clips.

Not part of the paper: this module lets a person look at the robot. It uses
only the environment's public API (`AnymalEnv.model`, `robot_qpos()`,
`set_commands`, `step`, `observe`) and never changes the simulation.

How a frame is drawn: a separate *scene model* (built here with `MjSpec`)
holds the world — a copy of the environment's static terrain geoms (the plane,
or the heightfield with its data) with a checker material, a sky, and an
oblique sun that casts shadows, so the relief and the robot's motion over the
ground are visible. The robots are added to that scene with `mjv_addGeoms`
from one `MjData` of the environment's own model per robot, filled with the
robot's `qpos` and `mj_kinematics`. The camera follows the base (smoothed).
With several robots each gets its own panel, side by side, its camera on it.

Headless GL: MuJoCo's EGL backend (default here) or OSMesa (`MUJOCO_GL=osmesa`).
When neither loads, `GLBackendMissing` carries a one-line install hint
(`GL_HINT`). Writers (media.py): GIF through Pillow, MP4 through imageio +
imageio-ffmpeg (the `video` extra).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import os
from pathlib import Path

import mujoco  # loads the MUJOCO_GL backend, when one is named; play.run reports a missing one
import numpy as np
import torch

from .writers import GL_HINT  # the one line of how to install a GL backend
from .writers import WriterMissing, default_video_suffix, open_writer


DEMO_SCHEDULE = ((0.0, (1.0, 0.0, 0.0)), (4.0, (0.5, 0.0, 1.0)), (8.0, (0.0, 0.0, 0.0)))
"""The `demo` command schedule: walk forward 4 s, walk and turn left 4 s, stop."""


class GLBackendMissing(RuntimeError):
    """No OpenGL backend for offscreen rendering could be loaded."""


# ---------------------------------------------------------------------------- GL
def _backend_class(name: str):
    """The GLContext class of MuJoCo's backend `name` (egl, osmesa, glfw)."""
    return importlib.import_module(f"mujoco.{name}").GLContext


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A `mujoco.Renderer` on the headless backend MUJOCO_GL names (default egl,
    then osmesa), or GLBackendMissing with GL_HINT.

    The backend is chosen here rather than at `import mujoco` time (which picks
    glfw, a windowed one, when MUJOCO_GL is unset), so that rendering works
    headless whatever imported mujoco first, and this process's environment
    variables are left as they were (mujoco.egl sets PYOPENGL_PLATFORM).
    """
    from mujoco.rendering.classic import gl_context
    wanted = os.environ.get("MUJOCO_GL", "").strip().lower()
    names = [wanted] if wanted in ("egl", "osmesa", "glfw") else ["egl", "osmesa"]
    errors = []
    platform = os.environ.get("PYOPENGL_PLATFORM")
    for name in names:
        saved = getattr(gl_context, "GLContext", None)
        try:
            gl_context.GLContext = _backend_class(name)
            return mujoco.Renderer(model, height=height, width=width)
        except Exception as e:  # ImportError, OSError, RuntimeError, mujoco.FatalError, EGL errors ...
            errors.append(f"{name}: {type(e).__name__}: {str(e).splitlines()[0][:100] if str(e) else ''}")
        finally:
            gl_context.GLContext = saved
            if platform is None:
                os.environ.pop("PYOPENGL_PLATFORM", None)
            else:
                os.environ["PYOPENGL_PLATFORM"] = platform
    raise GLBackendMissing(f"no OpenGL backend ({'; '.join(errors)})")


# ---------------------------------------------------------------------------- scene
def build_scene_model(env_model: mujoco.MjModel, width: int, height: int) -> mujoco.MjModel:
    """The static world of `env_model` (its world-body geoms) with a checker
    material, sky and shadowing sun; no robot."""
    spec = mujoco.MjSpec()
    vis = spec.visual
    vis.global_.offwidth, vis.global_.offheight = int(width), int(height)
    vis.headlight.ambient = [0.35, 0.35, 0.35]
    vis.headlight.diffuse = [0.45, 0.45, 0.45]
    vis.headlight.specular = [0.05, 0.05, 0.05]
    vis.quality.shadowsize = 2048
    vis.map.znear, vis.map.zfar = 0.01, 60.0
    vis.map.shadowclip = 3.0  # the default 1.0 leaves shadow acne on the floor near the camera
    spec.stat.extent = 4.0  # sizes the sun's shadow map around the robot
    spec.stat.center = [0.0, 0.0, 0.0]
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.55, 0.7, 0.9], rgb2=[0.95, 0.97, 1.0], width=64, height=384)
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.62, 0.64, 0.62], rgb2=[0.45, 0.48, 0.47], width=64, height=64,
                     mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=[0.3, 0.32, 0.32])
    mat = spec.add_material(name="grid", texrepeat=[1.0, 1.0], texuniform=True, reflectance=0.0, specular=0.1)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.worldbody.add_light(name="sun", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=True,
                                   pos=[0.0, 0.0, 6.0], dir=[-0.45, 0.35, -1.0],
                                   diffuse=[0.65, 0.65, 0.62], specular=[0.15, 0.15, 0.15], ambient=[0.1, 0.1, 0.1])
    m = env_model
    for g in range(m.ngeom):
        if m.geom_bodyid[g] != 0:
            continue
        kw = dict(pos=m.geom_pos[g].tolist(), quat=m.geom_quat[g].tolist(), contype=0, conaffinity=0)
        t = m.geom_type[g]
        if t == mujoco.mjtGeom.mjGEOM_PLANE:
            spec.worldbody.add_geom(type=t, size=[0, 0, 0.05], material="grid", **kw)
        elif t == mujoco.mjtGeom.mjGEOM_HFIELD:
            h = m.geom_dataid[g]
            adr, nr, nc = m.hfield_adr[h], m.hfield_nrow[h], m.hfield_ncol[h]
            name = f"hfield{h}"
            spec.add_hfield(name=name, size=m.hfield_size[h].tolist(), nrow=int(nr), ncol=int(nc),
                            userdata=m.hfield_data[adr:adr + nr * nc].tolist())
            spec.worldbody.add_geom(type=t, hfieldname=name, material="grid", rgba=[0.85, 0.8, 0.72, 1], **kw)
        else:  # boxes, etc.: copied as they are
            spec.worldbody.add_geom(type=t, size=m.geom_size[g].tolist(), rgba=m.geom_rgba[g].tolist(), **kw)
    return spec.compile()


@dataclasses.dataclass
class Camera:
    """A camera that follows a base: world-fixed azimuth (deg), elevation (deg), distance (m)."""

    distance: float = 2.6
    azimuth: float = 135.0
    elevation: float = -18.0
    smoothing: float = 0.15
    """share of the new base position taken per frame (1: no smoothing)."""


class SceneRenderer:
    """Draws robots of one environment model into frames (uint8 [H, W * panels, 3])."""

    def __init__(self, env_model: mujoco.MjModel, width: int = 480, height: int = 360, panels: int = 1,
                 camera: Camera | None = None):
        self.env_model, self.width, self.height = env_model, int(width), int(height)
        self.scene_model = build_scene_model(env_model, self.width, self.height)
        self.scene_data = mujoco.MjData(self.scene_model)
        mujoco.mj_forward(self.scene_model, self.scene_data)
        self.renderer = make_renderer(self.scene_model, self.width, self.height)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = True
        self.robot_data = mujoco.MjData(env_model)
        self.opt = mujoco.MjvOption()
        self.pert = mujoco.MjvPerturb()
        self.cam = camera or Camera()
        self.panels = int(panels)
        self._lookat = [None] * self.panels

    def close(self) -> None:
        self.renderer.close()

    def _camera(self, panel: int, base: np.ndarray) -> mujoco.MjvCamera:
        prev = self._lookat[panel]
        a = self.cam.smoothing
        look = base.copy() if prev is None else (1 - a) * prev + a * base
        self._lookat[panel] = look
        c = mujoco.MjvCamera()
        c.type = mujoco.mjtCamera.mjCAMERA_FREE
        c.lookat[:] = look
        c.distance, c.azimuth, c.elevation = self.cam.distance, self.cam.azimuth, self.cam.elevation
        return c

    def frame(self, qpos: np.ndarray, labels=None) -> np.ndarray:
        """One frame of the robots whose qpos rows are given ([R, nq]); panel p follows robot p."""
        qpos = np.atleast_2d(qpos)
        out = []
        scn = self.renderer.scene
        for p in range(self.panels):
            base = qpos[p, :3].astype(np.float64)
            self.renderer.update_scene(self.scene_data, camera=self._camera(p, base))
            for lt in range(scn.nlight):  # keep the sun's shadow map centred on the robot
                if scn.lights[lt].type == mujoco.mjtLightType.mjLIGHT_DIRECTIONAL:
                    scn.lights[lt].pos[:] = base + np.array([0.0, 0.0, 4.0])
            for r in range(qpos.shape[0]):
                if r != p and np.linalg.norm(qpos[r, :2] - base[:2]) > 6.0:
                    continue
                self.robot_data.qpos[:] = qpos[r]
                mujoco.mj_kinematics(self.env_model, self.robot_data)
                mujoco.mjv_addGeoms(self.env_model, self.robot_data, self.opt, self.pert,
                                    int(mujoco.mjtCatBit.mjCAT_DYNAMIC), scn)
            img = self.renderer.render()
            if labels is not None:
                img = _label(img, labels[p])
            out.append(img)
        return np.concatenate(out, axis=1) if len(out) > 1 else out[0]


def _label(img: np.ndarray, text: str) -> np.ndarray:
    """`text` in the top-left corner (Pillow when installed; else the image as it is), in Pillow's
    fixed-width bitmap font (6 px a character, so the box fits and spaces stay wide)."""
    try:
        from PIL import Image, ImageDraw, ImageFont
    except ImportError:
        return img
    load = getattr(ImageFont, "load_default_imagefont", ImageFont.load_default)
    im = Image.fromarray(img)
    d = ImageDraw.Draw(im)
    d.rectangle([0, 0, 8 + 6 * len(text), 16], fill=(255, 255, 255))
    d.text((4, 3), text, fill=(20, 20, 20), font=load())
    return np.asarray(im)


# ---------------------------------------------------------------------------- rollouts
def command_at(schedule, t: float):
    """The command of `schedule` ((start_s, (vx, vy, yaw)), ...) in force at time t."""
    cmd = schedule[0][1]
    for start, c in schedule:
        if t + 1e-9 >= start:
            cmd = c
    return cmd


def record(policy, env, path, seconds: float, schedules, fps: float = 25.0, width: int = 480, height: int = 360,
           camera: Camera | None = None, stochastic_std: torch.Tensor | None = None,
           generator: torch.Generator | None = None, labels: bool = True, progress: bool = False,
           colors: int = 96, names=None) -> dict:
    """Run `policy(obs) -> actions` in `env` for `seconds` and write the video to `path`.

    `schedules`: one command schedule per robot, each ((start_s, (vx, vy, yaw)), ...).
    `stochastic_std`: when given, actions are mean + std * N(0, 1) from `generator`.
    `names`: a label per robot, written before its time and command.
    Fallen robots are reset by the environment and their command restored.
    Returns the frame count, fps, distance per robot and falls per robot.
    """
    n = env.num_envs
    if len(schedules) != n:
        raise ValueError(f"{len(schedules)} schedules for {n} robots")
    dt = env.dt
    every = max(1, int(round(1.0 / (fps * dt))))
    fps = 1.0 / (every * dt)
    steps = int(round(seconds / dt))
    writer = open_writer(path, fps, colors)
    rend = SceneRenderer(env.model, width, height, panels=n, camera=camera)
    obs = env.reset()
    current = [command_at(s, 0.0) for s in schedules]
    env.set_commands(current, heading=False)
    obs = env.observe()
    start = env.robot_qpos()[:, :2].copy()
    banked = np.zeros((n, 2))
    falls = np.zeros(n, dtype=np.int64)
    frames = 0
    from tqdm import tqdm
    bar = tqdm(total=steps, disable=not progress, unit="step", desc=Path(path).name, dynamic_ncols=True)
    try:
        with torch.no_grad():
            for k in range(steps + 1):
                t = k * dt
                if k % every == 0:
                    qpos = env.robot_qpos()
                    text = None
                    if labels:
                        text = [f"t {t:4.1f} s  cmd vx {c[0]:+.1f} vy {c[1]:+.1f} yaw {c[2]:+.1f}" for c in current]
                        if names:
                            text = [f"{name}  {x}" for name, x in zip(names, text)]
                    writer.append(rend.frame(qpos, text))
                    frames += 1
                if k == steps:
                    break
                want = [command_at(s, t + dt) for s in schedules]
                if want != current:
                    current = want
                    env.set_commands(current, heading=False)
                    obs = env.observe()
                a = policy(obs)
                if stochastic_std is not None:
                    noise = torch.randn(a.shape, generator=generator, device=generator.device if generator else "cpu")
                    a = a + stochastic_std * noise.to(a.device)
                before = env.robot_qpos()[:, :2]
                obs, _, done, info = env.step(a)
                d = done.cpu().numpy().astype(bool)
                if d.any():
                    to = info["time_outs"].cpu().numpy().astype(bool)
                    falls += d & ~to
                    banked[d] += before[d] - start[d]
                    start[d] = env.robot_qpos()[d, :2]
                    env.set_commands(current, heading=False)
                    obs = env.observe()
                bar.update(1)
    finally:
        bar.close()
        rend.close()
    writer.close()
    distance = np.linalg.norm(banked + env.robot_qpos()[:, :2] - start, axis=1)
    return dict(path=str(path), frames=frames, fps=fps, seconds=steps * dt, distance=distance.tolist(),
                falls=falls.tolist())


def env_config_of(saved_cfg: dict):
    """The EnvConfig a run trained with, every training randomisation turned off (config.EVAL_OFF)."""
    from ..config import EVAL_OFF
    from ..settings import from_dict
    return dataclasses.replace(from_dict(saved_cfg).env, **EVAL_OFF)


# ---------------------------------------------------------------------------- training clips
def video_evaluator(evaluator, every: int, seconds: float = 4.0, command=(1.0, 0.0, 0.0), width: int = 320,
                    height: int = 240, fps: float = 25.0, suffix: str | None = None):
    """Wrap train's `evaluator(trainer)`: besides the evaluation, write a clip of
    the deterministic policy to OUT/videos/iter_NNNNNN.(mp4|gif) at the first
    evaluation at or after every multiple of `every` iterations, and at the end.

    The evaluation row is returned unchanged. If no GL backend loads, one
    warning is printed and training goes on without clips.
    """
    if every < 1:
        raise ValueError(f"--video-every must be >= 1, got {every}")
    if evaluator is None:
        raise ValueError("--video-every writes its clips at the periodic evaluations: drop --no-eval")
    state = dict(last=None, off=False)
    suffix = suffix or default_video_suffix()

    def wrapped(trainer):
        row = evaluator(trainer)
        it = trainer.iteration
        final = it >= trainer.budget.iterations
        due = state["last"] is None or it // every > state["last"] // every or final
        if due and not state["off"]:
            state["last"] = it
            try:
                write_training_clip(trainer, Path(trainer.out) / "videos" / f"iter_{it:06d}{suffix}", seconds,
                                    command, width, height, fps)
            except (GLBackendMissing, WriterMissing) as e:
                state["off"] = True
                print(f"warning: no training videos: {e}. {GL_HINT if isinstance(e, GLBackendMissing) else ''}")
        return row

    return wrapped


def write_training_clip(trainer, path, seconds=4.0, command=(1.0, 0.0, 0.0), width=320, height=240, fps=25.0):
    """A clip of `trainer.ac`'s mean action on the training terrain (one robot, fixed command)."""
    from ..config import EVAL_OFF
    from ..env import AnymalEnv
    cfg = trainer.cfg
    env_cfg = dataclasses.replace(cfg.env, **EVAL_OFF)
    env = AnymalEnv(cfg.terrain, 1, seed=trainer.eval_seed if hasattr(trainer, "eval_seed") else 0,
                    nthread=1, device=trainer.device, cfg=env_cfg, engine=cfg.engine)
    ac = trainer.ac
    was_training = ac.training
    ac.eval()
    try:
        return record(ac.act_inference, env, path, seconds, [((0.0, tuple(command)),)], fps, width, height,
                      labels=True, progress=False)
    finally:
        ac.train(was_training)


def parse_schedule(text: str):
    """'demo' or 'T:vx,vy,yaw;T:vx,vy,yaw;...' (T: start second) -> ((T, (vx, vy, yaw)), ...)."""
    if text.strip().lower() == "demo":
        return DEMO_SCHEDULE
    out = []
    for part in text.split(";"):
        part = part.strip()
        if not part:
            continue
        try:
            t, c = part.split(":")
            vals = tuple(float(x) for x in c.split(","))
            t = float(t)
        except ValueError:
            raise ValueError(f"bad schedule entry {part!r}: write START_S:vx,vy,yaw, e.g. 0:1,0,0;4:0,0,1;8:0,0,0")
        if len(vals) != 3 or not math.isfinite(t) or t < 0:
            raise ValueError(f"bad schedule entry {part!r}: write START_S:vx,vy,yaw")
        out.append((t, vals))
    if not out:
        raise ValueError("empty schedule")
    out.sort(key=lambda e: e[0])
    if out[0][0] > 0:
        out.insert(0, (0.0, (0.0, 0.0, 0.0)))
    return tuple(out)
