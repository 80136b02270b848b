"""`python -m ecim_ref cut RUN --iterations N --out DIR`: a run's first N iterations as the run folder
of a budget of N iterations.

Not part of the paper. Nothing in training depends on the total number of iterations (the learning
rate, AECPOM's beta_t, the curriculum and every random stream only see the iterations done so far;
tests/test_train.py checks it), so the first N iterations of a longer run are, bit for bit, a run of
N iterations: the same metrics.csv and eval.csv rows (timing.csv: the wall clock those iterations
took in the long run) and, where the long run kept its slim policy at N (`train --keep-policy-at N`,
file `policy_itN.pt`), the same final policy. This lets a
plateau seen in a long run stand for a shorter budget without training that run again (the evidence
plan's rule: one budget per terrain, so a seed trained longer is cut to the others' budget).

The folder written holds config.json (the long run's, with its iterations set to N and a "cut"
record: the iterations it was cut from), metrics.csv, timing.csv and eval.csv (the rows up to N)
and policy.pt; it is written whole or not at all. N must be a multiple of the run's evaluation
interval, so that both runs evaluate at N.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import os
import shutil
import tempfile
from pathlib import Path

from .. import config as C
from ..files import atomic_write_bytes, atomic_write_text, read_csv, write_csv
from ..run_folder import (CONFIG, EVAL, METRICS, POLICY, TIMING, CheckpointError, load_checkpoint,
                          logged_iterations, policy_at)
from ..settings import load_config


def _rows_up_to(path: Path, n: int) -> list[dict]:
    """The rows of a run's CSV with iteration <= n, each without the cells it left empty (the keys a
    row of its own run would not have had), so that write_csv writes what that run would have."""
    return [{k: v for k, v in r.items() if v != ""} for r in read_csv(path) if int(float(r["iteration"])) <= n]


def cut_run(src: Path, iterations: int, out: Path) -> Path:
    """Write OUT, the run folder of SRC's first `iterations` iterations (module docstring);
    ValueError or CheckpointError with a one-line reason when it cannot be made."""
    src, out, n = Path(src), Path(out), int(iterations)
    cfg = load_config(src)
    b = cfg.resolved_budget()
    if not 0 < n < b.iterations:
        raise ValueError(f"--iterations must be between 0 and the run's {b.iterations}, got {n}")
    if n % b.eval_every:
        raise ValueError(f"--iterations must be a multiple of the run's evaluation interval {b.eval_every}, got {n}")
    if logged_iterations(src) < n:
        raise ValueError(f"{src} has logged {logged_iterations(src)} iterations, fewer than --iterations {n}")
    kept = src / policy_at(n)
    if not kept.is_file():
        raise CheckpointError(f"no {kept}: the run did not keep its policy at {n} (train --keep-policy-at {n})")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(f"--out {out} exists and is not an empty folder")
    policy = load_checkpoint(kept)
    if policy.get("iteration") != n:
        raise CheckpointError(f"{kept} holds iteration {policy.get('iteration')}, not {n}")
    cut_cfg = dataclasses.replace(cfg, iterations=n)
    policy["config"] = C.to_dict(cut_cfg)

    d = json.loads((src / CONFIG).read_text())
    d["iterations"] = n
    d["resolved_budget"] = C.to_dict(cut_cfg.resolved_budget())
    if "resumed" in d:  # resumes after N are not part of the first N iterations
        d["resumed"] = [r for r in d["resumed"] if r.get("iteration", 0) < n]
        if not d["resumed"]:
            del d["resumed"]
    d["cut"] = {"from_iterations": b.iterations, "policy": policy_at(n)}

    import torch
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.cut", dir=out.parent))
    try:
        for name in (METRICS, TIMING, EVAL):
            if (src / name).is_file():
                write_csv(tmp / name, _rows_up_to(src / name, n))
        buf = io.BytesIO()
        torch.save(policy, buf)
        atomic_write_bytes(tmp / POLICY, buf.getvalue())
        atomic_write_text(tmp / CONFIG, json.dumps(d, indent=2, sort_keys=True) + "\n")
        os.replace(tmp, out)  # an empty OUT is replaced, so OUT is either absent or whole
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The `cut` subcommand's options."""
    from ..arguments import positive_int
    p.add_argument("run", type=Path, help="a run folder trained with --keep-policy-at N")
    p.add_argument("--iterations", type=positive_int, required=True, metavar="N",
                   help="the shorter budget: a multiple of the run's evaluation interval")
    p.add_argument("--out", type=Path, required=True, help="the new run folder (absent or empty)")
    return p


def run(args) -> int:
    """The `cut` subcommand: 0 on success; bad input raises, and the command line makes it one line, exit 2."""
    out = cut_run(args.run, args.iterations, args.out)
    print(f"wrote {out}: the first {args.iterations} iterations of {args.run}")
    return 0
