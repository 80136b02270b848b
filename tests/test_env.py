"""The ANYmal C model and the vectorised environment: physical properties and invariants."""

import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from ecim_ref.config import EVAL_OFF, EnvConfig
from ecim_ref.env import DEFAULT_JOINT_ANGLES, MODEL_PATH, AnymalEnv
from ecim_ref.task import NUM_ACTIONS, NUM_OBS, NUM_PROPRIO
from ecim_ref.task import OBS_SLICES, roll_pitch_yaw

pytestmark = pytest.mark.mujoco

torch.set_num_threads(1)


def test_model_compiles_with_the_table_masses_and_actuators():
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    # 19.2035 + 4 * (2.781 + 3.071 + 0.58842) = 44.965 kg: the sum of the parameter
    # table's figures (its "about 45.9 kg" is not that sum; see anymal/README.md)
    assert m.body_mass.sum() == pytest.approx(19.2035 + 4 * (2.781 + 3.071 + 0.58842), abs=1e-6)
    assert 44.5 < m.body_mass.sum() < 46.0
    assert m.nu == 12 and m.nq == 19
    names = [m.actuator(i).name for i in range(m.nu)]
    assert names == [f"{leg}_{j}" for leg in ("LF", "RF", "LH", "RH") for j in ("HAA", "HFE", "KFE")]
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


def _env(n=1, terrain="flat", seed=3, **kw):
    cfg = dataclasses.replace(EnvConfig(), **kw)
    return AnymalEnv(terrain, n, seed=seed, nthread=1, cfg=cfg)


def _quiet(n=1, terrain="flat", **kw):
    """An environment with every training randomisation off (as evaluation)."""
    return _env(n, terrain, **{**EVAL_OFF, **kw})


def _zeros(n):
    return torch.zeros(n, NUM_ACTIONS)


def test_stands_for_ten_seconds_with_zero_actions_and_the_feet_hold():
    env = _quiet(1)
    env.reset()
    z, done = [], False
    for _ in range(500):  # 10 s at 50 Hz
        _, _, d, _ = env.step(_zeros(1))
        done |= bool(d[0])
        z.append(float(env.engine.qpos[0, 2]))
    z = np.array(z)
    assert not done
    assert 0.45 < z[-1] < 0.65
    assert z[249] - z[-1] < 0.005  # sinks less than 5 mm over the last 5 s


def test_upside_down_robot_terminates_by_base_contact():
    env = _quiet(1)
    env.reset()
    env.engine.qpos[0, 3:7] = torch.tensor([0.0, 1.0, 0.0, 0.0], dtype=torch.float64)  # rolled by pi
    env.engine.qpos[0, 2] = 0.3
    dones = [bool(env.step(_zeros(1))[2][0]) for _ in range(30)]
    assert any(dones)
    assert EnvConfig().terminate_tilt_rad == 0.0  # legged_gym: base contact, no tilt limit


def test_observation_and_action_shapes_and_dtypes():
    env = _env(4)
    obs = env.reset()
    assert obs.shape == (4, NUM_OBS) == (4, 235) and obs.dtype == torch.float32
    obs, r, d, info = env.step(_zeros(4))
    assert r.shape == d.shape == info["time_outs"].shape == (4,)
    assert info["next_obs"].shape == (4, 235)
    assert info["base_ang_vel"].shape == info["base_lin_vel"].shape == (4, 3) and info["base_pitch"].shape == (4,)
    # the step builds only what a caller reads
    assert set(info) - {"episode"} == {"time_outs", "base_lin_vel", "base_ang_vel", "base_pitch", "unstable",
                                       "unstable_total", "terrain_level", "next_obs"}, set(info)  # episode: at ends
    with pytest.raises(ValueError, match="shape"):
        env.step(torch.zeros(4, 11))


@pytest.mark.parametrize("terrain", ["flat", "rough", "stairs_up"])
def test_height_scan_equals_the_terrain_surface_under_the_turned_grid(terrain):
    env = _quiet(5, terrain, seed=4)
    env.reset()
    g = np.random.default_rng(0)
    q = env.engine.qpos
    xy = g.uniform([1.0, 1.0], [70.0, 30.0], (5, 2))
    yaw = g.uniform(-np.pi, np.pi, 5)
    q[:, :2] = torch.tensor(xy)
    q[:, 3:7] = torch.tensor(np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], 1))
    z = q[:, 2].numpy().copy()
    scan = env.observe()[:, OBS_SLICES["height_scan"]].numpy() / 5.0
    # the grid computed independently in numpy: x forward, y left, turned by yaw
    gx, gy = np.meshgrid(np.linspace(-0.8, 0.8, 17), np.linspace(-0.5, 0.5, 11), indexing="ij")
    gx, gy = gx.ravel(), gy.ravel()
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    h = env.terrain.height_at(xy[:, :1] + c * gx - s * gy, xy[:, 1:] + s * gx + c * gy)
    expected = np.clip(z[:, None] - 0.5 - h, -1, 1)
    # float32 scan: a point's sample index (x + border) / h, up to ~1000 on legged_gym's grid, rounds to ~1e-4 of a
    # sample (1e-5 m), which a stair's riser (up to 0.21 m over 0.1 m) turns into 2e-5 m of height
    assert np.abs(scan - expected).max() < 5e-5
    if terrain != "flat":
        assert np.ptp(expected) > 0.05  # the test sees relief


def test_height_scan_sees_the_stairs():
    env = _quiet(1, terrain="stairs_up")
    env.set_levels([9])
    flat = env.reset()[0, NUM_PROPRIO:]
    assert torch.all(flat == flat[0])  # the 3 m spawn platform is flat
    env.engine.qpos[0, 0] += 1.2  # near the platform's edge, the first riser is in view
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
    env.step(_zeros(3))
    before = env.state_dict()
    bad = _zeros(3)
    bad[1, 4] = float("nan")
    with pytest.raises(ValueError, match=r"NaN.*\[1\]"):
        env.step(bad)
    after = env.state_dict()
    for k in ("sim.qpos", "sim.qvel"):
        assert np.array_equal(before[k], after[k])
    for k in ("actions", "episode_length"):
        assert torch.equal(before[k], after[k])


def test_unstable_simulation_resets_only_that_robot_quietly(capfd):
    env = _env(3)
    env.reset()
    for _ in range(5):
        env.step(_zeros(3))
    env.engine.qvel[1, 6] = float("nan")
    _, r, d, info = env.step(_zeros(3))
    assert info["unstable"] == 1 and d.tolist() == [0.0, 1.0, 0.0] and r[1] == 0.0
    assert env.episode_length.tolist() == [6, 0, 6]
    assert torch.isfinite(env.engine.qpos).all()
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err


def test_time_outs_are_reported_apart_from_terminations():
    env = _env(2, episode_length_s=0.1)  # 5 policy steps
    env.reset()
    for i in range(5):
        _, _, d, info = env.step(_zeros(2))
    assert d.tolist() == [1.0, 1.0] and info["time_outs"].tolist() == [1.0, 1.0]
    assert info["episode"]["length"].tolist() == [5, 5]


def test_curriculum_moves_up_down_and_to_a_random_row():
    env = _env(3, terrain="slope")
    env.levels[:] = torch.tensor([4, 4, 9])
    ids = torch.arange(3)
    # robot 0 walked 5 m (> half a tile): up; robot 1 walked 1 m of the 10 m its
    # 1 m/s command asked for over 20 s (< half): down; robot 2 passed the last row
    env.update_curriculum(ids, torch.tensor([5.0, 1.0, 5.0]), torch.tensor([1.0, 1.0, 0.0]))
    assert env.levels[0] == 5 and env.levels[1] == 3
    assert 0 <= env.levels[2] < env.cfg.num_rows
    assert np.allclose(env.origins[1].numpy(), env.terrain.origins[3, int(env.cols[1])])
    rows = set()
    for _ in range(30):
        env.levels[2] = 9
        env.update_curriculum(torch.tensor([2]), torch.tensor([5.0]), torch.tensor([0.0]))
        rows.add(int(env.levels[2]))
    assert len(rows) > 3  # a random row, not a fixed one


def test_resets_use_one_identical_pose_at_the_platform_centre():
    env = _env(4, terrain="stairs_down")
    env.reset()
    q = env.robot_qpos()
    for i in range(4):
        o = env.terrain.origins[int(env.levels[i]), int(env.cols[i])]
        assert np.allclose(q[i, :3], o + [0, 0, 0.62])
        assert np.allclose(q[i, 7:], DEFAULT_JOINT_ANGLES)
    roll, pitch, yaw = roll_pitch_yaw(torch.tensor(q[:, 3:7]))
    assert torch.allclose(torch.stack([roll, pitch, yaw]), torch.zeros(3, 4, dtype=torch.float64))


def test_state_dict_restores_a_bit_identical_continuation():
    acts = _random_actions(1, 2, 20)
    env = AnymalEnv("rough", 2, seed=1, nthread=1, cfg=dataclasses.replace(EnvConfig(), push_interval_s=0.2))
    env.reset()
    for a in acts[:10]:
        env.step(a)
    sd = env.state_dict()
    ref = [env.step(a)[0] for a in acts[10:]]
    env2 = AnymalEnv("rough", 2, seed=1, nthread=1, cfg=dataclasses.replace(EnvConfig(), push_interval_s=0.2))
    env2.reset()
    env2.load_state_dict(sd)
    for a, r in zip(acts[10:], ref):
        assert torch.equal(env2.step(a)[0], r)


def test_training_conditions_default_to_legged_gyms_anymal_c():
    c = EnvConfig()
    assert c.add_noise and c.noise_level == 1.0
    assert c.push_robots and c.push_interval_s == 15.0 and c.max_push_vel_xy == 1.0
    assert c.randomize_friction and c.friction_range == (0.5, 1.25)
    assert c.randomize_base_mass and c.added_mass_range == (-5.0, 5.0)
    assert not c.randomize_reset  # the paper's identical spawn pose


def test_reset_randomisation_varies_the_spawn_only_when_on():
    env = _quiet(3, randomize_reset=True)
    env.reset()
    q, v = env.robot_qpos(), env.engine.qvel.numpy()
    assert not np.allclose(q[0, :2], q[1, :2]) and not np.allclose(q[0, 7:], q[1, 7:])
    assert not np.allclose(v[0, :6], 0.0)
    env = _quiet(3)
    env.reset()
    assert np.allclose(env.robot_qpos()[0, 7:], env.robot_qpos()[1, 7:])


def test_friction_and_mass_are_drawn_once_per_robot_with_their_own_flags():
    env = _env(6, randomize_base_mass=False)
    feet = [env.model.geom(f"{leg}_FOOT").id for leg in ("LF", "RF", "LH", "RH")]
    mu = env.engine.batch.expanded("geom_friction")[:, feet, 0]
    # the foot-ground contact acts with the mean of foot friction in [0.5, 1.25] and ground 1.0
    assert np.all((mu >= 0.75) & (mu <= 1.125)) and np.ptp(mu[:, 0]) > 0.01
    assert np.all(env.model.geom_priority[feet] == 1)
    assert env.engine.batch.expanded("body_mass") is None
    env = _env(6, randomize_friction=False)
    base = env.model.body("base").id
    dm = env.engine.batch.expanded("body_mass")[:, base] - env.model.body_mass[base]
    assert np.all(np.abs(dm) <= 5.0) and np.ptp(dm) > 0.5
    assert env.engine.batch.expanded("geom_friction") is None
    env = _quiet(2)
    assert env.engine.batch.expanded("geom_friction") is None and env.engine.batch.expanded("body_mass") is None
    assert np.isclose(env.model.geom_friction[feet[0], 0], 0.9)  # (0.8 + 1.0) / 2


def test_pushes_set_the_base_velocity_at_the_interval():
    env = _quiet(4, push_robots=True, push_interval_s=0.1)  # every 5 policy steps
    env.reset()
    for _ in range(5):
        env.step(_zeros(4))
    v_before = env.engine.qvel[:, :2].clone()
    env.step(_zeros(4))  # the 6th step begins with a push
    assert (env.engine.qvel[:, :2] - v_before).abs().max() > 0.2


def test_observation_noise_only_when_on():
    env = _quiet(2, add_noise=True)
    env.reset()
    assert not torch.equal(env.observe(), env.observe())
    noisy = env.observe() - env.observe()
    assert noisy[:, OBS_SLICES["commands"]].abs().max() == 0  # no noise on commands
    env = _quiet(2)
    env.reset()
    assert torch.equal(env.observe(), env.observe())


def test_fixed_commands_are_in_the_first_observation_after_a_reset():
    env = _quiet(2)
    cmd = [[0.7, -0.2, 0.3], [0.0, 0.0, -1.0]]
    env.set_commands(cmd)
    obs = env.reset()
    expected = torch.tensor(cmd) * torch.tensor([2.0, 2.0, 0.25])
    assert torch.allclose(obs[:, OBS_SLICES["commands"]], expected)
    env.engine.qpos[1, 3:7] = torch.tensor([0.0, 1.0, 0.0, 0.0], dtype=torch.float64)  # robot 1 falls
    env.engine.qpos[1, 2] = 0.3
    for _ in range(20):
        obs, _, d, _ = env.step(_zeros(2))
        if d[1]:
            break
    assert d[1] == 1.0
    assert torch.allclose(obs[:, OBS_SLICES["commands"]], expected)  # the reset robot's first observation


def test_substep_recording_keeps_the_physics_and_differences_at_the_sim_step():
    acts = _random_actions(2, 2, 10)
    plain, rec = _quiet(2, "rough"), AnymalEnv("rough", 2, seed=3, nthread=1, record_substeps=True,
                                              cfg=dataclasses.replace(EnvConfig(), **EVAL_OFF))
    plain.reset(), rec.reset()
    for a in acts:
        v0 = rec.engine.qvel[:, 6:].clone()
        o1, *_ = plain.step(a)
        o2, _, _, info = rec.step(a)
        assert torch.equal(o1, o2)  # one substep at a time is the same simulation
        sub = info["substeps"]
        cfg = rec.cfg
        assert sub["torques"].shape == (2, cfg.decimation, 12) and sub["dt"] == cfg.sim_dt
        assert sub["qpos"].shape == (2, cfg.decimation, rec.model.nq)
        assert torch.equal(sub["qpos"][:, -1], rec.engine.qpos.float())  # the last substep is the step's end
        assert torch.equal(sub["qvel_start"][:, 6:], v0) and torch.equal(sub["qvel"][:, -1], rec.engine.qvel)
        from ecim_ref import metrics
        v = torch.cat([sub["qvel_start"][:, None], sub["qvel"]], 1).numpy().swapaxes(0, 1)
        a = metrics.joint_acceleration(v[..., 6:], sub["dt"])  # eq. (20) at the simulation step
        assert a.shape == (cfg.decimation, 2, 12)
        assert np.allclose(a.sum(0) * cfg.sim_dt, (rec.engine.qvel[:, 6:] - v0).numpy(), atol=1e-9)
