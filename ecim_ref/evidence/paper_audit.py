"""Audit of the paper's own numbers: every derived number stated in the text
and abstract recomputed from its Tables 1-9 (transcribed in paper_tables.py).

Paper section
-------------
Abstract; Sec. 4.1 (Table 1), 4.3 (Table 2), 4.4 (Tables 3-9 and the text).
The tables are data in `paper_tables.py`, imported (and re-exported) here.

Key equations
-------------
(26) AG = (1/E) sum_e (M_full,e - M_minus-m,e)  -> Table 8 (metrics.attribution_gain)
Table 9: std over the E = 6 terrains           -> metrics.cross_terrain_std
percentage change = 100 * (ECIM - PPO) / PPO   -> Table 2, Sec. 4.4.1 text

What the paper leaves open and what we chose
--------------------------------------------
* "Holds" means: equal within the rounding of the stated value (half a unit
  of its last printed digit; an exact half counts as holding).  Ranges hold
  when both ends do.  "n/a": the paper gives no data to check it against.
* Table 2's groups (its footnote): Simple = flat, Medium = slope + rough,
  Complex = stairs up/down + stepping stones.  A group value is recomputed
  both as the mean of the per-terrain % changes and as the % change of the
  group means; it holds if either matches.  Complex is a range: min..max of
  the per-terrain % changes.
* Table 2's "Joint Acceleration RMS" row can only be compared with the
  "Acc RMS" rows of Tables 3-4, which eq. (24) defines as base acceleration.
* Tables 3-7 have no reward row, so no reward claim can be checked.

References
----------
Gong et al., ECIM paper (arXiv 2512.06486), Sec. 4.
Run: python -m ecim_ref audit --out docs/paper_audit.md
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ecim_ref.files import atomic_write_text
from ecim_ref.metrics import attribution_gain, cross_terrain_std
from ecim_ref.evidence.paper_tables import (GROUPS, METRICS, TABLE1, TABLE2, TABLE2_SOURCE, TABLE8, TABLE8_BOLD,  # noqa: F401
                                   TABLE9, TABLES, TERRAINS)  # transcribed tables, re-exported here

COMMAND = "python -m ecim_ref audit --out docs/paper_audit.md"
LABEL = {"steps": "Steps-to-R*", "pitch": "Pitch RMS", "acc": "Acc RMS",
         "torque": "Torque RMS", "reward": "Reward", "joint_acc": "Joint Acceleration RMS"}


@dataclass
class Check:
    section: str
    claim: str
    where: str
    stated: str
    recomputed: str
    holds: Optional[bool]  # None: cannot be checked from the paper's data

    def __post_init__(self):
        self.holds = None if self.holds is None else bool(self.holds)  # not np.bool_


def _decimals(s: str) -> int:
    return len(s.split(".")[1]) if "." in s else 0


def within(stated: str, value: float) -> bool:
    """True if `value` rounds to the printed `stated` (half-unit tolerance)."""
    tol = 0.5 * 10.0 ** -_decimals(stated)
    return abs(float(stated) - value) <= tol * (1 + 1e-9) + 1e-12


def _f(value: float, like: str, extra: int = 1) -> str:
    """Format like the printed value, with `extra` more digits (shows ties)."""
    d = _decimals(like) + extra
    return f"{value:+.{d}f}" if like[0] in "+-" else f"{value:.{d}f}"


def col(variant: str, metric: str) -> np.ndarray:
    return np.asarray(TABLES[variant][metric], dtype=np.float64)


def mean(variant: str, metric: str) -> float:
    return float(col(variant, metric).mean())


def pct(new: float, old: float) -> float:
    return 100.0 * (new - old) / old  # % change


def _value_check(sec, claim, where, stated, value, unit="") -> Check:
    return Check(sec, claim, where, stated + unit, _f(value, stated) + unit, within(stated, value))


def _na(sec, claim, where, stated) -> Check:
    return Check(sec, claim, where, stated, "no per-terrain reward table", None)


def _ranking(s, w, claim, inc, named, d) -> Check:
    """Do the `named` terrains have the largest increases `inc`?"""
    order = np.argsort(-inc, kind="stable")
    top = {TERRAINS[i] for i in order[:len(named)]}
    return Check(s, claim, w, ", ".join(named) + " largest", "largest->smallest: " + ", ".join(
        f"{TERRAINS[i]} {inc[i]:+.{d}f}" for i in order), top == set(named))


def checks_sec441() -> list:
    s, w = "Sec. 4.4.1: PPO vs full ECIM (Tables 3-4)", "Sec. 4.4.1"
    out = [Check(s, "PPO average Steps-to-R* exceeds 1300", w, "> 1300",
                 f"{mean('PPO', 'steps'):.2f}", mean("PPO", "steps") > 1300)]
    out.append(_value_check(s, "ECIM average Steps-to-R*", w, "853.5", mean("ECIM", "steps")))
    dec = -pct(mean("ECIM", "steps"), mean("PPO", "steps"))
    per = -float(np.mean(pct(col("ECIM", "steps"), col("PPO", "steps"))))
    out.append(Check(s, "Steps-to-R* decrease vs PPO (from Tables 3-4)", w, "35.2 %",
                     f"{dec:.1f} % (mean of per-terrain: {per:.1f} %)",
                     within("35.2", dec) or within("35.2", per)))
    for m, p_avg, e_avg, red in (("pitch", "0.0883", "0.0548", "37.9"),
                                 ("torque", "0.1011", "0.0679", "32.8")):
        out.append(_value_check(s, f"PPO average {LABEL[m]}", w, p_avg, mean("PPO", m)))
        out.append(_value_check(s, f"ECIM average {LABEL[m]}", w, e_avg, mean("ECIM", m)))
        r_st = -pct(float(e_avg), float(p_avg))
        out.append(_value_check(s, f"{LABEL[m]} reduction, from the text's own averages "
                                f"{p_avg} -> {e_avg}", w, red, r_st, " %"))
        r_tab = -pct(mean("ECIM", m), mean("PPO", m))
        out.append(_value_check(s, f"{LABEL[m]} reduction, from Tables 3-4", w, red, r_tab, " %"))
    exc = [f"{v} {m} {TERRAINS[i]}: PPO {col('PPO', m)[i]} < {col(v, m)[i]}"
           for v in TABLES if v != "PPO" for m in METRICS
           for i in np.flatnonzero(col("PPO", m) <= col(v, m))]
    out.append(Check(s, "PPO 'is worse than other algorithm' (all metrics, all terrains)",
                     w, "worse everywhere", "; ".join(exc) or "yes", not exc))
    return out


def checks_ablation_text() -> list:
    out = []
    s, w = "Sec. 4.4.2: ECIM_minus_AECPOM (Table 5)", "Sec. 4.4.2"
    a = "ECIM_minus_AECPOM"
    out.append(_value_check(s, "average Steps-to-R*", w, "1068.5", mean(a, "steps")))
    out.append(_value_check(s, "increase vs full ECIM, from the text's averages 1068.5 - 853.5",
                            w, "+215.0", 1068.5 - 853.5))
    out.append(_value_check(s, "increase vs full ECIM, from Tables 4-5", w, "+215.0",
                            mean(a, "steps") - mean("ECIM", "steps")))
    out.append(_ranking(s, w, "Steps-to-R* degradation 'most pronounced on complex terrains such "
                        "as rough and stepping-stones'", col(a, "steps") - col("ECIM", "steps"),
                        ("rough", "stepping_stones"), 2))
    s, w, a = "Sec. 4.4.3: ECIM_minus_MCRF (Table 6)", "Sec. 4.4.3", "ECIM_minus_MCRF"
    out.append(_value_check(s, "average Steps-to-R*", w, "931.0", mean(a, "steps")))
    for m, full, minus in (("pitch", "0.0548", "0.0620"), ("acc", "0.0567", "0.0608")):
        ok = within(full, mean("ECIM", m)) and within(minus, mean(a, m))
        out.append(Check(s, f"{LABEL[m]} rises from full ECIM to minus-MCRF", w,
                         f"{full} -> {minus}", f"{mean('ECIM', m):.5f} -> {mean(a, m):.5f}", ok))
    for m in ("pitch", "acc"):
        out.append(_ranking(s, w, f"{LABEL[m]} degradation 'particularly on sloped and "
                            "stair-descending terrains'", col(a, m) - col("ECIM", m),
                            ("slope", "stairs_down"), 4))
    s, w, a = "Sec. 4.4.4: ECIM_minus_IMDEEM (Table 7)", "Sec. 4.4.4", "ECIM_minus_IMDEEM"
    out.append(_value_check(s, "average Torque RMS", w, "0.0849", mean(a, "torque")))
    d = mean(a, "torque") - mean("ECIM", "torque")
    out.append(_value_check(s, "Torque RMS increase vs full ECIM", w, "+0.0170", d))
    out.append(_value_check(s, "relative Torque RMS increase", w, "25.0",
                            100 * d / mean("ECIM", "torque"), " %"))
    out.append(_value_check(s, "average Steps-to-R*", w, "885.0", mean(a, "steps")))
    return out


def checks_table8() -> list:
    s = "Table 8: Attribution Gain = eq. (26) on Tables 3-7"
    out, ag = [], {}
    for mod, row in TABLE8.items():
        where = f"Table 8, {mod}"
        out.append(_na(s, f"AG({mod}, Reward)", where, row["reward"]))
        for m in METRICS:
            ag[mod, m] = float(attribution_gain(col("ECIM", m), col("ECIM_minus_" + mod, m)))
            out.append(_value_check(s, f"AG({mod}, {LABEL[m]}) = mean(full - minus)",
                                    where, row[m], ag[mod, m]))
    n_ok = sum(within(TABLE8[k][m], v) for (k, m), v in ag.items())
    n_rev = sum(within(TABLE8[k][m], -v) for (k, m), v in ag.items())
    out.append(Check(s, "sign convention: Table 8 is full - minus, as eq. (26) prints it",
                     "eq. (26), Table 8", "full - minus",
                     f"{n_ok}/{len(ag)} match full - minus, {n_rev}/{len(ag)} minus - full",
                     n_ok == len(ag)))
    val = {**ag, **{(k, "reward"): float(TABLE8[k]["reward"]) for k in TABLE8}}
    top = {m: max(TABLE8, key=lambda k: val[k, m]) for m in TABLE8_BOLD}
    wrong = [f"{LABEL[m]}: highest AG {top[m]}, bold {TABLE8_BOLD[m]}" for m in TABLE8_BOLD
             if top[m] != TABLE8_BOLD[m]]
    right = [LABEL[m] for m in TABLE8_BOLD if top[m] == TABLE8_BOLD[m]]
    out.append(Check(s, "'a higher AG value indicates a greater influence' (vs Table 8's bold)",
                     "Sec. 4.2", "highest AG = strongest module", "; ".join(wrong) +
                     f" (holds for: {', '.join(right) or 'none'})", not wrong))
    text = {("AECPOM", "reward"): "+1.1008", ("AECPOM", "steps"): "-213.3833",
            ("MCRF", "pitch"): "-0.0077", ("MCRF", "acc"): "-0.0040",
            ("IMDEEM", "torque"): "-0.0170"}  # Sec. 4.4.5 bullets
    out.append(Check(s, "Sec. 4.4.5 bullet values equal Table 8", "Sec. 4.4.5",
                     ", ".join(f"{k} {LABEL[m]} {v}" for (k, m), v in text.items()),
                     "equal" if all(TABLE8[k][m] == v for (k, m), v in text.items()) else "differ",
                     all(TABLE8[k][m] == v for (k, m), v in text.items())))
    ratio = ag["IMDEEM", "torque"] / min(ag["AECPOM", "torque"], ag["MCRF", "torque"], key=abs)
    ratio2 = ag["IMDEEM", "torque"] / max(ag["AECPOM", "torque"], ag["MCRF", "torque"], key=abs)
    out.append(Check(s, "IMDEEM Torque AG 'far exceeding the other modules'", "Sec. 4.4.5",
                     "far exceeding", f"{ratio2:.1f}x and {ratio:.1f}x the others", ratio2 > 2))
    for m in METRICS:
        best = min(TABLE8, key=lambda k: ag[k, m])
        out.append(Check(s, f"bold (strongest) module for {LABEL[m]}", "Table 8 / Sec. 4.4.5",
                         TABLE8_BOLD[m], f"{best} (most negative AG)", best == TABLE8_BOLD[m]))
    return out


def checks_table9() -> list:
    s = "Table 9: Std over the six terrains of Tables 3-7 (ddof=0)"
    out, hits = [], {0: 0, 1: 0}
    for v, row in TABLE9.items():
        where = f"Table 9, {v}"
        for m in METRICS:
            for dd in (0, 1):
                hits[dd] += within(row[m], float(cross_terrain_std(col(v, m), ddof=dd)))
            out.append(_value_check(s, f"Std({v}, {LABEL[m]})", where, row[m],
                                    float(cross_terrain_std(col(v, m), ddof=0))))
        out.append(_na(s, f"Std({v}, Reward)", where, row["reward"]))
    out.append(Check(s, "which ddof reproduces Table 9", "Table 9", "(not stated)",
                     f"ddof=0: {hits[0]}/20, ddof=1: {hits[1]}/20", None))
    w = "Sec. 4.4.5"
    for m in METRICS + ("reward",):
        vals = {v: float(TABLE9[v][m]) for v in TABLE9}
        lower = [v for v in vals if v != "ECIM" and vals[v] < vals["ECIM"]]
        out.append(Check(s, f"ECIM has the lowest Std of all models: {LABEL[m]}", w,
                         f"ECIM {TABLE9['ECIM'][m]} lowest",
                         "lower: " + ", ".join(f"{v} {TABLE9[v][m]}" for v in lower) if lower
                         else "yes", not lower))
    for v, m in (("ECIM_minus_AECPOM", "steps"), ("ECIM_minus_MCRF", "pitch"),
                 ("ECIM_minus_IMDEEM", "torque")):
        out.append(Check(s, f"{v} has a higher {LABEL[m]} Std than ECIM", w,
                         f"{TABLE9[v][m]} > {TABLE9['ECIM'][m]}",
                         str(float(TABLE9[v][m]) > float(TABLE9["ECIM"][m])).lower(),
                         float(TABLE9[v][m]) > float(TABLE9["ECIM"][m])))
    return out


def _group(metric: str, idx) -> tuple:
    e, p = col("ECIM", metric)[list(idx)], col("PPO", metric)[list(idx)]
    per = pct(e, p)
    return float(per.mean()), pct(float(e.mean()), float(p.mean())), per


def checks_table2() -> list:
    s = "Table 2: % change ECIM vs PPO, recomputed from Tables 3-4"
    out = []
    for m, row in TABLE2.items():
        where = f"Table 2, {LABEL[m]}"
        if m not in TABLE2_SOURCE:
            out += [_na(s, f"{LABEL[m]}, {g}", where, (row[g] if g != "complex" else
                        "..".join(row[g])) + " %") for g in ("simple", "medium", "complex", "overall")]
            continue
        src = TABLE2_SOURCE[m]
        note = "" if src == m else f" (vs Tables 3-4 '{LABEL[src]}')"
        for g, idx in (("simple", GROUPS["simple"]), ("medium", GROUPS["medium"]),
                       ("overall", range(6))):
            a, b, _ = _group(src, idx)
            out.append(Check(s, f"{LABEL[m]}, {g}{note}", where, row[g] + " %",
                             f"{a:+.1f} % (of group means: {b:+.1f} %)",
                             within(row[g], a) or within(row[g], b)))
        _, _, per = _group(src, GROUPS["complex"])
        lo, hi = sorted(row["complex"], key=float)
        out.append(Check(s, f"{LABEL[m]}, complex range{note}", where, f"{lo}..{hi} %",
                         f"{per.min():+.1f}..{per.max():+.1f} %",
                         within(lo, per.min()) and within(hi, per.max())))
    s2 = "Table 2: internal consistency"
    for m, row in TABLE2.items():
        # overall = terrain-weighted mean (1 simple, 2 medium, 3 complex terrains)
        half = 0.05
        lo, hi = sorted(float(x) for x in row["complex"])
        base = float(row["simple"]) + 2 * float(row["medium"])
        o_lo, o_hi = (base - 3 * half + 3 * (lo - half)) / 6, (base + 3 * half + 3 * (hi + half)) / 6
        out.append(Check(s2, f"{LABEL[m]}: overall = mean over the six terrains of the group values",
                         "Table 2", row["overall"] + " %", f"feasible {o_lo:+.2f}..{o_hi:+.2f} %",
                         o_lo - 0.05 <= float(row["overall"]) <= o_hi + 0.05))
    for m, red in (("pitch", "37.9"), ("torque", "32.8")):  # Sec. 4.4.1, same comparison
        ov = TABLE2[m]["overall"]
        out.append(Check(s2, f"Table 2 overall {LABEL[m]} equals Sec. 4.4.1's reduction "
                         "(both ECIM vs PPO, six terrains)", "Table 2 vs Sec. 4.4.1",
                         f"{ov} % vs -{red} %", f"difference {abs(float(ov) + float(red)):.1f} points",
                         within(red, -float(ov))))
    s3, w = "Sec. 4.3 text vs Table 2", "Sec. 4.3.1-4.3.3"
    t2 = TABLE2
    said = {"simple": "+10.5", "medium": "+4.3", "complex": ("+11.1", "+11.8"), "overall": "+8.6"}

    def fmt(r):
        return ", ".join("..".join(r[g]) if g == "complex" else r[g] for g in said)
    out.append(Check(s3, "reward gains by group (text) equal Table 2's reward row", w,
                     fmt(said), "Table 2: " + fmt(t2["reward"]), said == t2["reward"]))
    for m, st in (("pitch", "25"), ("joint_acc", "27"), ("torque", "16")):
        ov = -float(t2[m]["overall"])
        out.append(Check(s3, f"{LABEL[m]} reduced by 'around/about' {st} % on average", w,
                         f"-{st} %", f"Table 2 overall {t2[m]['overall']} %", within(st, ov)))
    for m, rng in (("pitch", ("23.1", "29.4")), ("joint_acc", ("20.3", "32.4")),
                   ("torque", ("11.3", "20.0"))):
        vals = [-float(t2[m]["simple"]), -float(t2[m]["medium"])] + [-float(x) for x in t2[m]["complex"]]
        ok = within(rng[0], min(vals)) and within(rng[1], max(vals))
        out.append(Check(s3, f"{LABEL[m]} reduced by {rng[0]}-{rng[1]} %", w,
                         "..".join(rng) + " %", f"Table 2: {min(vals):.1f}..{max(vals):.1f} %", ok))
    return out


def checks_abstract() -> list:
    s, w = "Abstract ranges", "Abstract"
    out = []
    for m, lo, hi in (("reward", "4", "12"), ("pitch", "23", "29"), ("joint_acc", "20", "32"),
                      ("torque", "11", "20")):
        r = TABLE2[m]
        vals = [abs(float(r["simple"])), abs(float(r["medium"]))] + [abs(float(x)) for x in r["complex"]]
        out.append(Check(s, f"{LABEL[m]} improves by {lo}-{hi} % (vs Table 2)", w, f"{lo}..{hi} %",
                         f"{min(vals):.1f}..{max(vals):.1f} %",
                         within(lo, min(vals)) and within(hi, max(vals))))
        if m not in TABLE2_SOURCE:
            out.append(_na(s, f"{LABEL[m]} improves by {lo}-{hi} % (vs Tables 3-4)", w, f"{lo}..{hi} %"))
            continue
        src = TABLE2_SOURCE[m]
        per = np.abs(pct(col("ECIM", src), col("PPO", src)))
        out.append(Check(s, f"{LABEL[m]} improves by {lo}-{hi} % (vs Tables 3-4 {LABEL[src]}, "
                         "per terrain)", w, f"{lo}..{hi} %", f"{per.min():.1f}..{per.max():.1f} %",
                         within(lo, per.min()) and within(hi, per.max())))
    abstract = {"slope", "slope_down", "rough", "stairs_up", "stairs_down", "flat"}
    diff = sorted(abstract ^ set(TERRAINS))
    out.append(Check(s, "six terrains: upward/downward slopes, rough, stairs up/down, flat",
                     "Abstract vs Sec. 4 / Fig. 4", ", ".join(sorted(abstract)),
                     "Sec. 4 has " + ", ".join(TERRAINS) + "; differ in: " + ", ".join(diff),
                     not diff))
    return out


def checks_table1() -> list:
    s, w = "Table 1 and Sec. 4.1", "Table 1"
    t, allst = TABLE1, np.concatenate([col(v, "steps") for v in TABLES])
    return [
        Check(s, "mini-batch = batch / 4 (4 mini-batches, as legged_gym)", w,
              f"{t['minibatch']}", f"{t['batch']} / 4 = {t['batch'] // 4}",
              t["batch"] == 4 * t["minibatch"]),
        Check(s, "batch = parallel robots x steps per robot", "Table 1 vs Sec. 4.1",
              f"{t['batch']} with {t['n_envs']} robots",
              f"{t['batch'] // t['n_envs']} steps/robot (legged_gym: 4096 x 24 = 98304)", None),
        Check(s, "Steps-to-R* counts environment interaction steps", "Sec. 4.2 vs Tables 3-7",
              "environment steps", f"Tables 3-7: {min(allst):.2f}..{max(allst):.2f}, fractional; "
              f"2000 iterations x {t['batch']} samples: fits iterations or episodes "
              "averaged over runs, not steps", None),
    ]


def build_checks() -> list:
    return (checks_sec441() + checks_ablation_text() + checks_table8() + checks_table9()
            + checks_table2() + checks_abstract() + checks_table1())


def _cell(x: str) -> str:
    return str(x).replace("|", "\\|")


def render(checks) -> str:
    n_yes = sum(c.holds is True for c in checks)
    n_no = sum(c.holds is False for c in checks)
    n_na = sum(c.holds is None for c in checks)
    lines = ["# Audit of the paper's own numbers", "",
             f"Generated by `{COMMAND}` (ecim_ref/evidence/paper_audit.py); do not edit by hand.", "",
             f"{len(checks)} checks: **{n_yes} hold, {n_no} do not, {n_na} cannot be checked** "
             "(n/a). A value holds when it equals the recomputed one within half a unit of its "
             "last printed digit. Tables 3-7 are recomputed with `ecim_ref.metrics`.", ""]
    section, k = None, 0
    for c in checks:
        if c.section != section:
            section = c.section
            lines += ["", f"## {section}", "", "| # | Claim | Where | Stated | Recomputed | Holds |",
                      "|---|---|---|---|---|---|"]
        k += 1
        h = {True: "yes", False: "**no**", None: "n/a"}[c.holds]
        lines.append(f"| {k} | {_cell(c.claim)} | {_cell(c.where)} | {_cell(c.stated)} | "
                     f"{_cell(c.recomputed)} | {h} |")
    bad = [f"{i + 1}" for i, c in enumerate(checks) if c.holds is False]
    lines += ["", f"Checks that do not hold: {', '.join(bad)}.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="ecim_ref audit", description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the Markdown report here (atomically)")
    ap.add_argument("--quiet", action="store_true", help="do not print the report")
    args = ap.parse_args(argv)
    text = render(build_checks())
    if args.out:
        try:
            atomic_write_text(args.out, text)
        except OSError as e:
            print(f"error: cannot write {args.out}: {e.strerror or e}", file=sys.stderr)
            return 1
    if not args.quiet:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
