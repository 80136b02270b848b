"""actuator.py: the lagged PD law against the ANYdrive's measured response, and the leg's step response."""

import dataclasses
import math

import pytest
import torch

from ecim_ref.tools import bench
from ecim_ref.actuator import LaggedPD, frequency_response
from ecim_ref.config import PRE_PLANT, EnvConfig

CFG = EnvConfig()


def _pd(**kw):
    c = dataclasses.replace(CFG, **kw)
    return LaggedPD(1, 1, c.actuator_kp, c.actuator_kd, c.actuator_lag_s, 80.0, c.sim_dt)


def test_a_held_error_step_reaches_45_percent_after_5_ms_and_over_90_after_20():
    pd, one, zero = _pd(sim_dt=0.005), torch.ones(1, 1, dtype=torch.float64), torch.zeros(1, 1, dtype=torch.float64)
    tau = [float(pd.torque(0.5 * one, zero, zero)) for _ in range(4)]  # 0.5 rad: kp * 0.5 = 40 N m, 5 ms steps
    assert tau[0] == pytest.approx(40.0 * (1 - math.exp(-0.005 / 0.0084)), rel=1e-12)  # 44.9 %
    assert tau[0] / 40.0 == pytest.approx(0.45, abs=0.01)
    assert tau[3] / 40.0 == pytest.approx(1 - math.exp(-0.020 / 0.0084), rel=1e-12) and tau[3] / 40.0 > 0.9
    assert bench.lag_shares(CFG) == pytest.approx(dict(after_5ms=tau[0] / 40, after_20ms=tau[3] / 40))


def test_the_lag_is_the_same_in_time_at_another_physics_step():
    one, zero = torch.ones(1, 1, dtype=torch.float64), torch.zeros(1, 1, dtype=torch.float64)
    fine = _pd(sim_dt=0.001)
    tau = [float(fine.torque(one, zero, zero)) for _ in range(5)]  # five steps of 1 ms = 5 ms
    assert tau[4] / CFG.actuator_kp == pytest.approx(1 - math.exp(-0.005 / 0.0084), rel=1e-12)


def test_torque_is_clipped_and_no_lag_is_the_plain_pd_law():
    big = LaggedPD(2, 1, 80.0, 4.5, 0.0, 80.0, 0.005)
    t = big.torque(torch.tensor([[2.0], [0.1]], dtype=torch.float64), torch.zeros(2, 1, dtype=torch.float64),
                   torch.tensor([[0.0], [1.0]], dtype=torch.float64))
    assert t[:, 0].tolist() == pytest.approx([80.0, 80.0 * 0.1 - 4.5])


@pytest.mark.parametrize("freq", [1.0, 1.5, 2.0])
def test_effective_stiffness_and_damping_at_gait_frequencies_are_the_anydrives(freq):
    """Driven by a sinusoidal position error at every physics step, as the ANYdrive's model was measured:
    stiffness 76-85 N m/rad and damping 3.8-5 N m s/rad at 1-2 Hz; the continuous formula agrees."""
    k, d = bench.drive_response(_pd(), freq, CFG.sim_dt)
    assert 76.0 <= k <= 85.0 and 3.8 <= d <= 5.0
    kc, dc = frequency_response(CFG.actuator_kp, CFG.actuator_kd, CFG.actuator_lag_s, freq)
    assert k == pytest.approx(kc, rel=0.02) and d == pytest.approx(dc, rel=0.1)  # the discrete lag lags a little less


def test_an_unlagged_pd_has_exactly_its_gains():
    k, d = bench.drive_response(_pd(actuator_lag_s=0.0), 2.0, CFG.sim_dt)
    assert (k, d) == pytest.approx((CFG.actuator_kp, CFG.actuator_kd), rel=1e-6)


@pytest.mark.mujoco
@pytest.mark.parametrize("joint", ["LF_HAA", "LF_HFE", "RH_HFE"])
def test_the_legs_step_response_rises_in_75_to_85_ms_slower_than_the_ideal_pd(joint):
    """The robot hung by its base, a 0.1 rad target step: the hip joints rise (10-90 %) in the ANYdrive's
    75-85 ms; the ideal PD of 80 / 2 (the old plant) is faster."""
    lagged = bench.step_response(CFG, joint)
    ideal = bench.step_response(dataclasses.replace(CFG, **PRE_PLANT), joint)
    assert 0.075 <= lagged["rise_s"] <= 0.085
    assert ideal["rise_s"] < lagged["rise_s"] and ideal["overshoot"] > lagged["overshoot"]
    assert lagged["final_rad"] == pytest.approx(0.1, abs=0.02)  # gravity's share of the error is small
