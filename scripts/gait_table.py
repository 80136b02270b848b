"""Every final policy's gait on one terrain, in one table (`ecim_ref.media.gait`'s figures, summarised).

    python scripts/gait_table.py RESULTS [--terrain flat] [--command 1,0,0] [--level 0] [--diagrams DIR]

For each run folder RESULTS/runs/<variant>/<terrain>/seed<k> with a policy.pt: the deterministic
policy walks one robot at the command in clean conditions on its own plant (1 s settling, 6 s
measured at every physics step, terrain row --level, seed 0), and a row gives `gait.summary`'s
figures: base height, mean roll, the most time any joint spends at a stop, the median slip per
stance and in the first 60 ms (pooled over the feet), the most contacts per second of any foot and
the largest share of a foot's contacts after gaps <= 20 ms (by the touch sensor and, 1 mm up, by geometry), the deepest penetration (p95), the
mean duty, and the diagonal contact correlations (+1 a clean trot; "—" where a foot never changed
contact). A policy whose robot falls gets a row saying so. --diagrams DIR also draws each run's
contacts over 2 s (DIR/<variant>_<terrain>_<seed>.png).
"""
import argparse
import sys
from pathlib import Path

from ecim_ref.media import gait as G
from ecim_ref.arguments import command_arg
from ecim_ref.config import VARIANTS
from ecim_ref.files import atomic_write_bytes


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path)
    p.add_argument("--terrain", default="flat")
    p.add_argument("--command", default="1,0,0")
    p.add_argument("--level", type=int, default=0)
    p.add_argument("--diagrams", type=Path, default=None)
    a = p.parse_args(argv)
    try:
        command = command_arg(a.command)
    except argparse.ArgumentTypeError as e:
        print(f"error: --command: {e}", file=sys.stderr)
        return 2
    if a.diagrams is not None:
        try:
            a.diagrams.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            print(f"error: --diagrams: cannot make the folder {a.diagrams}: {e.strerror}", file=sys.stderr)
            return 2
    rows = []
    for v in VARIANTS:
        for run in sorted((a.results / "runs" / v / a.terrain).glob("seed*/policy.pt")):
            name = f"{v} {run.parent.name}"
            try:
                r, C = G.measure_policy(run, command, level=a.level, terrain=a.terrain)
            except ValueError as e:
                rows.append((f"{name} ({e})", {}))
                continue
            rows.append((name, G.summary(r)))
            if a.diagrams is not None:
                atomic_write_bytes(a.diagrams / f"{v}_{a.terrain}_{run.parent.name}.png",
                                   G.contact_diagram(C, r["physics_dt"], f"{v} {a.terrain} {run.parent.name}"))
    if not rows:
        print(f"error: no runs/<variant>/{a.terrain}/seed*/policy.pt under {a.results}", file=sys.stderr)
        return 2
    print(f"Gaits at the command {command} on {a.terrain}, row {a.level} (`python scripts/gait_table.py "
          f"{a.results} --terrain {a.terrain} --command {a.command} --level {a.level}`)\n")
    print("\n".join(G.summary_table(rows)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
