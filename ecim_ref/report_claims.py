"""The report's "Paper claim vs measured" rows: each claim of the paper, where
it is made, the paper's value, ours and a verdict.

Paper section
-------------
Sec. 4.3.1 and Table 2 (ECIM against PPO, reward and the RMS metrics; the
abstract's overall numbers), Sec. 4.4.1 (average Steps-to-R*, Pitch and
Torque RMS), Table 8 / Sec. 4.4.5 (strongest module by the Attribution Gain,
eq. (26)) and Table 9 / Sec. 4.4.5 (lowest cross-terrain Std).

What the paper leaves open and what we chose
--------------------------------------------
* A direction claim ("ECIM higher", "lowest Std", "strongest AG") holds when
  our means are in that order; ties within floating-point noise (1e-9
  relative) count as best.
* A size claim ("-26.3 %") holds when ours has the paper's sign and at least
  half its size; the paper gives no uncertainty, so no tighter test is fair.
* "Strongest AG" is the highest AG for reward and the most negative for the
  lower-is-better metrics (the sign of eq. (26), PAPER_NOTES.md).
* "not measurable" when a variant, terrain or value the claim needs is
  missing (e.g. a variant that never reaches R*).
* Averages over terrains (Sec. 4.4.1) use the paper's terrains where both
  ECIM and PPO have a value.

References
----------
Gong et al., ECIM paper, Secs. 4.3-4.4 and Tables 2, 8, 9
(/work/shared/paper/ecim_paper.tex).
"""
from __future__ import annotations

import math

import numpy as np

from . import paper_audit as P
from .report import (GROUPS, METRICS, MODULES, NA, PAPER_TERRAINS, TABLE2_ROWS, TERRAIN_LABEL, Analysis, _pct,
                     attribution, cross_std, fmt, table2)  # report.py imports this module inside functions only

HOLDS, FAILS, NM = "holds", "does not hold", "not measurable"


def _size_verdict(ours: float, paper: float) -> str:
    if not np.isfinite(ours):
        return NM
    return HOLDS if np.sign(ours) == np.sign(paper) and abs(ours) >= 0.5 * abs(paper) else FAILS


def _ties(values: dict, best) -> list:
    """The keys whose value equals the best (min or max) within floating-point noise; ties count as best."""
    b = best(values.values())
    return [k for k, x in values.items() if abs(x - b) <= 1e-9 * max(1.0, abs(b))]


def claims(a: Analysis) -> list[dict]:
    """The paper's claims, each with its figure, ours and a verdict."""
    out = []

    def add(claim, where, paper, ours, verdict):
        out.append(dict(claim=claim, where=where, paper=paper, ours=ours, verdict=verdict))
    for t in [t for t in PAPER_TERRAINS if t in a.terrains] or [NA]:
        e, p = a.mean("ecim", t, "reward"), a.mean("ppo", t, "reward")
        g = next((g for g, ts in GROUPS.items() if t in ts), "overall")
        pv = P.TABLE2["reward"][g]
        ok = np.isfinite(e) and np.isfinite(p)
        add(f"ECIM's reward is higher than PPO's on {TERRAIN_LABEL.get(t, 'each terrain')}", "Sec. 4.3.1, Table 2",
            f"ECIM > PPO ({g}: {'..'.join(pv) if isinstance(pv, tuple) else pv} %)",
            f"ECIM {e:.3f} vs PPO {p:.3f} ({_pct(e, p):+.1f} %)" if ok else NA,
            (HOLDS if e > p else FAILS) if ok else NM)
    t2 = {(r["metric"], r["group"]): r for r in table2(a)}
    for key, label, pkey in TABLE2_ROWS[:4]:
        ours, pv = t2[label, "overall"]["ours"], P.TABLE2[pkey]["overall"]
        add(f"Table 2 overall {label[:-4]}: ECIM vs PPO {pv} %", "Table 2, abstract", f"{pv} %",
            f"{ours:+.1f} % over {t2[label, 'overall']['terrains'].replace(' ', ', ')}" if np.isfinite(ours) else NA,
            _size_verdict(ours, float(pv)))
    for key, pv, where in (("steps_to_r_star", "-35.2", "Sec. 4.4.1 (Steps-to-R*, 35.2 % fewer)"),
                           ("pitch_rms", "-37.9", "Sec. 4.4.1 (Pitch RMS)"),
                           ("torque_rms_norm", "-32.8", "Sec. 4.4.1 (Torque RMS)")):
        ts = [t for t in PAPER_TERRAINS if np.isfinite(a.mean("ecim", t, key)) and np.isfinite(a.mean("ppo", t, key))]
        e = float(np.mean([a.mean("ecim", t, key) for t in ts])) if ts else math.nan
        p = float(np.mean([a.mean("ppo", t, key) for t in ts])) if ts else math.nan
        f = METRICS[key][3]
        add(f"ECIM's average {METRICS[key][0]} is {pv[1:]} % below PPO's", where, f"{pv} %",
            f"ECIM {fmt(e, f)} vs PPO {fmt(p, f)}: {_pct(e, p):+.1f} % ({len(ts)} terrains)" if ts else NA,
            _size_verdict(_pct(e, p), float(pv)))
    for mod, key, best in (("AECPOM", "reward", max), ("AECPOM", "steps_to_r_star", min), ("MCRF", "pitch_rms", min),
                           ("MCRF", "acc_rms_norm", min), ("IMDEEM", "torque_rms_norm", min)):
        ag = {m: attribution(a, m, key)[0] for m in MODULES}
        ok = all(np.isfinite(x) for x in ag.values())
        word = "highest" if best is max else "most negative"
        add(f"{mod} has the strongest AG on {METRICS[key][0]} ({word})", "Table 8, Sec. 4.4.5",
            f"{mod} {P.TABLE8[mod][METRICS[key][2]]}",
            ", ".join(f"{m} {fmt(x, METRICS[key][3].replace('{:', '{:+'))}" for m, x in ag.items()),
            (HOLDS if mod in _ties(ag, best) else FAILS) if ok else NM)
    for key in ("steps_to_r_star", "pitch_rms", "acc_rms_norm", "torque_rms_norm", "reward"):
        sd = {v: cross_std(a, v, key)[0] for v in a.variants}
        sd = {v: x for v, x in sd.items() if np.isfinite(x)}
        ok = "ecim" in sd and len(sd) >= 2
        add(f"ECIM has the lowest cross-terrain Std of {METRICS[key][0]}", "Table 9, Sec. 4.4.5",
            f"ECIM {P.TABLE9['ECIM'][METRICS[key][2]]}",
            ", ".join(f"{v} {fmt(x, METRICS[key][3])}" for v, x in sd.items()) or NA,
            (HOLDS if "ecim" in _ties(sd, min) else FAILS) if ok else NM)
    return out
