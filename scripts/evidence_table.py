"""The README's headline tables: ECIM against PPO, and each ablation against ECIM, per terrain,
from a results folder's runs.

    python scripts/evidence_table.py evidence

Per metric: each variant's mean over seeds with its 95 % interval, and the paired difference
ECIM - PPO (ablation - ECIM) with its interval (`analysis.differences`, the report's own numbers);
"open" where the interval spans zero, "higher" / "lower" where it excludes it. The ablation table
appears for a terrain with ECIM and at least one ablation.
"""
import math
import sys
from pathlib import Path

from ecim_ref.evidence import analysis as A
from ecim_ref.evidence.report import cell_text
from ecim_ref.evidence.report_runs import load_runs

KEYS = ("reward", "steps_to_r_star", "pitch_rms", "joint_acc_rms_si", "acc_rms_si", "torque_rms_si",
        "vel_error", "distance")


ABLATIONS = ("ecim_minus_aecpom", "ecim_minus_mcrf", "ecim_minus_imdeem")


def diff_text(d, m) -> tuple[str, str]:
    """'+x [lo, hi]' and open / higher / lower of one row of analysis.differences (None: a dash)."""
    if d is None:
        return "—", ""
    sf = A.signed(m.fmt)
    if not (math.isfinite(d["ci_lo"]) and math.isfinite(d["ci_hi"])):
        return f"{sf.format(d['diff'])} (1 seed)", ""
    text = f"{d['bound'] if d['bound'] != '=' else ''}{sf.format(d['diff'])} [{sf.format(d['ci_lo'])}, {sf.format(d['ci_hi'])}]"
    return text, "open" if d["ci_lo"] <= 0 <= d["ci_hi"] else ("higher" if d["diff"] > 0 else "lower")


def seeds_of(a, v, t) -> list[int]:
    return sorted(r.seed for r in a.runs if (r.variant, r.terrain) == (v, t))


def ablation_table(a, t, diffs) -> None:
    present = [v for v in ABLATIONS if seeds_of(a, v, t)]
    if "ecim" not in a.variants or not seeds_of(a, "ecim", t) or not present:
        return
    print(f"**{A.TERRAIN_LABEL[t]}, ablations**, {a.iterations(t)} iterations; seeds: ECIM "
          f"{', '.join(map(str, seeds_of(a, 'ecim', t)))}; " +
          "; ".join(f"{A.PAPER_NAME[v]} {', '.join(map(str, seeds_of(a, v, t)))}" for v in present) +
          "; each difference paired over the seeds both have\n")
    print("| metric | ECIM | " + " | ".join(f"{A.PAPER_NAME[v]} − ECIM [95 %]" for v in present) + " |")
    print("|---|---|" + "---|" * len(present))
    for k in KEYS:
        m = A.METRICS[k]
        cells = []
        for v in present:
            text, sign = diff_text(diffs.get((t, k, f"{v} - ecim")), m)
            cells.append(text if sign in ("", "open") else f"{text} {sign}")
        print(f"| {m.label} [{m.unit}] | {cell_text(a, 'ecim', t, k, False)} | " + " | ".join(cells) + " |")
    print()


def main(root: Path) -> int:
    try:
        a = A.analyse(load_runs(root))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    diffs = {(d["terrain"], d["metric"], d["comparison"]): d for d in A.differences(a)}
    for t in a.terrains:
        if not {"ppo", "ecim"} <= {r.variant for r in a.runs if r.terrain == t}:
            continue
        seeds = {v: seeds_of(a, v, t) for v in ("ppo", "ecim")}
        both = sorted(set(seeds["ppo"]) & set(seeds["ecim"]))
        print(f"**{A.TERRAIN_LABEL[t]}**, {a.iterations(t)} iterations; PPO seeds {', '.join(map(str, seeds['ppo']))}, "
              f"ECIM seeds {', '.join(map(str, seeds['ecim']))}; differences paired over seeds "
              f"{', '.join(map(str, both))}\n")
        print("| metric | PPO | ECIM | ECIM − PPO [95 %] | |")
        print("|---|---|---|---|---|")
        for k in KEYS:
            m = A.METRICS[k]
            dt, sign = diff_text(diffs.get((t, k, "ecim - ppo")), m)
            print(f"| {m.label} [{m.unit}] | {cell_text(a, 'ppo', t, k, False)} | {cell_text(a, 'ecim', t, k, False)} "
                  f"| {dt} | {sign} |")
        print()
    for t in a.terrains:
        ablation_table(a, t, diffs)
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "evidence")))
