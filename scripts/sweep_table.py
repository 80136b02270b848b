"""One Markdown table of every grid-search point under a sweep folder (all stages of
scripts/sweep_flat.sh), with the stage each belongs to and whether it finished.

    python scripts/sweep_table.py evidence/sweep > evidence/sweep/table.md

The ranking column is the sweep's own (`sweep.final_evaluation`: the final fixed-row evaluation
return; none for a partial point); "last 3" is the mean of the last three evaluations, to show how much one evaluation
moves; the base point of stages imdeem and mcrf is stage aecpom's beta_max 0.005 run.
"""
import json
import math
import sys
from pathlib import Path

from ecim_ref.evidence import sweep as SW
from ecim_ref.files import read_csv


def fmt(x, f="{:.3g}"):
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f.format(x)


def main(root: Path) -> int:
    if not root.is_dir():
        print(f"error: no folder {root}", file=sys.stderr)
        return 2
    rows = []
    for stage in sorted(p for p in root.iterdir() if (p / "runs").is_dir()):
        for run in sorted(p for p in (stage / "runs").iterdir() if (p / "config.json").is_file()):
            cfg = json.loads((run / "config.json").read_text())
            ev = read_csv(run / "eval.csv")
            its = len((run / "metrics.csv").read_text().splitlines()) - 1
            done = (run / "policy.pt").is_file() and its >= cfg["resolved_budget"]["iterations"]
            e, t = SW.final_evaluation(run), SW.final_training(run)
            last3 = [float(r["reward"]) for r in ev[-3:]]
            rows.append([stage.name, run.name, cfg["variant"], f"{its}" + ("" if done else " (partial)"),
                         fmt(e["reward"] if done else None, "{:.2f}"), fmt(sum(last3) / len(last3) if last3 else None, "{:.2f}"),
                         fmt(e["pitch_rms"]), fmt(e["joint_acc_rms_si"]), fmt(e["torque_rms_si"]),
                         fmt(t["action_std"]), fmt(t["beta_t"]), cfg.get("code", {}).get("commit", "?")[:7]])
    head = ["stage", "point", "variant", "iterations", "eval reward", "last 3 evals", "pitch RMS (rad)",
            "joint acc RMS (rad/s^2)", "torque RMS (N m)", "action std", "beta_t", "commit"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        print("| " + " | ".join(r) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "evidence/sweep")))
