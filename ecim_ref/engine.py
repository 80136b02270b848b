"""The physics-engine seam: what the ANYmal task needs from a simulator, and no more.

Paper section: Sec. 4.1 (the paper simulates in Isaac Gym; we simulate in
MuJoCo). The task (env.py) is written once in torch over this interface, so a
CPU engine and a GPU engine run the same task code where the state lives.

The interface (`Engine`)
------------------------
- built from an `MjModel` and a number of robots N;
- `qpos` [N, nq], `qvel` [N, nv], `ctrl` [N, nu]: the state and the controls,
  torch tensors on `device` that the task reads and writes in place;
- `actuator_force` [N, nu], `sensordata` [N, nsensordata]: outputs of the last
  step, torch tensors on `device` (read-only for the task);
- `reset(ids, qpos, qvel)`: rows `ids` start afresh from that pose;
- `step(nstep) -> unstable [N] bool`: advance every robot by nstep physics
  substeps; the robots whose simulation went unstable are flagged (the task
  resets them);
- `fused_law`, `step_law(nstep, target, law)`: where `fused_law` is True,
  nstep substeps under the lagged PD law `law` (actuator.LaggedPD) in one
  call, the law computed inside MuJoCo's step (fused_actuator.py), bit for
  bit the same as `law.torque` then `step(1)`, nstep times;
- `set_geom_friction(ids, geoms, mu)`, `add_body_mass(ids, body, dm)`: per-robot
  model values (domain randomisation);
- `state_dict()` / `load_state_dict()`: everything a bit-exact resume needs.

`WarpEngine` (engine_warp.py, imported only by `make_engine("warp", ...)`)
implements it over MuJoCo Warp, on a CUDA device or Warp's CPU device.

`BatchEngine` implements it over `mujoco.batch.Batch` (MuJoCo 4, CPU): the
state tensors are zero-copy torch views of the arrays the batch binds, so the
task's writes reach the simulation without a copy, and the batch is
bit-identical at any thread count.

What we chose: an unstable simulation is one that MuJoCo reset after a
warning (its clock no longer matches the steps taken), that raised a
`SimulationError` (it kept its old state), or whose state holds a NaN/inf;
MuJoCo's warnings are counted, never printed (an unstable run would print one
per robot and step).

References: MuJoCo 4 `mujoco.batch` documentation.
"""

from __future__ import annotations

import warnings

import mujoco
import mujoco.batch as mjb
import numpy as np
import torch

from . import fused_actuator
from .config import ENGINES

MUJOCO_WARNINGS = [0]
"""MuJoCo warnings seen by this process (counted, never printed)."""


def _count_warning(msg: str) -> None:
    MUJOCO_WARNINGS[0] += 1


mujoco.set_mju_user_warning(_count_warning)


class Engine:
    """The seam's interface; see the module docstring. Subclasses set the attributes."""

    num_envs: int
    device: torch.device
    model: mujoco.MjModel
    qpos: torch.Tensor
    qvel: torch.Tensor
    ctrl: torch.Tensor
    actuator_force: torch.Tensor
    sensordata: torch.Tensor
    fused_law: bool = False

    def reset(self, ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        raise NotImplementedError

    def step(self, nstep: int) -> torch.Tensor:
        raise NotImplementedError

    def set_geom_friction(self, ids: torch.Tensor, geoms, mu: torch.Tensor) -> None:
        raise NotImplementedError

    def add_body_mass(self, ids: torch.Tensor, body: int, dm: torch.Tensor) -> None:
        raise NotImplementedError

    def state_dict(self) -> dict:
        raise NotImplementedError

    def load_state_dict(self, sd: dict) -> None:
        raise NotImplementedError


def _view(a: np.ndarray) -> torch.Tensor:
    """A zero-copy torch view of a bound array (outputs are read-only arrays)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "non-writable array": the task only reads outputs
        return torch.from_numpy(a)


class BatchEngine(Engine):
    """`Engine` over `mujoco.batch.Batch`: N MuJoCo simulations of one model on a CPU thread pool."""

    _STATE = ("time", "qpos", "qvel", "act", "qacc_warmstart", "ctrl")

    def __init__(self, model: mujoco.MjModel, num_envs: int, nthread: int = 2, device="cpu"):
        if torch.device(device).type != "cpu":
            raise ValueError(f"the mujoco.batch engine runs on the CPU, not on {device!r}")
        self.model, self.num_envs, self.device = model, int(num_envs), torch.device("cpu")
        self.batch = mjb.Batch(model, self.num_envs, nthread)
        b = self.batch
        self._time = b.bind("time")
        self.qpos, self.qvel, self.ctrl = _view(b.bind("qpos")), _view(b.bind("qvel")), _view(b.bind("ctrl"))
        self.actuator_force, self.sensordata = _view(b.bind("actuator_force")), _view(b.bind("sensordata"))
        self.expected_time = np.zeros(self.num_envs)
        self._friction = self._mass = None
        self.fused_law = model.nuserdata > 0 and model.nuserdata == fused_actuator.nuserdata(model.nu)
        if self.fused_law:  # the model carries the lagged PD law's inputs in its userdata
            self._rows, self._userdata = b.state, _view(b.bind("userdata"))
            self._rows_before = np.empty_like(self._rows)
            self.fused_law = fused_actuator.install()

    def reset(self, ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        idx = ids.cpu().numpy()
        if idx.size == 0:
            return
        self.batch.reset(idx, keyframe=0, stage=int(mujoco.mjtStage.mjSTAGE_NONE))
        self.qpos[ids], self.qvel[ids] = qpos.to(self.qpos.dtype), qvel.to(self.qvel.dtype)
        self.expected_time[idx] = 0.0

    def step(self, nstep: int) -> torch.Tensor:
        unstable = np.zeros(self.num_envs, dtype=bool)
        try:
            self.batch.step(nstep=nstep)
        except mjb.SimulationError as e:  # those simulations kept their old state
            unstable[e.ids] = True
        self.expected_time += nstep * self.model.opt.timestep
        unstable |= np.abs(self._time - self.expected_time) > 1e-6  # MuJoCo reset it after a warning
        bad = ~(torch.isfinite(self.qpos).all(-1) & torch.isfinite(self.qvel).all(-1))
        return torch.from_numpy(unstable) | bad

    def step_law(self, nstep: int, target: torch.Tensor, law) -> torch.Tensor:
        """`nstep` physics substeps towards the joint targets `target` [N, nu] under the lagged PD law `law`
        (actuator.LaggedPD, whose lagged torques it advances), in one call: MuJoCo computes the law before every
        substep (fused_actuator.py). Returns unstable [N] bool, as `step`.

        Bit for bit the reference path (`law.torque` before each of nstep `step(1)` calls): a robot flagged
        unstable here (an error, a reset after a warning, a NaN) is replayed from its state before the call on
        the reference path (`_replay`), so that it ends as the reference path would have left it; every other
        robot's substeps are the reference path's. expected_time advances by one physics step at a time, as
        there."""
        h, ud = self.model.opt.timestep, self._userdata
        fused_actuator.arm(ud, law, target, qpos_adr=7, qvel_adr=6)
        np.copyto(self._rows_before, self._rows)
        expected_before = self.expected_time.copy()
        unstable = np.zeros(self.num_envs, dtype=bool)
        try:
            self.batch.step(nstep=nstep)
        except mjb.SimulationError as e:  # those simulations kept their old state
            unstable[e.ids] = True
        finally:
            ud[:, 0] = 0.0  # disarmed: no MuJoCo call outside this one computes the law
        for _ in range(nstep):
            self.expected_time += h
        unstable |= np.abs(self._time - self.expected_time) > 1e-6
        unstable = torch.from_numpy(unstable) | ~(torch.isfinite(self.qpos).all(-1) & torch.isfinite(self.qvel).all(-1))
        law.tau.copy_(fused_actuator.lagged_torque(ud))
        if unstable.any():
            ids = unstable.nonzero()[:, 0]
            unstable[ids] = self._replay(ids, nstep, target, law, expected_before)
        return unstable

    def _replay(self, ids: torch.Tensor, nstep: int, target: torch.Tensor, law, expected_before) -> torch.Tensor:
        """The reference path for robots `ids` from their state before `step_law`'s call: the law in torch
        (`law.torque` on their rows), then one `Batch.step` of those robots, nstep times, each followed by
        `step`'s checks; their flags [len(ids)]."""
        idx, h = ids.numpy(), self.model.opt.timestep
        self._rows[idx] = self._rows_before[idx]  # userdata included: disarmed, the lag as before the call
        self._userdata[ids, 0] = 0.0
        law.tau[ids] = fused_actuator.lagged_torque(self._userdata)[ids]
        self.expected_time[idx] = expected_before[idx]
        flags = torch.zeros(len(idx), dtype=torch.bool)
        for _ in range(nstep):
            self.ctrl[ids] = law.torque(target[ids], self.qpos[ids, 7:], self.qvel[ids, 6:], ids=ids)
            failed = np.zeros(len(idx), dtype=bool)
            try:
                self.batch.step(ids=idx, nstep=1)
            except mjb.SimulationError as e:
                failed = np.isin(idx, e.ids)
            self.expected_time[idx] += 1 * h
            failed |= np.abs(self._time[idx] - self.expected_time[idx]) > 1e-6
            q, v = self.qpos[ids], self.qvel[ids]
            flags |= torch.from_numpy(failed) | ~(torch.isfinite(q).all(-1) & torch.isfinite(v).all(-1))
        return flags

    def set_geom_friction(self, ids: torch.Tensor, geoms, mu: torch.Tensor) -> None:
        """Sliding friction of `geoms` in robots `ids`: mu [len(ids), len(geoms)]."""
        if self._friction is None:
            self._friction = self.batch.expand("geom_friction")
        self._friction[np.ix_(ids.cpu().numpy(), np.asarray(geoms), [0])] = mu.cpu().numpy()[..., None]

    def add_body_mass(self, ids: torch.Tensor, body: int, dm: torch.Tensor) -> None:
        """Add dm [len(ids)] kg to `body` of robots `ids`, then recompute the derived constants."""
        if self._mass is None:
            self._mass = self.batch.expand("body_mass")
        self._mass[ids.cpu().numpy(), body] += dm.cpu().numpy()
        self.batch.set_const()

    def state_dict(self) -> dict:
        sd = {k: self.batch.bind(k).copy() for k in self._STATE}
        sd["expected_time"] = self.expected_time.copy()
        return sd

    def load_state_dict(self, sd: dict) -> None:
        for k in self._STATE:
            self.batch.bind(k)[:] = sd[k]
        self.expected_time[:] = sd["expected_time"]


def resolve_engine(name: str, device="cpu") -> str:
    """The engine that `name` (one of config.ENGINES) means on `device`: "auto" is "warp" on a CUDA
    device, else "batch" (mujoco.batch, CPU); "warp" is engine_warp.py (MuJoCo Warp, CUDA or Warp's CPU)."""
    if name not in ENGINES:
        raise ValueError(f"unknown engine {name!r}; valid: {', '.join(ENGINES)}")
    if name == "auto":
        return "warp" if torch.device(device).type == "cuda" else "batch"
    return name


def make_engine(name: str, model: mujoco.MjModel, num_envs: int, nthread: int = 2, device="cpu", **kw) -> Engine:
    """The engine called `name` ("batch": mujoco.batch on the CPU; "warp": MuJoCo Warp on `device`,
    imported only here, a missing extra a one-line ValueError; "auto": resolve_engine's choice)."""
    name = resolve_engine(name, device)
    if name == "batch":
        return BatchEngine(model, num_envs, nthread, device, **kw)
    from .engine_warp import WarpEngine  # lazy: warp is imported only when asked for
    return WarpEngine(model, num_envs, nthread, device, **kw)
