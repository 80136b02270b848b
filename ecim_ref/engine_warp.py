"""The physics-engine seam over MuJoCo Warp: N ANYmal simulations on a GPU (or on Warp's CPU device).

Paper section: Sec. 4.1 (the paper trains 2048 robots at a time in Isaac Gym
on a GPU). `WarpEngine` implements engine.py's `Engine` over `mujoco_warp`
(MJWarp, MuJoCo's own GPU engine, `pip install -e '.[gpu]'`), so env.py's
task code runs unchanged where the state lives. Nothing imports warp unless
`make_engine("warp", ...)` is called.

How it maps the seam (engine.Engine's interface, by duck typing: see WarpEngine)
--------------------------------------------------------------------------------
- One `mjw.Model` and one `mjw.Data` with nworld = N; `qpos`, `qvel`, `ctrl`,
  `actuator_force`, `sensordata` are `wp.to_torch` views of the Data arrays
  (no copies; float32, MJWarp's precision).
- Per-robot model values: an MJWarp model field whose spec starts with "*"
  has a leading batch dimension that kernels index as `worldid % shape[0]`;
  `put_model` gives it size 1 (shared). `set_geom_friction` replaces
  `geom_friction` by an [N, ngeom] copy on its first call (as mujoco.batch's
  `expand`); `add_body_mass` replaces `body_mass` and every field that
  `mjw.set_const` derives from it (`body_subtreemass`, `body_invweight0`,
  `dof_invweight0`, `actuator_acc0`, `tendon_invweight0`) by [N, ...] copies,
  then runs `mjw.set_const`, as the CPU engine runs `Batch.set_const`.
- `reset(ids, ...)` clears the state of those worlds as `mj_resetData` does
  (time, act, qacc_warmstart, applied forces, the sticky overflow flags,
  and the outputs sensordata and actuator_force), then writes qpos and qvel;
  every other Data field is recomputed by the next step.
- `step(nstep)` runs `mjw.step` nstep times; on CUDA the nstep steps are
  captured once into a CUDA graph (`wp.ScopedCapture`) and replayed (the
  first call of each nstep runs eagerly, which also compiles the kernels);
  a capture that fails (e.g. a driver without graph support) falls back to
  eager launches, once, with a warning. Warp's work runs on Warp's stream,
  ordered against torch's current stream by events both ways.
- Unstable worlds: a NaN/inf in qpos or qvel, or an overflow that made
  MJWarp drop constraint rows (nefc > njmax, njmax_nnz) or contacts
  (broadphase, narrowphase or CCD buffers); a height-field pair with more
  than 50 prisms in contact is not flagged (CPU MuJoCo caps a pair's
  contacts at 50 as well). The CPU engine
  flags the same cases (MuJoCo resets a world whose arena is full or whose
  state went bad); the task resets only those robots. MJWarp never resets a
  world by itself, so a NaN stays in that row until the task resets it.
  Contact buffers are pooled over worlds, so a contact overflow flags every
  world (a warning says to raise nconmax). Overflows are counted in
  `overflow_counts`, never printed (`opt.warn_overflow = 0`).
- `state_dict()` holds the keys of the CPU engine (time, qpos, qvel, act,
  qacc_warmstart, ctrl, expected_time) as float64 numpy arrays.

Buffer sizes (what the paper leaves open; our choice)
-----------------------------------------------------
MJWarp allocates contacts and constraint rows once: `nconmax` contacts per
world on average (a pool of N x nconmax shared by every world) and `njmax`
constraint rows per world (a hard per-world cap). `probe_sizes` measures
them on the terrain with CPU MuJoCo: the robot is dropped standing (keyframe
pose and controls), upside down and on either side (base and legs on the
ground) at a 6 x 4 grid of points over the height field (one point on a
plane), 40 steps each;
the largest contact and constraint counts seen, times `MARGIN` (2), are the
sizes, at least `MIN_NCONMAX` = 32 contacts and `MIN_NJMAX` = 160 rows (the
whole robot on the ground at once). Measured on the default terrains, terrain
seed 0 (largest contacts / rows -> nconmax / njmax): flat 4 / 28 -> 32 / 160; slope, rough,
stairs_up 36 / 156 -> 72 / 312; stairs_down 41 / 176 -> 82 / 352;
slope_down 42 / 180 -> 84 / 360; stepping_stones 109 / 448 -> 218 / 896 (a
fallen base across stone edges). `nconmax=` / `njmax=` override them.

Determinism
-----------
Warp's CPU device runs each kernel's threads in order, so two runs there are
bit-identical (tested). On a GPU, MJWarp's default uses floating-point
atomics and unordered contact lists: runs are not bit-reproducible.
`deterministic=True` sets MJWarp's `opt.deterministic = DeterminismType.ALL`
(ordered contacts, canonical constraint rows, invariant atomics), whose
run-to-run determinism MJWarp's own tests check; it costs speed, runs here on
Warp's CPU device, is untested on a GPU (none was available), and does not
make torch's own CUDA kernels deterministic.

References: MuJoCo Warp documentation and source (`mujoco_warp` 4.0:
`put_model(batch_sizes=...)`, `make_data`, `set_const`, `OverflowType`,
`DeterminismType`); NVIDIA Warp documentation (`wp.to_torch`,
`wp.ScopedCapture`, streams).
"""

from __future__ import annotations

import math
import warnings

import mujoco
import numpy as np
import torch

MARGIN = 2.0
"""Buffer sizes = MARGIN x the largest contact / constraint counts of the probe."""
MIN_NCONMAX, MIN_NJMAX = 32, 160
"""Floors of the sizes: every robot geom on the ground at once (base box 4 contacts, 8 capsules 2 each,
4 feet 1: 24 contacts, 96 pyramidal rows, plus 12 friction-loss and 4 limit rows) fits."""

_MASS_FIELDS = ("body_mass", "body_subtreemass", "body_invweight0", "dof_invweight0", "actuator_acc0",
                "tendon_invweight0")
"""body_mass and the per-robot fields mjw.set_const derives from it."""


def _import_warp():
    try:
        import warp as wp
        import mujoco_warp as mjw
    except ImportError as e:
        raise ValueError(f"the warp engine needs the gpu extra ({e.name} is missing): pip install -e '.[gpu]'"
                         ) from None
    wp.config.quiet = True  # no start-up banner
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)  # no line per compiled module
    return wp, mjw


def probe_sizes(model: mujoco.MjModel, steps: int = 40, grid=(6, 4)) -> dict:
    """The largest contact and constraint counts of CPU MuJoCo over the terrain
    (see the module docstring): {"ncon": ..., "nefc": ..., "points": ...}."""
    d = mujoco.MjData(model)
    key = 0 if model.nkey else -1
    hf = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD]
    if hf:
        g = hf[0]
        sx, sy = model.hfield_size[model.geom_dataid[g], :2]
        cx, cy = model.geom_pos[g, :2]
        xs = cx + sx * np.linspace(-0.9, 0.9, grid[0])
        ys = cy + sy * np.linspace(-0.9, 0.9, grid[1])
        points = [(x, y) for x in xs for y in ys]
    else:
        points = [(0.0, 0.0)]
    c = math.sqrt(0.5)
    poses = ((None, 0.62), (np.array([0.0, 1.0, 0.0, 0.0]), 0.25),  # standing; upside down
             (np.array([c, c, 0.0, 0.0]), 0.3), (np.array([c, -c, 0.0, 0.0]), 0.3))  # on either side
    ncon = nefc = 0
    geomid = np.zeros(1, dtype=np.int32)
    for x, y in points:
        z = mujoco.mj_ray(model, d, np.array([x, y, 100.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geomid)
        ground = 100.0 - z if z >= 0 else 0.0
        for quat, height in poses:
            if key >= 0:
                mujoco.mj_resetDataKeyframe(model, d, key)
            else:
                mujoco.mj_resetData(model, d)
            d.qpos[:3] = (x, y, ground + height)
            if quat is not None:
                d.qpos[3:7] = quat
            for _ in range(steps):
                mujoco.mj_step(model, d)
                ncon, nefc = max(ncon, d.ncon), max(nefc, d.nefc)
    return dict(ncon=int(ncon), nefc=int(nefc), points=len(points))


class WarpEngine:
    """engine.py's `Engine` over `mujoco_warp`: N worlds of one model on a CUDA device or Warp's CPU device.

    It implements every attribute and method of `engine.Engine` without subclassing it:
    `engine.make_engine` imports this module, and the package has no import cycle
    (tests/test_import_graph.py); tests/test_engine_warp.py checks the interface name by name.
    """

    _STATE = ("time", "qpos", "qvel", "act", "qacc_warmstart", "ctrl")
    fused_law = False
    """The lagged PD law runs in the task's torch, one engine call per substep (no `step_law`)."""
    _STRUCTURAL = ("NEFC", "NJMAX_NNZ", "BROADPHASE", "NARROWPHASE", "CCD")
    """Overflows after which MJWarp dropped constraint rows or contacts: the world is flagged unstable."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, nthread: int = 2, device="cpu",
                 nconmax: int | None = None, njmax: int | None = None, graph: bool = True,
                 deterministic: bool = False):
        wp, mjw = _import_warp()
        self._wp, self._mjw = wp, mjw
        dev = torch.device(device)
        if dev.type == "cuda":
            if not torch.cuda.is_available():
                raise ValueError("the warp engine on cuda needs a CUDA build of torch and a GPU")
            dev = torch.device("cuda", torch.cuda.current_device() if dev.index is None else dev.index)
            wp_dev = f"cuda:{dev.index}"
        elif dev.type == "cpu":
            wp_dev = "cpu"
        else:
            raise ValueError(f"the warp engine runs on cpu (Warp's CPU device) or cuda, not on {device!r}")
        self.model, self.num_envs, self.device = model, int(num_envs), dev
        self.wp_device = wp.get_device(wp_dev)
        self._cuda = self.wp_device.is_cuda
        if nconmax is None or njmax is None:
            self.probe = probe_sizes(model)
            nconmax = nconmax or max(MIN_NCONMAX, math.ceil(MARGIN * self.probe["ncon"]))
            njmax = njmax or max(MIN_NJMAX, math.ceil(MARGIN * self.probe["nefc"]))
        else:
            self.probe = None
        self.nconmax, self.njmax = int(nconmax), int(njmax)
        with wp.ScopedDevice(self.wp_device):
            self.m = mjw.put_model(model)
            self.m.opt.warn_overflow = 0  # counted in overflow_counts, never printed
            if deterministic:
                self.m.opt.deterministic = int(mjw.DeterminismType.ALL)
            self.d = mjw.make_data(model, nworld=self.num_envs, nconmax=self.nconmax, njmax=self.njmax)
            if model.nkey:  # the keyframe's pose and controls, as the CPU engine starts
                self.d.qpos.assign(np.tile(model.key_qpos[0], (self.num_envs, 1)).astype(np.float32))
                self.d.ctrl.assign(np.tile(model.key_ctrl[0], (self.num_envs, 1)).astype(np.float32))
        t = wp.to_torch
        d = self.d
        self._time, self.qpos, self.qvel, self.ctrl = t(d.time), t(d.qpos), t(d.qvel), t(d.ctrl)
        self.actuator_force, self.sensordata = t(d.actuator_force), t(d.sensordata)
        self._act, self._warm, self._overflow = t(d.act), t(d.qacc_warmstart), t(d.overflow)
        self._zero_on_reset = [t(a) for a in (d.qfrc_applied, d.xfrc_applied, d.qacc, d.act_dot)]
        OverflowType = mjw.OverflowType
        self._bad_overflow = int(sum(int(getattr(OverflowType, k)) for k in self._STRUCTURAL))
        self.overflow_counts = {k: 0 for k in self._STRUCTURAL}
        self._overflow_types = {k: int(getattr(OverflowType, k)) for k in self._STRUCTURAL}
        self._contact_overflow = int(OverflowType.BROADPHASE) | int(OverflowType.NARROWPHASE)
        self._warned = False
        self._use_graph = bool(graph) and self._cuda
        self._graphs: dict[int, object] = {}
        self._eager_seen: set[int] = set()
        self._stream = wp.get_stream(self.wp_device) if self._cuda else None
        self._friction_expanded = self._mass_expanded = False

    # ------------------------------------------------------------------ device work
    class _OnDevice:
        """Run Warp's work on its device and stream, ordered after torch's pending work and before torch's next."""

        def __init__(self, eng):
            self.eng = eng

        def __enter__(self):
            e, wp = self.eng, self.eng._wp
            self.dev = wp.ScopedDevice(e.wp_device)
            self.dev.__enter__()
            if e._cuda:
                self.ts = wp.stream_from_torch(torch.cuda.current_stream(e.device))
                e._stream.wait_stream(self.ts)
            return self

        def __exit__(self, *exc):
            e = self.eng
            if e._cuda:
                self.ts.wait_stream(e._stream)
            self.dev.__exit__(*exc)
            return False

    def _steps(self, nstep: int) -> None:
        for _ in range(nstep):
            self._mjw.step(self.m, self.d)

    def _run(self, nstep: int) -> None:
        wp = self._wp
        if not self._use_graph or nstep not in self._eager_seen:
            self._eager_seen.add(nstep)  # the first call compiles every kernel: eager
            self._steps(nstep)
            return
        g = self._graphs.get(nstep)
        if g is None:
            try:
                with wp.ScopedCapture(device=self.wp_device, stream=self._stream) as cap:
                    self._steps(nstep)
                g = self._graphs[nstep] = cap.graph
            except Exception as exc:  # no graph support: launch eagerly from now on
                warnings.warn(f"warp engine: CUDA graph capture failed ({type(exc).__name__}: {exc}); "
                              "stepping without graphs")
                self._use_graph, self._graphs = False, {}
                self._steps(nstep)
                return
        wp.capture_launch(g, stream=self._stream)

    # ------------------------------------------------------------------ the seam
    def reset(self, ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        ids = ids.to(self.device)
        if ids.numel() == 0:
            return
        self._time[ids] = 0.0
        self._act[ids] = 0.0
        self._warm[ids] = 0.0
        self._overflow[ids] = 0
        self.sensordata[ids] = 0.0
        self.actuator_force[ids] = 0.0
        for a in self._zero_on_reset:
            a[ids] = 0.0
        self.qpos[ids] = qpos.to(self.device, self.qpos.dtype)
        self.qvel[ids] = qvel.to(self.device, self.qvel.dtype)

    def step(self, nstep: int) -> torch.Tensor:
        with self._OnDevice(self):
            self._run(int(nstep))
        bad = ~(torch.isfinite(self.qpos).all(-1) & torch.isfinite(self.qvel).all(-1))
        ov = self._overflow
        flagged = (ov & self._bad_overflow) != 0
        if bool(flagged.any()):
            for k, bit in self._overflow_types.items():
                self.overflow_counts[k] += int(((ov & bit) != 0).sum())
            if not self._warned and bool(((ov & self._contact_overflow) != 0).any()):
                self._warned = True
                warnings.warn(f"warp engine: more contacts than nconmax={self.nconmax} per world on average; "
                              "every world of that step is reset (raise nconmax)")
            ov.zero_()
        return bad | flagged

    def _expand(self, name: str) -> torch.Tensor:
        """Give model field `name` one row per world (a copy of the shared row); its torch view."""
        wp = self._wp
        a = getattr(self.m, name)
        if a.shape[0] != self.num_envs:
            with wp.ScopedDevice(self.wp_device):
                rows = np.repeat(a.numpy()[:1], self.num_envs, axis=0)
                setattr(self.m, name, wp.array(rows, dtype=a.dtype, shape=(self.num_envs, *a.shape[1:])))
            self._graphs = {}  # captured graphs hold the old arrays
        return wp.to_torch(getattr(self.m, name))

    def set_geom_friction(self, ids: torch.Tensor, geoms, mu: torch.Tensor) -> None:
        """Sliding friction of `geoms` in robots `ids`: mu [len(ids), len(geoms)]."""
        fr = self._expand("geom_friction")  # [N, ngeom, 3]
        i = ids.to(self.device)[:, None]
        g = torch.as_tensor(np.asarray(geoms), device=self.device)[None, :]
        fr[i, g, 0] = mu.to(self.device, fr.dtype)

    def add_body_mass(self, ids: torch.Tensor, body: int, dm: torch.Tensor) -> None:
        """Add dm [len(ids)] kg to `body` of robots `ids`, then recompute the derived constants (mjw.set_const)."""
        views = {k: self._expand(k) for k in _MASS_FIELDS if getattr(self.m, k).shape[0] >= 1
                 and getattr(self.m, k).size > 0}
        mass = views["body_mass"]
        mass[ids.to(self.device), body] += dm.to(self.device, mass.dtype)
        with self._OnDevice(self):
            self._mjw.set_const(self.m, self.d)

    def _sync(self) -> None:
        """Wait for torch's and Warp's pending work on the device (before host reads and after host writes)."""
        if self._cuda:
            torch.cuda.synchronize(self.device)
            self._wp.synchronize_device(self.wp_device)

    def state_dict(self) -> dict:
        """The CPU engine's keys, as float64 numpy arrays (so a checkpoint reads the same on either engine)."""
        self._sync()
        sd = {k: getattr(self.d, k).numpy().astype(np.float64) for k in self._STATE}
        sd["expected_time"] = sd["time"].copy()
        return sd

    def load_state_dict(self, sd: dict) -> None:
        self._sync()
        for k in self._STATE:
            a = getattr(self.d, k)
            a.assign(np.asarray(sd[k], dtype=np.float32).reshape(a.shape))
        self._sync()
