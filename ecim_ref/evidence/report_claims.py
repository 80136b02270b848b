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
* The paper gives no uncertainty, so a claim is tested on its direction at
  our budget: the claimed difference (ECIM - PPO, ablation - ECIM, AG_m -
  AG_o, Std_ECIM - Std_other) with its paired-by-seed 95 % bootstrap
  interval (`analysis.compare`). Verdict (`stats.verdict`): supported when
  the interval excludes zero on the paper's side, contradicted when it
  excludes zero on the other side, not resolved when it spans zero, when a
  censored Steps-to-R* leaves only a bound that could overturn it, with one
  seed ("1 seed: anecdote") or without the data it needs ("no data").
* Size: the paper's figure stands beside ours, and `paper_in_interval` says
  whether it lies in our interval (for the % and difference claims).
* "Strongest AG" / "lowest Std": supported only if every pairwise comparison
  with the other modules / variants is, contradicted if any one is
  (`stats.combine`). Strongest is the highest AG for reward and the most
  negative for the lower-is-better metrics (the sign of eq. (26),
  PAPER_NOTES.md).
* Averages over terrains (Secs. 4.4.1-4.4.4) and Table 8 use the paper's
  terrains where both variants have paired seeds.

References
----------
Gong et al., ECIM paper, Secs. 4.3-4.4 and Tables 2, 8, 9
(arXiv 2512.06486).
"""
from __future__ import annotations

import math
import re

import numpy as np

from . import analysis as A
from . import paper_tables as PT
from . import stats as S
from ..config import PAPER_TERRAINS, TERRAIN_GROUPS

# The ablation paragraphs of Sec. 4.4.2-4.4.4: (ablation, metric, paper's figure, what it says)
ABLATION_TEXT = (("ecim_minus_aecpom", "steps_to_r_star", "+215.0 iterations (1068.5 vs 853.5)", "Sec. 4.4.2"),
                 ("ecim_minus_mcrf", "pitch_rms", "+0.0072 (0.0620 vs 0.0548)", "Sec. 4.4.3"),
                 ("ecim_minus_mcrf", "acc_rms_norm", "+0.0041 (0.0608 vs 0.0567)", "Sec. 4.4.3"),
                 ("ecim_minus_imdeem", "torque_rms_norm", "+0.0170, +25.0 % (0.0849 vs 0.0679)", "Sec. 4.4.4"))
SEC441 = (("steps_to_r_star", "-35.2", "Sec. 4.4.1 (Steps-to-R*, 35.2 % fewer)"),
          ("pitch_rms", "-37.9", "Sec. 4.4.1 (Pitch RMS)"),
          ("torque_rms_norm", "-32.8", "Sec. 4.4.1 (Torque RMS)"))
STRONGEST = (("AECPOM", "reward", max), ("AECPOM", "steps_to_r_star", min), ("MCRF", "pitch_rms", min),
             ("MCRF", "acc_rms_norm", min), ("IMDEEM", "torque_rms_norm", min))


def _in(paper: str, c: dict) -> str:
    """Whether the paper's figure (the number its text starts with, e.g. "+0.0170, +25.0 % (...)")
    lies in our interval ('yes', 'no', or '—' without one)."""
    m = re.match(r"\s*([+-]?\d+(?:\.\d+)?)", paper or "")
    if m is None:
        return A.NA
    p = float(m.group(1))
    if not (np.isfinite(c["lo"]) and np.isfinite(c["hi"])):
        return A.NA
    return "yes" if c["lo"] <= p <= c["hi"] else "no"


def _terrains(c: dict) -> str:
    return ", ".join(c["terrains"]) if c["terrains"] else A.NA


def claims(a: A.Analysis) -> list[dict]:
    """Every claim of the paper with its figure, ours with a 95 % interval and a verdict."""
    out = []

    def add(claim, where, paper, ours, c, verdict, paper_in=A.NA, parts=None):
        seeds = (f"{min(c['n_pairs'])}" if len(set(c["n_pairs"])) == 1 else
                 f"{min(c['n_pairs'])}..{max(c['n_pairs'])}") if c.get("n_pairs") else "0"
        # a claim made of several comparisons holds only if all do: its p is the largest of theirs
        ps = [S.p_value(x["estimate"], x["lo"], x["hi"], x["n_min"]) for x in (parts if parts else [c])
              if "estimate" in x]
        p = max(ps) if ps and all(np.isfinite(ps)) else math.nan
        out.append(dict(claim=claim, where=where, paper=paper, ours=ours, terrains=_terrains(c), seeds=seeds,
                        paper_in_interval=paper_in, verdict=verdict[0], why=verdict[1], p=p))

    # Sec. 4.3.1 / Table 2: ECIM's reward above PPO's on each terrain (paired by seed)
    for t in [t for t in PAPER_TERRAINS if t in a.terrains] or [None]:
        c = A.compare(a, ("ecim", "ppo"), (t,) if t else (), "reward")
        g = next((g for g, ts in TERRAIN_GROUPS.items() if t in ts), "overall")
        pv = PT.TABLE2["reward"][g]
        ours = (f"ECIM - PPO {A.interval_text(c, '{:+.3f}')} "
                f"({A.pct(a.mean('ecim', t, 'reward'), a.mean('ppo', t, 'reward')):+.1f} %)"
                if np.isfinite(c["estimate"]) else A.NA)
        add(f"ECIM's reward is higher than PPO's on {A.TERRAIN_LABEL.get(t, 'each terrain')}", "Sec. 4.3.1, Table 2",
            f"ECIM > PPO ({g}: {'..'.join(pv) if isinstance(pv, tuple) else pv} %)", ours, c,
            S.verdict(c["estimate"], c["lo"], c["hi"], c["bound"], +1, c["n_min"]))
    # Table 2 overall (and the abstract)
    t2 = {(r["metric"], r["group"]): r for r in A.table2(a)}
    for key, label, pkey in A.TABLE2_ROWS[:4]:
        r, pv = t2[label, "overall"], PT.TABLE2[pkey]["overall"]
        c = dict(estimate=r["ours"], lo=r["ci_lo"], hi=r["ci_hi"], bound=r["bound"], n_min=r["n_min"],
                 terrains=r["terrains"].split(), n_pairs=[a.cells.get(("ecim", t, key), {}).get("n", 0)
                                                          for t in r["terrains"].split()])
        add(f"Table 2 overall {label[:-4]}: ECIM vs PPO {pv} %", "Table 2, abstract", f"{pv} %",
            A.interval_text(c, "{:+.1f}", " %"), c,
            S.verdict(r["ours"], r["ci_lo"], r["ci_hi"], r["bound"], int(np.sign(float(pv))), r["n_min"]),
            _in(pv, c))
    # Sec. 4.4.1: averages over terrains
    for key, pv, where in SEC441:
        c = A.compare(a, ("ecim", "ppo"), PAPER_TERRAINS, key, A.stat_pct_of_means)
        f = A.METRICS[key].fmt
        e = np.mean([a.mean("ecim", t, key) for t in c["terrains"]]) if c["terrains"] else math.nan
        p = np.mean([a.mean("ppo", t, key) for t in c["terrains"]]) if c["terrains"] else math.nan
        ours = (f"{A.interval_text(c, '{:+.1f}', ' %')}; ECIM {A.fmt(e, f)} vs PPO {A.fmt(p, f)}"
                if np.isfinite(c["estimate"]) else A.NA)
        add(f"ECIM's average {A.METRICS[key].label} is {pv[1:]} % below PPO's", where, f"{pv} %", ours, c,
            S.verdict(c["estimate"], c["lo"], c["hi"], c["bound"], -1, c["n_min"]), _in(pv, c))
    # Sec. 4.4.2-4.4.4: removing a module worsens its metric (ablation - ECIM > 0)
    for v, key, pv, where in ABLATION_TEXT:
        c = A.compare(a, (v, "ecim"), PAPER_TERRAINS, key, A.stat_diff)
        m = A.METRICS[key]
        add(f"{A.PAPER_NAME[v]}'s average {m.label} is above ECIM's", where, pv,
            A.interval_text(c, A.signed(m.fmt), f" {m.unit}"), c,
            S.verdict(c["estimate"], c["lo"], c["hi"], c["bound"], +1, c["n_min"]), _in(pv, c))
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
            S.combine(S.verdict(p["estimate"], p["lo"], p["hi"], p["bound"], expect, p["n_min"]) for p in parts),
            parts=parts)
    # Table 9 / Sec. 4.4.5: ECIM has the lowest Std over terrains
    for key in ("steps_to_r_star", "pitch_rms", "acc_rms_norm", "torque_rms_norm", "reward"):
        m = A.METRICS[key]
        others = [v for v in a.variants if v != "ecim"]
        parts = [A.compare(a, ("ecim", v), PAPER_TERRAINS, key, A.stat_std_diff, min_terrains=2) for v in others]
        named = [(v, p) for v, p in zip(others, parts) if np.isfinite(p["estimate"])]  # fewer than 2 terrains: no Std
        parts = [p for _, p in named]
        # each pair's Stds over the terrains both have (a variant with more terrains would not compare)
        ours = "; ".join(f"{v} {A.fmt(A.cross_std(a, v, key, p['terrains'])[0], m.fmt)}, ecim "
                         f"{A.fmt(A.cross_std(a, 'ecim', key, p['terrains'])[0], m.fmt)}" for v, p in named) or A.NA
        c = min(parts, key=lambda p: p["n_min"]) if parts else dict(terrains=[], n_pairs=[])
        verdicts = [S.verdict(p["estimate"], p["lo"], p["hi"], p["bound"], -1, p["n_min"]) for p in parts]
        add(f"ECIM has the lowest cross-terrain Std of {m.label}", "Table 9, Sec. 4.4.5",
            f"ECIM {PT.TABLE9['ECIM'][m.paper]}", ours, c, S.combine(verdicts), parts=parts)
    # Holm's adjustment over the family of claims: a verdict stands only if it survives it
    for r, q in zip(out, S.holm([r["p"] for r in out])):
        r["holm_p"] = q
        r["holm_verdict"] = (r["verdict"] if r["verdict"] == S.NOT_RESOLVED or (np.isfinite(q) and q < 1 - S.LEVEL)
                             else S.NOT_RESOLVED)
    return out
