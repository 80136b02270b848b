"""Falls of every final policy under the training's commands and pushes, on flat and on rough at a middle row.

    python scripts/robustness_table.py RESULTS [--terrains flat,rough] [--robots 128] [--seconds 20] [--only ppo/flat]

For each RESULTS/runs/<variant>/<terrain>/seed<k>/policy.pt, `bench.bench_robustness`: first on flat
with the commands alone (no pushes), then on each of --terrains (rough at its middle row) with a push
of the training's size every 5 s; the robots walk with commands drawn from the run's training ranges
(resampled as in training, the slow ones included); a fall is an episode ended by base contact. Prints
a Markdown table of falls per robot-episode and, over a run's falls on flat (with and without pushes),
the commands they walked: how many at a speed |(vx, vy)| of at least 0.8 m/s, and how many backwards
(vx < 0); of commands drawn uniformly from +-1 m/s, about half are either.
"""
import argparse
import sys
from pathlib import Path

from ecim_ref.tools import bench
from ecim_ref.config import VARIANTS


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path)
    p.add_argument("--terrains", default="flat,rough")
    p.add_argument("--robots", type=int, default=128)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--only", default="", help="only the runs whose <variant>/<terrain>/seed<k> starts with this")
    a = p.parse_args(argv)
    terrains = [t.strip() for t in a.terrains.split(",") if t.strip()]
    runs = sorted(q for v in VARIANTS for q in (a.results / "runs" / v).glob("*/seed*/policy.pt")
                  if str(q.parent.relative_to(a.results / "runs")).startswith(a.only))
    if not runs:
        print(f"error: no runs/<variant>/<terrain>/seed*/policy.pt under {a.results}", file=sys.stderr)
        return 2
    only = f" --only {a.only}" if a.only else ""
    print(f"Falls under training commands and pushes (`python scripts/robustness_table.py {a.results} --terrains "
          f"{a.terrains} --robots {a.robots} --seconds {a.seconds:g}{only}`): {a.robots} robots x {a.seconds:g} s "
          "per cell, a push of up to 1 m/s every 5 s; falls / robot-episodes of 20 s\n")
    print("| run | flat, no pushes (row) | " + " | ".join(f"{t} (row)" for t in terrains)
          + " | flat falls at >= 0.8 m/s | flat falls walking backwards |")
    print("|---|---|" + "---|" * len(terrains) + "---|---|")
    for run in runs:
        cells, fell = [], []
        for t, push in [("flat", None)] + [(t, 5.0) for t in terrains]:
            r = bench.bench_robustness(run, t, a.robots, a.seconds, push_interval_s=push)
            cells.append(f"{r['falls']} / {r['robot_episodes']:g} = {r['fall_rate']:.1%} (row {r['level']})")
            fell += r["fall_commands"] if t == "flat" else []
        fast = sum((vx * vx + vy * vy) ** 0.5 >= 0.8 for vx, vy, _ in fell)
        cells += [f"{fast} of {len(fell)}", f"{sum(vx < 0 for vx, _, _ in fell)} of {len(fell)}"]
        rel = run.parent.relative_to(a.results / "runs")
        print(f"| {rel} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
