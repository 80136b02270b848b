"""One run's folder: its file names, its checkpoint, whether it is finished, and where its bits came from.

Not part of the paper. A run folder OUT holds config.json (the configuration and the code version),
metrics.csv (one deterministic row per iteration), timing.csv (wall clock; `cpu_clock`), eval.csv (the periodic
evaluations), checkpoint.pt (everything a bit-exact resume needs) and, once finished, policy.pt (the
slim final policy); policy_itN.pt, where asked for, the slim policy at iteration N. Training (train.py), the plans (plan.py), the sweep, evaluation, serving, playing,
gait and export all read a folder through this module, so none of them needs the training loop.
Importing it imports neither torch nor mujoco; `load_checkpoint` and `machine` import them when called.

A run folder is never overwritten (the rules, in one place):
* A folder that holds anything of a run (`run_files`) is only continued (`train --resume`) or
  refused with a one-line FolderError; the checks run before anything is written.
* One writer per folder: `WriterLock`, the file OUT/writer.lock, holds the writer's pid and host while
  it writes; a second writer is refused with the holder's pid, and a lock left by a process that no
  longer runs (a kill -9) is taken over with a warning.
* The commands that write a file beside runs (play, export, plot, gait, evaluate --json) never write
  onto a run's own file (`refuse_run_file`); a report is regenerated but never into a run
  (`refuse_run_folder`).
"""

from __future__ import annotations

import json
import os
import platform
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.csv"
TIMING = "timing.csv"
CONFIG = "config.json"
EVAL = "eval.csv"
POLICY = "policy.pt"
LOCK = "writer.lock"
RUN_FILES = (CONFIG, METRICS, TIMING, EVAL, CHECKPOINT, POLICY)
"""The files training writes into a run folder (besides the kept policies, policy_itN.pt, and the clips in videos/)."""
KEPT_POLICY = re.compile(r"policy_it\d+\.pt")


def policy_at(iteration: int) -> str:
    """The file name of the slim policy kept at `iteration` of a longer run (`train --keep-policy-at`),
    from which `cut` makes the run folder of that shorter budget."""
    return f"policy_it{iteration}.pt"


RESUME_HELP = ("continue the run in OUT, only as the same run: a field that changes results and differs from "
               "OUT/config.json's (or its checkpoint's) is an error naming it, as is an unreadable config.json. From "
               "OUT/checkpoint.pt; a finished run without one (policy.pt and every metrics row) is left as it is; "
               "an OUT holding only the config.json a run wrote at its start (it stopped before its first "
               "checkpoint) is used: the run starts at iteration 0 and that file is kept as it is, never "
               "rewritten (one written by hand, or by another commit, is refused); OUT empty or absent: a new "
               "run. Without --resume, an OUT holding anything of a run is refused")
"""`train --resume`'s help: the rules train.open_folder applies to a run folder."""


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, unreadable or from another configuration."""


class SaveError(CheckpointError):
    """A run file that could not be written (a full disk, a lost permission): the run stopped, and
    what it saved before (its last checkpoint and every row logged with it) is intact."""


class FolderError(ValueError):
    """A folder or file a command may not write: a run's folder without --resume, another writer's
    folder, a run's own file."""


def run_files(out: Path) -> list[str]:
    """The files of a run that folder OUT holds: those of RUN_FILES there, then the kept policies
    (policy_itN.pt); [] for a folder that holds none (or no folder)."""
    out = Path(out)
    if not out.is_dir():
        return []
    return [n for n in RUN_FILES if (out / n).exists()] + sorted(
        p.name for p in out.iterdir() if KEPT_POLICY.fullmatch(p.name))


def _run_of(path: Path) -> Path | None:
    """The run folder that `path` would be a training-made file of: its folder, if that holds a run and the
    name is a run file's (RUN_FILES, policy_itN.pt), or OUT for an existing clip OUT/videos/FILE; else None."""
    path = Path(path)
    if (path.name in RUN_FILES or KEPT_POLICY.fullmatch(path.name)) and run_files(path.parent):
        return path.parent
    if path.parent.name == "videos" and path.exists() and run_files(path.parent.parent):
        return path.parent.parent
    return None


def refuse_run_file(path: Path, option: str = "--out", given: Path | None = None) -> None:
    """FolderError if writing `path` would write onto a run's own file (run folder rules above): a run's
    files are made by training only. Any other file is new or replaced (a generated artefact). `given`:
    the option's value where `path` is a file made from it (export's FILE.json)."""
    run = _run_of(path)
    if run is not None:
        what = f"{option} {path}" if given is None else f"{option} {given}: its {path.name}"
        raise FolderError(f"{what} is a file of the run in {run}, which only training writes; give another {option}")


def refuse_run_folder(folder: Path, option: str = "--out") -> None:
    """FolderError if `folder` holds a run (run_files) or a results folder's runs/, so that a generated
    artefact written there (a report) would land among a run's files."""
    folder = Path(folder)
    found = run_files(folder) or (["runs/"] if (folder / "runs").is_dir() else [])
    if found:
        raise FolderError(f"{option} {folder} holds a run ({', '.join(found[:3])}); a report goes into a folder "
                          f"of its own: give another {option}")


def _proc_start(pid: int) -> str | None:
    """The start time of process `pid` (field 22 of /proc/PID/stat, clock ticks since boot), which tells
    a reused pid from the process that wrote a lock; None where there is no /proc."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rpartition(")")[2].split()[19]


def _runs(pid: int, start: str | None) -> bool:
    """Whether process `pid` (started at `start`, when known) still runs on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        pass
    now = _proc_start(pid)
    return start is None or now is None or now == start


class WriterLock:
    """One writer per run folder: OUT/writer.lock, a file held with flock(2) while the writer runs, holding
    {"pid", "host", "start", "since"} of its process. `acquire` refuses (FolderError) while another
    process holds it, naming its pid and host; a lock file left by a process that no longer runs (killed:
    the kernel releases its flock) is taken over with a warning on stderr. `release` removes the file.
    Use as a context manager. Where the filesystem has no flock, the pid in the file decides."""

    def __init__(self, out: Path, option: str = "--out"):
        self.out, self.path, self.option, self.fd, self.made = Path(out), Path(out) / LOCK, option, None, False

    def _holder(self) -> dict:
        try:
            d = json.loads(self.path.read_text() or "{}")
            return d if isinstance(d, dict) else {}
        except (OSError, ValueError):
            return {}

    def _refuse(self, h: dict, why: str = ""):
        who = f"pid {h['pid']} on {h.get('host', '?')}" if "pid" in h else "another process"
        since = f" since {h['since']}" if h.get("since") else ""
        raise FolderError(f"{self.out} is being written by {who}{since} ({self.path}){why}; wait for it to end, "
                          f"or give another {self.option}")

    def acquire(self) -> WriterLock:
        import fcntl
        self.made = not self.out.exists()
        self.out.mkdir(parents=True, exist_ok=True)
        host, me = socket.gethostname(), os.getpid()
        for _ in range(20):  # the file may be removed or replaced between open and flock: try again
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                self._refuse(self._holder())
            except OSError:  # no flock here (some network filesystems): the pid in the file decides
                pass
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            h = self._holder()
            if "pid" in h and h.get("pid") != me:
                dead = h.get("host") == host and not _runs(int(h["pid"]), h.get("start"))
                if not dead:
                    os.close(fd)
                    why = (f" (another host: remove {self.path} if no process there writes this folder)"
                           if h.get("host") != host else "")
                    self._refuse(h, why)
                print(f"warning: {self.path} was left by pid {h['pid']} on {host}, which no longer runs; "
                      "taking it over", file=sys.stderr)
            record = dict(pid=me, host=host, start=_proc_start(me),
                          since=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(record) + "\n").encode(), 0)
            self.fd = fd
            return self
        raise FolderError(f"cannot take {self.path}: it keeps changing under another writer; give another "
                          f"{self.option}")

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            if os.stat(self.path).st_ino == os.fstat(self.fd).st_ino:
                self.path.unlink()
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None
        if self.made:  # a folder made for the lock and left empty (the writer was refused) goes too
            try:
                self.out.rmdir()
            except OSError:
                pass

    def __enter__(self) -> WriterLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def remove_stale_temp_files(out: Path) -> list[str]:
    """Remove the temp files (files.atomic_write_bytes' .NAME.tmpPID) of run files that a killed writer
    left in OUT; only the folder's lock holder may call it. Returns their names."""
    out, gone = Path(out), []
    names = "|".join(re.escape(n) for n in RUN_FILES) + r"|policy_it\d+\.pt"
    for p in out.glob(".*.tmp*") if out.is_dir() else ():
        if re.fullmatch(rf"\.({names})\.tmp\d+", p.name) and p.is_file():
            p.unlink(missing_ok=True)
            gone.append(p.name)
    return gone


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
