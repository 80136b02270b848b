"""`python -m ecim_ref play CHECKPOINT --out FILE.gif|.mp4`: watch a policy walk.

Not part of the paper. Loads a checkpoint (or slim policy.pt), turns off every
training randomisation (config.EVAL_OFF), runs the deterministic policy (the
mean action; `--stochastic` samples with the policy's std) under fixed
commands or a command schedule, and renders it offscreen (video.py: EGL by
default, OSMesa with MUJOCO_GL=osmesa) with a camera that follows the base.

Examples:
    python -m ecim_ref play evidence/runs/ppo/flat/seed1/policy.pt --command 1,0,0 --seconds 5 --out walk.gif
    python -m ecim_ref play CK --command=0,0.5,0 --command=1,0,0 --out two.mp4   # two robots side by side
    python -m ecim_ref play CK --schedule demo --seconds 10 --out demo.mp4       # walk, turn, stop
    python -m ecim_ref play evidence/runs/{ppo,ecim}/stairs_up/seed1/policy.pt --level 4 --out pair.gif  # side by side
    python -m ecim_ref play CK --schedule "0:1,0,0;3:0,0,1;6:0,0,0" --out s.gif
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from pathlib import Path

from .writers import GL_HINT



def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The `play` subcommand's options."""
    from ..arguments import command_arg, engine_arguments, positive_float, positive_int
    p.add_argument("checkpoint", type=Path, nargs="+",
                   help="a checkpoint.pt or policy.pt; two or more (runs of one task configuration, for example "
                        "PPO and ECIM on one terrain) walk side by side, each under every command")
    p.add_argument("--out", type=Path, required=True,
                   help="FILE.gif (Pillow) or FILE.mp4 (imageio-ffmpeg); a video there is replaced (a generated "
                        "artefact, written whole or not at all), a run's own clip (RUN/videos/) never")
    p.add_argument("--terrain", default=None, help="default: the checkpoint's")
    p.add_argument("--level", type=int, default=0, help="terrain row (difficulty) the robots start on")
    p.add_argument("--command", type=command_arg, action="append",
                   help="vx,vy,yaw_rate (default 1,0,0); repeat it for robots side by side; "
                        "write --command=-0.5,0,0 when it starts with a minus")
    p.add_argument("--schedule", default=None,
                   help="'demo' (walk 4 s, turn 4 s, stop) or 'START_S:vx,vy,yaw;START_S:...' for every robot")
    p.add_argument("--robots", type=positive_int, default=1, help="robots per command, side by side")
    p.add_argument("--seconds", type=positive_float, default=8.0)
    p.add_argument("--fps", type=positive_float, default=25.0, help="rounded to 50 Hz / an integer")
    p.add_argument("--width", type=int, default=0, help="panel width in pixels (default 640 for MP4, 400 for GIF)")
    p.add_argument("--height", type=int, default=0, help="panel height (default 480 for MP4, 300 for GIF)")
    p.add_argument("--colors", type=int, default=96, help="GIF palette size")
    p.add_argument("--stochastic", action="store_true", help="sample actions with the policy's std")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--camera-distance", type=float, default=2.6)
    p.add_argument("--camera-azimuth", type=float, default=135.0, help="degrees, world frame (90: from the side)")
    p.add_argument("--camera-elevation", type=float, default=-18.0)
    p.add_argument("--no-label", action="store_true", help="no time / command text in the frames")
    p.add_argument("--nthread", type=int, default=1)
    engine_arguments(p)
    p.add_argument("--no-progress", action="store_true")
    return p


def play(args) -> dict:
    """Render the rollout `args` describe; returns video.record's summary."""
    import torch
    from . import video
    from ..env import AnymalEnv
    from ..evaluate import load_policy
    if not args.seconds > 0:
        raise ValueError(f"--seconds must be positive, got {args.seconds}")
    if args.robots < 1:
        raise ValueError(f"--robots must be >= 1, got {args.robots}")
    suffix = Path(args.out).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"--out must end in .gif or .mp4, got {args.out}")
    from ..run_folder import refuse_run_file
    refuse_run_file(args.out)
    width = args.width or (640 if suffix == ".mp4" else 400)
    height = args.height or (480 if suffix == ".mp4" else 300)
    checkpoints = args.checkpoint
    loaded = [load_policy(c) for c in checkpoints]
    cfg = loaded[0][1]
    env_cfg = video.env_config_of(cfg)
    for c, (_, other) in zip(checkpoints[1:], loaded[1:]):
        if video.env_config_of(other) != env_cfg or other["terrain"] != cfg["terrain"]:
            raise ValueError(f"{c} was trained with another task configuration than {checkpoints[0]}; "
                             "side by side takes runs of one terrain and task")
    terrain = args.terrain or cfg["terrain"]
    if args.schedule:
        base = [video.parse_schedule(args.schedule)] * max(1, len(args.command or [None]))
    else:
        base = [((0.0, tuple(c)),) for c in (args.command or [(1.0, 0.0, 0.0)])]
    per_policy = [s for s in base for _ in range(args.robots)]
    k = len(per_policy)
    schedules = per_policy * len(loaded)
    env = AnymalEnv(terrain, len(schedules), seed=args.seed, nthread=args.nthread, device=args.device, cfg=env_cfg,
                    engine=args.engine)
    acs = [ac.to(env.device) for ac, _ in loaded]

    def policy(obs):  # robots [i k, (i + 1) k) walk with checkpoint i
        return torch.cat([ac.act_inference(obs[i * k:(i + 1) * k]) for i, ac in enumerate(acs)])

    names = None
    if len(loaded) > 1:
        names = [f"{c['variant']} seed {c['seed']}" for _, c in loaded for _ in range(k)]
    if args.level:
        _set_level(env, args.level)
    std = gen = None
    if args.stochastic:
        std = torch.cat([ac.std.detach().expand(k, -1) for ac in acs])
        gen = torch.Generator().manual_seed(args.seed)
    cam = video.Camera(distance=args.camera_distance, azimuth=args.camera_azimuth, elevation=args.camera_elevation)
    return video.record(policy, env, args.out, args.seconds, schedules, args.fps, width, height, cam,
                        std, gen, labels=not args.no_label, progress=not args.no_progress, colors=args.colors,
                        names=names)


def _set_level(env, level: int) -> None:
    """Start every robot on terrain row `level` (as evaluate.rollout places robots)."""
    rows = env.terrain.origins.shape[0]
    if not 0 <= level < rows:
        raise ValueError(f"--level must be in [0, {rows - 1}] for terrain {env.terrain.name!r}, got {level}")
    env.set_levels([level] * env.num_envs)


def _gl_failure(e: BaseException) -> bool:
    """Whether an exception came out of an OpenGL backend's import (PyOpenGL, mujoco.egl / osmesa / glfw)."""
    files = [f.filename.replace("\\", "/") for f in traceback.extract_tb(e.__traceback__)]
    return any(k in f for f in files for k in ("/OpenGL/", "/gl_context", "/mujoco/egl", "/mujoco/osmesa",
                                                 "/mujoco/glfw", "/glfw/"))


def run(args) -> int:
    """The `play` subcommand: 0 on success, 2 on a bad argument or file, 3 without a GL backend."""
    from ..run_folder import FolderError, refuse_run_file
    try:
        refuse_run_file(args.out)  # before the GL backend loads
    except FolderError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        from . import video
    except Exception as e:  # `import mujoco` loads the MUJOCO_GL backend and fails there when it is missing
        if not _gl_failure(e):
            raise
        gl = os.environ.get("MUJOCO_GL", "")
        print(f"error: MuJoCo could not load its OpenGL backend MUJOCO_GL={gl!r} ({type(e).__name__}: {e})",
              file=sys.stderr)
        print(GL_HINT, file=sys.stderr)
        return 3
    from ..run_folder import CheckpointError
    try:
        r = play(args)
    except video.GLBackendMissing as e:
        print(f"error: {e}", file=sys.stderr)
        print(GL_HINT, file=sys.stderr)
        return 3
    except (video.WriterMissing, ValueError, CheckpointError, FileNotFoundError, PermissionError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    kb = Path(r["path"]).stat().st_size / 1024
    dist = ", ".join(f"{d:.2f}" for d in r["distance"])
    print(f"wrote {r['path']}: {r['frames']} frames at {r['fps']:g} fps ({r['seconds']:g} s), {kb:.0f} kB; "
          f"distance walked {dist} m; falls {sum(r['falls'])}")
    return 0
