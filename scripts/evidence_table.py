"""The README's headline table: ECIM against PPO per terrain, from a results folder's runs.

    python scripts/evidence_table.py evidence

Per metric: each variant's mean over seeds with its 95 % bootstrap interval, and the paired
difference ECIM - PPO with its interval (`analysis.differences`, the report's own numbers);
"open" where the interval spans zero, "higher" / "lower" where it excludes it.
"""
import sys
from pathlib import Path

from ecim_ref import analysis as A
from ecim_ref.report import cell_text
from ecim_ref.report_runs import load_runs

KEYS = ("reward", "steps_to_r_star", "pitch_rms", "joint_acc_rms_si", "acc_rms_si", "torque_rms_si",
        "vel_error", "distance")


def main(root: Path) -> int:
    try:
        a = A.analyse(load_runs(root))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    diffs = {(d["terrain"], d["metric"]): d for d in A.differences(a) if d["comparison"] == "ecim - ppo"}
    for t in a.terrains:
        if not {"ppo", "ecim"} <= {r.variant for r in a.runs if r.terrain == t}:
            continue
        seeds = {v: sorted(r.seed for r in a.runs if (r.variant, r.terrain) == (v, t)) for v in ("ppo", "ecim")}
        both = sorted(set(seeds["ppo"]) & set(seeds["ecim"]))
        print(f"**{A.TERRAIN_LABEL[t]}**, {a.iterations(t)} iterations; PPO seeds {', '.join(map(str, seeds['ppo']))}, "
              f"ECIM seeds {', '.join(map(str, seeds['ecim']))}; differences paired over seeds "
              f"{', '.join(map(str, both))}\n")
        print("| metric | PPO | ECIM | ECIM − PPO [95 %] | |")
        print("|---|---|---|---|---|")
        for k in KEYS:
            m, d = A.METRICS[k], diffs.get((t, k))
            sf = A.signed(m.fmt)
            if d is None:
                dt, sign = "—", ""
            else:
                dt = f"{d['bound'] if d['bound'] != '=' else ''}{sf.format(d['diff'])} [{sf.format(d['ci_lo'])}, {sf.format(d['ci_hi'])}]"
                sign = "open" if d["ci_lo"] <= 0 <= d["ci_hi"] else ("higher" if d["diff"] > 0 else "lower")
            print(f"| {m.label} [{m.unit}] | {cell_text(a, 'ppo', t, k, False)} | {cell_text(a, 'ecim', t, k, False)} "
                  f"| {dt} | {sign} |")
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "evidence")))
