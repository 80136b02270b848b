"""`python -m ecim_ref sweep`: the grid search of Sec. 3.4 over ECIM's weights.

Paper section: Sec. 3.4: "All hyperparameters {beta_max, tau, eta, lambda}
were optimized via grid search". The paper publishes neither the grid nor the
winners; this command runs the full ECIM variant at every point of a grid the
user gives and ranks the points.

What the paper leaves open and what we chose: the objective of the search.
We rank by the final training return (the mean of `mean_return` over the last
10 % of iterations, extrinsic reward only, as logged by train.py), which is the
quantity Steps-to-R* thresholds; ties keep grid order. `eta` sets all three
intrinsic weights (eta_icm, eta_rnd, eta_cnt scaled together, keeping their
default ratios) and `lambda` both smoothness weights (lambda_T, lambda_S,
likewise); sigma is the L_S perturbation. Each point is a resumable run, so an
interrupted sweep continues where it stopped.
"""

from __future__ import annotations

import copy
import itertools
import json
from pathlib import Path

import numpy as np

from . import config as C
from .train import METRICS, atomic_write_text, train, write_csv

GRID_NAMES = ("beta_max", "tau", "eta", "lambda", "sigma")
DEFAULT_GRID = {"beta_max": [0.01, 0.02, 0.04]}


def parse_grid(items: list[str]) -> dict:
    """{"beta_max": [..], ...} from NAME=V1,V2 strings."""
    grid = {}
    for it in items:
        name, _, vals = it.partition("=")
        if name not in GRID_NAMES or not vals:
            raise ValueError(f"bad --grid {it!r}: use NAME=V1,V2 with NAME one of {', '.join(GRID_NAMES)}")
        try:
            grid[name] = [int(v) if name == "tau" else float(v) for v in vals.split(",")]
        except ValueError:
            raise ValueError(f"bad --grid {it!r}: values must be numbers")
    return grid or dict(DEFAULT_GRID)


def apply_point(base: C.ECIMConfig, point: dict) -> C.ECIMConfig:
    """The ECIM configuration of one grid point."""
    cfg = copy.deepcopy(base)
    if "beta_max" in point:
        cfg.beta_max = point["beta_max"]
    if "tau" in point:
        cfg.tau = point["tau"]
    if "sigma" in point:
        cfg.sigma = point["sigma"]
    if "eta" in point:  # scale the three intrinsic weights together
        f = point["eta"] / base.eta_icm
        cfg.eta_icm, cfg.eta_rnd, cfg.eta_cnt = base.eta_icm * f, base.eta_rnd * f, base.eta_cnt * f
    if "lambda" in point:  # scale both smoothness weights together
        f = point["lambda"] / base.lambda_T
        cfg.lambda_T, cfg.lambda_S = base.lambda_T * f, base.lambda_S * f
    return cfg


def final_return(metrics_csv: Path) -> float:
    """Mean of mean_return over the last 10 % of iterations (NaN if none logged)."""
    import csv
    with open(metrics_csv) as f:
        vals = [float(r["mean_return"]) if r.get("mean_return") else np.nan for r in csv.DictReader(f)]
    tail = np.array(vals[-max(1, len(vals) // 10):])
    return float(np.nanmean(tail)) if np.isfinite(tail).any() else float("nan")


def run_sweep(args) -> list[dict]:
    grid = parse_grid(args.grid)
    names = list(grid)
    points = [dict(zip(names, vals)) for vals in itertools.product(*(grid[n] for n in names))]
    out = Path(args.out)
    rows = []
    for i, point in enumerate(points):
        key = "_".join(f"{k}{v:g}" for k, v in point.items())
        cfg = C.TrainConfig(variant="ecim", terrain=args.terrain, budget=args.budget, seed=args.seed,
                            num_envs=args.num_envs, iterations=args.iterations, nthread=args.nthread,
                            torch_threads=args.torch_threads,
                            ecim=apply_point(C.ECIMConfig(), point))
        cfg.resolved_budget()
        print(f"[{i + 1}/{len(points)}] {key}")
        train(cfg, out / "runs" / key, resume=True, progress=True)
        rows.append({"point": key, **point, "final_return": final_return(out / "runs" / key / METRICS)})
    order = sorted(range(len(rows)), key=lambda j: (-np.nan_to_num(rows[j]["final_return"], nan=-np.inf), j))
    ranked = [{"rank": r + 1, **rows[j]} for r, j in enumerate(order)]
    write_csv(out / "sweep.csv", ranked)
    lines = [f"# ECIM grid search on `{args.terrain}` (budget `{args.budget}`, seed {args.seed})", "",
             "Ranked by the final training return (mean of the last 10 % of iterations).", "",
             "| rank | " + " | ".join(names) + " | final return |", "|---" * (len(names) + 2) + "|"]
    for r in ranked:
        lines.append(f"| {r['rank']} | " + " | ".join(f"{r[n]:g}" for n in names) + f" | {r['final_return']:.4f} |")
    atomic_write_text(out / "sweep.md", "\n".join(lines) + "\n")
    atomic_write_text(out / "sweep.json", json.dumps(ranked, indent=2) + "\n")
    print(f"ranked table: {out / 'sweep.md'}")
    return ranked
