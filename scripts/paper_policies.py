"""The gait and the falls of every paper-budget policy, and of the policies kept at 500 and 1000 iterations.

    python scripts/paper_policies.py [RESULTS] [--robots 512] [--seconds 20] [--json FILE]

RESULTS (default evidence/paper) holds runs/<variant>/flat/seed<k>/ with policy_it500.pt,
policy_it1000.pt (train --keep-policy-at) and policy.pt (iteration 2000). For each policy present:

* the gait (`ecim_ref.media.gait`): one robot in clean conditions at 1 m/s forward and at a slow
  command (0.3 m/s), `gait.summary`'s figures;
* the falls (`bench.bench_robustness`): `--robots` robots walk `--seconds` on flat ground with commands
  drawn from the run's training ranges and a push of the training's size at the training's interval
  (its config's env.push_interval_s); falls per robot-episode. The target is at most 2 %.

Prints one Markdown table per measurement; --json also writes every figure.
"""
import argparse
import json
import sys
from pathlib import Path

from ecim_ref.config import VARIANTS
from ecim_ref.media import gait as G
from ecim_ref.media.video import env_config_of
from ecim_ref.tools import bench

KEPT = (("policy_it500.pt", 500), ("policy_it1000.pt", 1000), ("policy.pt", None))
COMMANDS = (("1 m/s", (1.0, 0.0, 0.0)), ("0.3 m/s", (0.3, 0.0, 0.0)))
TARGET = 0.02


def policies(results: Path) -> list[tuple[str, Path]]:
    out = []
    for v in VARIANTS:
        for run in sorted((results / "runs" / v / "flat").glob("seed*")):
            for name, it in KEPT:
                if (run / name).is_file():
                    out.append((f"{v} {run.name} at {it or 'the end'}", run / name))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, nargs="?", default=Path("evidence/paper"))
    p.add_argument("--robots", type=int, default=512)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args(argv)
    found = policies(a.results)
    if not found:
        print(f"error: results: no runs/<variant>/flat/seed*/policy*.pt under {a.results}", file=sys.stderr)
        return 2
    if a.robots < 1 or a.seconds <= 0:
        print("error: --robots and --seconds must be positive", file=sys.stderr)
        return 2
    from ecim_ref.evaluate import load_policy
    figures = {}
    for label, path in found:
        rec = figures[label] = {"policy": str(path)}
        for cname, command in COMMANDS:
            try:
                r, _ = G.measure_policy(path, command, level=0, terrain="flat")
                rec[f"gait {cname}"] = G.summary(r)
            except ValueError as e:
                rec[f"gait {cname}"] = {"error": str(e)}
        push = env_config_of(load_policy(path)[1]).push_interval_s
        r = bench.bench_robustness(path, "flat", a.robots, a.seconds, push_interval_s=push, level=0)
        rec["falls"] = {k: r[k] for k in ("falls", "robot_episodes", "fall_rate")} | {"push_interval_s": push}
        print(f"{label}: falls {r['falls']} / {r['robot_episodes']:g} = {r['fall_rate']:.2%}", file=sys.stderr,
              flush=True)
    print(f"Paper-budget policies on flat ground (`python scripts/paper_policies.py {a.results} --robots "
          f"{a.robots} --seconds {a.seconds:g}`)\n")
    print(f"Falls under the training's commands and pushes, {a.robots} robots x {a.seconds:g} s (target at most "
          f"{TARGET:.0%}):\n")
    print("| policy | falls / robot-episodes | fall rate | push every | within the target |\n|---|---|---|---|---|")
    for label, rec in figures.items():
        f = rec["falls"]
        print(f"| {label} | {f['falls']} / {f['robot_episodes']:g} | {f['fall_rate']:.2%} | "
              f"{f['push_interval_s']:g} s | {'yes' if f['fall_rate'] <= TARGET else 'no'} |")
    for cname, _ in COMMANDS:
        print(f"\nGait at {cname} forward, clean conditions, row 0:\n")
        rows = [(label + (f" ({rec[f'gait {cname}']['error']})" if "error" in rec[f"gait {cname}"] else ""),
                 {} if "error" in rec[f"gait {cname}"] else rec[f"gait {cname}"]) for label, rec in figures.items()]
        print("\n".join(G.summary_table(rows)))
    if a.json is not None:
        a.json.write_text(json.dumps(figures, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
