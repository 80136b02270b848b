"""Evaluation metrics of ECIM (episode reward, stability, smoothness, effort,
learning speed and the ablation statistics).

Paper section
-------------
Sec. 4.2 "Evaluation Metrics", eqs. (17)-(26); used by Tables 2-9 and
Figs. 5-9 (Sec. 4.3-4.4).

Key equations
-------------
(17) R = sum_{t=1}^{T} r_t                                  episode_reward
(18) omega_t = [w_x, w_y, w_z]_t  (base angular velocity)   input layout
(19) L_ang-xy = sum_{t=1}^{N} (w_x,t^2 + w_y,t^2)           angular_velocity_loss
(20) a_t = (qdot_t - qdot_{t-1}) / dt                       joint_acceleration
(21) tau_t = [tau_1,t ... tau_n,t]^T                        input layout
(22) Steps-to-R* = min{N | (1/K) sum_{i=N-K+1}^{N} R_i >= R*} steps_to_r_star
(23) Pitch RMS = sqrt((1/T) sum_t theta_t^2)                pitch_rms
(24) Acc RMS = sqrt((1/T) sum_t ||a_t||^2), a_t = base linear acceleration
(25) Torque RMS = sqrt((1/(T J)) sum_t sum_j tau_{t,j}^2)   torque_rms
(26) AG = (1/E) sum_e (M_full,e - M_minus-m,e)              attribution_gain

Array layout: the time axis is axis 0; vector quantities (joints, xyz) have
their components on the last axis; any axes in between (e.g. environments)
are batch axes and are kept, so a [T, E, 12] torque array gives [E] values.

What the paper leaves open and what we chose
--------------------------------------------
* Units. Tables 3-7 give Torque RMS 0.06-0.12 and Acc RMS 0.05-0.09; neither
  can be N*m or m/s^2 for a ~50 kg ANYmal C.  We report SI values *and*
  normalised ones: torque / 80 N*m (ANYmal C's actuator limit; in ecim_ref:
  the forcerange of anymal/anymal_c.xml) and base acceleration / g.  The normalised values are
  the ones placed beside the paper's numbers (PAPER_COMPARABLE); the SI values
  go in their own columns.  Pitch is in radians (0.05-0.09 rad = 3-5 deg is
  plausible as printed).
* "Acc RMS": eq. (24)'s text says the body's linear acceleration; we follow
  it (base_lin_acc, kinematic acceleration without gravity) and report the
  joint-acceleration RMS of eq. (20) separately (joint_acc_rms), which is what
  Table 2's "Joint Acceleration RMS" row and Fig. 8 name.
* Joint-acceleration RMS is not defined in the paper; we use the per-joint
  RMS over T*J entries, like eq. (25).  Eq. (20) needs qdot_{t-1}, so a
  T-step velocity record yields T-1 accelerations.
* Steps-to-R*: eq. (22) indexes training episodes, the text says "environment
  interaction steps", the tables (~800-1400 against 2000 iterations) fit
  iterations.  We count the index N (1-based) of whatever sequence is passed,
  and map it through an optional x axis (environment steps, iterations).  The
  window needs K values, so N >= K.  R* is "e.g. 90 % of the optimal policy's
  average return": we use 90 % of the best final return among the variants on
  that terrain (r_star_from_finals).
* AG sign: eq. (26) is full minus ablated, so for lower-is-better metrics a
  useful module has a negative AG; Table 8 follows this, all 12 checkable
  entries (in ecim_ref: evidence/paper_audit.py recomputes them).
* Cross-terrain Std (Table 9): the population std (ddof=0) over the six
  terrains reproduces all 20 checkable entries of Table 9 from Tables 3-7;
  ddof=1 does not.  ddof=0 is the default.

References
----------
Gong et al., "Entropy-Controlled Intrinsic Motivation RL for Quadruped
Robot Locomotion in Complex Terrains", Sec. 4.2.  Rudin et al., "Learning to
walk in minutes using massively parallel deep RL", CoRL 2021 (legged_gym).
"""
from __future__ import annotations

import numpy as np

TORQUE_LIMIT = 80.0  # N*m, ANYmal C actuator limit (anymal/anymal_c.xml forcerange)
GRAVITY = 9.81  # m/s^2, scale for normalised base acceleration

SERIES = {"reward": "[T]", "pitch": "[T]", "torques": "[T, 12]", "joint_vel": "[T, 12]", "joint_acc": "[T, 12]",
          "base_ang_vel": "[T, 3]", "base_lin_acc": "[T, 3]"}
"""The time series summarize_episode reads, and the shape of each (optional env axes before the last)."""

# Paper table row -> summarize_episode key placed beside the paper's value.
PAPER_COMPARABLE = {
    "Pitch RMS": "pitch_rms",
    "Acc RMS": "acc_rms_norm",
    "Torque RMS": "torque_rms_norm",
}


def _arr(x, fn: str = "metrics", expected: str = "[T, ...]", ndim: int = 1, last: int | None = None) -> np.ndarray:
    """x as float64, or a ValueError naming the shape `fn` expects: at least `ndim` axes, the time
    axis first, and `last` components on the last axis where given."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim < max(ndim, 1) or (last is not None and a.shape[-1] != last):
        raise ValueError(f"{fn}: expected {expected}; got shape {a.shape}")
    return a


def episode_reward(rewards) -> np.ndarray | float:
    """Episode reward, eq. (17): R = sum_{t=1}^{T} r_t over the time axis."""
    r = _arr(rewards, "episode_reward", "rewards [T, ...]")
    return r.sum(axis=0)  # R = sum_t r_t


def angular_velocity_loss(omega) -> np.ndarray | float:
    """Angular-velocity loss L_ang-xy, eq. (19), of base angular velocities
    omega [T, ..., 3] laid out as eq. (18): (w_x roll, w_y pitch, w_z yaw)."""
    w = _arr(omega, "angular_velocity_loss", "omega [T, ..., 3] (w_x, w_y, w_z)", ndim=2, last=3)
    return (w[..., 0] ** 2 + w[..., 1] ** 2).sum(axis=0)  # sum_t w_x^2 + w_y^2


def joint_acceleration(qdot, dt: float) -> np.ndarray:
    """Joint acceleration by finite difference, eq. (20), of joint velocities
    qdot [T, ..., J]; returns [T-1, ..., J] (a_t needs qdot_{t-1})."""
    v = _arr(qdot, "joint_acceleration", "qdot [T, ..., J]", ndim=2)
    if dt <= 0:
        raise ValueError("dt must be positive")
    return (v[1:] - v[:-1]) / dt  # a_t = (qdot_t - qdot_{t-1}) / dt


def base_acceleration(v, dt: float) -> np.ndarray:
    """The base's kinematic linear acceleration that eq. (24) takes the RMS of, by finite
    difference of its world-frame velocities v [T, ..., 3]; returns [T-1, ..., 3]."""
    x = _arr(v, "base_acceleration", "v [T, ..., 3]", ndim=2, last=3)
    if dt <= 0:
        raise ValueError("dt must be positive")
    return (x[1:] - x[:-1]) / dt  # a_t = (v_t - v_{t-1}) / dt


def _rms_over_time_and_components(x: np.ndarray) -> np.ndarray | float:
    # sqrt( 1/(T*J) sum_t sum_j x_tj^2 ): mean over axis 0 and the last axis
    return np.sqrt(np.mean(x ** 2, axis=(0, x.ndim - 1)))


def joint_acc_rms(acc) -> np.ndarray | float:
    """RMS of joint accelerations [T, ..., J] over time and joints (eq. (20)
    accelerations, aggregated like eq. (25); the paper gives no formula)."""
    a = _arr(acc, "joint_acc_rms", "acc [T, ..., J]", ndim=2)
    return _rms_over_time_and_components(a)  # sqrt(1/(T J) sum a_tj^2)


def torque_rms(tau) -> np.ndarray | float:
    """Torque RMS, eq. (25), of joint torques tau [T, ..., J] (eq. (21))."""
    t = _arr(tau, "torque_rms", "tau [T, ..., J]", ndim=2)
    return _rms_over_time_and_components(t)  # sqrt(1/(T J) sum tau_tj^2)


def pitch_rms(theta) -> np.ndarray | float:
    """Pitch RMS, eq. (23), of base pitch angles theta [T, ...] (rad)."""
    th = _arr(theta, "pitch_rms", "theta [T, ...]")
    return np.sqrt(np.mean(th ** 2, axis=0))  # sqrt(1/T sum_t theta_t^2)


def acc_rms(a) -> np.ndarray | float:
    """Acc RMS, eq. (24), of base linear accelerations a [T, ..., 3]; a_t is
    the kinematic acceleration (subtract gravity from IMU specific force)."""
    x = _arr(a, "acc_rms", "a [T, ..., 3]", ndim=2, last=3)
    sq_norm = np.sum(x ** 2, axis=-1)  # ||a_t||^2
    return np.sqrt(np.mean(sq_norm, axis=0))  # sqrt(1/T sum_t ||a_t||^2)


def normalised_torque(tau, limit: float = TORQUE_LIMIT) -> np.ndarray:
    """Torques as a fraction of the actuator limit (default 80 N*m): the scale
    we put beside the paper's Torque RMS (eq. (25)) values."""
    return _arr(tau, "normalised_torque", "tau [T, ..., J]") / float(limit)  # tau / tau_max


def normalised_acc(a, g: float = GRAVITY) -> np.ndarray:
    """Base linear acceleration in units of g, beside the paper's Acc RMS
    (eq. (24)) values."""
    return _arr(a, "normalised_acc", "a [T, ..., 3]") / float(g)  # a / g


def steps_to_r_star(returns, r_star: float, K: int = 1, x=None, never=None):
    """Steps-to-R*, eq. (22): the smallest N (1-based, N >= K) such that the
    mean of R_{N-K+1..N} is >= r_star.  With an x axis (e.g. environment steps
    or iterations per entry of `returns`) return x[N-1] instead of N.
    Returns `never` (default None; pass np.nan for tables) if never reached.
    """
    r = np.asarray(returns, dtype=np.float64)
    if r.ndim != 1:
        raise ValueError(f"steps_to_r_star: expected returns [n], the sequence R_1..R_n; got shape {r.shape}")
    K = int(K)
    if K < 1:
        raise ValueError("K must be >= 1")
    if x is not None and len(x) != len(r):
        raise ValueError(f"steps_to_r_star: expected x [{len(r)}], one entry per return; got {len(x)} entries")
    if len(r) < K:
        return never
    windows = np.lib.stride_tricks.sliding_window_view(r, K)
    means = windows.mean(axis=1)  # (1/K) sum_{i=N-K+1}^{N} R_i, N = K..n
    hits = np.flatnonzero(means >= r_star)  # NaN compares False
    if hits.size == 0:
        return never
    n = int(hits[0]) + K  # min N, 1-based
    return n if x is None else x[n - 1]


def r_star_from_finals(final_returns_by_variant, fraction: float = 0.9) -> float:
    """Target R* for eq. (22): `fraction` (0.9) of the best final return among
    the variants on one terrain.  Values may be scalars or arrays (averaged).
    For a non-positive best we use best - (1-fraction)*|best| (same as
    fraction*best when best > 0, and still below the best when it is not)."""
    vals = final_returns_by_variant
    if isinstance(vals, dict):
        vals = list(vals.values())
    finals = [float(np.mean(np.asarray(v, dtype=np.float64))) for v in vals]
    if not finals:
        raise ValueError("no variants given")
    best = max(finals)
    return best - (1.0 - fraction) * abs(best)  # = fraction * best if best > 0


def attribution_gain(M_full, M_minus, axis: int = 0) -> np.ndarray | float:
    """Attribution Gain, eq. (26): mean over environments (axis) of
    M_full,e - M_minus-m,e.  Negative AG on a lower-is-better metric means the
    module m helps."""
    f = np.asarray(M_full, dtype=np.float64)
    m = np.asarray(M_minus, dtype=np.float64)
    if f.shape != m.shape:
        raise ValueError(f"attribution_gain: expected M_full and M_minus of one shape, [E, ...]; got {f.shape} and "
                         f"{m.shape}")
    return np.mean(f - m, axis=axis)  # (1/E) sum_e (M_full,e - M_minus,e)


def cross_terrain_std(values, ddof: int = 0, axis: int = 0) -> np.ndarray | float:
    """Std of a metric over environments (Table 9).  ddof=0 (population std)
    reproduces Table 9 from Tables 3-7; ddof=1 does not."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 0:
        raise ValueError(f"cross_terrain_std: expected values [E, ...], one per environment; got shape {v.shape}")
    return np.std(v, axis=axis, ddof=ddof)  # sqrt(1/(E-ddof) sum (M_e - mean)^2)


def summarize_episode(info_arrays: dict, dt: float, torque_limit: float = TORQUE_LIMIT,
                      g: float = GRAVITY) -> dict:
    """All per-episode metrics, eqs. (17), (19), (20), (23)-(25), in SI and
    normalised forms.  info_arrays keys (time axis first, optional env axes):
    torques [T,12] (N*m), joint_vel [T,12] (rad/s), joint_acc [T,12]
    (optional, rad/s^2; else eq. (20) from joint_vel with dt), base_ang_vel
    [T,3] (rad/s), base_lin_acc [T,3] (m/s^2, gravity removed), pitch [T]
    (rad), reward [T].  Missing keys are skipped.

    Returned keys: steps, reward, ang_xy_loss, ang_xy_mean, pitch_rms (rad),
    acc_rms_si (m/s^2), acc_rms_norm (g), torque_rms_si (N*m),
    torque_rms_norm (fraction of the limit), joint_acc_rms_si (rad/s^2).
    """
    for key, expected in SERIES.items():
        v = info_arrays.get(key)
        if v is not None and np.ndim(v) < expected.count(",") + 1:
            raise ValueError(f"summarize_episode: expected {key} {expected} (time axis first); got shape {np.shape(v)}")
    out: dict = {}
    for key in ("reward", "torques", "base_ang_vel", "pitch", "joint_vel"):
        if key in info_arrays:
            out["steps"] = int(_arr(info_arrays[key]).shape[0])  # T
            break
    if "reward" in info_arrays:
        out["reward"] = episode_reward(info_arrays["reward"])  # eq. (17)
    if "base_ang_vel" in info_arrays:
        w = _arr(info_arrays["base_ang_vel"])
        out["ang_xy_loss"] = angular_velocity_loss(w)  # eq. (19)
        out["ang_xy_mean"] = out["ang_xy_loss"] / w.shape[0]  # per step
    if "pitch" in info_arrays:
        out["pitch_rms"] = pitch_rms(info_arrays["pitch"])  # eq. (23)
    if "base_lin_acc" in info_arrays:
        a = _arr(info_arrays["base_lin_acc"])
        out["acc_rms_si"] = acc_rms(a)  # eq. (24)
        out["acc_rms_norm"] = acc_rms(normalised_acc(a, g))
    if "torques" in info_arrays:
        tau = _arr(info_arrays["torques"])
        out["torque_rms_si"] = torque_rms(tau)  # eq. (25)
        out["torque_rms_norm"] = torque_rms(normalised_torque(tau, torque_limit))
    if info_arrays.get("joint_acc") is not None:
        out["joint_acc_rms_si"] = joint_acc_rms(info_arrays["joint_acc"])
    elif "joint_vel" in info_arrays and _arr(info_arrays["joint_vel"]).shape[0] > 1:
        out["joint_acc_rms_si"] = joint_acc_rms(
            joint_acceleration(info_arrays["joint_vel"], dt))  # eq. (20)
    for k, v in out.items():
        if isinstance(v, np.ndarray) and v.ndim == 0:
            out[k] = float(v)
    return out


__all__ = [
    "TORQUE_LIMIT", "GRAVITY", "PAPER_COMPARABLE", "episode_reward",
    "angular_velocity_loss", "joint_acceleration", "base_acceleration", "joint_acc_rms",
    "torque_rms", "pitch_rms", "acc_rms", "normalised_torque", "normalised_acc",
    "steps_to_r_star", "r_star_from_finals", "attribution_gain",
    "cross_terrain_std", "summarize_episode",
]

