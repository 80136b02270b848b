"""The status table of a results folder's runs, for evidence/README.md.

    python scripts/evidence_status.py evidence

One row per run folder RESULTS/runs/<variant>/<terrain>/seed<k>: done (every planned iteration
logged, with the slim policy.pt) or partial (iterations logged, and whether a checkpoint.pt is
there to resume from); wall time (the sum of timing.csv's collect, learn and evaluation seconds:
run setup and checkpoint writes not counted; other work beside a run makes it longer); the commit
it started at (config.json `code`, with `+` if it was resumed at another, `dirty` if the package
differed from it); the machine (config.json `code.machine`: MuJoCo's version, whose height-field
contact differs between 4.1.0 and 4.2.0, and torch's CPU level where recorded; a resume on another
machine adds it with the first iteration it made, from config.json `resumed`); the last
evaluation's reward, distance and falls (eval.csv).
"""
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ecim_ref.files import read_csv  # noqa: E402


def rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    return read_csv(path)


def _built(m: dict | None) -> str:
    m = m or {}
    return f"MuJoCo {m.get('mujoco', '?')}" + (f", {m['torch_cpu']}" if m.get("torch_cpu") else "")


def status(run: Path) -> str:
    cfg = json.loads((run / "config.json").read_text())
    planned = cfg["resolved_budget"]["iterations"]
    done = len(rows(run / "metrics.csv"))
    if done >= planned and (run / "policy.pt").is_file():
        state = f"done ({planned} iterations)"
    else:
        state = f"partial ({done}/{planned}; " + ("resumes from its checkpoint.pt)" if (run / "checkpoint.pt").is_file()
                                                  else "no checkpoint)")
    secs = sum(float(r["collect_s"] or 0) + float(r["learn_s"] or 0) + float(r.get("eval_s") or 0)
               for r in rows(run / "timing.csv"))
    code = cfg.get("code") or {}
    commit = (code.get("commit") or "?")[:7] + (" dirty" if code.get("dirty") else "")
    if any((r.get("commit") or "")[:7] != commit[:7] for r in cfg.get("resumed") or []):
        commit += " +"
    built = now = _built(code.get("machine"))
    for r in cfg.get("resumed") or []:  # a resume on another machine type or build: from which iteration
        if r.get("machine") and _built(r["machine"]) != now:
            now = _built(r["machine"])
            built += f"; from iteration {int(r['iteration']) + 1}: {now}"
    ev = rows(run / "eval.csv")
    last = (f"{float(ev[-1]['reward']):.2f}, {float(ev[-1]['distance']):.2f} m, {int(float(ev[-1]['falls']))}"
            if ev else "—")
    name = "/".join(run.parts[-3:])
    return f"| {name} | {state} | {secs / 60:.1f} min | {commit} | {built} | {last} |"


def main(root: Path) -> int:
    runs = sorted((root / "runs").glob("*/*/seed*/config.json"))
    if not runs:
        print(f"error: no runs/<variant>/<terrain>/seed<k>/config.json under {root}", file=sys.stderr)
        return 2
    print("| run | state | wall time | commit | built with | last evaluation: reward, distance, falls |")
    print("|---|---|---|---|---|---|")
    for c in runs:
        print(status(c.parent))
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "evidence")))
