"""`python -m ecim_ref plot RUN_DIR --out FILE.png`: the learning curve of one run.

Reads a run directory written by train.py (metrics.csv, and eval.csv when
present) and draws four panels against environment steps: the episode return
of the periodic fixed-row evaluations (the one the report uses) beside that
of the training robots (whose rows the curriculum changes), the mean episode length, the periodic
evaluation's velocity-tracking error and distance walked, and the terrain
level of the curriculum. Reads files only, never a live run; imports neither
torch nor MuJoCo (files through `files.py`, Matplotlib's object API).
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from ..files import atomic_write_bytes, read_numbers


def _read(path: Path) -> dict:
    """column -> float array of a run's CSV (empty or non-numeric cells NaN)."""
    rows = read_numbers(path)
    return {k: np.array([r.get(k, math.nan) for r in rows]) for k in rows[0]}


def plot_run(run_dir: Path, out: Path, title: str | None = None) -> Path:
    """Draw the learning curve of `run_dir` into the PNG `out` (written atomically)."""
    from matplotlib.figure import Figure

    run_dir = Path(run_dir)
    if not (run_dir / "metrics.csv").is_file():
        raise ValueError(f"no metrics.csv in {run_dir}")
    m = _read(run_dir / "metrics.csv")
    ev = _read(run_dir / "eval.csv") if (run_dir / "eval.csv").is_file() else None
    if "env_steps" not in m or (ev is not None and "env_steps" not in ev):
        raise ValueError(f"no env_steps column in {run_dir}'s metrics.csv or eval.csv")
    x = m["env_steps"] / 1e6
    nan = x * np.nan
    fig = Figure(figsize=(11, 7))
    ax = fig.subplots(2, 2)
    ax[0, 0].plot(x, m.get("mean_return", nan), lw=1, color="0.6", label="training episodes (curriculum rows)")
    if ev is not None:
        ax[0, 0].plot(ev["env_steps"] / 1e6, ev.get("reward", ev["env_steps"] * np.nan), "o-", color="C0",
                      label="evaluation (fixed rows, eq. 17)")
    ax[0, 0].set(title="episode return", xlabel="environment steps (M)", ylabel="return")
    ax[0, 0].legend(fontsize=8)
    ax[0, 1].plot(x, m.get("mean_episode_length", nan) * 0.02, lw=1)
    ax[0, 1].set(title="training episodes: mean length", xlabel="environment steps (M)", ylabel="seconds (of 20)")
    if ev is not None:
        ex = ev["env_steps"] / 1e6
        ax[1, 0].plot(ex, ev.get("vel_error", ex * np.nan), "o-", label="|v_xy - v_cmd| (m/s)")
        ax[1, 0].plot(ex, ev.get("yaw_error", ex * np.nan), "s-", label="|w_z - w_cmd| (rad/s)")
        ax[1, 0].set(title="evaluation: tracking error (fixed commands)", xlabel="environment steps (M)")
        ax[1, 0].legend()
        ax[1, 1].plot(ex, ev.get("distance", ex * np.nan), "o-", color="C2")
        ax[1, 1].set(title="evaluation: mean distance walked per episode", xlabel="environment steps (M)",
                     ylabel="m")
    else:
        ax[1, 0].plot(x, m.get("terrain_level", nan))
        ax[1, 0].set(title="terrain level", xlabel="environment steps (M)")
        ax[1, 1].axis("off")
    fig.suptitle(title or str(run_dir))
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out, buf.getvalue())
    except OSError as e:
        raise ValueError(f"cannot write {out}: {e.strerror or e}") from None
    return out
