"""The task's pure-torch pieces (ecim_ref/task.py): reward terms against hand values on
hand-made states, the observation layout, the noise vector. No MuJoCo here."""

import math
import subprocess
import sys
from dataclasses import make_dataclass, replace

import pytest
import torch

from conftest import ROOT
from ecim_ref import task
from ecim_ref.config import EnvConfig, RewardScales


def state(n=2, **kw) -> task.State:
    """A standing robot: upright, still, feet down, zero command; fields overridable."""
    z = lambda *s: torch.zeros(*s, dtype=torch.float64)  # noqa: E731
    base = dict(lin_vel=z(n, 3), ang_vel=z(n, 3), gravity=torch.tensor([[0.0, 0.0, -1.0]] * n, dtype=torch.float64),
                dof_pos=z(n, 12), dof_vel=z(n, 12), torques=z(n, 12), contacts=torch.ones(n, 4, dtype=torch.bool),
                knee_contacts=torch.zeros(n, dtype=torch.long), commands=z(n, 4), actions=z(n, 12),
                last_actions=z(n, 12), last_dof_vel=z(n, 12), feet_air_time=z(n, 4),
                first_contact=torch.zeros(n, 4, dtype=torch.bool), dt=0.02,
                terminated=torch.zeros(n, dtype=torch.bool))
    base.update(kw)
    return task.State(**base)


CFG = EnvConfig()


def test_tracking_terms_are_exp_of_the_squared_error_over_sigma():
    s = state(2, commands=torch.tensor([[1.0, 0.0, 0.5, 0.0], [0.0, 0.0, 0.0, 0.0]], dtype=torch.float64),
              lin_vel=torch.tensor([[0.5, 0.5, 0.0], [0.0, 0.0, 0.0]], dtype=torch.float64),
              ang_vel=torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], dtype=torch.float64))
    # robot 0: |(1, 0) - (0.5, 0.5)|^2 = 0.5 -> exp(-0.5 / 0.25) = exp(-2); yaw error 0.5^2 -> exp(-1)
    assert task.tracking_lin_vel(s, CFG).tolist() == pytest.approx([math.exp(-2.0), 1.0])
    assert task.tracking_ang_vel(s, CFG).tolist() == pytest.approx([math.exp(-1.0), 1.0])


def test_penalty_terms_on_hand_values():
    s = state(1, lin_vel=torch.tensor([[0.0, 0.0, 0.3]], dtype=torch.float64),
              ang_vel=torch.tensor([[0.1, -0.2, 5.0]], dtype=torch.float64),
              gravity=torch.tensor([[0.6, 0.0, -0.8]], dtype=torch.float64),
              torques=torch.full((1, 12), 2.0, dtype=torch.float64),
              dof_vel=torch.full((1, 12), 1.0, dtype=torch.float64),
              last_dof_vel=torch.full((1, 12), 0.8, dtype=torch.float64),
              actions=torch.full((1, 12), 0.5, dtype=torch.float64),
              knee_contacts=torch.tensor([3]))
    assert task.lin_vel_z(s, CFG).item() == pytest.approx(0.09)
    assert task.ang_vel_xy(s, CFG).item() == pytest.approx(0.01 + 0.04)  # the yaw rate is not penalised
    assert task.orientation(s, CFG).item() == pytest.approx(0.36)
    assert task.torques(s, CFG).item() == pytest.approx(12 * 4.0)
    assert task.dof_acc(s, CFG).item() == pytest.approx(12 * (0.2 / 0.02) ** 2)  # 12 x 100
    assert task.action_rate(s, CFG).item() == pytest.approx(12 * 0.25)
    assert task.collision(s, CFG).item() == 3.0


def test_feet_air_time_pays_at_touch_down_only_while_commanded_to_move():
    air = torch.tensor([[0.7, 0.3, 0.0, 0.6]], dtype=torch.float64)
    first = torch.tensor([[True, True, False, False]])
    moving = state(1, feet_air_time=air, first_contact=first,
                   commands=torch.tensor([[0.5, 0.0, 0.0, 0.0]], dtype=torch.float64))
    # touch-downs of feet 0 and 1: (0.7 - 0.5) + (0.3 - 0.5) = 0; foot 3 is still in the air
    assert task.feet_air_time(moving, CFG).item() == pytest.approx(0.0)
    first = torch.tensor([[True, False, False, True]])
    assert task.feet_air_time(replace(moving, first_contact=first), CFG).item() == pytest.approx(0.2 + 0.1)
    still = replace(moving, first_contact=first, commands=torch.zeros(1, 4, dtype=torch.float64))
    assert task.feet_air_time(still, CFG).item() == 0.0


def test_compute_rewards_scales_by_dt_clips_at_zero_then_adds_termination():
    scales = task.reward_scales(RewardScales(termination=-5.0), dt=0.02)
    assert scales["tracking_lin_vel"] == pytest.approx(0.02) and scales["torques"] == pytest.approx(-2e-7)
    assert "orientation" not in scales  # scale 0: not computed
    s = state(2, torques=torch.tensor([[1e4] * 12, [0.0] * 12], dtype=torch.float64),
              terminated=torch.tensor([True, False]))
    total, terms = task.compute_rewards(s, scales, CFG)
    # robot 1 tracks a zero command perfectly: (1.0 + 0.5) x 0.02 = 0.03; robot 0's torques sink it below 0
    assert terms["torques"][0].item() == pytest.approx(-2e-7 * 12 * 1e8)
    assert total[1].item() == pytest.approx(0.03)
    assert total[0].item() == pytest.approx(0.0 + (-5.0 * 0.02))  # clipped to 0, then the termination term
    unclipped, _ = task.compute_rewards(s, scales, replace(CFG, only_positive_rewards=False))
    assert unclipped[0].item() < -1.0
    with pytest.raises(ValueError, match="no reward term"):
        task.reward_scales(make_dataclass("S", [("bogus", float, 1.0)])(), 0.02)


def test_observation_layout_is_named_once_and_sums_to_235():
    assert task.NUM_OBS == 235 and task.NUM_PROPRIO == 48 and task.NUM_SCAN == 187
    assert task.OBS_SLICES["commands"] == slice(9, 12) and task.OBS_SLICES["height_scan"] == slice(48, 235)
    assert task.obs_indices("lin_vel", "actions") == [0, 1, 2] + list(range(36, 48))
    sc = task.scale_vector(torch.float64)
    assert sc[0].item() == 2.0 and sc[3].item() == 0.25 and sc[9:12].tolist() == [2.0, 2.0, 0.25]
    assert sc[24].item() == 0.05 and sc[48].item() == 5.0
    nz = task.noise_vector(1.0, torch.float64)
    assert nz[0].item() == pytest.approx(0.2) and nz[3].item() == pytest.approx(0.05)  # 0.1 x 2, 0.2 x 0.25
    assert nz[24].item() == pytest.approx(0.075) and nz[48].item() == pytest.approx(0.5)
    assert torch.all(nz[9:12] == 0) and torch.all(nz[36:48] == 0)  # commands and actions are exact


def test_observation_assembles_the_scaled_parts_in_layout_order():
    s = state(1, lin_vel=torch.tensor([[1.0, 0.0, 0.0]], dtype=torch.float64),
              commands=torch.tensor([[0.5, 0.0, 1.0, 0.0]], dtype=torch.float64),
              dof_pos=torch.full((1, 12), 0.1, dtype=torch.float64))
    scan = task.height_scan(torch.tensor([0.6]), torch.zeros(1, 187))  # 0.6 - 0.5 - 0 = 0.1
    obs = task.observation(s, scan, task.scale_vector(), torch.zeros(12, dtype=torch.float64))
    assert obs.shape == (1, 235) and obs.dtype == torch.float32
    assert obs[0, 0].item() == pytest.approx(2.0) and obs[0, 8].item() == -1.0
    assert obs[0, 9].item() == pytest.approx(1.0) and obs[0, 11].item() == pytest.approx(0.25)
    assert obs[0, 12].item() == pytest.approx(0.1) and obs[0, 48].item() == pytest.approx(0.5)
    assert task.height_scan(torch.tensor([3.0]), torch.zeros(1, 187)).max().item() == 1.0  # clipped


def test_rotations_of_a_quarter_turn_about_z():
    q = torch.tensor([[math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]], dtype=torch.float64)
    R = task.quat_to_mat(q)[0]
    assert torch.allclose(R @ torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64),
                          torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64))
    roll, pitch, yaw = task.roll_pitch_yaw(q)
    assert yaw.item() == pytest.approx(math.pi / 2) and abs(roll.item()) < 1e-12 and abs(pitch.item()) < 1e-12
    assert task.wrap_angle(torch.tensor([3 * math.pi / 2])).item() == pytest.approx(-math.pi / 2)


def test_task_module_imports_without_mujoco():
    code = "import sys; import ecim_ref.task; assert 'mujoco' not in sys.modules, 'mujoco imported'"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
