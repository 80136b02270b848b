"""Tests for ecim_ref/metrics.py (Sec. 4.2, eqs. (17)-(26)) against
hand-computed values and against the paper's own Tables 3-9."""
import importlib.util
import math
import pathlib
import re

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
METRICS_PY = ROOT / "ecim_ref" / "metrics.py"


def _load_by_path():
    spec = importlib.util.spec_from_file_location("metrics_standalone", METRICS_PY)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


M = _load_by_path()  # the module must load alone, by file path


def test_docstring_sections_and_equation_tags():
    doc = M.__doc__
    for head in ("Paper section", "Key equations",
                 "What the paper leaves open and what we chose", "References"):
        assert head in doc
    tags = {"episode_reward": 17, "angular_velocity_loss": 19, "joint_acceleration": 20,
            "steps_to_r_star": 22, "pitch_rms": 23, "acc_rms": 24, "torque_rms": 25,
            "attribution_gain": 26}
    for name, eq in tags.items():
        assert f"eq. ({eq})" in getattr(M, name).__doc__, name
        # the formula sits as a comment beside the line in the body
        src = METRICS_PY.read_text()
        body = src[src.index(f"def {name}("):]
        body = body[:body.index("\ndef ", 1)] if "\ndef " in body[1:] else body
        assert re.search(r"\S.*#\s*\S", body.split('"""', 2)[-1]), name


def test_episode_reward_eq17():
    r = np.array([1.0, 2.0, -0.5, 4.0])
    assert M.episode_reward(r) == pytest.approx(6.5)
    r2 = np.stack([r, 2 * r], axis=1)  # [T, E]
    np.testing.assert_allclose(M.episode_reward(r2), [6.5, 13.0])


def test_angular_velocity_loss_eq19_hand_sum():
    omega = np.array([[1.0, 2.0, 5.0], [3.0, -1.0, 7.0], [0.5, 0.0, -9.0]])
    # 1 + 4 + 9 + 1 + 0.25 + 0 = 15.25 (w_z ignored)
    assert M.angular_velocity_loss(omega) == pytest.approx(15.25)
    both = np.stack([omega, 2 * omega], axis=1)  # [T, E, 3]
    np.testing.assert_allclose(M.angular_velocity_loss(both), [15.25, 61.0])
    with pytest.raises(ValueError):
        M.angular_velocity_loss(np.zeros((4, 2)))


def test_joint_acceleration_eq20_constant_acceleration():
    dt, T = 0.02, 50
    t = np.arange(T) * dt
    acc = np.array([1.5, -3.0, 0.0, 10.0] * 3)  # 12 joints
    qdot = 0.3 + t[:, None] * acc[None, :]  # qdot linear in t
    a = M.joint_acceleration(qdot, dt)
    assert a.shape == (T - 1, 12)
    np.testing.assert_allclose(a, np.broadcast_to(acc, a.shape), atol=1e-9)
    assert M.joint_acc_rms(a) == pytest.approx(np.sqrt(np.mean(acc ** 2)))
    with pytest.raises(ValueError):
        M.joint_acceleration(qdot, 0.0)


def test_torque_rms_eq25():
    assert M.torque_rms(np.full((100, 12), -7.0)) == pytest.approx(7.0)
    # sqrt((9 + 16 + 0 + 0) / 4) = 2.5
    assert M.torque_rms(np.array([[3.0, 4.0], [0.0, 0.0]])) == pytest.approx(2.5)
    tau = np.stack([np.full((10, 12), 2.0), np.full((10, 12), 80.0)], axis=1)  # [T, E, J]
    np.testing.assert_allclose(M.torque_rms(tau), [2.0, 80.0])
    np.testing.assert_allclose(M.torque_rms(M.normalised_torque(tau)), [2.0 / 80, 1.0])


def test_pitch_rms_eq23_sine_over_whole_periods():
    A, f, dt, periods = 0.08, 1.7, 0.005, 5
    n = int(round(periods / f / dt))
    dt = periods / f / n  # exact whole periods, endpoint excluded
    t = np.arange(n) * dt
    theta = A * np.sin(2 * np.pi * f * t)
    assert M.pitch_rms(theta) == pytest.approx(A / math.sqrt(2), rel=1e-9)
    both = np.stack([theta, 2 * theta], axis=1)
    np.testing.assert_allclose(M.pitch_rms(both), [A / math.sqrt(2), 2 * A / math.sqrt(2)])


def test_acc_rms_eq24_constant_vector_is_its_norm():
    a = np.tile([3.0, 4.0, 12.0], (25, 1))
    assert M.acc_rms(a) == pytest.approx(13.0)
    assert M.acc_rms(M.normalised_acc(a, g=13.0)) == pytest.approx(1.0)


def test_steps_to_r_star_eq22():
    R = [1.0, 5.0, 2.0, 6.0, 7.0]
    assert M.steps_to_r_star(R, 5.0, K=1) == 2
    # K=3 window means at N = 3, 4, 5: 8/3, 13/3, 5 -> first >= 5 at N = 5
    assert M.steps_to_r_star(R, 5.0, K=3) == 5
    assert M.steps_to_r_star(R, 4.0, K=3) == 4
    assert M.steps_to_r_star(R, 100.0, K=1) is None
    assert math.isnan(M.steps_to_r_star(R, 100.0, K=3, never=np.nan))
    x = [100, 200, 300, 400, 500]  # e.g. environment steps per entry
    assert M.steps_to_r_star(R, 5.0, K=3, x=x) == 500
    assert M.steps_to_r_star(R, 5.0, K=1, x=x) == 200
    assert M.steps_to_r_star(R[:2], 0.0, K=3) is None  # fewer than K episodes
    assert M.steps_to_r_star([np.nan, 9.0], 5.0, K=1) == 2
    with pytest.raises(ValueError):
        M.steps_to_r_star(R, 5.0, K=0)


def test_r_star_from_finals():
    assert M.r_star_from_finals({"ppo": 100.0, "ecim": [80.0, 120.0]}) == pytest.approx(90.0)
    assert M.r_star_from_finals([10.0, 20.0], fraction=0.5) == pytest.approx(10.0)
    assert M.r_star_from_finals([-10.0, -20.0]) == pytest.approx(-11.0)  # below the best


def test_attribution_gain_and_std_hand():
    full, minus = np.array([1.0, 2.0, 3.0]), np.array([2.0, 2.0, 5.0])
    assert M.attribution_gain(full, minus) == pytest.approx(-1.0)
    assert M.cross_terrain_std([1.0, 3.0]) == pytest.approx(1.0)  # ddof=0 default
    assert M.cross_terrain_std([1.0, 3.0], ddof=1) == pytest.approx(math.sqrt(2))


def test_summarize_episode():
    T, dt = 40, 0.02
    t = np.arange(T) * dt
    info = {
        "torques": np.full((T, 12), 8.0),
        "joint_vel": 2.0 * t[:, None] * np.ones((1, 12)),  # 2 rad/s^2
        "base_ang_vel": np.tile([1.0, 1.0, 3.0], (T, 1)),
        "base_lin_acc": np.tile([0.0, 0.0, 9.81], (T, 1)),
        "pitch": np.full(T, 0.05),
        "reward": np.full(T, 0.5),
    }
    s = M.summarize_episode(info, dt)
    assert s["steps"] == T
    assert s["reward"] == pytest.approx(20.0)
    assert s["ang_xy_loss"] == pytest.approx(2.0 * T)
    assert s["ang_xy_mean"] == pytest.approx(2.0)
    assert s["pitch_rms"] == pytest.approx(0.05)
    assert s["acc_rms_si"] == pytest.approx(9.81)
    assert s["acc_rms_norm"] == pytest.approx(1.0)
    assert s["torque_rms_si"] == pytest.approx(8.0)
    assert s["torque_rms_norm"] == pytest.approx(0.1)
    assert s["joint_acc_rms_si"] == pytest.approx(2.0)
    s2 = M.summarize_episode(dict(info, joint_acc=np.full((T, 12), 3.0)), dt)
    assert s2["joint_acc_rms_si"] == pytest.approx(3.0)
    assert set(M.PAPER_COMPARABLE.values()) <= set(s)
    # env axis: [T, E, ...] gives per-env values
    multi = {k: np.stack([v, 2 * v], axis=1) for k, v in info.items()}
    sm = M.summarize_episode(multi, dt)
    np.testing.assert_allclose(sm["torque_rms_si"], [8.0, 16.0])
    np.testing.assert_allclose(sm["pitch_rms"], [0.05, 0.1])


# --- against the paper's own Tables 3-9 -----------------------------------
from ecim_ref.evidence import paper_audit as PA  # noqa: E402


def _col(v, m):
    return np.asarray(PA.TABLES[v][m], dtype=float)


def _round_ok(stated, value):
    return PA.within(stated, value)


@pytest.mark.parametrize("module", ["AECPOM", "MCRF", "IMDEEM"])
@pytest.mark.parametrize("metric", ["steps", "pitch", "acc", "torque"])
def test_attribution_gain_reproduces_table8(module, metric):
    ag = M.attribution_gain(_col("ECIM", metric), _col("ECIM_minus_" + module, metric))
    assert _round_ok(PA.TABLE8[module][metric], float(ag))
    # the 4-decimal check itself
    assert abs(float(ag) - float(PA.TABLE8[module][metric])) <= 0.5e-4 + 1e-12


@pytest.mark.parametrize("variant", list(PA.TABLE9))
@pytest.mark.parametrize("metric", ["steps", "pitch", "acc", "torque"])
def test_cross_terrain_std_reproduces_table9(variant, metric):
    sd = float(M.cross_terrain_std(_col(variant, metric)))  # default ddof
    assert _round_ok(PA.TABLE9[variant][metric], sd)


def test_table9_needs_ddof0():
    hits1 = sum(PA.within(PA.TABLE9[v][m], float(M.cross_terrain_std(_col(v, m), ddof=1)))
                for v in PA.TABLE9 for m in ("steps", "pitch", "acc", "torque"))
    assert hits1 < 20
