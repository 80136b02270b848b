"""The curriculum's mean row over training of several runs, side by side, each labelled with its ground.

    python scripts/level_curves.py RUN_DIR [RUN_DIR ...] --out FILE.png [--last 100]

Reads each RUN_DIR's metrics.csv (`terrain_level`: the training robots' mean curriculum row after each
iteration) and config.json (its terrain and grid, `report_runs.grid_text`: a config.json without the
border field ran on 10 x 4 tiles inside 5 m), draws the rows against iterations in one figure and prints,
per run, the mean row over its last `--last` iterations (the figure the stepping-stones target is read
from). Reads files only. Not part of the paper.
"""
from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def curve(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(iterations, terrain_level) of a run's metrics.csv."""
    from ecim_ref.files import read_numbers
    rows = read_numbers(run_dir / "metrics.csv")
    if not rows or "terrain_level" not in rows[0]:
        raise ValueError(f"{run_dir / 'metrics.csv'} has no terrain_level column")
    return np.array([r["iteration"] for r in rows]), np.array([r["terrain_level"] for r in rows])


def main(argv=None) -> int:
    from ecim_ref.arguments import OneLineParser, positive_int
    from ecim_ref.evidence.report_runs import grid_text
    from ecim_ref.files import atomic_write_bytes
    p = OneLineParser(prog="level_curves.py", description=__doc__.split("\n")[0])
    p.add_argument("runs", type=Path, nargs="+", metavar="RUN_DIR")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--last", type=positive_int, default=100)
    a = p.parse_args(argv)
    for r in a.runs:
        if not (r / "metrics.csv").is_file() or not (r / "config.json").is_file():
            p.error(f"RUN_DIR: no metrics.csv and config.json in {r}")
    if not a.out.parent.is_dir():
        p.error(f"--out: no folder {a.out.parent}")
    from matplotlib.figure import Figure
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for r in a.runs:
        cfg = json.loads((r / "config.json").read_text())
        it, level = curve(r)
        label = f"{cfg.get('variant')} {cfg.get('terrain')} seed {cfg.get('seed')}: {grid_text(cfg.get('terrain', '?'), cfg.get('env'))}"
        last = float(np.mean(level[-a.last:]))
        print(f"{r}: {label}; {len(it)} iterations, mean row over the last {min(a.last, len(it))}: {last:.2f}")
        ax.plot(it, level, lw=1, label=f"{label} (last {a.last}: {last:.2f})")
    ax.set(xlabel="iteration", ylabel="mean curriculum row of the training robots")
    ax.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    atomic_write_bytes(a.out, buf.getvalue())
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
