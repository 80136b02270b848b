"""gait.py: the gait figures on a hand-made trot, and on a committed walking policy."""

import numpy as np
import pytest

from conftest import ROOT
from ecim_ref import gait

POLICY = ROOT / "evidence" / "ppo_flat_1000" / "policy.pt"


def test_figures_of_a_hand_made_trot():
    """Diagonal pairs alternate every 10 steps of 0.02 s: duty 0.5, 2.5 touch-downs per second,
    LF-RH +1 and LF-RF -1; the feet are planted except RH, which slides at 0.3 m/s."""
    T, dt = 80, 0.02
    phase = (np.arange(T) // 10) % 2 == 0
    C = np.stack([phase, ~phase, ~phase, phase], axis=1)[:, None, :]  # LF, RF, LH, RH
    FB = np.tile(np.array([[0.3, 0.25, 0], [0.3, -0.25, 0], [-0.3, 0.25, 0], [-0.3, -0.25, 0]]), (T, 1, 1, 1))
    FW = FB.copy()
    FW[:, 0, 3, 0] += 0.3 * dt * np.arange(T)  # RH slides forward at 0.3 m/s
    H = np.full((T, 1), 0.55)
    A = np.zeros((T, 1, 4))
    (r,) = gait.figures(H, FB, FW, C, A, dt, [(1.0, 0.0, 0.0)])
    assert r["base_height"] == pytest.approx(0.55)
    assert r["contact_correlation"]["LF-RH"] == pytest.approx(1.0)
    assert r["contact_correlation"]["LF-RF"] == pytest.approx(-1.0)
    for leg, g in r["legs"].items():
        assert g["duty"] == pytest.approx(0.5)
        # LF and RH start in contact: 3 touch-downs in 1.6 s; RF and LH start in the air: 4
        assert g["touchdowns_per_s"] == pytest.approx((3 if leg in ("LF", "RH") else 4) / 1.6)
        assert g["slip"] == pytest.approx(0.3 if leg == "RH" else 0.0, abs=1e-12)
    assert (r["legs"]["LF"]["y"], r["legs"]["RH"]["x"]) == (0.25, -0.3)


@pytest.mark.mujoco
def test_a_walking_policy_has_a_physical_gait():
    from ecim_ref.env import AnymalEnv
    from ecim_ref.evaluate import load_policy
    from ecim_ref.video import env_config_of
    ac, cfg = load_policy(POLICY)
    env = AnymalEnv("flat", 1, seed=0, nthread=1, cfg=env_config_of(cfg))
    (r,) = gait.measure(ac, env, [(1.0, 0.0, 0.0)], seconds=1.0, settle=0.5)
    assert 0.3 < r["base_height"] < 0.7  # standing ANYmal C: about 0.5-0.6 m
    g = r["legs"]
    assert g["LF"]["y"] > 0 > g["RF"]["y"] and g["LH"]["y"] > 0 > g["RH"]["y"]  # left feet on the left
    assert min(g["LF"]["x"], g["RF"]["x"]) > 0 > max(g["LH"]["x"], g["RH"]["x"])  # front feet in front
    assert all(0 < x["duty"] < 1 and x["touchdowns_per_s"] > 0 for x in g.values())  # every foot steps
    assert all(-1 <= v <= 1 for v in r["contact_correlation"].values())
