"""`python -m ecim_ref report RESULTS_DIR`: the paper's Tables 2-9 and Figs. 5-9
from the run directories that `reproduce` writes, beside the paper's numbers.

Paper section
-------------
Sec. 4.2 (the metrics, eqs. (17)-(26)), Sec. 4.3 (Table 2, Figs. 5-9) and
Sec. 4.4 (Tables 3-9). The paper's own numbers come from `paper_audit`.
Input: RESULTS_DIR/runs/<variant>/<terrain>/seed<k>/{config.json, metrics.csv,
eval.csv}; timing.csv and checkpoints are never read, so the report is a pure
function of those files (byte-identical for identical runs).

What the paper leaves open and what we chose
--------------------------------------------
* Final return of a run: the mean of `mean_return` (training episodes) over
  its last 10 % of iterations (at least one), iterations where no episode
  ended skipped; the same definition as `sweep.final_return`.
* R* (eq. (22), "90 % of the optimal policy's average return"): 90 % of the
  best final return, averaged over seeds, among the variants present on that
  terrain (`metrics.r_star_from_finals`). R* is thus relative to our runs.
* Steps-to-R*: eq. (22) on the per-iteration `mean_return` series, counted in
  iterations (the unit the paper's 836-1397 fits, PAPER_NOTES.md), also in
  env steps; iterations with no finished episode are left out of the series;
  window K = max(1, iterations // 20). A seed that never reaches R* is left
  out of the mean and the cell says how many did ("2/3 reached").
* Pitch, Acc, Torque RMS and Reward: the LAST evaluation of each run (the
  deterministic policy, `evaluate.py`); paper-comparable units (rad, g,
  fraction of 80 N*m: `metrics.PAPER_COMPARABLE`) beside the paper, SI values
  in their own rows.
* Over seeds: mean, sample std (ddof 1) and a 95 % percentile bootstrap CI of
  the mean (2000 resamples, numpy Generator seeded by a CRC32 of the cell's
  name, so a cell's CI does not depend on which other cells exist).
* Table 2: % change = 100 (ECIM - PPO) / |PPO| per terrain on seed means; a
  group is the mean of its terrains' changes (Complex also as min..max, as
  printed); Overall the mean over the terrains present. "Joint Acceleration
  RMS" is eq. (20)'s `joint_acc_rms_si`; base Acc RMS (eq. (24)) gets a row.
* Tables 2, 8, 9 use the paper's six terrains only; `slope_down` appears in
  Tables 3-7. AG (eq. (26)) and Std (ddof 0) use the terrains where both /
  all values exist.
* Verdicts: a direction claim ("ECIM higher") holds when the means are in
  that order; a size claim ("-26.3 %") holds when ours has the paper's sign
  and at least half its size; "not measurable" when data are missing.

References
----------
Gong et al., ECIM paper, Sec. 4 (/work/shared/paper/ecim_paper.tex); Efron &
Tibshirani, "An Introduction to the Bootstrap", 1993 (percentile interval).
"""
from __future__ import annotations

import csv
import io
import json
import math
import re
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics as M
from . import paper_audit as P
from .config import VARIANTS
from .terrain import TERRAINS as ALL_TERRAINS
from .train import atomic_write_bytes, atomic_write_text

PAPER_TERRAINS = P.TERRAINS
ORDER = PAPER_TERRAINS + tuple(t for t in ALL_TERRAINS if t not in PAPER_TERRAINS)
TERRAIN_LABEL = {"flat": "Flat", "slope": "Slope", "rough": "Rough", "stairs_up": "Stairs Up",
                 "stairs_down": "Stairs Down", "stepping_stones": "Stepping Stones", "slope_down": "Slope Down"}
PAPER_NAME = {v: v.upper() if v in ("ppo", "ecim") else "ECIM_minus_" + v.split("_")[-1].upper() for v in VARIANTS}
TABLE_NO = dict(zip(VARIANTS, (3, 4, 5, 6, 7)))
MODULES = {"AECPOM": "ecim_minus_aecpom", "MCRF": "ecim_minus_mcrf", "IMDEEM": "ecim_minus_imdeem"}
GROUPS = {"simple": ("flat",), "medium": ("slope", "rough"), "complex": ("stairs_up", "stairs_down", "stepping_stones")}
PAPER_RUN = (2048, 24, 2000)  # Sec. 4.1: robots x steps x iterations
NA = "—"
# key -> (label, unit, paper_audit metric or None, format)
METRICS = {
    "steps_to_r_star": ("Steps-to-R*", "iterations", "steps", "{:.1f}"),
    "pitch_rms": ("Pitch RMS", "rad", "pitch", "{:.4f}"),
    "acc_rms_norm": ("Acc RMS", "g", "acc", "{:.4f}"),
    "torque_rms_norm": ("Torque RMS", "/ 80 N·m", "torque", "{:.4f}"),
    "steps_to_r_star_env": ("Steps-to-R*", "env steps", None, "{:.0f}"),
    "reward": ("Reward", "eval episode return", "reward", "{:.3f}"),
    "acc_rms_si": ("Acc RMS", "m/s²", None, "{:.3f}"),
    "torque_rms_si": ("Torque RMS", "N·m", None, "{:.2f}"),
    "joint_acc_rms_si": ("Joint acc RMS", "rad/s²", None, "{:.1f}"),
    "final_return": ("Final training return", "reward units", None, "{:.3f}"),
}
assert all(METRICS[k][0] == lbl for lbl, k in M.PAPER_COMPARABLE.items())
PAPER_ROWS = ("steps_to_r_star",) + tuple(M.PAPER_COMPARABLE.values())
EVAL_KEYS = ("reward", "pitch_rms", "acc_rms_norm", "torque_rms_norm", "acc_rms_si", "torque_rms_si",
             "joint_acc_rms_si")
T8_COLS = ("reward", "steps_to_r_star", "pitch_rms", "acc_rms_norm", "torque_rms_norm")


@dataclass
class Run:
    variant: str
    terrain: str
    seed: int
    budget: dict
    rows: dict = field(default_factory=dict)  # column -> np.ndarray over iterations
    evals: list = field(default_factory=list)  # dicts of floats

    @property
    def finished(self) -> bool:
        return len(self.rows.get("iteration", ())) == self.budget["iterations"]


def _read_csv(path: Path) -> tuple[dict, list]:
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f"cannot read {path}: {e}")
    if not rows or "iteration" not in rows[0]:
        raise ValueError(f"{path} has no rows or no 'iteration' column")

    def num(s):
        try:
            return float(s) if s not in (None, "") else math.nan
        except ValueError:
            raise ValueError(f"{path}: not a number: {s!r}")
    dicts = [{k: num(v) for k, v in r.items()} for r in rows]
    return {k: np.array([d.get(k, math.nan) for d in dicts]) for k in rows[0]}, dicts


def load_runs(results_dir) -> list[Run]:
    """Every run under RESULTS_DIR/runs that has logged at least one iteration."""
    root = Path(results_dir)
    if not root.is_dir():
        raise FileNotFoundError(f"no results directory at {root}")
    base = root / "runs"
    if not base.is_dir():
        raise FileNotFoundError(f"no runs/ folder in {root} (expected runs/<variant>/<terrain>/seed<k>/)")
    runs = []
    for vdir in sorted(p for p in base.iterdir() if p.is_dir()):
        if vdir.name not in VARIANTS:
            raise ValueError(f"unknown variant folder {vdir}; valid: {', '.join(VARIANTS)}")
        for tdir in sorted(p for p in vdir.iterdir() if p.is_dir()):
            if tdir.name not in ALL_TERRAINS:
                raise ValueError(f"unknown terrain folder {tdir}; valid: {', '.join(ALL_TERRAINS)}")
            for sdir in sorted(p for p in tdir.iterdir() if p.is_dir()):
                m = re.fullmatch(r"seed(\d+)", sdir.name)
                if not m:
                    raise ValueError(f"unexpected folder {sdir} (expected seed<k>)")
                if not (sdir / "metrics.csv").is_file():
                    continue  # started, no iteration logged yet
                try:
                    cfg = json.loads((sdir / "config.json").read_text())
                    budget = {k: int(cfg["resolved_budget"][k]) for k in ("num_envs", "num_steps", "iterations")}
                    budget["name"] = str(cfg.get("budget", "?"))
                except (OSError, ValueError, KeyError, TypeError) as e:
                    raise ValueError(f"{sdir / 'config.json'}: missing or malformed ({type(e).__name__}: {e})")
                if cfg.get("variant", vdir.name) != vdir.name or cfg.get("terrain", tdir.name) != tdir.name:
                    raise ValueError(f"{sdir / 'config.json'} belongs to another variant or terrain")
                run = Run(vdir.name, tdir.name, int(m.group(1)), budget, _read_csv(sdir / "metrics.csv")[0])
                if (sdir / "eval.csv").is_file():
                    run.evals = _read_csv(sdir / "eval.csv")[1]
                runs.append(run)
    if not runs:
        raise ValueError(f"no runs with a metrics.csv under {base}")
    budgets = {(r.budget["num_envs"], r.budget["num_steps"], r.budget["iterations"]) for r in runs}
    if len(budgets) > 1:
        raise ValueError(f"runs under {base} use different budgets {sorted(budgets)}; report one budget at a time")
    return sorted(runs, key=lambda r: (VARIANTS.index(r.variant), ORDER.index(r.terrain), r.seed))


def final_return(run: Run, fraction: float = 0.1) -> float:
    """Mean of mean_return over the last `fraction` of the run's iterations."""
    ret = run.rows.get("mean_return", np.full(len(run.rows["iteration"]), np.nan))
    tail = ret[-max(1, int(len(ret) * fraction + 1e-9)):]
    return float(np.nanmean(tail)) if np.isfinite(tail).any() else math.nan


def bootstrap_ci(values, key: str, n_boot: int = 2000, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean; the Generator's seed is CRC32(key)."""
    v = np.asarray(values, dtype=np.float64)
    if v.size < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(zlib.crc32(key.encode()))
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    lo, hi = np.percentile(means, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)


def _nanmean(a, axis=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(a, axis=axis)


@dataclass
class Analysis:
    runs: list
    budget: dict
    K: int
    r_star_fraction: float
    final_fraction: float
    r_star: dict  # terrain -> R*
    per_run: list  # dicts
    cells: dict  # (variant, terrain, key) -> dict(n, n_runs, mean, std, ci_lo, ci_hi)
    variants: list
    terrains: list

    def mean(self, v, t, key) -> float:
        c = self.cells.get((v, t, key))
        return c["mean"] if c else math.nan


def analyse(runs, r_star_fraction=0.9, final_fraction=0.1, k_window=None, n_boot=2000) -> Analysis:
    budget = dict(runs[0].budget)
    K = int(k_window) if k_window else max(1, budget["iterations"] // 20)
    if K < 1 or not 0 < r_star_fraction <= 1 or not 0 < final_fraction <= 1:
        raise ValueError("need window K >= 1 and fractions in (0, 1]")
    variants = [v for v in VARIANTS if any(r.variant == v for r in runs)]
    terrains = [t for t in ORDER if any(r.terrain == t for r in runs)]
    finals = {id(r): final_return(r, final_fraction) for r in runs}
    r_star = {}
    for t in terrains:
        by_v = {v: [finals[id(r)] for r in runs if (r.variant, r.terrain) == (v, t) and np.isfinite(finals[id(r)])]
                for v in variants}
        by_v = {v: x for v, x in by_v.items() if x}
        r_star[t] = M.r_star_from_finals(by_v, r_star_fraction) if by_v else math.nan
    per_run = []
    for r in runs:
        it, steps = r.rows["iteration"], r.rows.get("env_steps", r.rows["iteration"] * np.nan)
        ret = r.rows.get("mean_return", np.full(len(it), np.nan))
        ok = np.isfinite(ret)
        rs = r_star[r.terrain]
        row = dict(variant=r.variant, terrain=r.terrain, seed=r.seed, iterations_done=len(it),
                   finished=r.finished, final_return=finals[id(r)], r_star=rs, K=K,
                   steps_to_r_star=float(M.steps_to_r_star(ret[ok], rs, K, x=it[ok], never=np.nan)),
                   steps_to_r_star_env=float(M.steps_to_r_star(ret[ok], rs, K, x=steps[ok], never=np.nan)),
                   eval_iteration=r.evals[-1]["iteration"] if r.evals else math.nan)
        row.update({k: float(r.evals[-1].get(k, math.nan)) if r.evals else math.nan for k in EVAL_KEYS})
        per_run.append(row)
    cells = {}
    for v in variants:
        for t in terrains:
            rows = [p for p in per_run if (p["variant"], p["terrain"]) == (v, t)]
            for key in METRICS if rows else ():
                x = np.array([p[key] for p in rows], dtype=np.float64)
                x = x[np.isfinite(x)]
                lo, hi = bootstrap_ci(x, f"{v}/{t}/{key}", n_boot)
                cells[v, t, key] = dict(n=int(x.size), n_runs=len(rows), mean=float(x.mean()) if x.size else math.nan,
                                        std=float(x.std(ddof=1)) if x.size > 1 else math.nan, ci_lo=lo, ci_hi=hi)
    return Analysis(runs, budget, K, r_star_fraction, final_fraction, r_star, per_run, cells, variants, terrains)


def paper_value(variant: str, terrain: str, key: str) -> str:
    m = METRICS[key][2]
    if m is None or m == "reward" or terrain not in PAPER_TERRAINS:
        return NA
    return P.TABLES[PAPER_NAME[variant]][m][PAPER_TERRAINS.index(terrain)]


def fmt(x, f="{:.4f}") -> str:
    return NA if x is None or not np.isfinite(x) else f.format(x)


def cell_text(a: Analysis, v: str, t: str, key: str, paper: bool = True) -> str:
    c, f = a.cells.get((v, t, key)), METRICS[key][3]
    if not c or c["n"] == 0:
        ours = NA
    else:
        ours = fmt(c["mean"], f)
        if c["n"] > 1:
            ours += f" ±{fmt(c['std'], f)} [{fmt(c['ci_lo'], f)}, {fmt(c['ci_hi'], f)}]"
        if key.startswith("steps") and c["n"] < c["n_runs"]:
            ours += f" ({c['n']}/{c['n_runs']} reached)"
    return f"{ours} ({paper_value(v, t, key)})" if paper else ours


def _pct(new: float, old: float) -> float:
    return 100.0 * (new - old) / abs(old) if np.isfinite(new) and np.isfinite(old) and old != 0 else math.nan


TABLE2_ROWS = (("reward", "Cumulative Reward (%)", "reward"), ("pitch_rms", "Pitch Angle RMS (%)", "pitch"),
               ("joint_acc_rms_si", "Joint Acceleration RMS (%)", "joint_acc"),
               ("torque_rms_norm", "Torque RMS (%)", "torque"), ("acc_rms_norm", "Acc RMS, base, eq. (24) (%)", None))


def table2(a: Analysis) -> list[dict]:
    """ECIM vs PPO % change per complexity group (Table 2), ours beside the paper's."""
    out = []
    for key, label, pkey in TABLE2_ROWS:
        per = {t: _pct(a.mean("ecim", t, key), a.mean("ppo", t, key)) for t in PAPER_TERRAINS}
        per = {t: x for t, x in per.items() if np.isfinite(x)}
        for g, ts in list(GROUPS.items()) + [("overall", PAPER_TERRAINS)]:
            vals = [per[t] for t in ts if t in per]
            pv = P.TABLE2[pkey][g] if pkey else NA
            out.append(dict(metric=label, group=g, ours=float(np.mean(vals)) if vals else math.nan,
                            ours_min=min(vals, default=math.nan), ours_max=max(vals, default=math.nan),
                            terrains=" ".join(t for t in ts if t in per),
                            paper="..".join(pv) if isinstance(pv, tuple) else pv))
    return out


def attribution(a: Analysis, module: str, key: str) -> tuple[float, int]:
    """AG (eq. (26)) of a module on one metric over the paper terrains with both values."""
    pairs = [(a.mean("ecim", t, key), a.mean(MODULES[module], t, key)) for t in PAPER_TERRAINS]
    pairs = [p for p in pairs if np.isfinite(p[0]) and np.isfinite(p[1])]
    if not pairs:
        return math.nan, 0
    return float(M.attribution_gain([p[0] for p in pairs], [p[1] for p in pairs])), len(pairs)


def cross_std(a: Analysis, v: str, key: str) -> tuple[float, int]:
    vals = [x for x in (a.mean(v, t, key) for t in PAPER_TERRAINS) if np.isfinite(x)]
    return (float(M.cross_terrain_std(vals)), len(vals)) if len(vals) >= 2 else (math.nan, len(vals))


def csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    keys = list(rows[0]) if rows else ["empty"]
    w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()
