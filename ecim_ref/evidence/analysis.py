"""The report's analysis: from loaded runs to every number of the report
(per-run values, means over seeds with intervals, paired differences,
Tables 2, 8 and 9), with no formatting and no files.

Paper section
-------------
Sec. 4.2 (the metrics, eqs. (17)-(26)), Sec. 4.3 (Table 2) and Sec. 4.4
(Tables 3-9). `report.py` renders what this module computes,
`report_claims.py` turns it into verdicts and `report_figures.py` into
Figs. 5-9; all three import this module and nothing of each other.

What the paper leaves open and what we chose
--------------------------------------------
* Source: every reward number (the final return, R*, Steps-to-R*, Figs. 5-6)
  and every RMS metric comes from the periodic fixed-row evaluations of a run
  (eval.csv: deterministic policy, the same terrain rows, commands and seeds
  every time; `reward` is eq. (17) over the evaluation episode, averaged over
  the evaluation robots). Never from the training episodes of metrics.csv:
  under the terrain curriculum a faster learner is promoted to harder rows
  and logs *lower* training returns. metrics.csv gives only the curriculum's
  terrain level, on the terrains whose rows differ (`CURRICULUM_TERRAINS`;
  flat ground's rows are one plane, so there it is left empty).
* Final value of a run (`final_value`; the final return is `final_return`,
  the one definition of the rule, also for the sweep's ranking): the mean of
  its last `final_evals` (`FINAL_EVALS`, 3) evaluations, the same number on
  every terrain whatever its budget (every 50 iterations: 400-500 of a
  500-iteration flat run, 900-1000 of a 1000-iteration one). The report's
  sensitivity table gives every resolved claim with 1, 2 and 3.
* R* (eq. (22), "90 % of the optimal policy's average return"): 90 % of the
  best seed-averaged final return among the variants on the terrain
  (`metrics.r_star_from_finals`), so R* is relative to our runs; by the
  two-pairs rule (`r_star_of`, `across`) only variants with at least
  MIN_SEEDS_ACROSS seeds there take part, so a one-seed anecdote (a wave
  being trained) moves neither R* nor every Steps-to-R* measured against it.
* Steps-to-R*: eq. (22) on the run's series of evaluation rewards, window K
  evaluations (default 1: each evaluation already averages over robots and a
  whole episode), in iterations (the unit of the paper's tables) and in env
  steps, at the resolution of the evaluation interval, which its intervals
  carry (the quantisation rule, `QUANTISED`, `eval_spacing`, `stats.quantised`).
* Censoring: a seed that never reaches R* is censored at its last evaluation
  (for a finished run: the budget, "> budget"); a run with no evaluation at 0.
  It is never dropped: its censoring point enters every mean as a lower
  bound, so a mean with censored members is a lower bound, printed "> X",
  with the count ("k/N censored"); a difference or claim built on it gets the
  bound that `stats.bound` derives and stays open whichever way the bound
  points (the censoring rule, `stats.verdict`).
* Over seeds: mean, sample std (ddof 1) and the 95 % bootstrap t interval
  (`stats.bootstrap`: estimate +- t_df x the bootstrap standard error, every
  resample enumerated where they are few, else 10000 seeded by the
  quantity's name; for a mean or a paired difference on one terrain the
  paired t interval; over several terrains df by Satterthwaite). One seed
  gives no interval: "1 seed: anecdote".
* Over terrains (Tables 2, 8 and 9, Sec. 4.4.1's averages and the claims
  built on them): a terrain enters only with at least MIN_SEEDS_ACROSS seed
  pairs (seeds, for one variant's Std) when some terrain has that many; with
  one its spread is unknown, and an interval over the terrains would have
  no degree of freedom. Its own tables still show it, as an anecdote.
* Paired differences: ECIM - PPO and each ablation - ECIM per terrain and
  metric, paired by seed (the seeds both variants have).
* The one %-change estimator (`stat_pct`, `stat_pct_of_means`): 100 (v0 -
  v1) / |v1| on the means over the seeds both variants have, its interval
  from the bootstrap of that ratio (each resample recomputes the reference's
  mean), in Table 2, the claims and Sec. 4.4's averages alike.
* Table 2: that % change per terrain (`paired_pct`, also each terrain of a
  range); a group is the mean of its terrains' changes
  (config.TERRAIN_GROUPS; Complex also as min..max); Overall over the
  paper's terrains present; each row also with the unpaired interval and
  the pairs' correlation (`pair_correlation`).
* Table 8 (AG, eq. (26)) and Table 9 (Std, ddof 0) over the paper's terrains
  where the variants have data; Tables 2, 8 and 9 use config.PAPER_TERRAINS.

References
----------
Gong et al., ECIM paper, Secs. 4.2-4.4 (arXiv 2512.06486);
Efron & Tibshirani, "An Introduction to the Bootstrap", 1993.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import metrics as M
from . import paper_tables as PT
from . import stats as S
from ..config import PAPER_TERRAINS, TERRAIN_GROUPS, VARIANTS
from .report_runs import ORDER, Run, load_run

TERRAIN_LABEL = {"flat": "Flat", "slope": "Slope", "rough": "Rough", "stairs_up": "Stairs Up",
                 "stairs_down": "Stairs Down", "stepping_stones": "Stepping Stones", "slope_down": "Slope Down"}
PAPER_NAME = {v: v.upper() if v in ("ppo", "ecim") else "ECIM_minus_" + v.split("_")[-1].upper() for v in VARIANTS}
TABLE_NO = dict(zip(VARIANTS, (3, 4, 5, 6, 7)))
MIN_SEEDS_ACROSS = 2
"""Seed pairs (seeds, for one variant) a terrain needs to enter a figure over several terrains."""


def across(n_seeds: dict) -> list:
    """The terrains (of {terrain: seed pairs}) that enter a figure over several: those with at least
    MIN_SEEDS_ACROSS pairs, since one pair would leave the whole interval without a degree of
    freedom; all with any when none has so many (the figure is then an anecdote)."""
    full = [t for t, n in n_seeds.items() if n >= MIN_SEEDS_ACROSS]
    return full or [t for t, n in n_seeds.items() if n > 0]


MODULES = {"AECPOM": "ecim_minus_aecpom", "MCRF": "ecim_minus_mcrf", "IMDEEM": "ecim_minus_imdeem"}
COMPARISONS = (("ecim", "ppo"),) + tuple((v, "ecim") for v in MODULES.values())
"""The paired differences of the report: ECIM - PPO, then each ablation - ECIM."""
PAPER_RUN = (2048, 24, 2000)  # Sec. 4.1: robots x steps x iterations
R_STAR_FRACTION, FINAL_FRACTION, K_DEFAULT = 0.9, 0.1, 1
FINAL_EVALS = 3
"""A run's final value is the mean of its last this many evaluations (FINAL_FRACTION: the share of the
logged iterations a training-log figure, the terrain level, is averaged over)."""
CURRICULUM_TERRAINS = TERRAIN_GROUPS["medium"] + TERRAIN_GROUPS["complex"]
"""The terrains whose curriculum rows differ; flat ground's ten rows are one plane, so its level says nothing."""


@dataclass(frozen=True)
class Metric:
    label: str
    unit: str
    paper: str | None  # paper_tables metric key, or None
    fmt: str
    better: int  # +1 higher is better, -1 lower is better


METRICS = {
    "steps_to_r_star": Metric("Steps-to-R*", "iterations", "steps", "{:.1f}", -1),
    "pitch_rms": Metric("Pitch RMS", "rad", "pitch", "{:.4f}", -1),
    "acc_rms_norm": Metric("Acc RMS", "g", "acc", "{:.4f}", -1),
    "torque_rms_norm": Metric("Torque RMS", "fraction of 80 N·m", "torque", "{:.4f}", -1),
    "steps_to_r_star_env": Metric("Steps-to-R*", "env steps", None, "{:.0f}", -1),
    "reward": Metric("Reward", "final evaluation return", "reward", "{:.3f}", +1),
    "acc_rms_si": Metric("Acc RMS", "m/s²", None, "{:.3f}", -1),
    "torque_rms_si": Metric("Torque RMS", "N·m", None, "{:.2f}", -1),
    "joint_acc_rms_si": Metric("Joint acc RMS", "rad/s²", None, "{:.1f}", -1),
    "distance": Metric("Distance", "m per evaluation episode", None, "{:.2f}", +1),
    "vel_error": Metric("Velocity error", "m/s", None, "{:.3f}", -1),
    "terrain_level": Metric("Terrain level", "curriculum row, training", None, "{:.2f}", +1),
}
assert all(METRICS[k].label == lbl for lbl, k in M.PAPER_COMPARABLE.items())
PAPER_ROWS = ("steps_to_r_star",) + tuple(M.PAPER_COMPARABLE.values())
EVAL_KEYS = ("reward", "pitch_rms", "acc_rms_norm", "torque_rms_norm", "acc_rms_si", "torque_rms_si",
             "joint_acc_rms_si", "distance", "vel_error")
CENSORABLE = ("steps_to_r_star", "steps_to_r_star_env")
T8_COLS = ("reward", "steps_to_r_star", "pitch_rms", "acc_rms_norm", "torque_rms_norm")
TABLE2_ROWS = (("reward", "Cumulative Reward (%)", "reward"), ("pitch_rms", "Pitch Angle RMS (%)", "pitch"),
               ("joint_acc_rms_si", "Joint Acceleration RMS (%)", "joint_acc"),
               ("torque_rms_norm", "Torque RMS (%)", "torque"), ("acc_rms_norm", "Acc RMS, base, eq. (24) (%)", None))


# ---------------------------------------------------------------- per run
def final_window(eval_iterations, k: int = FINAL_EVALS) -> np.ndarray:
    """Mask of the last k evaluations (by iteration; all of them if there are fewer)."""
    it = np.asarray(eval_iterations, dtype=np.float64)
    mask = np.zeros(it.size, dtype=bool)
    mask[np.argsort(it, kind="stable")[-k:]] = True
    return mask


def final_value(run: Run, key: str, k: int = FINAL_EVALS) -> float:
    """Mean of an eval.csv column over the run's last k evaluations (NaN if none is finite)."""
    v = run.ev(key)[final_window(run.ev("iteration"), k)]
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def final_return(run: Run, k: int = FINAL_EVALS) -> float:
    """The final return of a run: the mean evaluation reward (eq. (17)) over
    its final window. The one definition, used by the report, R* and the sweep."""
    return final_value(run, "reward", k)


def run_final_return(run_dir, k: int = FINAL_EVALS) -> float:
    """`final_return` of one run directory (config.json, metrics.csv, eval.csv)."""
    return final_return(load_run(Path(run_dir)), k)


def final_training_value(run: Run, key: str, fraction: float = FINAL_FRACTION) -> float:
    """Mean of a metrics.csv column over the last `fraction` of the logged iterations."""
    v = run.col(key)
    v = v[-max(1, int(len(v) * fraction + 1e-9)):]
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def steps_to_r_star(run: Run, r_star: float, K: int = K_DEFAULT) -> tuple[float, float, bool]:
    """(iterations, env steps, censored) of eq. (22) on the evaluation rewards.
    Censored: the last evaluation's iteration and env steps (0 without one)."""
    if not np.isfinite(r_star):
        return math.nan, math.nan, False
    it, st, rw = run.ev("iteration"), run.ev("env_steps"), run.ev("reward")
    ok = np.isfinite(rw)
    n = M.steps_to_r_star(rw[ok], r_star, K, never=None)  # 1-based index into the finite evaluations
    if n is None:
        return (float(it.max()) if it.size else 0.0), (float(np.nanmax(st)) if np.isfinite(st).any() else 0.0), True
    return float(it[ok][n - 1]), float(st[ok][n - 1]), False


# ---------------------------------------------------------------- the analysis
@dataclass
class Analysis:
    runs: list
    budget: dict  # the first run's; robots and steps are every run's (report_runs._checked)
    K: int
    r_star_fraction: float
    final_evals: int
    n_boot: int
    r_star: dict  # terrain -> R*
    per_run: list  # one dict per run
    cells: dict  # (variant, terrain, key) -> dict (see `_cell`)
    variants: list
    terrains: list
    cache: dict = field(default_factory=dict, repr=False)
    quantum: dict = field(default_factory=dict)  # (terrain, key) -> resolution of a quantised metric

    def iterations(self, t: str) -> int:
        """The planned iterations of terrain t's runs (one per terrain, report_runs._checked)."""
        return next(r.budget["iterations"] for r in self.runs if r.terrain == t)

    def mean(self, v, t, key) -> float:
        c = self.cells.get((v, t, key))
        return c["mean"] if c else math.nan

    def values(self, v: str, t: str, key: str) -> dict:
        """seed -> (value, censored) of the finite values of one cell."""
        out = {}
        for p in self.per_run:
            if (p["variant"], p["terrain"]) == (v, t) and np.isfinite(p[key]):
                out[p["seed"]] = (p[key], bool(p["steps_censored"]) if key in CENSORABLE else False)
        return out


def r_star_of(runs, finals, variants, t: str, fraction: float = R_STAR_FRACTION) -> float:
    """R* of terrain t (eq. (22)): `fraction` of the best seed-averaged final return among the variants
    on t. Rule (two pairs, `across`): only the variants with at least MIN_SEEDS_ACROSS seeds there take
    part when some has so many, so a one-seed anecdote (a wave being trained) cannot move R*. The
    runs of one terrain share one budget (report_runs._checked), so R* comes from that budget's runs."""
    by_v = {v: [f for r, f in zip(runs, finals) if (r.variant, r.terrain) == (v, t) and np.isfinite(f)]
            for v in variants}
    by_v = {v: by_v[v] for v in across({v: len(x) for v, x in by_v.items()})}
    return M.r_star_from_finals(by_v, fraction) if by_v else math.nan


QUANTISED = {"steps_to_r_star": "iteration", "steps_to_r_star_env": "env_steps"}
"""The metrics known only at the evaluations, and the eval.csv column whose spacing is their resolution."""


def eval_spacing(runs, t: str, column: str) -> float:
    """The resolution of a quantised metric on terrain t: the largest median spacing of `column` between
    consecutive evaluations of t's runs (0 without two evaluations)."""
    gaps = [float(np.median(np.diff(np.sort(r.ev(column))))) for r in runs if r.terrain == t and len(r.evals) > 1]
    return max(gaps, default=0.0)


def _cell(a_values: dict, n_runs: int, n_boot: int, name: str, quantum: float = 0.0) -> dict:
    x = np.array([v for v, _ in a_values.values()], dtype=np.float64)
    n_cens = sum(c for _, c in a_values.values())
    mean, lo, hi = S.mean_ci(x, name, n_boot, quantum=quantum) if x.size else (math.nan, math.nan, math.nan)
    return dict(n=int(x.size), n_runs=n_runs, n_censored=int(n_cens), mean=mean,
                std=float(x.std(ddof=1)) if x.size > 1 else math.nan, ci_lo=lo, ci_hi=hi,
                bound=">" if n_cens else "=")


def analyse(runs, r_star_fraction: float = R_STAR_FRACTION, final_evals: int = FINAL_EVALS,
            k_window: int | None = None, n_boot: int = S.N_BOOT) -> Analysis:
    """Per-run values, R* per terrain and every cell's mean and interval."""
    if not runs:
        raise ValueError("no runs to analyse")
    K = int(k_window) if k_window else K_DEFAULT
    if K < 1 or not 0 < r_star_fraction <= 1 or int(final_evals) != final_evals or final_evals < 1 or n_boot < 1:
        raise ValueError("need window K >= 1, R* fraction in (0, 1], final evaluations >= 1 and n_boot >= 1")
    budget = dict(runs[0].budget)
    variants = [v for v in VARIANTS if any(r.variant == v for r in runs)]
    terrains = [t for t in ORDER if any(r.terrain == t for r in runs)]
    finals = [final_return(r, final_evals) for r in runs]
    r_star = {t: r_star_of(runs, finals, variants, t, r_star_fraction) for t in terrains}
    per_run = []
    for r, fin in zip(runs, finals):
        it_s, env_s, cens = steps_to_r_star(r, r_star[r.terrain], K)
        row = dict(variant=r.variant, terrain=r.terrain, seed=r.seed, iterations_done=len(r.rows["iteration"]),
                   finished=r.finished, n_evals=len(r.evals),
                   last_eval_iteration=float(r.ev("iteration").max()) if r.evals else math.nan,
                   r_star=r_star[r.terrain], K=K, steps_to_r_star=it_s, steps_to_r_star_env=env_s,
                   steps_censored=cens)
        row.update({k: final_value(r, k, final_evals) for k in EVAL_KEYS})
        row["reward"] = fin
        row["terrain_level"] = (final_training_value(r, "terrain_level") if r.terrain in CURRICULUM_TERRAINS
                                else math.nan)
        per_run.append(row)
    a = Analysis(runs, budget, K, r_star_fraction, final_evals, n_boot, r_star, per_run, {}, variants, terrains)
    a.quantum = {(t, key): eval_spacing(runs, t, col) for t in terrains for key, col in QUANTISED.items()}
    for v in variants:
        for t in terrains:
            n_runs = sum((p["variant"], p["terrain"]) == (v, t) for p in per_run)
            for key in METRICS if n_runs else ():
                a.cells[v, t, key] = _cell(a.values(v, t, key), n_runs, n_boot, f"{v}/{t}/{key}",
                                           a.quantum.get((t, key), 0.0))
    return a


# ---------------------------------------------------------------- comparisons
def comparable_seeds(a: Analysis, variants, t: str, seeds) -> list:
    """The seeds whose runs of every variant on t logged the same number of iterations: a partial run
    is paired only with a run stopped at the same iteration, never with a finished one."""
    done = {(p["variant"], p["seed"]): p["iterations_done"] for p in a.per_run if p["terrain"] == t}
    return [s for s in seeds if len({done.get((v, s)) for v in variants}) == 1]


def paired(a: Analysis, variants, t: str, key: str):
    """([V, n] values, [V] any-censored flags, seeds) of the seeds every variant has on t
    (`comparable_seeds`: runs of equal length)."""
    vals = [a.values(v, t, key) for v in variants]
    seeds = comparable_seeds(a, variants, t, sorted(set.intersection(*(set(x) for x in vals))) if vals else [])
    X = np.array([[x[s][0] for s in seeds] for x in vals], dtype=np.float64).reshape(len(variants), len(seeds))
    C = [any(x[s][1] for s in seeds) for x in vals]
    return X, C, seeds


def sign_tests(a: Analysis, variants=("ecim", "ppo"), terrains=PAPER_TERRAINS) -> list[dict]:
    """Per Table 2 metric, the exact sign test over every seed pair of the two variants on every terrain:
    how many pairs have variant 0 below variant 1, of how many (ties, pairs with a censored value and
    pairs of runs of unequal length, out),
    and the two-sided p (`stats.sign_test`)."""
    rows = []
    for key, label, _ in TABLE2_ROWS:
        below = n = 0
        used = []
        for t in terrains:
            vals = [a.values(v, t, key) for v in variants]
            seeds = comparable_seeds(a, variants, t, sorted(set(vals[0]) & set(vals[1])))
            pairs = [(vals[0][s][0], vals[1][s][0]) for s in seeds if not (vals[0][s][1] or vals[1][s][1])]
            pairs = [(x, y) for x, y in pairs if x != y]
            below += sum(x < y for x, y in pairs)
            n += len(pairs)
            used += [t] if pairs else []
        rows.append(dict(metric=label, key=key, below=below, pairs=n, terrains=" ".join(used),
                         p=S.sign_test(below, n) if n else math.nan))
    return rows


def _stack(ms, i):
    return np.stack([m[..., i] for m in ms], axis=-1)  # [..., T]: variant i's mean on each terrain


def stat_diff(ms):
    """mean over terrains of (variant 0 - variant 1): a paired difference on one terrain, AG (eq. (26)) on many."""
    return M.attribution_gain(_stack(ms, 0), _stack(ms, 1), axis=-1)  # (1/E) sum_e (M_0,e - M_1,e)


def stat_pct(ms):
    """mean over terrains of 100 (v0 - v1) / |v1| (Table 2)."""
    b = _stack(ms, 1)
    with np.errstate(all="ignore"):
        return np.mean(100.0 * (_stack(ms, 0) - b) / np.abs(b), axis=-1)


def stat_pct_of_means(ms):
    """100 (mean_t v0 - mean_t v1) / |mean_t v1| (Sec. 4.4.1's averages over terrains)."""
    a, b = np.mean(_stack(ms, 0), axis=-1), np.mean(_stack(ms, 1), axis=-1)
    with np.errstate(all="ignore"):
        return 100.0 * (a - b) / np.abs(b)


def stat_std_diff(ms):
    """Std over terrains (ddof 0, Table 9) of v0 minus that of v1."""
    return M.cross_terrain_std(_stack(ms, 0), axis=-1) - M.cross_terrain_std(_stack(ms, 1), axis=-1)


def stat_std(ms):
    """Std over terrains (ddof 0) of variant 0 (Table 9)."""
    return M.cross_terrain_std(_stack(ms, 0), axis=-1)


SIGNS = {stat_diff: (1, -1), stat_pct: (1, -1), stat_pct_of_means: (1, -1), stat_std_diff: (0, 0), stat_std: (0,)}
"""Monotonicity of each statistic in each variant's values (for positive values), for `stats.bound`."""


def compare(a: Analysis, variants, terrains, key: str, stat=stat_diff, min_terrains: int = 1,
            need=(), unpaired: bool = False) -> dict:
    """stat over the terrains where every variant (and every one in `need`)
    has data, paired by seed (or, unpaired, each variant's seeds resampled on their own, over the
    same seeds): estimate, 95 % interval (`stats.bootstrap`: Satterthwaite df, the quantisation rule
    for a quantised metric), bound, seeds and terrains."""
    name = f"{stat.__name__}/{key}/{','.join(variants)}/{','.join(terrains)}/{','.join(need)}"
    name += "/unpaired" if unpaired else ""
    if name in a.cache:
        return a.cache[name]
    groups, cens, used, n_pairs = [], [False] * len(variants), [], []
    per = {t: paired(a, variants, t, key) for t in terrains if all(a.values(v, t, key) for v in need)}
    for t in across({t: len(p[2]) for t, p in per.items()}):
        X, C, seeds = per[t]
        if seeds:
            groups.append(X)
            cens = [c or d for c, d in zip(cens, C)]
            used.append(t)
            n_pairs.append(len(seeds))
    if len(used) < max(1, min_terrains):
        res = dict(estimate=math.nan, lo=math.nan, hi=math.nan, bound="=", n_min=0, se=math.nan, df=math.nan,
                   widen_lo=0.0, widen_hi=0.0, terrains=used, n_pairs=n_pairs)
    else:
        iv = S.bootstrap(groups, stat, name, a.n_boot, paired=not unpaired,
                         quanta=[a.quantum.get((t, key), 0.0) for t in used])
        res = dict(iv, bound=S.bound(cens, SIGNS[stat]), terrains=used, n_pairs=n_pairs)
    a.cache[name] = res
    return res


def differences(a: Analysis) -> list[dict]:
    """Every paired difference (COMPARISONS) per terrain and metric."""
    out = []
    for t in a.terrains:
        for x, y in COMPARISONS:
            if x not in a.variants or y not in a.variants:
                continue
            for key, m in METRICS.items():
                c = compare(a, (x, y), (t,), key)
                if not np.isfinite(c["estimate"]):
                    continue
                v, why, _ = S.verdict(c, c["bound"], +1)
                out.append(dict(terrain=t, metric=key, comparison=f"{x} - {y}", n_pairs=c["n_min"],
                                diff=c["estimate"], ci_lo=c["lo"], ci_hi=c["hi"], bound=c["bound"],
                                sign="+" if v == S.SUPPORTED else "-" if v == S.CONTRADICTED else "open",
                                why=why.replace(" on the other side", "").replace(" on the paper's side", "")))
    return out


def paper_value(variant: str, terrain: str, key: str) -> str | None:
    """The paper's printed value of a Tables 3-7 cell (None where it has none)."""
    m = METRICS[key].paper
    if m is None or m == "reward" or terrain not in PAPER_TERRAINS:
        return None
    return PT.TABLES[PAPER_NAME[variant]][m][PAPER_TERRAINS.index(terrain)]


def pct(new: float, old: float) -> float:
    return 100.0 * (new - old) / abs(old) if np.isfinite(new) and np.isfinite(old) and old != 0 else math.nan


def paired_pct(a: Analysis, t: str, key: str) -> float:
    """Table 2's % change on one terrain, 100 (ECIM - PPO) / |PPO| on the means over the seeds both
    have (`paired`), so that a terrain whose seed pairs are still being trained mixes no unpaired seed."""
    X, _, seeds = paired(a, ("ecim", "ppo"), t, key)
    return pct(float(X[0].mean()), float(X[1].mean())) if seeds else math.nan


def table2(a: Analysis) -> list[dict]:
    """ECIM vs PPO % change per complexity group (Table 2) with intervals, ours beside the paper's."""
    out = []
    for key, label, pkey in TABLE2_ROWS:
        per = {t: paired_pct(a, t, key) for t in PAPER_TERRAINS}
        per = {t: x for t, x in per.items() if np.isfinite(x)}
        for g, ts in list(TERRAIN_GROUPS.items()) + [("overall", PAPER_TERRAINS)]:
            c = compare(a, ("ecim", "ppo"), tuple(t for t in ts if t in per), key, stat_pct)
            ts = c["terrains"]  # those `across` let in
            vals = [per[t] for t in ts]
            pv = PT.TABLE2[pkey][g] if pkey else None
            # ours: the paired estimate over the seeds both variants have, the one the interval is
            # about (it equals the mean of `vals` when the seed sets are equal)
            ours = c["estimate"] if np.isfinite(c["estimate"]) else float(np.mean(vals)) if vals else math.nan
            u = compare(a, ("ecim", "ppo"), tuple(ts), key, stat_pct, unpaired=True)
            out.append(dict(metric=label, key=key, group=g, ours=ours,
                            ci_lo=c["lo"], ci_hi=c["hi"], bound=c["bound"], n_min=c["n_min"], df=c["df"],
                            se=c["se"], widen_lo=c["widen_lo"], widen_hi=c["widen_hi"],
                            ci_lo_unpaired=u["lo"], ci_hi_unpaired=u["hi"], df_unpaired=u["df"],
                            pair_correlation=pair_correlation(a, key, ts),
                            ours_min=min(vals, default=math.nan), ours_max=max(vals, default=math.nan),
                            terrains=" ".join(ts),
                            paper="..".join(pv) if isinstance(pv, tuple) else pv))
    return out


def pair_correlation(a: Analysis, key: str, terrains, variants=("ecim", "ppo")) -> float:
    """Correlation of the two variants' values over their seed pairs once each terrain's means are
    removed: how alike a pair's runs are beyond their terrain (NaN with fewer than 2 pairs on some)."""
    x, y = [], []
    for t in terrains:
        X, _, seeds = paired(a, variants, t, key)
        if len(seeds) > 1:
            x += list(X[0] - X[0].mean())
            y += list(X[1] - X[1].mean())
    x, y = np.array(x), np.array(y)
    den = math.sqrt(float(np.sum(x * x) * np.sum(y * y)))
    return float(np.sum(x * y)) / den if x.size > 2 and den > 0 else math.nan


def attribution(a: Analysis, module: str, key: str) -> dict:
    """AG (eq. (26)) of a module on one metric over the paper terrains with both, with its interval."""
    return compare(a, ("ecim", MODULES[module]), PAPER_TERRAINS, key, stat_diff)


def cross_std(a: Analysis, v: str, key: str, terrains=PAPER_TERRAINS) -> tuple[float, int]:
    """Std over the paper's terrains, or those of `terrains` (ddof 0, Table 9), of a variant's seed means,
    and their number (>= 2); the terrains with MIN_SEEDS_ACROSS seeds enter (`across`)."""
    n = {t: a.cells.get((v, t, key), {}).get("n", 0) for t in terrains if np.isfinite(a.mean(v, t, key))}
    vals = [a.mean(v, t, key) for t in across(n)]
    return (float(M.cross_terrain_std(vals)), len(vals)) if len(vals) >= 2 else (math.nan, len(vals))


def cross_std_censored(a: Analysis, v: str, key: str) -> bool:
    return any(a.cells.get((v, t, key), {}).get("n_censored", 0) for t in PAPER_TERRAINS)


# ---------------------------------------------------------------- text shared by report.py and report_claims.py
NA = "—"
BOUND_PREFIX = {"=": "", ">": "> ", "<": "< ", "?": ""}


def fmt(x, f: str = "{:.4f}") -> str:
    return NA if x is None or not np.isfinite(x) else f.format(x)


def signed(f: str) -> str:
    """'{:.3f}' -> '{:+.3f}'."""
    return f.replace("{:", "{:+", 1)


def interval_text(c: dict, f: str = "{:.4f}", unit: str = "") -> str:
    """'est [lo, hi] unit' of a `compare` result or a cell, with its bound
    ('> est') and '(1 seed: anecdote)' where there is no interval."""
    est = c.get("estimate", c.get("mean", math.nan))
    if not np.isfinite(est):
        return NA
    n = c.get("n_min", c.get("n", 0))
    s = BOUND_PREFIX[c.get("bound", "=")] + f.format(est)
    s += f"{unit} ({S.ANECDOTE})" if n < 2 else \
        f" [{fmt(c.get('lo', c.get('ci_lo')), f)}, {fmt(c.get('hi', c.get('ci_hi')), f)}]{unit}"
    if c.get("bound") == "?":
        s += " (censored on both sides: no bound)"
    return s


def one_seed(a: Analysis) -> bool:
    """True when no variant has 2 seeds on any terrain: every number is an anecdote."""
    return all(c["n_runs"] < 2 for c in a.cells.values())
