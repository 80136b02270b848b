"""`python -m ecim_ref sweep`: the grid search of Sec. 3.4 over ECIM's weights.

Paper section: Sec. 3.4: "All hyperparameters {beta_max, tau, eta, lambda}
were optimized via grid search". The paper publishes neither the grid nor the
winners; this command trains at every point of a grid the user gives and
ranks the points.

What the paper leaves open and what we chose: the objective of the search.
We rank by the final return of the fixed-row evaluations (`analysis.final_return`,
the report's rule: the mean eval.csv `reward` over the final window of
iterations; deterministic policy, the same rows, commands and seeds every
time), not by the training
`mean_return`, which the terrain curriculum lowers for the faster learner;
ties keep grid order. The table shows the evaluation's pitch, joint and base
acceleration and torque RMS beside it, and the training return for reference.

A grid axis is any configuration field by its dotted name
(`--grid ecim.beta_max=0.01,0.02,0.04 --grid ppo.learning_rate=3e-4,1e-3`;
values of a tuple field are separated by `|`: `ppo.actor_hidden=128,64|256,128`),
or one of the short names: beta_max, tau, sigma (the ECIM fields), `eta` (all
three intrinsic weights scaled together, keeping their ratios; the value is
eta_icm's) and `lambda` (lambda_T and lambda_S likewise; the value is
lambda_T's). The base configuration is variant ecim on rough at the tiny
budget, changed by the shorthands and `--set`. Each point is a resumable run
(a folder holding another configuration is an error), so an interrupted
sweep continues where it stopped.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from pathlib import Path

from .. import config as C
from .. import arguments as A
from .. import settings as S
from .analysis import final_training_value, final_value
from .report_runs import load_run

ALIASES = {"beta_max": "ecim.beta_max", "tau": "ecim.tau", "sigma": "ecim.sigma"}
"""Short grid names of single fields."""
SCALED = {"eta": ("ecim.eta_icm", "ecim.eta_rnd", "ecim.eta_cnt"), "lambda": ("ecim.lambda_T", "ecim.lambda_S")}
"""Short grid names that scale several fields together; the value given is the first field's."""
DEFAULT_GRID = {"beta_max": [0.01, 0.02, 0.04]}
BASE = C.TrainConfig(variant="ecim", terrain="rough", budget="tiny")
"""The sweep's own defaults (the shorthands and --set change them)."""
SHORTHANDS = ("variant", "terrain", "budget", "seed", "num_envs", "iterations", "nthread", "torch_threads", "device")
EVAL_COLUMNS = ("reward", "pitch_rms", "joint_acc_rms_si", "acc_rms_si", "torque_rms_si")
"""Columns of the final evaluation row reported per point; the first ranks."""


def _field(name: str) -> str:
    """The dotted field of a grid name ('' for a SCALED name), or ValueError."""
    if name in SCALED:
        return ""
    full = ALIASES.get(name, name)
    if full not in S.field_names():
        raise ValueError(f"bad --grid name {name!r}: use a configuration field (--help-config) or one of "
                         f"{', '.join([*ALIASES, *SCALED])}")
    return full


def parse_grid(items: list[str]) -> dict:
    """{name: [values]} from NAME=V1,V2 strings (NAME=V1|V2 for a tuple field),
    each value parsed with its field's type."""
    grid = {}
    for it in items:
        name, sep, vals = it.partition("=")
        name = name.strip()
        if not sep or not name or not vals.strip():
            raise ValueError(f"bad --grid {it!r}: use NAME=V1,V2,... (e.g. ecim.beta_max=0.01,0.02)")
        full = _field(name)
        tp = S.field_type(full) if full else float
        sep = "|" if getattr(tp, "__origin__", None) is tuple else ","
        grid[name] = [S.parse_value(full or name, v, tp) for v in vals.split(sep)]
    return grid or dict(DEFAULT_GRID)


def point_overrides(base: C.TrainConfig, point: dict) -> list[str]:
    """The NAME=VALUE overrides of one grid point, relative to the base configuration."""
    out = []
    for name, v in point.items():
        if name in SCALED:
            ecim = base.ecim or C.variant_config(base.variant)
            if ecim is None:
                raise ValueError(f"--grid {name}: variant 'ppo' has no ECIM weights")
            fields = [f.split(".")[1] for f in SCALED[name]]
            ref = getattr(ecim, fields[0])
            if ref == 0:
                raise ValueError(f"--grid {name}: cannot scale from {SCALED[name][0]} = 0")
            out += [f"ecim.{f}={getattr(ecim, f) * v / ref!r}" for f in fields]
        else:
            out.append(f"{_field(name)}={S.format_value(v)}")
    return out


def point_config(base: C.TrainConfig, point: dict) -> C.TrainConfig:
    """The validated TrainConfig of one grid point (its ECIM configuration filled in)."""
    cfg = S.apply_overrides(base, point_overrides(base, point))
    if cfg.ecim is None and cfg.variant != "ppo":
        cfg.ecim = C.variant_config(cfg.variant)
    return S.validate(cfg)


def point_key(point: dict) -> str:
    """The run folder name of a point, e.g. beta_max0.02_lambda_T0.01."""
    shorts = [n.split(".")[-1] for n in point]
    names = shorts if len(set(shorts)) == len(shorts) else list(point)
    return "_".join(n + re.sub(r"[^\w.+-]", "-", S.format_value(v)) for n, v in zip(names, point.values()))


def final_evaluation(run_dir: Path) -> dict:
    """EVAL_COLUMNS of the run over its final window (`analysis.final_value`, the
    report's one final-value rule: the reward column is `analysis.final_return`)."""
    run = load_run(Path(run_dir))
    return {k: final_value(run, k) for k in EVAL_COLUMNS}


TRAINING_COLUMNS = {"action_std": "action std", "beta_t": "beta_t", "r_int_mean": "r_int per step",
                    "mean_return": "train return"}
"""metrics.csv columns reported per point (final window), with their table headings."""


def final_training(run_dir: Path) -> dict:
    """TRAINING_COLUMNS over the final window of metrics.csv (NaN where absent);
    r_int_mean is the sum of the three bonuses' means."""
    run = load_run(Path(run_dir))
    out = {k: final_training_value(run, k) for k in TRAINING_COLUMNS if k != "r_int_mean"}
    parts = [final_training_value(run, f"{k}_mean") for k in ("r_icm", "r_rnd", "r_cnt")]
    parts = [p for p in parts if math.isfinite(p)]
    out["r_int_mean"] = sum(parts) if parts else math.nan
    return out


def rank(rows: list[dict]) -> list[dict]:
    """Rows sorted by their final evaluation `reward`, best first (NaN last, ties in
    grid order), each with its `rank`."""
    order = sorted(range(len(rows)), key=lambda j: (-rows[j]["reward"] if math.isfinite(rows[j]["reward"])
                                                    else math.inf, j))
    return [{"rank": r + 1, **rows[j]} for r, j in enumerate(order)]


def _check_folder(cfg: C.TrainConfig, run_dir: Path) -> None:
    """ValueError if run_dir holds a run of another configuration (settings.config_differences, the
    comparison `train --resume` makes) or a config.json that cannot be read, naming it."""
    path = run_dir / "config.json"
    if not path.is_file():
        return
    try:
        diff = S.config_differences(json.loads(path.read_text()), cfg)
    except (OSError, ValueError) as e:
        raise ValueError(f"cannot read {path}: {e}") from None
    if diff:
        raise ValueError(f"{run_dir} holds a run with another configuration ({S.describe_differences(diff)}); "
                         "use another --out or remove it")


def finished(cfg: C.TrainConfig, run_dir: Path) -> bool:
    """Whether run_dir holds the whole run: its final policy and every iteration's metrics row."""
    from ..run_folder import is_finished
    return is_finished(run_dir, cfg.resolved_budget().iterations)


def run_sweep(args) -> list[dict]:
    grid = parse_grid(args.grid)
    names = list(grid)
    points = [dict(zip(names, vals)) for vals in itertools.product(*(grid[n] for n in names))]
    base = A.config_from_args(args, SHORTHANDS, BASE)
    cfgs = [point_config(base, p) for p in points]  # every point checked before any training
    out = Path(args.out)
    from ..run_folder import FolderError, run_files
    from ..train import open_folder
    if run_files(out):
        raise FolderError(f"--out {out} is a run's folder ({', '.join(run_files(out)[:3])}); a sweep writes a "
                          "folder of its own: give another --out")
    for p, cfg in zip(points, cfgs):  # every point's folder checked before any training (train's rules)
        _check_folder(cfg, out / "runs" / point_key(p))
        open_folder(cfg, out / "runs" / point_key(p), resume=True)
    from ..evaluate import make_evaluator
    from ..files import atomic_write_text, write_csv
    from ..train import train
    rows = []
    for i, (point, cfg) in enumerate(zip(points, cfgs)):
        key = point_key(point)
        run_dir = out / "runs" / key
        if finished(cfg, run_dir):  # e.g. a committed point without its checkpoint
            print(f"[{i + 1}/{len(points)}] {key}: finished")
        else:
            print(f"[{i + 1}/{len(points)}] {key}")
            train(cfg, run_dir, resume=True, progress=not args.no_progress, evaluator=make_evaluator(run_dir))
        rows.append({"point": key, **point, **final_evaluation(run_dir), **final_training(run_dir)})
    ranked = rank(rows)
    write_csv(out / "sweep.csv", [{k: S.format_value(v) if isinstance(v, tuple) else v for k, v in r.items()}
                                  for r in ranked])
    cols = ("eval reward", "pitch RMS (rad)", "joint acc RMS (rad/s^2)", "acc RMS (m/s^2)", "torque RMS (N m)",
            *TRAINING_COLUMNS.values())
    lines = [f"# Grid search: {base.variant} on `{base.terrain}` (budget `{base.budget}`, seed {base.seed})", "",
             "Ranked by the final return of the fixed-row evaluations (`analysis.final_return`: the mean "
             "evaluation reward over the last 10 % of iterations), with the evaluation's smoothness and torque "
             "figures beside it; the training columns (same window) show how the run got there: the action std "
             "the entropy term and the intrinsic rewards push, AECPOM's beta_t, the mean intrinsic reward per "
             "step, and the training return for reference.", "",
             "| rank | " + " | ".join([*names, *cols]) + " |", "|---" * (len(names) + len(cols) + 1) + "|"]
    for r in ranked:
        vals = [S.format_value(r[n]) for n in names]
        vals += [f"{r[k]:.4f}" if k == "reward" else f"{r[k]:.3g}" for k in (*EVAL_COLUMNS, *TRAINING_COLUMNS)]
        lines.append(f"| {r['rank']} | " + " | ".join(vals) + " |")
    atomic_write_text(out / "sweep.md", "\n".join(lines) + "\n")
    atomic_write_text(out / "sweep.json", json.dumps(ranked, indent=2) + "\n")
    print(f"ranked table: {out / 'sweep.md'}")
    return ranked


def add_arguments(p) -> None:
    """The options of `python -m ecim_ref sweep`."""
    A.add_cli_arguments(p, SHORTHANDS, BASE)
    p.add_argument("--grid", action="append", default=[], metavar="NAME=V1,V2",
                   help="a grid axis: a configuration field (ecim.beta_max=0.01,0.02; V1|V2 for a tuple field) or "
                        f"one of {', '.join([*ALIASES, *SCALED])}; repeatable (default: beta_max=0.01,0.02,0.04)")
    p.add_argument("--out", type=Path, required=True,
                   help="the sweep's folder: each point a run in OUT/runs/<point>, continued where it stopped (a "
                        "folder of another configuration is refused); sweep.md, .csv, .json regenerated")
    p.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    run_sweep(args)
    return 0
