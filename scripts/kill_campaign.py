"""Kill -9 at chosen and random moments of short runs; every `--resume` must end bit-identical.

    python scripts/kill_campaign.py [--kills 24] [--seed 0] [--jobs 1] [--reproduce-kills 3] [--workdir DIR]

The run folder's promise (ecim_ref/run_folder.py, train.py): a run killed at any moment loses at most the
iterations since its last checkpoint, and `train --resume` then ends bit-identical to an uninterrupted
run. This script checks it the hard way, on two short runs of ECIM on rough ground (nthread 1):

* A: the smoke budget, 6 iterations (a checkpoint every iteration, evaluations at 2, 4, 6), keeping
  its policy at 4 (a checkpoint iteration);
* B: the tiny budget at 8 robots, 8 iterations (checkpoints at 6 and 8, evaluations at the same, so a
  kill loses up to 5 iterations), keeping its policy at 3 (between checkpoints).

Each is first trained uninterrupted (the reference). Then each trial trains it anew in a fresh folder
and kills it (SIGKILL) at one moment, cycling through: inside a file's atomic write (the process
stops itself in os.replace, the temp file written and the file not yet replaced, and is killed there:
checkpoint.pt, metrics.csv after the new checkpoint, eval.csv, config.json at the start, policy.pt,
the kept policy), at the start of a checkpoint write (killed at once: it lands in or just after the
write), during an evaluation (at a random point of its length in the reference run), during an
iteration (between two metrics rows) and at a random time of the whole run. Every second trial kills
the first resume again, at a random time. A kill counts only if it stopped the run (not a process
that had finished it and was exiting). The last resume is the plain command line (`python -m
ecim_ref train ... --resume`), which must exit 0; the folder must then hold the reference's files,
metrics.csv and eval.csv byte for byte, the checkpoint and the slim policies tensor for tensor (the
wall-clock timing aside), config.json but for its `resumed` record, and no lock or temp file.

`--reproduce-kills N` then does the same to `bash reproduce.sh --smoke` (4 runs and the report):
killed N times while one of its runs, chosen at random, trains (a random delay after its lock appears)
or while it writes the report, and resumed by the same command, its runs and report.md compared with an
uninterrupted reproduce's. The instrumented child (`--child`) is this script: it only adds the
markers and the self-stop around the real code. Prints one line per kill and the count; exit status
1 if any resume differs.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from ecim_ref.run_folder import is_finished  # noqa: E402  (light: no torch)

COMMON = ["train", "--variant", "ecim", "--terrain", "rough", "--nthread", "1", "--torch-threads", "1",
          "--no-progress"]
SETUPS = {"A": ["--budget", "smoke", "--iterations", "6", "--keep-policy-at", "4"],
          "B": ["--budget", "tiny", "--num-envs", "8", "--iterations", "8", "--keep-policy-at", "3"]}
KINDS = ("stop:checkpoint.pt", "stop:metrics.csv", "begin:checkpoint.pt", "eval", "iter", "stop:eval.csv",
         "stop:config.json", "time", "stop:policy.pt", "stop:kept", "eval", "iter")
"""The moments of the first kill of a trial, in turn."""


# ---------------------------------------------------------------------------------------------- the child
def child(argv: list[str]) -> int:
    """Run `python -m ecim_ref ARGV` with markers on fd $KILL_FD and a self-stop at $KILL_STOP (NAME:K:
    the K-th os.replace onto a file NAME)."""
    import ecim_ref.evaluate as E
    import ecim_ref.files as F
    import ecim_ref.train as T
    from ecim_ref.__main__ import main
    fd = int(os.environ["KILL_FD"])
    stop = os.environ.get("KILL_STOP", "")
    stop_name, _, stop_k = stop.partition(":")
    t0 = time.perf_counter()

    def emit(text: str) -> None:
        os.write(fd, f"{time.perf_counter() - t0:.6f} {text}\n".encode())

    real_replace, counts = os.replace, {}

    def replace(src, dst, *a, **k):
        name = Path(dst).name
        key = "kept" if name.startswith("policy_it") else name
        counts[key] = counts.get(key, 0) + 1
        emit(f"replace {key} {counts[key]}")
        if key == stop_name and str(counts[key]) == stop_k:
            emit("stopped")
            os.kill(os.getpid(), signal.SIGSTOP)
        return real_replace(src, dst, *a, **k)
    os.replace = replace

    real_write, writes = F.atomic_write_bytes, {}

    def atomic_write_bytes(path, data, durable=False):
        name = Path(path).name
        writes[name] = writes.get(name, 0) + 1
        emit(f"begin {name} {writes[name]}")
        return real_write(path, data, durable)
    F.atomic_write_bytes = T.atomic_write_bytes = atomic_write_bytes

    real_iterate = T.Trainer.iterate

    def iterate(self):
        emit(f"iter {self.iteration + 1}")
        return real_iterate(self)
    T.Trainer.iterate = iterate

    real_make = E.make_evaluator

    def make_evaluator(out_dir=None):
        ev = real_make(out_dir)

        def evaluator(trainer):
            emit(f"eval {trainer.iteration}")
            row = ev(trainer)
            emit(f"evaldone {trainer.iteration}")
            return row
        evaluator.settings_for = ev.settings_for
        return evaluator
    E.make_evaluator = make_evaluator
    emit("start")
    rc = main(argv)
    emit("exit")
    return rc


# --------------------------------------------------------------------------------------------- the parent
def spawn(argv: list[str], stop: str = "") -> tuple[subprocess.Popen, int]:
    r, w = os.pipe()
    env = dict(os.environ, KILL_FD=str(w), KILL_STOP=stop, PYTHONPATH=str(ROOT))
    p = subprocess.Popen(["nice", "-n", "19", sys.executable, __file__, "--child", "--", *argv], env=env,
                         pass_fds=(w,), stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    os.close(w)
    return p, r


def events(p: subprocess.Popen, r: int, timeout: float = 3600.0):
    """Yield (t, text) of the child's markers until it exits."""
    buf, end = b"", time.time() + timeout
    while time.time() < end:
        ready, _, _ = select.select([r], [], [], 0.5)
        if ready:
            chunk = os.read(r, 4096)
            if not chunk:
                return
            buf += chunk
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                t, _, text = line.decode().partition(" ")
                yield float(t), text
        elif p.poll() is not None:
            return
    raise TimeoutError("the child ran past its time")


def timeline(argv: list[str]) -> list[tuple[float, str]]:
    """The markers of an uninterrupted instrumented run."""
    p, r = spawn(argv)
    ev = list(events(p, r))
    out, err = p.communicate()
    os.close(r)
    if p.returncode != 0:
        raise SystemExit(f"the reference run failed: {err.decode()[-500:]}")
    return ev


def trigger(kind: str, tl: list, rng: random.Random):
    """(stop rule for the child, (event text to wait for, delay after it) or None, kill time or None)."""
    if kind.startswith("stop:"):
        name = kind[5:]
        k = sum(1 for _, e in tl if e.startswith(f"replace {name} "))
        return f"{name}:{rng.randint(1, k)}", ("stopped", 0.0), None
    if kind.startswith("begin:"):
        name = kind[6:]
        k = sum(1 for _, e in tl if e.startswith(f"begin {name} "))
        return "", (f"begin {name} {rng.randint(1, k)}", 0.0), None
    if kind in ("eval", "iter"):
        starts = [(t, e) for t, e in tl if e.startswith(f"{kind} ")]
        t, e = rng.choice(starts)
        nxt = [u for u, f in tl if u > t and (f.startswith("evaldone") if kind == "eval" else
                                               f.startswith(("iter ", "exit")))]
        return "", (e, rng.uniform(0.0, (nxt[0] - t) if nxt else 0.05)), None
    total = tl[-1][0]
    return "", None, rng.uniform(0.0, total)


def attempt(argv: list[str], stop: str, wait, at) -> str:
    """Run the child and kill it at the moment given; returns what happened ('killed ...' or 'exited N')."""
    p, r = spawn(argv, stop)
    t_start = time.perf_counter()
    what = None
    try:
        if at is not None:
            deadline = t_start + at
            for _ in events_until(p, r, deadline):
                pass
            if p.poll() is None:
                p.kill()
                what = f"killed at {at:.2f} s"
        else:
            target, delay = wait
            for t, e in events(p, r):
                if e == target:
                    if delay:
                        time.sleep(delay)
                    p.kill()
                    what = f"killed at '{e}'" + (f" + {delay * 1000:.0f} ms" if delay else "")
                    break
    finally:
        if p.poll() is None and what is None:
            p.kill()
            what = "killed (timeout)"
        p.communicate()
        os.close(r)
    return what or f"exited {p.returncode}"


def events_until(p, r, deadline):
    while time.perf_counter() < deadline and p.poll() is None:
        ready, _, _ = select.select([r], [], [], max(0.0, min(0.05, deadline - time.perf_counter())))
        if ready and not os.read(r, 4096):
            break
        yield None


def same(a, b, path="") -> list[str]:
    """Where two loaded checkpoints differ (the wall-clock `timing` aside)."""
    import numpy as np
    import torch
    if isinstance(a, dict):
        if set(a) != set(b):
            return [f"{path}: keys"]
        return [d for k in a if k != "timing" for d in same(a[k], b[k], f"{path}.{k}")]
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return [f"{path}: length"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in same(x, y, f"{path}[{i}]")]
    if torch.is_tensor(a):
        return [] if torch.equal(a, b) else [path]
    if isinstance(a, np.ndarray):
        return [] if np.array_equal(a, b) else [path]
    if isinstance(a, float) and a != a:
        return [] if b != b else [path]
    return [] if a == b else [path]


def compare(ref: Path, got: Path) -> list[str]:
    """The ways run folder `got` differs from the reference `ref` (module docstring); [] if none."""
    import torch
    diffs = []
    names = lambda d: sorted(p.name for p in d.iterdir())  # noqa: E731
    if names(ref) != names(got):
        return [f"files {names(got)} != {names(ref)}"]
    for p in sorted(ref.iterdir()):
        q = got / p.name
        if p.name in ("metrics.csv", "eval.csv"):
            if p.read_bytes() != q.read_bytes():
                diffs.append(p.name)
        elif p.name == "timing.csv":
            rows = lambda f: [line.split(",")[0] for line in f.read_text().splitlines()]  # noqa: E731
            if rows(p) != rows(q):
                diffs.append("timing.csv rows")
        elif p.suffix == ".pt":
            d = same(torch.load(p, weights_only=False), torch.load(q, weights_only=False))
            if d:
                diffs.append(f"{p.name}: {d[:3]}")
        elif p.name == "config.json":
            a, b = json.loads(p.read_text()), json.loads(q.read_text())
            b.pop("resumed", None)
            if a != b:
                diffs.append("config.json")
        elif p.is_dir():
            diffs += [f"{p.name}/{d}" for d in compare(p, q)]
        elif p.read_bytes() != q.read_bytes():
            diffs.append(p.name)
    return diffs


def state(d: Path) -> str:
    """What a killed run left: the iteration of its checkpoint, rows logged, temp files, lock."""
    if not d.is_dir():
        return "no folder"
    files = sorted(p.name for p in d.iterdir())
    rows = 0
    if (d / "metrics.csv").is_file():
        rows = len((d / "metrics.csv").read_text().splitlines()) - 1
    temps = [f for f in files if ".tmp" in f]
    return (f"{'checkpoint' if 'checkpoint.pt' in files else 'no checkpoint'}, {rows} rows"
            f"{', temp ' + ','.join(temps) if temps else ''}{', lock' if 'writer.lock' in files else ''}")


def train_cli(argv: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(["nice", "-n", "19", sys.executable, "-m", "ecim_ref", *argv], cwd=ROOT,
                          capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=3600)


def trial(i: int, rng: random.Random, work: Path, refs: dict, tls: dict) -> tuple[int, bool, str]:
    """Trial i (1, 2, ...): (kills, whether its last resume differs, its line)."""
    setup, kind = "AB"[(i - 1) % 2], KINDS[(i - 1) % len(KINDS)]
    out = work / f"trial{i:02d}"
    argv = [*COMMON, *SETUPS[setup], "--out", str(out)]
    tl = tls[setup]
    stop, wait, at = trigger(kind, tl, rng)
    lines, kills = [], 0
    total = sum(1 for _, e in tl if e.startswith("iter "))

    def landed(what: str) -> bool:  # a kill counts if it stopped the run: not one of a process done with it
        return what.startswith("killed") and not (is_finished(out, total) and not (out / "writer.lock").exists())

    what = attempt(argv, stop, wait, at)
    if landed(what):
        kills += 1
        lines.append(f"{kind}: {what}; left {state(out)}")
    else:
        lines.append(f"{kind}: no kill during the run ({what}; left {state(out)})")
    if i % 2 == 0 and landed(what):  # kill the resume too, at a random time of a whole run
        what = attempt([*argv, "--resume"], "", None, rng.uniform(0.0, tl[-1][0]))
        if landed(what):
            kills += 1
            lines.append(f"resume {what}; left {state(out)}")
    r = train_cli([*argv, "--resume"])
    took_over = "taking it over" in r.stderr
    diffs = [f"resume exited {r.returncode}: {r.stderr.strip()[-300:]}"] if r.returncode else compare(refs[setup], out)
    shutil.rmtree(out, ignore_errors=True)
    verdict = "identical" if not diffs else f"DIFFERS: {diffs}"
    return kills, bool(diffs), (f"trial {i} ({setup}) " + "; ".join(lines) +
                                f"; resume{' (lock taken over)' if took_over else ''}: {verdict}")


def campaign(kills: int, seed: int, work: Path, jobs: int) -> tuple[int, int, int]:
    """(kills, resumes checked, resumes that differ); `jobs` trials at a time."""
    from concurrent.futures import ThreadPoolExecutor
    if kills <= 0:
        return 0, 0, 0
    refs, tls = {}, {}
    for name, extra in SETUPS.items():
        refs[name] = work / f"reference_{name}"
        tls[name] = timeline([*COMMON, *extra, "--out", str(refs[name])])
        print(f"reference {name}: {' '.join(extra)}: {tls[name][-1][0]:.1f} s, "
              f"{sum(e.startswith('iter ') for _, e in tls[name])} iterations", flush=True)
    n_kills = trials = bad = 0
    with ThreadPoolExecutor(jobs) as pool:
        while n_kills < kills:  # a batch of trials, each with its own generator (seed, trial)
            batch = range(trials + 1, trials + 1 + jobs)
            for k, differs, line in pool.map(lambda i: trial(i, random.Random(seed * 1000 + i), work, refs, tls),
                                            batch):
                n_kills, bad, trials = n_kills + k, bad + differs, trials + 1
                print(f"[{n_kills:2d} kills] {line}", flush=True)
    return n_kills, trials, bad


def reproduce_campaign(kills: int, seed: int, work: Path) -> tuple[int, int, int]:
    """(kills, trials, differing) of `bash reproduce.sh --smoke` killed and resumed by the same command. Each
    kill waits for a moment of the plan that does not depend on the machine's speed: one of its runs being
    trained (its writer.lock there; then a random delay of up to 3 s) or the report being written (its
    tables/ folder made); a plan that ends first counts no kill and is tried again."""
    from ecim_ref.evidence.plan import make_plan
    rng = random.Random(seed + 1)
    env = dict(os.environ, ECIM_PY=sys.executable, PYTHONPATH=str(ROOT))
    cmd = lambda out: ["nice", "-n", "19", "bash", str(ROOT / "reproduce.sh"), "--smoke", "--no-calibrate",  # noqa: E731
                       "--no-progress", "--out", str(out)]
    ref = work / "reproduce_reference"
    t0 = time.perf_counter()
    r = subprocess.run(cmd(ref), env=env, capture_output=True, text=True, cwd=ROOT, timeout=7200)
    if r.returncode != 0:
        raise SystemExit(f"reproduce failed: {r.stderr[-500:]}")
    print(f"reproduce reference: {time.perf_counter() - t0:.1f} s", flush=True)
    n, bad, i = 0, 0, 0
    while n < kills and i < 3 * kills:
        i += 1
        out = work / f"reproduce{i}"
        runs = [q.out for q in make_plan("smoke", out=out)]
        j = rng.randrange(len(runs) + 1)  # a run, or the report
        mark = runs[j] / "writer.lock" if j < len(runs) else out / "report" / "tables"
        delay = rng.uniform(0.0, 3.0) if j < len(runs) else 0.0
        p = subprocess.Popen(cmd(out), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT,
                             start_new_session=True)
        while p.poll() is None and not mark.exists():
            time.sleep(0.02)
        if delay and p.poll() is None:
            time.sleep(delay)
        where = f"{runs[j].relative_to(out)} in training + {delay:.2f} s" if j < len(runs) else "writing the report"
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)  # reproduce.sh execs Python; the group holds nothing else
            p.wait()
            n += 1
            what = f"killed {where}; left {sum(1 for q in runs if (q / 'policy.pt').is_file())} runs finished"
        else:
            what = f"exited {p.returncode} before {where}"
        r = subprocess.run(cmd(out), env=env, capture_output=True, text=True, cwd=ROOT, timeout=7200)
        diffs = [] if r.returncode == 0 else [f"exit {r.returncode}: {r.stderr.strip()[-300:]}"]
        if not diffs:
            for run in sorted((ref / "runs").glob("*/*/*")):
                diffs += [f"{run.relative_to(ref)}: {d}" for d in compare(run, out / run.relative_to(ref))]
            if (ref / "report" / "report.md").read_bytes() != (out / "report" / "report.md").read_bytes():
                diffs.append("report.md")
        bad += bool(diffs)
        print(f"[reproduce {i}] {what}; resumed: {'identical runs and report.md' if not diffs else diffs}",
              flush=True)
        shutil.rmtree(out, ignore_errors=True)
    return n, i, bad


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        return child(argv[2:] if argv[1:2] == ["--"] else argv[1:])
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kills", type=int, default=24, help="kills of train runs (at least; default 24)")
    p.add_argument("--reproduce-kills", type=int, default=3, help="kills of reproduce.sh --smoke (default 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=1, help="trials at a time (default 1)")
    p.add_argument("--workdir", type=Path, default=None, help="default: a temporary folder, removed at the end")
    a = p.parse_args(argv)
    work = a.workdir or Path(tempfile.mkdtemp(prefix="ecim_kill_campaign_"))
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    try:
        kills, trials, bad = campaign(a.kills, a.seed, work, max(1, a.jobs))
        if a.kills > 0:
            print(f"train: {kills} kills in {trials} trials; {trials - bad} of {trials} resumes identical to the "
                  f"uninterrupted run", flush=True)
        rkills, rtrials, rbad = reproduce_campaign(a.reproduce_kills, a.seed, work) if a.reproduce_kills else (0, 0, 0)
        if a.reproduce_kills:
            print(f"reproduce.sh --smoke: {rkills} kills in {rtrials} trials; {rtrials - rbad} of {rtrials} resumed "
                  "plans identical", flush=True)
    finally:
        if a.workdir is None:
            shutil.rmtree(work, ignore_errors=True)
    print(f"total: {kills + rkills} kills, {bad + rbad} differing resumes, {time.perf_counter() - t0:.0f} s")
    return 1 if bad or rbad else 0


if __name__ == "__main__":
    sys.exit(main())
