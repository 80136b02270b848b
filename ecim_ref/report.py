"""`python -m ecim_ref report RESULTS_DIR`: the paper's Tables 2-9 and Figs. 5-9
from the run directories that `reproduce` writes, beside the paper's numbers.

Paper section
-------------
Sec. 4.2 (the metrics, eqs. (17)-(26)), Sec. 4.3 (Table 2, Figs. 5-9) and
Sec. 4.4 (Tables 3-9). The paper's own numbers come from `paper_audit`.
Input: RESULTS_DIR/runs/<variant>/<terrain>/seed<k>/{config.json, metrics.csv,
eval.csv}, read by `report_runs.py`; timing.csv and checkpoints are never
read, so the report is a pure function of those files (byte-identical for
identical runs).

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
* Figures: `report_figures.py`; the claims and their verdicts:
  `report_claims.py` (a direction claim holds when the means are in the
  paper's order, a size claim when ours has its sign and half its size).

References
----------
Gong et al., ECIM paper, Sec. 4 (/work/shared/paper/ecim_paper.tex); Efron &
Tibshirani, "An Introduction to the Bootstrap", 1993 (percentile interval).
"""
from __future__ import annotations

import csv
import io
import math
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import metrics as M
from . import paper_audit as P
from .config import VARIANTS
from .report_runs import ORDER, PAPER_TERRAINS, Run, _read_csv, load_runs  # noqa: F401 (re-exported)
from .train import atomic_write_bytes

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
    "torque_rms_norm": ("Torque RMS", "fraction of 80 N·m", "torque", "{:.4f}"),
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


def final_return(run: Run, fraction: float = 0.1) -> float:
    """Mean of mean_return over the last `fraction` of the run's iterations."""
    ret = run.col("mean_return")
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
        it, steps, ret = r.col("iteration"), r.col("env_steps"), r.col("mean_return")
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


def _human(n: float) -> str:
    return f"{n / 1e6:.1f}M" if n >= 1e6 else f"{n / 1e3:.1f}k" if n >= 1e4 else f"{n:g}"


def budget_statement(a: Analysis) -> str:
    b, runs = a.budget, a.runs
    per, paper = b["num_envs"] * b["num_steps"] * b["iterations"], math.prod(PAPER_RUN)
    seeds = sorted({r.seed for r in runs})
    counts = sorted({sum((r.variant, r.terrain) == (v, t) for r in runs) for v in a.variants for t in a.terrains} - {0})
    text = (f"**Budget.** Budget `{b['name']}`: each run is {b['num_envs']} robots × {b['num_steps']} steps × "
            f"{b['iterations']} iterations = {per:,} env steps{f' ({_human(per)})' if per >= 1e4 else ''}; "
            f"seeds {', '.join(map(str, seeds))} "
            f"({counts[0] if len(counts) == 1 else f'{counts[0]}..{counts[-1]}'} per variant and terrain); "
            f"{len(runs)} runs. The paper (Sec. 4.1): 2048 × 24 × 2000 = {paper:,} env steps ({_human(paper)}) "
            "per run, "
            f"seeds not stated; ours is {per / paper:.3g} of it ({100 * per / paper:.3g} %).")
    if per < paper:
        text += (" **This is not a reproduction of the paper's numbers: the budget is below the paper's, so the "
                 "values below show what this code does at this budget, not what ECIM does at the paper's.**")
    return text


def _md_table(header: list, rows: list) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


def variant_table(a: Analysis, v: str) -> list[str]:
    """Tables 3-7: one variant's metrics per terrain, ours (paper), as Markdown lines."""
    rows_si = ("steps_to_r_star_env", "reward", "acc_rms_si", "torque_rms_si", "joint_acc_rms_si")
    return _md_table(["Metric"] + [TERRAIN_LABEL[t] for t in a.terrains],
                     [[f"{METRICS[k][0]} [{METRICS[k][1]}]"] + [cell_text(a, v, t, k, k in PAPER_ROWS)
                                                                for t in a.terrains] for k in PAPER_ROWS + rows_si])


def render_markdown(a: Analysis, figure_names) -> str:
    from .report_claims import claims
    L = ["# ECIM results report", "", budget_statement(a), ""]
    unfinished = [f"{r.variant}/{r.terrain}/seed{r.seed} ({len(r.rows['iteration'])}/{r.budget['iterations']})"
                  for r in a.runs if not r.finished]
    L += ["## Runs and definitions", "",
          f"* Variants: {', '.join(a.variants)}. Terrains: {', '.join(a.terrains)}. "
          + (f"Unfinished runs (their logged rows are used): {', '.join(unfinished)}." if unfinished
             else "All runs are finished."),
          f"* Final return of a run: mean `mean_return` of the training episodes over its last "
          f"{100 * a.final_fraction:g} % of iterations. R* = {100 * a.r_star_fraction:g} % of the best final return "
          "(mean over seeds) among the variants on that terrain: "
          + ", ".join(f"{t} {fmt(a.r_star[t], '{:.3f}')}" for t in a.terrains) + ".",
          f"* Steps-to-R* (eq. 22): first iteration whose window of the last K = {a.K} logged `mean_return` values "
          "averages >= R*, in iterations (the paper's tables) and env steps; seeds that never reach R* are left out "
          "of the mean and counted (\"n/N reached\").",
          "* Pitch, Acc, Torque RMS and Reward: the last evaluation of each run (deterministic policy). Beside the "
          "paper: Pitch in rad, Acc in g, Torque as a fraction of 80 N·m; SI values in their own rows.",
          "* Cells: `mean ±std [95 % bootstrap CI] (paper)` over seeds (std and CI from 2 seeds on); "
          f"`{NA}` = no data. Tables 2, 8 and 9 use the paper's six terrains only.", ""]
    for v in a.variants:
        L += [f"## Table {TABLE_NO[v]}: {PAPER_NAME[v]} (ours (paper))", ""] + variant_table(a, v) + [""]
    L += ["## Table 2: ECIM vs PPO, % change by terrain group (ours (paper))", "",
          "Simple: Flat; Medium: Slope, Rough; Complex: Stairs Up/Down, Stepping Stones (min..max over its terrains). "
          "% change = 100 (ECIM - PPO) / |PPO| on seed means; negative is better except for reward. Joint "
          "Acceleration RMS is eq. (20)'s (`joint_acc_rms_si`), as the paper's row names it; the last row is the "
          "base Acc RMS of eq. (24), which Table 2 does not have.", ""]
    t2, body = table2(a), []
    for _, label, _ in TABLE2_ROWS:
        cells = []
        for g in ("simple", "medium", "complex", "overall"):
            r = next(r for r in t2 if (r["metric"], r["group"]) == (label, g))
            ours = fmt(r["ours"], "{:+.1f}")
            if g == "complex" and len(r["terrains"].split()) > 1:
                ours = f"{r['ours_min']:+.1f}..{r['ours_max']:+.1f}"
            cells.append(f"{ours} ({r['paper']})")
        body.append([label] + cells)
    L += _md_table(["Metric", "Simple", "Medium", "Complex", "Overall"], body) + [""]
    L += ["## Table 8: Attribution Gain, eq. (26) = mean over terrains of full - ablation (ours (paper))", "",
          "For the lower-is-better metrics a helpful module has a negative AG: more negative = stronger.", ""]
    mods = [m for m in MODULES if "ecim" in a.variants and MODULES[m] in a.variants]
    L += _md_table(["Module"] + [METRICS[k][0] for k in T8_COLS],
                   [[m] + [f"{fmt(attribution(a, m, k)[0], METRICS[k][3].replace('{:', '{:+'))} "
                           f"({P.TABLE8[m][METRICS[k][2]]})" for k in T8_COLS] for m in mods]) if mods else [
        "Not measurable: needs `ecim` and at least one `ecim_minus_*` variant."]
    L.append("")
    L += ["## Table 9: Std over terrains (ddof 0; lower is better) (ours (paper))", "",
          "Population std over the paper's terrains that have a value (at least two).", ""]
    L += _md_table(["Model"] + [METRICS[k][0] for k in T8_COLS[1:] + T8_COLS[:1]],
                   [[PAPER_NAME[v]] + [f"{fmt(cross_std(a, v, k)[0], METRICS[k][3])} "
                                       f"({P.TABLE9[PAPER_NAME[v]][METRICS[k][2]]})"
                                       for k in T8_COLS[1:] + T8_COLS[:1]] for v in a.variants]) + [""]
    L += ["## Figures", ""] + [f"![{n}](figures/{n})" for n in figure_names] + [""]
    L += ["## Paper claim vs measured", "",
          "A direction claim holds when our means are in the paper's order; a size claim holds when our change has "
          "the paper's sign and at least half its size. **At small budgets and with few seeds these verdicts are not "
          "evidence for or against the paper**: they show what this code measures at this budget.", ""]
    L += _md_table(["#", "Claim", "Where", "Paper", "Ours", "Verdict"],
                   [[str(i + 1), c["claim"], c["where"], c["paper"], c["ours"], c["verdict"]]
                    for i, c in enumerate(claims(a))]) + [""]
    return "\n".join(L)


# ---------------------------------------------------------------- CSV tables and the entry point
def csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]) if rows else ["empty"], lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def tables(a: Analysis) -> dict:
    """name -> CSV text of every table."""
    from .report_claims import claims
    out = {"per_run.csv": csv_text(a.per_run)}
    out["summary.csv"] = csv_text([dict(variant=v, terrain=t, metric=k, unit=METRICS[k][1], **a.cells[v, t, k],
                                        paper=paper_value(v, t, k))
                                   for v in a.variants for t in a.terrains for k in METRICS if (v, t, k) in a.cells])
    for v in a.variants:
        out[f"table{TABLE_NO[v]}_{v}.csv"] = csv_text([dict(metric=METRICS[k][0], unit=METRICS[k][1], **{
            f"{t}{s}": (a.mean(v, t, k) if s == "" else paper_value(v, t, k))
            for t in a.terrains for s in ("", "_paper")}) for k in METRICS])
    out["table2.csv"] = csv_text(table2(a))
    out["table8.csv"] = csv_text([dict(module=m, metric=k, ag=attribution(a, m, k)[0],
                                       n_terrains=attribution(a, m, k)[1], paper=P.TABLE8[m][METRICS[k][2]])
                                  for m in MODULES for k in T8_COLS])
    out["table9.csv"] = csv_text([dict(variant=v, metric=k, std=cross_std(a, v, k)[0], n_terrains=cross_std(a, v, k)[1],
                                       paper=P.TABLE9[PAPER_NAME[v]][METRICS[k][2]])
                                  for v in a.variants for k in T8_COLS])
    out["r_star.csv"] = csv_text([dict(terrain=t, r_star=a.r_star[t], K=a.K, r_star_fraction=a.r_star_fraction,
                                       final_fraction=a.final_fraction) for t in a.terrains])
    out["claims.csv"] = csv_text(claims(a))
    return out


def build_report(results_dir, out_dir=None, r_star_fraction: float = 0.9, final_fraction: float = 0.1,
                 k_window: int | None = None, n_boot: int = 2000) -> Path:
    """Write OUT/report.md, OUT/tables/*.csv and OUT/figures/*.png (default OUT =
    RESULTS_DIR/report); everything is computed before anything is written, each
    file is written atomically and report.md last. Returns report.md's path."""
    from .report_figures import figures
    a = analyse(load_runs(results_dir), r_star_fraction, final_fraction, k_window, n_boot)
    out = Path(out_dir) if out_dir is not None else Path(results_dir) / "report"
    figs = figures(a)
    files = {f"tables/{k}": v.encode() for k, v in tables(a).items()}
    files.update({f"figures/{k}": v for k, v in figs.items()})
    files["report.md"] = render_markdown(a, list(figs)).encode()
    for rel, data in files.items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out / rel, data)
    return out / "report.md"


_MOVED = {**dict.fromkeys(("COLORS", "CURVES", "_grid", "_png", "_over_seeds", "_curves", "_heatmaps", "figures"),
                          "report_figures"),
          **dict.fromkeys(("HOLDS", "FAILS", "NM", "_size_verdict", "_ties", "claims"), "report_claims")}


def __getattr__(name):
    """`report.figures`, `report.claims` etc. still resolve after the move (loaded on first use)."""
    if name in _MOVED:
        import importlib
        return getattr(importlib.import_module(f".{_MOVED[name]}", __package__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
