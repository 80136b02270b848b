"""The ANYmal C model and the vectorised environment: physical properties and invariants."""

import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from ecim_ref.config import EnvConfig
from ecim_ref.env import (DEFAULT_JOINT_ANGLES, MODEL_PATH, NUM_ACTIONS, NUM_OBS, NUM_PROPRIO, AnymalEnv,
                          roll_pitch_yaw)

torch.set_num_threads(1)


def test_model_compiles_with_the_table_masses_and_actuators():
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    # 19.2035 + 4 * (2.781 + 3.071 + 0.58842) = 44.965 kg: the sum of the parameter
    # table's figures (its "about 45.9 kg" is not that sum; see anymal/README.md)
    assert m.body_mass.sum() == pytest.approx(19.2035 + 4 * (2.781 + 3.071 + 0.58842), abs=1e-6)
    assert 44.5 < m.body_mass.sum() < 46.0
    assert m.nu == 12 and m.nq == 19
    names = [m.actuator(i).name for i in range(m.nu)]
    assert names == [f"{l}_{j}" for l in ("LF", "RF", "LH", "RH") for j in ("HAA", "HFE", "KFE")]
    assert np.allclose(m.actuator_gainprm[:, 0], 80.0) and np.allclose(m.actuator_biasprm[:, 2], -2.0)
    assert np.allclose(m.actuator_forcerange, [[-80.0, 80.0]] * 12)


def test_lf_foot_is_front_left_of_the_heading():
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    lf, rh = d.geom("LF_FOOT").xpos, d.geom("RH_FOOT").xpos
    assert lf[0] > 0.2 and lf[1] > 0.1  # +x forward, +y left
    assert rh[0] < -0.2 and rh[1] < -0.1


def _env(n=1, terrain="flat", **kw):
    cfg = dataclasses.replace(EnvConfig(), **kw)
    return AnymalEnv(terrain, n, seed=3, nthread=1, cfg=cfg)


def test_stands_for_ten_seconds_with_zero_actions_and_the_feet_hold():
    env = _env(1, curriculum=False)
    env.reset()
    z, done = [], False
    for _ in range(500):  # 10 s at 50 Hz
        _, _, d, _ = env.step(torch.zeros(1, NUM_ACTIONS))
        done |= bool(d[0])
        z.append(env.qpos[0, 2])
    z = np.array(z)
    assert not done
    assert 0.45 < z[-1] < 0.65
    assert z[249] - z[-1] < 0.005  # sinks less than 5 mm over the last 5 s


def test_upside_down_robot_terminates():
    env = _env(1, curriculum=False)
    env.reset()
    env.qpos[0, 3:7] = [0.0, 1.0, 0.0, 0.0]  # rolled by pi
    env.qpos[0, 2] = 0.3
    dones = [bool(env.step(torch.zeros(1, NUM_ACTIONS))[2][0]) for _ in range(10)]
    assert any(dones)


def test_observation_and_action_shapes_and_dtypes():
    env = _env(4)
    obs = env.reset()
    assert obs.shape == (4, NUM_OBS) == (4, 235) and obs.dtype == torch.float32
    obs, r, d, info = env.step(torch.zeros(4, NUM_ACTIONS))
    assert r.shape == d.shape == info["time_outs"].shape == (4,)
    assert info["next_obs"].shape == (4, 235)
    for k in ("torques", "joint_vel", "joint_acc"):
        assert info[k].shape == (4, 12)
    assert info["base_ang_vel"].shape == info["base_lin_acc"].shape == (4, 3)
    assert info["base_pitch"].shape == info["base_roll"].shape == (4,)
    assert set(info["reward_terms"]) >= {"tracking_lin_vel", "torques", "action_rate", "feet_air_time"}
    with pytest.raises(ValueError, match="shape"):
        env.step(torch.zeros(4, 11))


def test_height_scan_on_flat_ground_is_constant():
    env = _env(2)
    env.reset()
    obs, *_ = env.step(torch.zeros(2, NUM_ACTIONS))
    scan = obs[:, NUM_PROPRIO:]
    assert torch.all(scan == scan[:, :1])


def test_height_scan_sees_the_stairs():
    env = _env(1, terrain="stairs_up", curriculum=False)
    env.levels[:] = 9
    env.origins[:] = env.terrain.origins[9, 0]
    flat = env.reset()[0, NUM_PROPRIO:]
    assert torch.all(flat == flat[0])  # the 3 m spawn platform is flat
    env.qpos[0, 0] += 1.2  # near the platform's edge, the first riser is in view
    scan = env.observe()[0, NUM_PROPRIO:].reshape(17, 11)
    assert scan[-1].mean() < scan[0].mean() - 0.5  # ahead (+x) the ground is higher: smaller values


def _random_actions(seed, n, steps):
    g = torch.Generator().manual_seed(seed)
    return [torch.randn(n, NUM_ACTIONS, generator=g) for _ in range(steps)]


def test_same_seed_same_observations_and_thread_count_invariance():
    acts = _random_actions(0, 3, 30)

    def run(nthread, seed=5):
        env = AnymalEnv("rough", 3, seed=seed, nthread=nthread)
        out = [env.reset()]
        for a in acts:
            out.append(env.step(a)[0])
        return torch.stack(out)

    a1, a2 = run(1), run(2)
    assert torch.equal(a1, run(1))
    assert torch.equal(a1, a2)
    assert not torch.equal(a1, run(1, seed=6))


def test_unknown_terrain_and_bad_num_envs():
    with pytest.raises(ValueError, match="stairs_up"):
        AnymalEnv("lava", 2)
    with pytest.raises(ValueError, match="num_envs"):
        AnymalEnv("flat", 0)


def test_nan_actions_raise_without_touching_any_environment():
    env = _env(3)
    env.reset()
    env.step(torch.zeros(3, NUM_ACTIONS))
    before = env.state_dict()
    bad = torch.zeros(3, NUM_ACTIONS)
    bad[1, 4] = float("nan")
    with pytest.raises(ValueError, match=r"NaN.*\[1\]"):
        env.step(bad)
    after = env.state_dict()
    for k in ("sim.qpos", "sim.qvel", "actions", "episode_length"):
        assert np.array_equal(before[k], after[k])


def test_unstable_simulation_resets_only_that_robot_quietly(capfd):
    env = _env(3)
    env.reset()
    for _ in range(5):
        env.step(torch.zeros(3, NUM_ACTIONS))
    env.qvel[1, 6] = np.nan
    _, r, d, info = env.step(torch.zeros(3, NUM_ACTIONS))
    assert info["unstable"] == 1 and d.tolist() == [0.0, 1.0, 0.0] and r[1] == 0.0
    assert env.episode_length.tolist() == [6, 0, 6]
    assert np.isfinite(env.qpos).all()
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err


def test_time_outs_are_reported_apart_from_terminations():
    env = _env(2, episode_length_s=0.1)  # 5 policy steps
    env.reset()
    for i in range(5):
        _, _, d, info = env.step(torch.zeros(2, NUM_ACTIONS))
    assert d.tolist() == [1.0, 1.0] and info["time_outs"].tolist() == [1.0, 1.0]
    assert info["episode"]["length"].tolist() == [5, 5]


def test_curriculum_moves_up_down_and_to_a_random_row():
    env = _env(3, terrain="slope")
    env.levels[:] = [4, 4, 9]
    ids = np.arange(3)
    # robot 0 walked 5 m (> half a tile): up; robot 1 walked 1 m of the 10 m its
    # 1 m/s command asked for over 20 s (< half): down; robot 2 passed the last row
    env.update_curriculum(ids, np.array([5.0, 1.0, 5.0]), np.array([1.0, 1.0, 0.0]))
    assert env.levels[0] == 5 and env.levels[1] == 3
    assert 0 <= env.levels[2] < env.cfg.num_rows
    assert np.allclose(env.origins[1], env.terrain.origins[3, env.cols[1]])
    rows = set()
    for _ in range(30):
        env.levels[2] = 9
        env.update_curriculum(np.array([2]), np.array([5.0]), np.array([0.0]))
        rows.add(int(env.levels[2]))
    assert len(rows) > 3  # a random row, not a fixed one


def test_resets_use_one_identical_pose_at_the_platform_centre():
    env = _env(4, terrain="stairs_down")
    env.reset()
    for i in range(4):
        o = env.terrain.origins[env.levels[i], env.cols[i]]
        assert np.allclose(env.qpos[i, :3], o + [0, 0, 0.62])
        assert np.allclose(env.qpos[i, 7:], DEFAULT_JOINT_ANGLES)
    roll, pitch, yaw = roll_pitch_yaw(env.qpos[:, 3:7])
    assert np.allclose([roll, pitch, yaw], 0.0)


def test_state_dict_restores_a_bit_identical_continuation():
    acts = _random_actions(1, 2, 20)
    env = AnymalEnv("rough", 2, seed=1, nthread=1)
    env.reset()
    for a in acts[:10]:
        env.step(a)
    sd = env.state_dict()
    ref = [env.step(a)[0] for a in acts[10:]]
    env2 = AnymalEnv("rough", 2, seed=1, nthread=1)
    env2.reset()
    env2.load_state_dict(sd)
    for a, r in zip(acts[10:], ref):
        assert torch.equal(env2.step(a)[0], r)


def test_legged_gym_randomisation_is_off_by_default_and_varies_resets_when_on():
    env = _env(3, terrain="flat", curriculum=False, randomize_reset=True)
    env.reset()
    assert not np.allclose(env.qpos[0, :7], env.qpos[1, :7])  # xy offset, yaw
    assert not np.allclose(env.qvel[0, :6], 0.0)
    feet = [env.model.geom(f"{l}_FOOT").id for l in ("LF", "RF", "LH", "RH")]
    mu = env.friction[:, feet, 0]
    assert np.all((mu >= 0.5) & (mu <= 1.25)) and np.ptp(mu[:, 0]) > 0
    assert not EnvConfig().randomize_reset
