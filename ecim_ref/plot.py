"""`python -m ecim_ref plot RUN_DIR --out FILE.png`: the learning curve of one run.

Reads a run directory written by train.py (metrics.csv, and eval.csv when
present) and draws four panels against environment steps: the mean episode
return of the training robots, the mean episode length, the periodic
evaluation's velocity-tracking error and distance walked, and the terrain
level of the curriculum. Reads files only, never a live run.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from .train import atomic_write_bytes


def _read(path: Path) -> dict:
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} has no rows")
    return {k: np.array([float(r[k]) if r.get(k) not in (None, "") else np.nan for r in rows]) for k in rows[0]}


def plot_run(run_dir: Path, out: Path, title: str | None = None) -> Path:
    """Draw the learning curve of `run_dir` into the PNG `out` (written atomically)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    if not (run_dir / "metrics.csv").is_file():
        raise FileNotFoundError(f"no metrics.csv in {run_dir}")
    m = _read(run_dir / "metrics.csv")
    ev = _read(run_dir / "eval.csv") if (run_dir / "eval.csv").is_file() else None
    x = m["env_steps"] / 1e6
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    ax[0, 0].plot(x, m.get("mean_return", x * np.nan), lw=1)
    ax[0, 0].set(title="training episodes: mean return", xlabel="environment steps (M)", ylabel="return")
    ax[0, 1].plot(x, m.get("mean_episode_length", x * np.nan) * 0.02, lw=1)
    ax[0, 1].set(title="training episodes: mean length", xlabel="environment steps (M)", ylabel="seconds (of 20)")
    if ev is not None:
        ex = ev["env_steps"] / 1e6
        ax[1, 0].plot(ex, ev["vel_error"], "o-", label="|v_xy - v_cmd| (m/s)")
        ax[1, 0].plot(ex, ev["yaw_error"], "s-", label="|w_z - w_cmd| (rad/s)")
        ax[1, 0].set(title="evaluation: tracking error (fixed commands)", xlabel="environment steps (M)")
        ax[1, 0].legend()
        ax[1, 1].plot(ex, ev["distance"], "o-", color="C2")
        ax[1, 1].set(title="evaluation: mean distance walked per episode", xlabel="environment steps (M)",
                     ylabel="m")
    else:
        ax[1, 0].plot(x, m.get("terrain_level", x * np.nan))
        ax[1, 0].set(title="terrain level", xlabel="environment steps (M)")
        ax[1, 1].axis("off")
    fig.suptitle(title or str(run_dir))
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out, buf.getvalue())
    return out
