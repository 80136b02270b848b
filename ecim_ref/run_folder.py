"""One run's folder: its file names, its checkpoint, whether it is finished, and where its bits came from.

Not part of the paper. A run folder OUT holds config.json (the configuration and the code version),
metrics.csv (one deterministic row per iteration), timing.csv (wall clock; `cpu_clock`), eval.csv (the periodic
evaluations), checkpoint.pt (everything a bit-exact resume needs) and, once finished, policy.pt (the
slim final policy); policy_itN.pt, where asked for, the slim policy at iteration N. Training (train.py), the plans (plan.py), the sweep, evaluation, serving, playing,
gait and export all read a folder through this module, so none of them needs the training loop.
Importing it imports neither torch nor mujoco; `load_checkpoint` and `machine` import them when called.
"""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path

CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.csv"
TIMING = "timing.csv"
CONFIG = "config.json"
EVAL = "eval.csv"
POLICY = "policy.pt"


def policy_at(iteration: int) -> str:
    """The file name of the slim policy kept at `iteration` of a longer run (`train --keep-policy-at`),
    from which `cut` makes the run folder of that shorter budget."""
    return f"policy_it{iteration}.pt"


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, unreadable or from another configuration."""


def load_checkpoint(path: Path) -> dict:
    """A checkpoint's (or slim policy's) contents, or CheckpointError with a one-line reason."""
    import torch
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises many kinds for a damaged file
        raise CheckpointError(f"cannot read checkpoint {path}: {type(e).__name__}: {str(e).splitlines()[0][:120]}")


def logged_iterations(out: Path) -> int:
    """How many iterations OUT/metrics.csv has rows for (0 without the file)."""
    metrics = Path(out) / METRICS
    if not metrics.is_file():
        return 0
    with open(metrics) as f:
        return max(0, sum(1 for line in f if line.strip()) - 1)


def is_finished(out: Path, iterations: int) -> bool:
    """Whether OUT holds a whole run of `iterations`: its final policy and every iteration's metrics row."""
    return (Path(out) / POLICY).is_file() and logged_iterations(out) >= iterations


STAT_FIELDS = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal")
"""The first fields of /proc/stat's aggregate `cpu` line, in jiffies (guest time is inside user)."""


def cpu_times(line: str) -> dict[str, int]:
    """The aggregate 'cpu' line of /proc/stat -> jiffies per field of STAT_FIELDS."""
    parts = line.split()
    if not parts or parts[0] != "cpu" or len(parts) <= len(STAT_FIELDS):
        raise ValueError(f"not the aggregate cpu line of /proc/stat: {line!r}")
    return dict(zip(STAT_FIELDS, map(int, parts[1:1 + len(STAT_FIELDS)])))


def cpu_clock() -> tuple[float, float]:
    """(this process's CPU seconds so far, all its threads; the host's steal seconds so far, summed over
    the cores: the time a virtual machine's hypervisor gave other guests, from /proc/stat's `cpu` line, NaN
    where there is none). Differences over an iteration go into timing.csv as `cpu_s` and `steal_s`, so a
    slow iteration says whether this run was short of CPU (cpu_s well under threads x wall) or the host
    took it (steal_s)."""
    import os
    import time
    steal = float("nan")
    try:
        with open("/proc/stat") as f:
            steal = cpu_times(f.readline())["steal"] / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError):
        pass
    return time.process_time(), steal


def machine() -> dict:
    """The CPU model, its identity (`cpu_id`: vendor, family, model, stepping, where /proc/cpuinfo
    has them; one "AMD EPYC" model name covers several generations), torch's CPU level (`torch_cpu`:
    the vector instructions its kernels use, e.g. AVX2 or AVX512) and the library versions a run's
    bits depend on: the same commit and seed give the same bits only on the same CPU type and
    library builds (docs/determinism.md)."""
    import mujoco
    import numpy as np
    import torch
    cpu, ident = platform.processor() or platform.machine(), {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = (x.strip() for x in line.partition(":"))
            if not key:  # the first processor's block ends here
                break
            if key == "model name":
                cpu = value
            elif key in ("vendor_id", "cpu family", "model", "stepping"):
                ident[key] = value
    except OSError:
        pass
    out = {"cpu": cpu}
    if len(ident) == 4:
        out["cpu_id"] = "{vendor_id} family {cpu family} model {model} stepping {stepping}".format_map(ident)
    return {**out, "torch_cpu": torch.backends.cpu.get_cpu_capability(), "arch": platform.machine(),
            "python": platform.python_version(), "numpy": np.__version__, "torch": torch.__version__,
            "mujoco": mujoco.__version__}


def code_version() -> dict:
    """The git commit of the code that runs, whether its tracked files differ from it (None
    outside a git checkout), and the machine() it runs on; recorded in every run's config.json."""
    root = Path(__file__).resolve().parents[1]
    out = {"commit": None, "dirty": None}
    try:
        run = lambda *a: subprocess.run(["git", *a], cwd=root, capture_output=True, text=True, timeout=10)  # noqa: E731
        head = run("rev-parse", "HEAD")
        if head.returncode == 0:
            dirty = run("status", "--porcelain", "--untracked-files=no", "--", "ecim_ref", "anymal").stdout.strip()
            out = {"commit": head.stdout.strip(), "dirty": bool(dirty)}
    except (OSError, subprocess.SubprocessError):
        pass
    return {**out, "machine": machine()}
