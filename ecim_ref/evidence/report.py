"""`python -m ecim_ref report RESULTS_DIR [RESULTS_DIR ...]`: the paper's Tables 2-9 and Figs. 5-9
from the run directories that `reproduce` writes (several results directories merged into one), beside the paper's numbers,
with 95 % bootstrap intervals over seeds, paired differences and verdicts.

Paper section
-------------
Sec. 4.2 (the metrics, eqs. (17)-(26)), Sec. 4.3 (Table 2, Figs. 5-9) and
Sec. 4.4 (Tables 3-9). The paper's own numbers come from `paper_tables`.
Input: RESULTS_DIR/runs/<variant>/<terrain>/seed<k>/{config.json, metrics.csv,
eval.csv}, read by `report_runs.py`; timing.csv and checkpoints are never
read, so the report is a pure function of those files (byte-identical for
identical runs).

What this module does, and where the choices are
------------------------------------------------
This module only renders: the numbers come from `analysis.py` (whose
docstring states every choice: the final return and R* from the fixed-row
evaluations of eval.csv, never the training episodes; Steps-to-R* censored
"> budget" for a seed that never reaches R*, a mean with censored members
printed as the lower bound "> X"; the 95 % bootstrap t interval over seeds,
paired by seed), the statistics from `stats.py`, the verdicts from
`report_claims.py`, the figures from `report_figures.py`.
* Cells: `mean [95 % interval] (paper)`; one seed: `mean (1 seed)`, an
  anecdote without interval; `k/N censored` where seeds never reached R*.
* Output: OUT/report.md, OUT/tables/*.csv (per_run, summary, differences,
  learning_curves, table2-9, r_star, claims) and OUT/figures/*.png; served
  by `reproduce.sh --quick` (serve.py), also the section "Served evidence"
  (the plan's status, the fresh evaluation of the final policies, the
  provenance check), OUT/fresh_evaluation.md and its CSV tables. Every
  number is computed before anything is written; each file is written
  atomically through `files.py`, report.md last. Bad input is a ValueError
  with a one-line message, raised before any file is written.

References
----------
Gong et al., ECIM paper, Sec. 4 (arXiv 2512.06486); Efron &
Tibshirani, "An Introduction to the Bootstrap", 1993 (bootstrap standard
error and the standard interval).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import analysis as A
from . import paper_tables as PT
from .analysis import METRICS, NA, Analysis, fmt, interval_text, signed
from ..files import atomic_write_bytes, atomic_write_text, write_csv
from ..run_folder import refuse_run_folder
from .report_claims import claims
from .report_figures import figures
from .report_rules import definitions, pairing_table
from .report_runs import load_runs
from .report_shares import shares_section


def _human(n: float) -> str:
    return f"{n / 1e6:.1f}M" if n >= 1e6 else f"{n / 1e3:.1f}k" if n >= 1e4 else f"{n:g}"


def budget_statement(a: Analysis) -> str:
    b, runs = a.budget, a.runs
    step, paper = b["num_envs"] * b["num_steps"], math.prod(A.PAPER_RUN)
    its = {t: a.iterations(t) for t in a.terrains}
    seeds = sorted({r.seed for r in runs})
    counts = sorted({sum((r.variant, r.terrain) == (v, t) for r in runs) for v in a.variants for t in a.terrains} - {0})

    def size(n: int) -> str:
        per = step * n
        return f"{n} iterations = {per:,} env steps{f' ({_human(per)})' if per >= 1e4 else ''}"
    if len(set(its.values())) == 1:
        runs_are = f"each run is {b['num_envs']} robots × {b['num_steps']} steps × {size(its[a.terrains[0]])}"
    else:
        runs_are = (f"each run is {b['num_envs']} robots × {b['num_steps']} steps × "
                    + ", ".join(f"{size(n)} on {A.TERRAIN_LABEL[t].lower()}" for t, n in its.items()))
    share = sorted({step * n / paper for n in its.values()})
    share_text = (f"{share[0]:.3g} of it ({100 * share[0]:.3g} %)" if len(share) == 1 else
                  f"{share[0]:.3g} to {share[-1]:.3g} of it ({100 * share[0]:.3g} to {100 * share[-1]:.3g} %)")
    text = (f"**Budget.** Budget `{b['name']}`: {runs_are}; "
            f"seeds {', '.join(map(str, seeds))} "
            f"({counts[0] if len(counts) == 1 else f'{counts[0]}..{counts[-1]}'} per variant and terrain); "
            f"{len(runs)} run{'s' if len(runs) != 1 else ''}. The paper (Sec. 4.1): 2048 × 24 × 2000 = {paper:,} env steps ({_human(paper)}) "
            "per run, "
            f"seeds not stated; ours is {share_text}.")
    if share[-1] < 1:
        text += (" **This is not a reproduction of the paper's numbers: the budget is below the paper's, so the "
                 "values below show what this code does at this budget, not what ECIM does at the paper's.**")
    return text


def _md_table(header: list, rows: list) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


def cell_text(a: Analysis, v: str, t: str, key: str, paper: bool = True) -> str:
    """`mean [lo, hi] (paper)` of one variant, terrain and metric."""
    c, f = a.cells.get((v, t, key)), METRICS[key].fmt
    if not c or c["n"] == 0:
        ours = NA
    else:
        ours = A.BOUND_PREFIX[c["bound"]] + fmt(c["mean"], f)
        ours += " (1 seed)" if c["n"] < 2 else f" [{fmt(c['ci_lo'], f)}, {fmt(c['ci_hi'], f)}]"
        if c["n_censored"]:
            ours += f" ({c['n_censored']}/{c['n']} censored)"
        if c["n"] < c["n_runs"]:
            ours += f" ({c['n']}/{c['n_runs']} seeds)"
    pv = A.paper_value(v, t, key)
    return f"{ours} ({pv if pv is not None else NA})" if paper else ours


def variant_table(a: Analysis, v: str) -> list[str]:
    """Tables 3-7: one variant's metrics per terrain, ours (paper), as Markdown lines."""
    rest = tuple(k for k in METRICS if k not in A.PAPER_ROWS)
    return _md_table(["Metric"] + [A.TERRAIN_LABEL[t] for t in a.terrains],
                     [[f"{METRICS[k].label} [{METRICS[k].unit}]"] + [cell_text(a, v, t, k, k in A.PAPER_ROWS)
                                                                  for t in a.terrains] for k in A.PAPER_ROWS + rest])


def difference_tables(a: Analysis, diffs: list[dict]) -> list[str]:
    """One Markdown table per terrain: metric x comparison, `diff [lo, hi]`, bold where the interval excludes zero."""
    L = []
    for t in a.terrains:
        rows = [d for d in diffs if d["terrain"] == t]
        comps = [f"{x} - {y}" for x, y in A.COMPARISONS if any(d["comparison"] == f"{x} - {y}" for d in rows)]
        if not comps:
            continue
        body = []
        for key, m in METRICS.items():
            cells = []
            for comp in comps:
                d = next((d for d in rows if (d["metric"], d["comparison"]) == (key, comp)), None)
                if d is None:
                    cells.append(NA)
                    continue
                txt = interval_text(dict(estimate=d["diff"], lo=d["ci_lo"], hi=d["ci_hi"], bound=d["bound"],
                                         n_min=d["n_pairs"]), signed(m.fmt))
                cells.append(f"**{txt}**" if d["sign"] != "open" else txt)
            if any(c != NA for c in cells):  # a metric this terrain has no value of (flat's terrain level)
                body.append([f"{m.label} [{m.unit}]"] + cells)
        L += [f"### {A.TERRAIN_LABEL[t]}", ""] + _md_table(["Metric"] + comps, body) + [""]
    return L or ["No terrain has two variants to compare.", ""]


def curriculum_section(a: Analysis, diffs: list[dict], figure: bool) -> list[str]:
    """The headline of the curriculum terrains: each variant's final terrain level and ECIM - PPO, per terrain."""
    ts = [t for g in ("complex", "medium") for t in A.TERRAIN_GROUPS[g] if t in a.terrains]
    if not ts:
        return []
    key = "terrain_level"
    comp = "ecim - ppo"
    body = []
    for t in ts:
        d = next((d for d in diffs if (d["terrain"], d["metric"], d["comparison"]) == (t, key, comp)), None)
        txt = NA if d is None else interval_text(dict(estimate=d["diff"], lo=d["ci_lo"], hi=d["ci_hi"],
                                                      bound=d["bound"], n_min=d["n_pairs"]), signed("{:.2f}"))
        if d is not None and d["sign"] != "open":
            txt = f"**{txt}**"
        group = next(g for g, tt in A.TERRAIN_GROUPS.items() if t in tt)
        body.append([A.TERRAIN_LABEL[t], group] + [cell_text(a, v, t, key, paper=False) for v in a.variants] + [txt])
    L = ["## The curriculum terrains: how far up each variant climbs", "",
         "On the complex and medium terrains the curriculum moves a robot up a row (harder stairs, stones, "
         "slope) when it walks far enough and down when it does not, so the training robots' mean row is the "
         f"figure of progress (the final value: its mean over the last {A.FINAL_FRACTION:.0%} of the training iterations; rows 0-9). The paper "
         "reports no terrain level.", ""]
    L += _md_table(["Terrain", "Group"] + [f"{A.PAPER_NAME[v]}" for v in a.variants] + [comp], body) + [""]
    if figure:
        L += ["![terrain_level.png](figures/terrain_level.png)", ""]
    return L


def _verdict_text(c: dict) -> str:
    """A claim's verdict, in bold, with its reason."""
    return f"**{c['verdict']}** ({c['why']})"


FRESH_COLUMNS = (("reward", "Reward", "{:.3f}"), ("distance", "Distance [m]", "{:.2f}"),
                 ("vel_error", "Vel. error [m/s]", "{:.3f}"), ("falls", "Falls", "{:g}"),
                 ("pitch_rms", "Pitch RMS [rad]", "{:.4f}"), ("acc_rms_si", "Acc RMS [m/s²]", "{:.3f}"),
                 ("torque_rms_si", "Torque RMS [N·m]", "{:.2f}"))
"""The fresh-evaluation table's eval.csv columns (serve.FRESH_KEYS), labels and formats."""


def provenance_line(c: dict) -> str:
    """One line of the provenance check: the run, its first K iterations re-run, identical or the largest difference."""
    head = f"{c['run']}, first {c['iterations']} iterations re-run: "
    new = c.get("new_columns") or ""
    tail = f" (columns logged since the run was made, not compared: {', '.join(new.split())})" if new else ""
    if c["identical"]:
        return head + "identical" + tail
    line = head + (f"largest relative difference {c['rel_diff']:.3g} in column {c['column']} at iteration "
                   f"{c['iteration']} (fresh {c['fresh'] or 'empty'}, committed {c['committed'] or 'empty'})")
    first = c.get("first_iteration")
    if first and first != c["iteration"]:
        line += (f"; the first row that differs, iteration {first}, differs by at most "
                 f"{c['first_rel_diff']:.3g} ({c['first_column']})")
    return line + tail


def served_sections(s: dict) -> tuple[list[str], dict, str]:
    """`reproduce.sh --quick`'s section of report.md (the plan's status, the fresh evaluation, the
    provenance check), its CSV tables and fresh_evaluation.md, from serve.serve's dict."""
    status, fresh, checks = s["status"], s["fresh"], s["provenance"]
    n = {k: [r for r in status if r["status"] == k] for k in ("finished", "partial", "not yet run")}
    L = ["## Served evidence (`reproduce.sh --quick`)", "",
         f"{len(status)} runs planned in `{s['evidence']}`: {len(n['finished'])} finished, {len(n['partial'])} "
         f"partial, {len(n['not yet run'])} not yet run."]
    if n["partial"]:
        L.append("Partial: " + ", ".join(f"{r['run']} ({r['iterations']}/{r['of']})" for r in n["partial"]) + ".")
    for opt, what in ((False, "Not yet run"), (True, "Not yet run, optional")):
        names = [r["run"] for r in n["not yet run"] if r["optional"] == opt]
        if names:
            L.append(f"{what}: {', '.join(names)}.")
    k = s.get("fresh_seeds")
    which = ("Each committed final policy (`policy.pt`)" if k is None else
             f"The committed final policies (`policy.pt`) of seeds 1..{k}, {len(fresh)} of {s.get('policies', '?')} "
             f"(a sample that keeps `--quick` short; `--fresh-seeds N` takes seeds 1..N),")
    text = (f"{which} evaluated anew with evaluation seed {s['eval_seed']} (the "
            f"periodic evaluations of `eval.csv` used {fresh[0]['committed_eval_seed'] if fresh else 'another'}), "
            "in the same clean conditions (deterministic mean action, the fixed commands, no curriculum, noise, "
            "pushes or randomisation) and with the run's own episodes and seconds; cells `fresh (committed final "
            "evaluation)`. The seed draws the random tiles; where they do not depend on it (flat ground) nothing "
            f"random is left, so the numbers repeat exactly. {sum(r['repeats_exactly'] for r in fresh)} of "
            f"{len(fresh)} runs repeat their committed final evaluation exactly.")
    table = _md_table(["Run", "Iteration", "Episodes"] + [label for _, label, _ in FRESH_COLUMNS],
                      [[r["run"], str(r["iteration"]), f"{r['episodes']} x {r['seconds']:g} s"]
                       + [f"{fmt(r[k], f)} ({fmt(r[k + '_committed'], f)})" for k, _, f in FRESH_COLUMNS]
                       for r in fresh]) if fresh else [
        "No final policy evaluated anew" + (" (--fresh-seeds 0)." if k == 0 else ": no committed policy.pt yet.")]
    L += ["", "### Fresh evaluation of the committed final policies", "", text, ""] + table + [
        "", "Also in [fresh_evaluation.md](fresh_evaluation.md) and `tables/fresh_evaluation.csv`.", ""]
    L += ["### Provenance check", "",
          f"The first iterations (at most {s['check_iterations']}) of one committed run per variant, and of one "
          "off flat ground where none of those is (each one made on "
          "this CPU and library builds where there is one, since only there can the bits repeat), re-run from its "
          "`config.json` (the same seed, thread counts and settings) in a temporary folder; its metrics.csv rows "
          "compared with the committed ones cell by cell as written: identical, or the largest relative "
          "difference |a - b| / max(|a|, |b|) with its column.", ""]
    L += [f"* {provenance_line(c)} (run made at commit {c['made_at']}, re-run at {c['checked_at']})"
          for c in checks] or ["No run to check" + (" (--check-iterations 0)." if not s["check_iterations"] else ".")]
    gaits = s.get("gait", [])
    if gaits:
        from ..media.gait import summary_table
        L += ["", "### Gait of the committed final policies", "",
              "The final policies of the fresh evaluation's seeds: each walks one robot at 1 m/s on its terrain's "
              "easiest row in clean conditions, 6 s after "
              "1 s of settling, recorded at every physics step (`ecim_ref.media.gait`; `python -m ecim_ref gait POLICY`); "
              "the largest figure of any joint or foot where a target bounds the worst one, medians of slip pooled "
              "over the four feet's stances.", ""]
        for t in dict.fromkeys(g["terrain"] for g in gaits):
            L += [f"**{t}**", ""] + summary_table(
                [(g["run"] + (f" ({g['note']})" if g["note"] else ""), g) for g in gaits if g["terrain"] == t]) + [""]
        L += ["Contacts over 2 s, each variant's first seed (black: the foot touches the ground):", ""]
        L += [f"![{name}](figures/{name})" for name in s.get("diagrams", {})] + [""]
    fresh_md = "\n".join(["# Fresh evaluation of the committed final policies", "", text, ""] + table) + "\n"
    csvs = {"evidence_status.csv": status, "fresh_evaluation.csv": fresh, "provenance.csv": checks, "gait.csv": gaits}
    return L + [""], {k: v or [{"note": "no data"}] for k, v in csvs.items()}, fresh_md


def run_progress(r) -> str:
    """'variant/terrain/seedK (done/planned)', as the report names an unfinished run."""
    return f"{r.variant}/{r.terrain}/seed{r.seed} ({len(r.rows['iteration'])}/{r.budget['iterations']})"


def render_markdown(a: Analysis, figure_names, claim_rows: list[dict], diffs: list[dict],
                    served_lines=(), left_out=()) -> str:
    L = ["# ECIM results report", "", budget_statement(a), ""]
    if A.one_seed(a):
        L += ["**1 seed per variant and terrain: every number below is an anecdote; no interval can be given and "
              "no claim is resolved.**", ""]
    unfinished = [run_progress(r) for r in a.runs if not r.finished]
    no_eval = [f"{r.variant}/{r.terrain}/seed{r.seed}" for r in a.runs if not r.evals]
    L += ["## Runs and definitions", "",
          f"* Variants: {', '.join(a.variants)}. Terrains: {', '.join(a.terrains)}. "
          + (f"Unfinished runs (their logged rows are used; paired only with a run of the same length): "
             f"{', '.join(unfinished)}." if unfinished
             else f"Left out as unfinished (only finished runs are analysed): {', '.join(left_out)}." if left_out
             else "All runs are finished.")
          + (f" Runs without evaluations (metrics missing, Steps-to-R* censored at 0): {', '.join(no_eval)}."
             if no_eval else ""),
          "* Ground (each run's config.json; one grid per terrain): " + "; ".join(
              f"{t}: {next(r.grid for r in a.runs if r.terrain == t)}" for t in a.terrains) + ".",
          "* Every reward number comes from the periodic fixed-row evaluations (`eval.csv`: deterministic policy, "
          "the same rows, commands and seeds each time; reward = eq. (17) over the evaluation episode, mean over the "
          "evaluation robots), never from the training episodes, whose rows the curriculum changes.",
          f"* Final value of a run (Reward = the final return, and every RMS metric): the mean of its last "
          f"{a.final_evals} evaluations, on every terrain. R* = {100 * a.r_star_fraction:g} % of the best "
          "seed-averaged final return among the variants on that terrain: "
          + ", ".join(f"{t} {fmt(a.r_star[t], '{:.3f}')}" for t in a.terrains) + ".",
          f"* Steps-to-R* (eq. 22): the first evaluation whose window of the last K = {a.K} evaluation rewards "
          "averages >= R*, in iterations (the paper's tables) and env steps. A seed that never reaches R* is "
          "censored at its last evaluation (\"> budget\") and stays in the mean, which is then a lower bound, "
          "printed `> X` with `k/N censored`.",
          "* Beside the paper: Pitch in rad, Acc in g, Torque as a fraction of 80 N·m; SI values in their own rows. "
          "Terrain level: the curriculum's mean row of the training robots over the final iterations "
          "(medium and complex terrains; flat ground's rows are one plane).",
          "* Tables 2, 8 and 9 use the paper's six terrains only; "
          f"a figure over several terrains (Tables 2, 8 and 9, Sec. 4.4.1's averages, the claims built on them) "
          f"takes a terrain only with at least {A.MIN_SEEDS_ACROSS} seed pairs (seeds, for one variant's Std) "
          f"when some terrain has that many; with fewer, its own tables show it as an anecdote."]
    L += definitions(a) + [""]
    L += list(served_lines)
    for v in a.variants:
        L += [f"## Table {A.TABLE_NO[v]}: {A.PAPER_NAME[v]} (ours (paper))", ""] + variant_table(a, v) + [""]
    L += ["## Paired differences over seeds", "",
          "ECIM - PPO and each ablation - ECIM, paired by seed (the seeds both have), mean difference [95 % "
          "bootstrap interval]; **bold**: the interval excludes zero. For an ablation - ECIM column, a positive "
          "difference on a lower-is-better metric means the removed module helps.", ""]
    L += difference_tables(a, diffs)
    L += ["## Table 2: ECIM vs PPO, % change by terrain group (ours [95 % interval] (paper))", "",
          "Simple: Flat; Medium: Slope, Rough; Complex: Stairs Up/Down, Stepping Stones (with the min..max over its "
          "terrains). % change = 100 (ECIM - PPO) / |PPO| on the means over the seeds both have (the one %-change estimator; each terrain of the range too); negative is better except for reward. "
          "Joint Acceleration RMS is eq. (20)'s (`joint_acc_rms_si`), as the paper's row names it; the last row is "
          "the base Acc RMS of eq. (24), which Table 2 does not have.", ""]
    t2, body = A.table2(a), []
    for _, label, _ in A.TABLE2_ROWS:
        cells = []
        for g in ("simple", "medium", "complex", "overall"):
            r = next(r for r in t2 if (r["metric"], r["group"]) == (label, g))
            ours = interval_text(dict(estimate=r["ours"], lo=r["ci_lo"], hi=r["ci_hi"], bound=r["bound"],
                                      n_min=r["n_min"]), "{:+.1f}")
            if g == "complex" and len(r["terrains"].split()) > 1:
                ours += f", range {r['ours_min']:+.1f}..{r['ours_max']:+.1f}"
            cells.append(f"{ours} ({r['paper'] if r['paper'] is not None else NA})")
        body.append([label] + cells)
    L += _md_table(["Metric", "Simple", "Medium", "Complex", "Overall"], body) + [""]
    L += pairing_table(t2)
    L += ["Sign test over every seed pair on every terrain (a count that needs no interval): in how many pairs "
          "ECIM's value is below PPO's (ties, pairs with a censored value and pairs of runs of unequal length left "
          "out), and the exact two-sided p.",
          ""]
    L += _md_table(["Metric", "ECIM below PPO", "Terrains", "p"],
                   [[r["metric"].removesuffix(" (%)"), f"{r['below']} of {r['pairs']}", r["terrains"] or NA, A.fmt(r["p"], "{:.3f}")]
                    for r in A.sign_tests(a)]) + [""]
    L += ["## Table 8: Attribution Gain, eq. (26) = mean over terrains of full - ablation (ours [95 % interval] "
          "(paper))", "",
          "For the lower-is-better metrics a helpful module has a negative AG: more negative = stronger.", ""]
    mods = [m for m in A.MODULES if "ecim" in a.variants and A.MODULES[m] in a.variants]
    L += _md_table(["Module"] + [METRICS[k].label for k in A.T8_COLS],
                   [[m] + [f"{interval_text(A.attribution(a, m, k), signed(METRICS[k].fmt))} "
                           f"({PT.TABLE8[m][METRICS[k].paper]})" for k in A.T8_COLS] for m in mods]) if mods else [
        "Not measurable: needs `ecim` and at least one `ecim_minus_*` variant."]
    L.append("")
    L += ["## Table 9: Std over terrains (ddof 0; lower is better) (ours (paper))", "",
          "Population std of the seed means over the paper's terrains that have a value (at least two), each "
          "row over its own (table9.csv's n_terrains; the claims compare two variants over the terrains both "
          "have); \"(censored)\": some Steps-to-R* means are lower bounds.", ""]
    cols = A.T8_COLS[1:] + A.T8_COLS[:1]
    L += _md_table(["Model"] + [METRICS[k].label for k in cols],
                   [[A.PAPER_NAME[v]] + [f"{fmt(A.cross_std(a, v, k)[0], METRICS[k].fmt)}"
                                         f"{' (censored)' if A.cross_std_censored(a, v, k) and np.isfinite(A.cross_std(a, v, k)[0]) else ''} "
                                         f"({PT.TABLE9[A.PAPER_NAME[v]][METRICS[k].paper]})"
                                         for k in cols] for v in a.variants]) + [""]
    L += curriculum_section(a, diffs, "terrain_level.png" in figure_names)
    L += shares_section(a.runs)
    L += ["## Figures", "",
          "Fig. 5 is the learning curve: evaluation reward against env steps, mean over seeds with the min..max band "
          "of the seeds, R* dashed.", ""] + [f"![{n}](figures/{n})" for n in figure_names] + [""]
    L += ["## Paper claim vs measured", "",
          "Each claim is tested at our budget with the paired-by-seed 95 % interval of the quantity it states, "
          "on one scale with the paper's (a % of the reference variant) where it states a size; the verdicts "
          "(supported, direction only, size excluded, contradicted, open, not testable), df, p and Holm's "
          "adjustment are those of the definitions above. \"Paper in interval\": whether the paper's size lies "
          "in our interval. **These verdicts hold at this budget only; below the paper's budget they are not "
          "evidence for or against the paper.**", ""]
    L += _md_table(["#", "Claim", "Where", "Paper", "Ours [95 % interval]", "Terrains", "Seeds", "df",
                    "Paper in interval", "Verdict", "p", "Holm", "After Holm"],
                   [[str(i + 1), c["claim"], c["where"], c["paper"], c["ours"], c["terrains"], c["seeds"],
                     A.fmt(c["df"], "{:.1f}"), c["paper_in_interval"], _verdict_text(c), A.fmt(c["p"], "{:.3f}"),
                     A.fmt(c["holm_p"], "{:.3f}"), c["holm_verdict"]] for i, c in enumerate(claim_rows)]) + [""]
    n = {v: sum(c["verdict"] == v for c in claim_rows) for v in A.S.VERDICTS}
    h = {v: sum(c["holm_verdict"] == v for c in claim_rows) for v in A.S.VERDICTS}
    L += [f"{len(claim_rows)} claims: " + ", ".join(f"{n[v]} {v}" for v in A.S.VERDICTS)
          + "; after Holm's adjustment " + ", ".join(f"{h[v]} {v}" for v in A.S.VERDICTS[:4]) + ".", ""]
    return "\n".join(L)


# ---------------------------------------------------------------- CSV tables and the entry point
def learning_curves(a: Analysis) -> list[dict]:
    """Evaluation reward per variant, terrain and evaluation iteration: mean, min and max over seeds."""
    out = []
    for v in a.variants:
        for t in a.terrains:
            runs = [r for r in a.runs if (r.variant, r.terrain) == (v, t) and r.evals]
            its = sorted({float(i) for r in runs for i in r.ev("iteration")})
            for it in its:
                ys = [(float(r.ev("env_steps")[k]), float(r.ev("reward")[k])) for r in runs
                      for k in np.flatnonzero(r.ev("iteration") == it)]
                y = np.array([y for _, y in ys if np.isfinite(y)])
                out.append(dict(variant=v, terrain=t, iteration=int(it), env_steps=ys[0][0], n_seeds=int(y.size),
                                mean=float(y.mean()) if y.size else math.nan,
                                min=float(y.min()) if y.size else math.nan, max=float(y.max()) if y.size else math.nan))
    return out


def tables(a: Analysis, claim_rows: list[dict], diffs: list[dict]) -> dict:
    """name -> rows (list of dicts) of every CSV table."""
    out = {"per_run.csv": a.per_run}
    out["summary.csv"] = [dict(variant=v, terrain=t, metric=k, unit=METRICS[k].unit, **a.cells[v, t, k],
                               paper=A.paper_value(v, t, k) or "")
                          for v in a.variants for t in a.terrains for k in METRICS if (v, t, k) in a.cells]
    out["differences.csv"] = diffs
    out["learning_curves.csv"] = learning_curves(a)
    for v in a.variants:
        out[f"table{A.TABLE_NO[v]}_{v}.csv"] = [dict(metric=METRICS[k].label, unit=METRICS[k].unit, **{
            f"{t}{s}": (a.mean(v, t, k) if s == "" else A.paper_value(v, t, k) or "")
            for t in a.terrains for s in ("", "_paper")}) for k in METRICS]
    out["table2.csv"] = A.table2(a)
    out["sign_tests.csv"] = A.sign_tests(a)
    out["table8.csv"] = [dict(module=m, metric=k, ag=c["estimate"], ci_lo=c["lo"], ci_hi=c["hi"], bound=c["bound"],
                              n_terrains=len(c["terrains"]), paper=PT.TABLE8[m][METRICS[k].paper])
                         for m in A.MODULES for k in A.T8_COLS for c in [A.attribution(a, m, k)]]
    out["table9.csv"] = [dict(variant=v, metric=k, std=A.cross_std(a, v, k)[0], n_terrains=A.cross_std(a, v, k)[1],
                              censored=A.cross_std_censored(a, v, k), paper=PT.TABLE9[A.PAPER_NAME[v]][METRICS[k].paper])
                         for v in a.variants for k in A.T8_COLS]
    out["r_star.csv"] = [dict(terrain=t, r_star=a.r_star[t], K=a.K, r_star_fraction=a.r_star_fraction,
                              final_evals=a.final_evals) for t in a.terrains]
    out["claims.csv"] = claim_rows
    return {k: v or [{"note": "no data"}] for k, v in out.items()}


SENSITIVITY_WINDOWS = (1, 2, 3)
"""The final windows (last k evaluations) every resolved claim is shown under."""


def window_sensitivity(runs, claim_rows: list[dict], r_star_fraction: float, k_window, n_boot: int) -> list[dict]:
    """Each claim resolved (after Holm or not) in `claim_rows`, under every final window of
    SENSITIVITY_WINDOWS: its figure, verdict and Holm-adjusted verdict."""
    resolved = [i for i, c in enumerate(claim_rows) if c["verdict"] not in (A.S.OPEN, A.S.NOT_TESTABLE)]
    if not resolved:
        return []
    under = {k: claims(A.analyse(runs, r_star_fraction, k, k_window, n_boot)) for k in SENSITIVITY_WINDOWS}
    rows = []
    for i in resolved:
        row = dict(claim=claim_rows[i]["claim"])
        for k, cs in under.items():
            row.update({f"ours_last{k}": cs[i]["ours"], f"verdict_last{k}": cs[i]["verdict"],
                        f"holm_last{k}": cs[i]["holm_verdict"]})
        rows.append(row)
    return rows


def sensitivity_section(rows: list[dict]) -> str:
    """Markdown: the resolved claims under each final window (empty when none is resolved)."""
    if not rows:
        return ""
    L = ["", "## Sensitivity to the final window", "",
         "Every resolved claim, with a run's final value taken as the mean of its last 1, 2 or 3 evaluations "
         "(verdict; after Holm's adjustment in brackets). A verdict that changes with the window is not a "
         "finding of the method.", ""]
    head = ["Claim"] + [f"last {k}" for k in SENSITIVITY_WINDOWS]
    L += _md_table(head, [[r["claim"]] + [f"{r[f'ours_last{k}']}: {r[f'verdict_last{k}']} ({r[f'holm_last{k}']})"
                                          for k in SENSITIVITY_WINDOWS] for r in rows]) + [""]
    return "\n".join(L)


def build_report(results_dir, out_dir=None, r_star_fraction: float = A.R_STAR_FRACTION,
                 final_evals: int = A.FINAL_EVALS, k_window: int | None = None, n_boot: int = A.S.N_BOOT,
                 served: dict | None = None, finished_only: bool = False) -> Path:
    """Write OUT/report.md, OUT/tables/*.csv and OUT/figures/*.png (default OUT =
    RESULTS_DIR/report; `results_dir` may be a list of directories, merged by
    report_runs.load_runs, which then needs `out_dir`); everything is computed before anything is written, each
    file is written atomically and report.md last. A report already in OUT is replaced (regenerated); an
    OUT that holds a run or a runs/ folder is refused (run_folder.refuse_run_folder). `served`: serve.serve's fresh
    evaluations and provenance checks, rendered by `served_sections`. `finished_only`: analyse the
    finished runs alone and name the others as left out (the served evidence: a partial run's last
    evaluation is not its final value). Returns report.md's path."""
    dirs = list(results_dir) if isinstance(results_dir, (list, tuple)) else [results_dir]
    if out_dir is None and len(dirs) > 1:
        raise ValueError("a report of several results directories needs --out")
    out = Path(out_dir) if out_dir is not None else Path(dirs[0]) / "report"
    refuse_run_folder(out)  # a report is regenerated, never written among a run's files
    runs, left_out = load_runs(dirs), []
    if finished_only:
        left_out = [run_progress(r) for r in runs if not r.finished]
        runs = [r for r in runs if r.finished]
        if not runs:
            raise ValueError(f"no finished run in {', '.join(map(str, dirs))}")
    a = A.analyse(runs, r_star_fraction, final_evals, k_window, n_boot)
    claim_rows, diffs = claims(a), A.differences(a)
    sensitivity = window_sensitivity(runs, claim_rows, r_star_fraction, k_window, n_boot)
    figs = figures(a)
    names = list(figs)  # the report's own figures; the served contact diagrams are listed by their section
    csvs = tables(a, claim_rows, diffs)
    csvs["window_sensitivity.csv"] = sensitivity or [{"note": "no resolved claim"}]
    served_lines, texts = (), {}
    if served is not None:
        served_lines, served_csvs, texts["fresh_evaluation.md"] = served_sections(served)
        csvs.update(served_csvs)
        figs.update(served.get("diagrams", {}))
    md = render_markdown(a, names, claim_rows, diffs, served_lines, left_out) + sensitivity_section(sensitivity)
    try:
        for sub in ("tables", "figures"):
            (out / sub).mkdir(parents=True, exist_ok=True)
        for name, rows in csvs.items():
            write_csv(out / "tables" / name, rows)
        for name, png in figs.items():
            atomic_write_bytes(out / "figures" / name, png)
        for name, text in texts.items():
            atomic_write_text(out / name, text)
        atomic_write_text(out / "report.md", md)
    except OSError as e:
        raise ValueError(f"cannot write the report to {out}: {e.strerror or e}") from None
    return out / "report.md"
