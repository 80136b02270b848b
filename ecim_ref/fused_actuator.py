"""The lagged PD law of actuator.py inside MuJoCo's step, bit for bit: one engine call per policy step.

Not an equation of the paper: a speed-up of the plant's actuator (actuator.py),
which computes the joint torque before every physics substep. Computed in
torch, that law needs one engine call per substep (8 per policy step), each a
round trip through the batch's threads. Here the same law is a C function
that MuJoCo calls as its control callback (`mjcb_control`) inside every
substep, so `mujoco.batch.Batch.step(nstep=decimation)` runs all substeps in
one call (`engine.BatchEngine.step_law`).

Bit for bit: the C code performs the same IEEE double operations in the same
order as `LaggedPD.torque` (kp (q* - q), kd qdot, their difference, the gap to
the lagged torque, alpha times it, the sum, the clamp, which keeps a NaN as
torch's does), compiled without contraction into fused multiply-adds
(-ffp-contract=off) or fast-math. A robot whose simulation goes unstable in
the call is replayed from its state before the call with the torch law, one
substep per engine call (`BatchEngine.step_law`), so its trajectory and flags
are the reference path's too. tests/test_fused_actuator.py checks both.

Where the law's inputs live: in the simulation's `userdata` (part of every
state row of the batch, so each robot carries its own), laid out as
[MAGIC, kp, kd, alpha, torque limit, qpos address, qvel address, joints,
target x nu, tau x nu]. The callback acts only on a model whose nuserdata is
`nuserdata(nu)` and whose row starts with MAGIC (written by `arm` before the
call, cleared after it), so every other model, and every MuJoCo call made
outside `step_law`, is left alone.

The C source below is compiled on first use with the system's C compiler
(`cc`, or $CC) against the headers of the installed MuJoCo and cached under
$ECIM_CACHE_DIR (default ~/.cache/ecim_ref), named by a hash of the source,
the flags and those headers. Without a compiler, or with ECIM_FUSED_ACTUATOR=0,
the environment computes the law in torch (the reference path): the same
bits, more engine calls.

References: MuJoCo 4 documentation (mjcb_control: called after the
velocity-dependent computations, before the actuator forces; `mujoco.batch`:
callbacks must be C functions).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import mujoco
import torch

MAGIC = 4539213.0
"""userdata[0] of a row armed for the law (any other value: the callback does nothing)."""
HEAD = 8
"""userdata values before the targets: MAGIC, kp, kd, alpha, torque limit, qpos address, qvel address, joints."""

SOURCE = r"""
#include <mujoco/mujoco.h>

/* actuator.LaggedPD.torque for one simulation, before every substep (mjcb_control). */
void ecim_lagged_pd(const mjModel* m, mjData* d) {
  if (m->nuserdata != %(head)d + 2 * m->nu) return;
  mjtNum* u = d->userdata;
  if (u[0] != %(magic)r) return;
  const mjtNum kp = u[1], kd = u[2], alpha = u[3], lim = u[4];
  const int qa = (int)u[5], va = (int)u[6], n = (int)u[7];
  if (n < 0 || n > m->nu) return;
  mjtNum* target = u + %(head)d;
  mjtNum* tau = u + %(head)d + m->nu;
  for (int j = 0; j < n; j++) {
    const mjtNum cmd = kp * (target[j] - d->qpos[qa + j]) - kd * d->qvel[va + j];
    mjtNum t = tau[j] + alpha * (cmd - tau[j]);
    t = t < -lim ? -lim : (t > lim ? lim : t);  /* torch.clamp_: a NaN stays NaN */
    tau[j] = t;
    d->ctrl[j] = t;
  }
}
""" % dict(head=HEAD, magic=MAGIC)

FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")

_FUNC = None
_TRIED = False


def nuserdata(nu: int) -> int:
    """The model's nuserdata that carries the law for `nu` motors."""
    return HEAD + 2 * int(nu)


def enabled() -> bool:
    """False when ECIM_FUSED_ACTUATOR=0 asks for the reference path (the law in torch)."""
    return os.environ.get("ECIM_FUSED_ACTUATOR", "1") != "0"


def _include_dir() -> Path:
    return Path(mujoco.__file__).resolve().parent / "include"


def _cache_dir() -> Path:
    d = os.environ.get("ECIM_CACHE_DIR")
    return Path(d) if d else Path.home() / ".cache" / "ecim_ref"


def _build() -> Path | None:
    """The compiled library (compiled now if not cached), or None without a compiler or headers."""
    inc = _include_dir()
    headers = [inc / "mujoco" / h for h in ("mjmodel.h", "mjdata.h", "mjtype.h")]
    if not (inc / "mujoco" / "mujoco.h").is_file():
        return None
    h = hashlib.sha256(SOURCE.encode() + " ".join(FLAGS).encode() + mujoco.__version__.encode())
    for p in headers:
        if p.is_file():
            h.update(p.read_bytes())
    name = f"lagged_pd-{h.hexdigest()[:16]}.so"
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    for folder in (_cache_dir(), Path(tempfile.gettempdir()) / "ecim_ref"):
        lib = folder / name
        if lib.is_file():
            return lib
        if cc is None:
            return None
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=folder) as tmp:
                src, out = Path(tmp) / "lagged_pd.c", Path(tmp) / name
                src.write_text(SOURCE)
                subprocess.run([cc, *FLAGS, "-I", str(inc), str(src), "-o", str(out)], check=True,
                               capture_output=True, timeout=120)
                os.replace(out, lib)  # atomic: processes building at once leave one good file
            return lib
        except (OSError, subprocess.SubprocessError):
            continue
    return None


def function():
    """The C callback as a ctypes function, or None where it cannot be built."""
    global _FUNC, _TRIED
    if not _TRIED:
        _TRIED = True
        lib = _build()
        if lib is not None:
            try:
                f = ctypes.CDLL(str(lib)).ecim_lagged_pd
                f.restype, f.argtypes = None, [ctypes.c_void_p, ctypes.c_void_p]
                _FUNC = f
            except (OSError, AttributeError):
                _FUNC = None
    return _FUNC


def install() -> bool:
    """Install the callback as MuJoCo's mjcb_control; False (nothing changed) when it is not enabled, cannot
    be built, or another control callback is installed (that one is kept)."""
    if not enabled():
        return False
    f = function()
    if f is None:
        return False
    current = mujoco.get_mjcb_control()
    if current is f:
        return True
    if current is not None:
        return False
    mujoco.set_mjcb_control(f)
    return True


def arm(userdata: torch.Tensor, law, target: torch.Tensor, qpos_adr: int, qvel_adr: int) -> None:
    """Write the law's header, the targets [N, nu] and the lagged torques law.tau [N, nu] into every
    row's userdata [N, nuserdata] (a view of the batch's state rows)."""
    nu = target.shape[1]
    head = torch.tensor([MAGIC, law.kp, law.kd, law.alpha, law.torque_limit, qpos_adr, qvel_adr, nu],
                        dtype=userdata.dtype)
    userdata[:, :HEAD] = head
    userdata[:, HEAD:HEAD + nu] = target
    userdata[:, HEAD + nu:HEAD + 2 * nu] = law.tau


def lagged_torque(userdata: torch.Tensor) -> torch.Tensor:
    """The view of every row's lagged torque [N, nu] in userdata [N, nuserdata]."""
    nu = (userdata.shape[1] - HEAD) // 2
    return userdata[:, HEAD + nu:HEAD + 2 * nu]
