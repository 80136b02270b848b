"""Figs. 5-9 of the paper from `analysis.Analysis`: PNG bytes, no files.

Paper section
-------------
Sec. 4.3: Fig. 5 (average reward curves, six terrains), Fig. 6 (reward
heatmaps over training steps), Fig. 7 (pitch angle), Fig. 8 (joint
acceleration) and Fig. 9 (torque), each PPO against ECIM on the six terrains.
`report.build_report` writes them to OUT/figures/ and links them in report.md.

What the paper leaves open and what we chose
--------------------------------------------
* The .tex has empty image slots, so axes, units and smoothing are unknown;
  the figures are "Fig. N-like" and carry every variant present, not only
  PPO and ECIM, one panel per terrain present (3 columns).
* Fig. 5, the learning curves: the evaluation reward (eq. (17) over the
  fixed-row evaluation episode, eval.csv) against env steps, never the
  training episodes' return (under the curriculum a faster learner is moved
  to harder rows and logs less). Line: mean over seeds, aligned on the
  evaluation's iteration; band: min..max over the seeds (with one seed, the
  line alone); dashed: the terrain's R*.
* Fig. 6: the paper puts training steps on the vertical axis and "different
  colours" per algorithm; we draw one row per variant and up to 20 columns
  of training progress (% of iterations), each the mean evaluation reward
  over seeds and over the column's evaluations; grey = no evaluation there.
* terrain_level.png (not in the paper): the curriculum's mean terrain level
  of the training robots (metrics.csv), the headline figure on terrains where
  the curriculum promotes (the medium and complex ones: flat ground's rows
  are one plane, so it has no panel); drawn when the runs log it.
* Figs. 7-9: the periodic deterministic evaluations (eval.csv, every
  `eval_every` iterations and at the end), not the training rollouts: pitch
  RMS in rad (eq. (23)), joint-acceleration RMS in rad/s^2 (eq. (20), the
  quantity Fig. 8's caption names) and torque RMS in N*m (eq. (25)).
* Matplotlib's object API with the Agg canvas (no pyplot state), 100 dpi,
  no "Software" PNG metadata, so identical runs give byte-identical PNGs.

References
----------
Gong et al., ECIM paper, Sec. 4.3 and Figs. 5-9
(arXiv 2512.06486); Matplotlib, "Figure" and "savefig"
API reference.
"""
from __future__ import annotations

import io
import math
import textwrap
import warnings

import numpy as np

from .analysis import CURRICULUM_TERRAINS, TERRAIN_LABEL, Analysis
from ..config import VARIANTS

COLORS = dict(zip(VARIANTS, ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple")))
CURVES = (("fig7_pitch_rms.png", "pitch_rms", "pitch RMS [rad]", "Fig. 7-like: pitch RMS over training"),
          ("fig8_joint_acc_rms.png", "joint_acc_rms_si", "joint acceleration RMS [rad/s²]",
           "Fig. 8-like: joint-acceleration RMS (eq. 20) over training"),
          ("fig9_torque_rms.png", "torque_rms_si", "torque RMS [N·m]", "Fig. 9-like: torque RMS over training"))


def _grid(a: Analysis, title: str, terrains: tuple | None = None):
    from matplotlib.figure import Figure
    terrains = a.terrains if terrains is None else terrains
    n = len(terrains)
    nc = min(3, n)
    nr = -(-n // nc)
    fig = Figure(figsize=(4.8 * nc, 3.5 * nr + 0.5), layout="constrained")
    axes = fig.subplots(nr, nc, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(textwrap.fill(title, width=48 * nc), fontsize=10)  # wrapped to the figure's width
    return fig, dict(zip(terrains, axes))


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    return buf.getvalue()


def _over_seeds(a: Analysis, v: str, t: str, get):
    """x, mean, min, max over seeds of get(run) -> (x, y), aligned on the x values."""
    xy = [get(r) for r in a.runs if (r.variant, r.terrain) == (v, t)]
    xy = [(np.asarray(x, float), np.asarray(y, float)) for x, y in xy if len(x)]
    if not xy:
        return None
    X = np.unique(np.concatenate([x[np.isfinite(x)] for x, _ in xy]))
    Y = np.full((len(xy), len(X)), np.nan)
    for i, (x, y) in enumerate(xy):
        ok = np.isfinite(x)
        Y[i, np.searchsorted(X, x[ok])] = y[ok]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        m, lo, hi = np.nanmean(Y, 0), np.nanmin(Y, 0), np.nanmax(Y, 0)
    ok = np.isfinite(m)
    return X[ok], m[ok], lo[ok], hi[ok], len(xy)


def _curves(a: Analysis, title: str, ylabel: str, get, r_star: bool = False, terrains: tuple | None = None) -> bytes:
    fig, axes = _grid(a, title + " (line: mean over seeds; band: min..max over seeds)", terrains)
    for t, ax in axes.items():
        drawn = 0
        for v in a.variants:
            s = _over_seeds(a, v, t, get)
            if s is None or not len(s[0]):
                continue
            x, m, lo, hi, n = s
            ax.plot(x, m, color=COLORS[v], marker="o" if len(x) < 8 else None, ms=3,
                    label=f"{v} ({n} seed{'s' if n > 1 else ''})")
            if n > 1:
                ax.fill_between(x, lo, hi, color=COLORS[v], alpha=0.2, lw=0)
            drawn += 1
        if r_star and drawn and np.isfinite(a.r_star.get(t, math.nan)):
            ax.axhline(a.r_star[t], color="grey", ls="--", lw=1, label=f"R* = {a.r_star[t]:.3g}")
        ax.set(title=TERRAIN_LABEL[t], xlabel="environment steps", ylabel=ylabel)
        ax.grid(alpha=0.3)
        if drawn:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
    return _png(fig)


def _heatmaps(a: Analysis, bins: int = 20) -> bytes:
    import matplotlib
    fig, axes = _grid(a, "Fig. 6-like: evaluation reward over training progress "
                         "(mean over seeds; grey: no evaluation)")
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="lightgrey")
    for t, ax in axes.items():
        n_it = a.iterations(t)
        B = max(1, min(bins, n_it))
        mat = np.full((len(a.variants), B), np.nan)
        for i, v in enumerate(a.variants):
            s = _over_seeds(a, v, t, lambda r: (r.ev("iteration"), r.ev("reward")))
            if s is None:
                continue
            idx = np.minimum(((s[0] - 1) * B // n_it).astype(int), B - 1)
            for b in range(B):
                if (idx == b).any():
                    mat[i, b] = s[1][idx == b].mean()
        fin = mat[np.isfinite(mat)]
        im = ax.imshow(np.ma.masked_invalid(mat), aspect="auto", cmap=cmap, interpolation="nearest",
                       extent=(0, 100, len(a.variants) - 0.5, -0.5),
                       vmin=fin.min() if fin.size else 0, vmax=fin.max() if fin.size else 1)
        ax.set(title=TERRAIN_LABEL[t], xlabel="training progress [% of iterations]", yticks=range(len(a.variants)))
        ax.set_yticklabels(a.variants, fontsize=7)
        fig.colorbar(im, ax=ax, label="evaluation reward")
        if not fin.size:
            ax.text(50, (len(a.variants) - 1) / 2, "no evaluations", ha="center", va="center")
    return _png(fig)


def figures(a: Analysis) -> dict:
    """name -> PNG bytes of Figs. 5-9 (and the terrain level, when logged)."""
    out = {"fig5_reward_curves.png": _curves(
        a, "Fig. 5-like: learning curves, evaluation reward (eq. 17)", "evaluation reward",
        lambda r: (r.ev("env_steps"), r.ev("reward")), r_star=True),
        "fig6_reward_heatmaps.png": _heatmaps(a)}
    for name, key, ylabel, title in CURVES:
        out[name] = _curves(a, title + " (evaluations)", ylabel, lambda r, k=key: (r.ev("env_steps"), r.ev(k)))
    levelled = tuple(t for t in a.terrains if t in CURRICULUM_TERRAINS)  # flat's rows are one plane
    if any(np.isfinite(r.col("terrain_level")).any() for r in a.runs if r.terrain in levelled):
        out["terrain_level.png"] = _curves(a, "Curriculum: mean terrain level of the training robots",
                                           "terrain level (row)",
                                           lambda r: (r.col("env_steps"), r.col("terrain_level")), terrains=levelled)
    return out
