"""The report's "Paper claim vs measured" rows: each claim of the paper, where
it is made, the paper's figure, ours with its 95 % interval and a verdict.

Paper section
-------------
Sec. 4.3.1 and Table 2 (ECIM against PPO, reward and the RMS metrics; the
abstract's overall numbers), Sec. 4.4.1 (average Steps-to-R*, Pitch and
Torque RMS), Secs. 4.4.2-4.4.4 (what removing each module does), Table 8 /
Sec. 4.4.5 (strongest module by the Attribution Gain, eq. (26)) and Table 9 /
Sec. 4.4.5 (lowest cross-terrain Std).

What the paper leaves open and what we chose
--------------------------------------------
* The paper gives no uncertainty, so a claim is tested at our budget with
  the paired-by-seed 95 % interval (`analysis.compare`) of the quantity it
  states: a % change where it states a size, the difference (AG_m - AG_o,
  Std_ECIM - Std_other) where it states an order.
* One scale per size (rule): a size is compared with the paper's only on a
  common scale, the % of the reference variant (PPO; ECIM for an ablation:
  Secs. 4.4.2-4.4.4's averages, e.g. 1068.5 vs 853.5 = +25.2 %), never as an
  absolute difference (our pitch, acceleration and torque levels are 2-5 x
  the paper's, and our iteration is 1024 robots against its 2048);
  Steps-to-R* is also shown in samples. A per-terrain reward claim takes its
  group's Table 2 figure (Complex: the range). `stats.NO_SCALE` marks a size
  without a common scale.
* Verdict (`stats.verdict`, rule: verdicts on size): supported, direction
  only, size excluded, contradicted, open, not testable; "Paper in interval"
  says whether the paper's size lies in our interval.
* "Strongest AG" / "lowest Std" (`stats.combine`, the combined-claim p
  rule): supported only if every pairwise comparison is (p: the largest),
  contradicted if any one is (p: the smallest contradicting one times the
  number of comparisons). Strongest is the highest AG for reward and the
  most negative for the lower-is-better metrics (the sign of eq. (26),
  PAPER_NOTES.md). "Lowest Std" names every variant of the paper
  (`std_parts`): not testable while one has no Std over two terrains,
  never silently ECIM against PPO alone.
* p: that of the hypothesis the verdict rejects; Holm's step-down adjusts
  them over all the claims, and a verdict that does not survive it is open
  after it.
* Averages over terrains (Secs. 4.4.1-4.4.4) and Table 8 use the paper's
  terrains where both variants have paired seeds.

References
----------
Gong et al., ECIM paper, Secs. 4.3-4.4 and Tables 2, 8, 9
(arXiv 2512.06486).
"""
from __future__ import annotations

import math

import numpy as np

from . import analysis as A
from . import paper_tables as PT
from . import stats as S
from ..config import PAPER_TERRAINS, TERRAIN_GROUPS, VARIANTS

# The ablation paragraphs of Sec. 4.4.2-4.4.4: (ablation, metric, paper's figure, its averages ablation vs
# ECIM, where)
ABLATION_TEXT = (("ecim_minus_aecpom", "steps_to_r_star", "+215.0 iterations", (1068.5, 853.5), "Sec. 4.4.2"),
                 ("ecim_minus_mcrf", "pitch_rms", "+0.0072", (0.0620, 0.0548), "Sec. 4.4.3"),
                 ("ecim_minus_mcrf", "acc_rms_norm", "+0.0041", (0.0608, 0.0567), "Sec. 4.4.3"),
                 ("ecim_minus_imdeem", "torque_rms_norm", "+0.0170, +25.0 %", (0.0849, 0.0679), "Sec. 4.4.4"))
SEC441 = (("steps_to_r_star", "-35.2", "Sec. 4.4.1 (Steps-to-R*, 35.2 % fewer)"),
          ("pitch_rms", "-37.9", "Sec. 4.4.1 (Pitch RMS)"),
          ("torque_rms_norm", "-32.8", "Sec. 4.4.1 (Torque RMS)"))
STRONGEST = (("AECPOM", "reward", max), ("AECPOM", "steps_to_r_star", min), ("MCRF", "pitch_rms", min),
             ("MCRF", "acc_rms_norm", min), ("IMDEEM", "torque_rms_norm", min))
PAPER_SAMPLES_PER_ITERATION = A.PAPER_RUN[0] * A.PAPER_RUN[1]
"""Samples of one of the paper's iterations (2048 robots x 24 steps): its Steps-to-R* in samples."""


def paper_range(pv) -> tuple[float, float]:
    """The paper's printed % figure, or (lo, hi) range, as the range (lo, hi) a `stats.verdict` compares."""
    x = [float(v) for v in (pv if isinstance(pv, tuple) else (pv,))]
    return min(x), max(x)


def size_text(c: dict, paper) -> str:
    """The "paper in interval" column: 'yes' or 'no' for a paper range on our scale (a range: whether any
    of it is inside), `stats.NO_SCALE`, or '—' for a claim of an order or without an interval."""
    if paper is None or not (np.isfinite(c.get("lo", math.nan)) and np.isfinite(c.get("hi", math.nan))):
        return A.NA
    if not isinstance(paper, tuple):
        return str(paper)
    return "no" if paper[1] < c["lo"] or paper[0] > c["hi"] else "yes"


def _terrains(c: dict) -> str:
    return ", ".join(c["terrains"]) if c["terrains"] else A.NA


def _group_of(t: str) -> str:
    return next(g for g, ts in TERRAIN_GROUPS.items() if t in ts)


def std_parts(a: A.Analysis, key: str) -> list[tuple[str, dict]]:
    """(variant, Std_ECIM - Std_variant over the terrains both have) for every variant of the paper
    but ECIM, present or not: rule (named variants) a claim about all of them needs each one's value."""
    return [(v, A.compare(a, ("ecim", v), PAPER_TERRAINS, key, A.stat_std_diff, min_terrains=2))
            for v in VARIANTS if v != "ecim"]


def claims(a: A.Analysis) -> list[dict]:
    """Every claim of the paper with its figure, ours with a 95 % interval and a verdict
    (`stats.verdict`, `stats.combine`), each claim's p and Holm's adjustment over them all."""
    out = []

    def add(claim, where, paper, ours, c, judged, size=None):
        seeds = (f"{min(c['n_pairs'])}" if len(set(c["n_pairs"])) == 1 else
                 f"{min(c['n_pairs'])}..{max(c['n_pairs'])}") if c.get("n_pairs") else "0"
        out.append(dict(claim=claim, where=where, paper=paper, ours=ours, terrains=_terrains(c), seeds=seeds,
                        df=c.get("df", math.nan),
                        paper_in_interval=A.NA if judged[0] == S.NOT_TESTABLE else size_text(c, size), verdict=judged[0],
                        why=judged[1], p=judged[2]))

    # Sec. 4.3.1 / Table 2: ECIM's reward above PPO's on each terrain, by its group's % (paired by seed)
    for t in [t for t in PAPER_TERRAINS if t in a.terrains] or [None]:
        c = A.compare(a, ("ecim", "ppo"), (t,) if t else (), "reward", A.stat_pct)
        d = A.compare(a, ("ecim", "ppo"), (t,) if t else (), "reward")
        g = _group_of(t) if t else "overall"
        pv = PT.TABLE2["reward"][g]
        ours = (f"{A.interval_text(c, '{:+.1f}', ' %')}; ECIM - PPO {A.fmt(d['estimate'], '{:+.3f}')}"
                if np.isfinite(c["estimate"]) else A.NA)
        add(f"ECIM's reward is higher than PPO's on {A.TERRAIN_LABEL.get(t, 'each terrain')}",
            "Sec. 4.3.1, Table 2 (its group's figure)",
            f"ECIM > PPO ({g}: {'..'.join(pv) if isinstance(pv, tuple) else pv} %)", ours, c,
            S.verdict(c, c["bound"], +1, paper_range(pv)), paper_range(pv))
    # Table 2 overall (and the abstract)
    t2 = {(r["metric"], r["group"]): r for r in A.table2(a)}
    for key, label, pkey in A.TABLE2_ROWS[:4]:
        r, pv = t2[label, "overall"], PT.TABLE2[pkey]["overall"]
        c = dict(estimate=r["ours"], lo=r["ci_lo"], hi=r["ci_hi"], bound=r["bound"], n_min=r["n_min"],
                 se=r["se"], df=r["df"], widen_lo=r["widen_lo"], widen_hi=r["widen_hi"],
                 terrains=r["terrains"].split(), n_pairs=[a.cells.get(("ecim", t, key), {}).get("n", 0)
                                                          for t in r["terrains"].split()])
        add(f"Table 2 overall {label[:-4]}: ECIM vs PPO {pv} %", "Table 2, abstract", f"{pv} %",
            A.interval_text(c, "{:+.1f}", " %"), c,
            S.verdict(c, r["bound"], int(np.sign(float(pv))), paper_range(pv)), paper_range(pv))
    # Sec. 4.4.1: averages over terrains
    for key, pv, where in SEC441:
        c = A.compare(a, ("ecim", "ppo"), PAPER_TERRAINS, key, A.stat_pct_of_means)
        f = A.METRICS[key].fmt
        e = np.mean([a.mean("ecim", t, key) for t in c["terrains"]]) if c["terrains"] else math.nan
        p = np.mean([a.mean("ppo", t, key) for t in c["terrains"]]) if c["terrains"] else math.nan
        ours = (f"{A.interval_text(c, '{:+.1f}', ' %')}; ECIM {A.fmt(e, f)} vs PPO {A.fmt(p, f)}"
                if np.isfinite(c["estimate"]) else A.NA)
        add(f"ECIM's average {A.METRICS[key].label} is {pv[1:]} % below PPO's", where, f"{pv} %", ours, c,
            S.verdict(c, c["bound"], -1, paper_range(pv)), paper_range(pv))
    # Sec. 4.4.2-4.4.4: removing a module worsens its metric, as a % of ECIM's average (rule: one scale)
    for v, key, pv, (pm, pe), where in ABLATION_TEXT:
        c = A.compare(a, (v, "ecim"), PAPER_TERRAINS, key, A.stat_pct_of_means)
        d = A.compare(a, (v, "ecim"), PAPER_TERRAINS, key, A.stat_diff)
        m = A.METRICS[key]
        size = 100.0 * (pm - pe) / pe
        paper = f"{pv} ({pm:g} vs {pe:g}) = {size:+.1f} % of ECIM's"
        ours = f"{A.interval_text(c, '{:+.1f}', ' %')}; {A.fmt(d['estimate'], A.signed(m.fmt))} {m.unit}"
        if key == "steps_to_r_star":  # in samples too: ours of 1024 robots, the paper's of 2048
            paper += f"; {(pm - pe) * PAPER_SAMPLES_PER_ITERATION / 1e6:+.1f}M samples"
            env = A.compare(a, (v, "ecim"), PAPER_TERRAINS, "steps_to_r_star_env", A.stat_diff)["estimate"]
            ours += f" = {A.fmt(env / 1e6, '{:+.2f}')}M samples"
        add(f"{A.PAPER_NAME[v]}'s average {m.label} is above ECIM's", where, paper, ours, c,
            S.verdict(c, c["bound"], +1, (size, size)), (size, size))
    # Table 8 / Sec. 4.4.5: the strongest module by AG; AG_m - AG_o = mean_t (minus_o - minus_m)
    for mod, key, best in STRONGEST:
        m = A.METRICS[key]
        parts = [A.compare(a, (A.MODULES[o], A.MODULES[mod]), PAPER_TERRAINS, key, A.stat_diff, need=("ecim",))
                 for o in A.MODULES if o != mod]
        expect = +1 if best is max else -1
        ag = {o: A.attribution(a, o, key) for o in A.MODULES}
        word = "highest" if best is max else "most negative"
        c = min(parts, key=lambda p: p["n_min"])
        add(f"{mod} has the strongest AG on {m.label} ({word})", "Table 8, Sec. 4.4.5",
            f"{mod} {PT.TABLE8[mod][m.paper]}",
            ", ".join(f"{o} {A.interval_text(x, A.signed(m.fmt))}" for o, x in ag.items()), c,
            S.combine(S.verdict(p, p["bound"], expect) for p in parts))
    # Table 9 / Sec. 4.4.5: ECIM has the lowest Std over terrains, against every other variant
    for key in ("steps_to_r_star", "pitch_rms", "acc_rms_norm", "torque_rms_norm", "reward"):
        m = A.METRICS[key]
        named = std_parts(a, key)
        # each pair's Stds over the terrains both have (a variant with more terrains would not compare)
        ours = "; ".join(f"{v} {A.fmt(A.cross_std(a, v, key, p['terrains'])[0], m.fmt)}, ecim "
                         f"{A.fmt(A.cross_std(a, 'ecim', key, p['terrains'])[0], m.fmt)}" if np.isfinite(p["estimate"])
                         else f"{v} {A.NA}" for v, p in named)
        judged = [S.verdict(p, p["bound"], -1) if np.isfinite(p["estimate"]) else
                  (S.NOT_TESTABLE, f"no Std of {v} over two terrains", math.nan) for v, p in named]
        tested = [p for _, p in named if np.isfinite(p["estimate"])]
        c = min(tested, key=lambda p: p["n_min"]) if tested else dict(terrains=[], n_pairs=[])
        add(f"ECIM has the lowest cross-terrain Std of {m.label}", "Table 9, Sec. 4.4.5",
            f"ECIM {PT.TABLE9['ECIM'][m.paper]}", ours, c, S.combine(judged))
    # Holm's adjustment over the family of claims: a verdict stands only if it survives it
    for r, q in zip(out, S.holm([r["p"] for r in out])):
        r["holm_p"] = q
        r["holm_verdict"] = (r["verdict"] if r["verdict"] in (S.OPEN, S.NOT_TESTABLE) or (np.isfinite(q) and q < 1 - S.LEVEL)
                             else S.OPEN)
    return out
