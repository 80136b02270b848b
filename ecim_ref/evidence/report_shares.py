"""The report's "How much of ECIM acts" table: each ECIM variant's component shares, and the weights it ran.

Paper section: Sec. 3 (the three components) and Sec. 3.4's grid search; the paper gives neither the weights
nor how much each component contributes. PAPER_NOTES.md, "How much of ECIM acts", defines the shares:

* int_ext_ratio: sum of the intrinsic rewards over the task's, per rollout (IMDEEM);
* int_adv_var_share: Var(A_int) / Var(A) of the GAE advantages (IMDEEM);
* mcrf_grad_ratio: ||grad L_smooth|| / ||grad L^PPO|| on the actor's mean network (MCRF);
* beta_ratio: beta_t over PPO's entropy coefficient (AECPOM), over the first and the last 100 iterations.

A run's share is its mean over its last LAST iterations; a cell's, the mean over its seeds. Runs logged
before these columns existed get int_ext_ratio from their per-step means (the r_*_mean columns over
mean_return / mean_episode_length, marked "~"), beta_ratio from beta_t and their config's coefficient, and
no advantage or gradient share.
"""
from __future__ import annotations

import math

import numpy as np

LAST = 100
"""Iterations at the end (and, for beta_ratio, at the start) that a run's share averages."""
FIRST_SEARCH_WEIGHTS = dict(beta_max=0.005, eta_icm=0.002, eta_rnd=0.002, eta_cnt=0.0005, lambda_T=0.003,
                            lambda_S=0.015)
"""ECIM's weights in the evidence set's runs, from the first grid search (docs/tuning.md)."""


def weights_label(cfg: dict) -> str:
    """How the report names an ECIM run's weights: "first search", or the weights that differ from it."""
    e = cfg.get("ecim") or {}
    if not e:
        return "—"
    diff = [f"{k}={e[k]:g}" for k, v in FIRST_SEARCH_WEIGHTS.items() if k in e and not math.isclose(e[k], v)]
    if e.get("reward_outlier_sigma", 0.0):
        diff.append(f"outlier clip {e['reward_outlier_sigma']:g} std")
    if e.get("intrinsic_cap", 0.0):
        diff.append(f"bonus cap {e['intrinsic_cap']:g} x task")
    return "first search" if not diff else ", ".join(diff)


def _mean(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def run_shares(run) -> dict:
    """One run's shares (module docstring); `derived` is True where int_ext_ratio came from per-step means."""
    out, derived = {}, False
    n = len(run.rows["iteration"])
    last = slice(max(0, n - LAST), n)
    ratio = run.col("int_ext_ratio")
    if not np.isfinite(ratio).any():
        per_step = run.col("mean_return") / run.col("mean_episode_length")
        intr = sum(np.nan_to_num(run.col(k)) for k in ("r_icm_mean", "r_rnd_mean", "r_cnt_mean"))
        ratio = np.where(per_step > 0, intr / np.where(per_step > 0, per_step, 1.0), np.nan)
        derived = bool((run.config.get("ecim") or {}).get("use_imdeem", False))
    out["int_ext_ratio"] = _mean(ratio[last])
    out["int_adv_var_share"] = _mean(run.col("int_adv_var_share")[last])
    out["mcrf_grad_ratio"] = _mean(run.col("mcrf_grad_ratio")[last])
    beta = run.col("beta_ratio")
    if not np.isfinite(beta).any():
        c = (run.config.get("ppo") or {}).get("entropy_coef", math.nan)
        beta = run.col("beta_t") / c if c else np.full(n, math.nan)
    out["beta_first"], out["beta_last"] = _mean(beta[:LAST]), _mean(beta[last])
    out["derived"] = derived
    return out


def _pct(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{100 * x:.1f} %" if x >= 0.001 else f"{100 * x:.2g} %"


def shares_section(runs) -> list[str]:
    """Markdown lines of the table, one row per ECIM variant and terrain (empty without ECIM runs)."""
    cells = {}
    for r in runs:
        if r.variant != "ppo":
            cells.setdefault((r.variant, r.terrain), []).append(r)
    if not cells:
        return []
    L = ["## How much of ECIM acts", "",
         f"Each component's share in training, the mean over a run's last {LAST} iterations, then over its seeds "
         "(PAPER_NOTES.md, \"How much of ECIM acts\"): the intrinsic rewards against the task's (int/ext; `~`: "
         "from per-step means, in runs logged before the share columns), their share of the advantage variance, "
         "MCRF's gradient against PPO's on the actor, and beta_t against PPO's coefficient over the first and the "
         f"last {LAST} iterations. The floors of an active component (docs/tuning_protocol.md): int/ext >= 5 %, "
         "beta_max above PPO's coefficient, MCRF gradient ratio >= 10 %.", "",
         "| variant | terrain | weights | seeds | int/ext | int. adv. var. | MCRF grad. | beta / PPO's (first, last) |",
         "|---|---|---|---|---|---|---|---|"]
    for (v, t), cell in cells.items():
        sh = [run_shares(r) for r in cell]
        m = {k: float(np.nanmean([s[k] for s in sh])) if any(math.isfinite(s[k]) for s in sh) else math.nan
             for k in ("int_ext_ratio", "int_adv_var_share", "mcrf_grad_ratio", "beta_first", "beta_last")}
        tilde = "~" if any(s["derived"] for s in sh) else ""
        beta = "—" if not math.isfinite(m["beta_first"]) else f"{m['beta_first']:.2f}, {m['beta_last']:.2f}"
        L.append(f"| {v} | {t} | {weights_label(cell[0].config)} | {len(cell)} | {tilde}{_pct(m['int_ext_ratio'])} | "
                 f"{_pct(m['int_adv_var_share'])} | {_pct(m['mcrf_grad_ratio'])} | {beta} |")
    return L + [""]
