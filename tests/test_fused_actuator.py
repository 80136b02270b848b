"""The collection's speed-ups keep the bits: the lagged PD law inside MuJoCo's step (fused_actuator.py) gives the
torch law's, unstable robots included, and env.step's task on one torch thread gives the threaded task's."""

import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from ecim_ref import fused_actuator
from ecim_ref.config import EnvConfig
from ecim_ref.env import AnymalEnv, load_model
from ecim_ref.terrain import make_terrain

pytestmark = pytest.mark.mujoco

needs_cc = pytest.mark.skipif(fused_actuator.function() is None, reason="no C compiler: the law runs in torch")


def _pair(terrain, n=32, seed=3):
    """The same robots twice: the law inside the step (fused) and in torch (the reference path)."""
    fused, ref = AnymalEnv(terrain, n, seed=seed, nthread=2), AnymalEnv(terrain, n, seed=seed, nthread=2)
    assert fused.engine.fused_law
    ref.engine.fused_law = False
    return fused, ref


def _same(a, b):
    for x, y in ((a.engine.qpos, b.engine.qpos), (a.engine.qvel, b.engine.qvel), (a.engine.ctrl, b.engine.ctrl),
                 (a.engine.actuator_force, b.engine.actuator_force), (a.engine.sensordata, b.engine.sensordata),
                 (a.actuator.tau, b.actuator.tau)):
        assert torch.equal(x, y)
    assert np.array_equal(a.engine.expected_time, b.engine.expected_time)


def _step_both(a, b, actions):
    ra, rb = a.step(actions), b.step(actions)
    for x, y in zip(ra[:3], rb[:3]):
        assert torch.equal(x, y)
    assert ra[3]["unstable"] == rb[3]["unstable"]
    assert torch.equal(ra[3]["next_obs"], rb[3]["next_obs"])
    _same(a, b)
    return ra


@needs_cc
@pytest.mark.parametrize("terrain", ["flat", "rough"])
def test_the_law_inside_the_step_gives_the_torch_laws_bits(terrain):
    a, b = _pair(terrain)
    g = torch.Generator().manual_seed(0)
    assert torch.equal(a.reset(), b.reset())
    for _ in range(120):  # falls and resets included
        _step_both(a, b, 1.5 * torch.randn(a.num_envs, 12, generator=g))


@needs_cc
def test_robots_that_go_unstable_are_replayed_on_the_reference_path():
    a, b = _pair("rough")
    g = torch.Generator().manual_seed(1)
    a.reset(), b.reset()
    kicks = {10: ("qvel", 3, slice(None), 1e11),  # past mjMAXVAL: MuJoCo resets the robot at the first substep
             20: ("qvel", 5, slice(6, None), 1e4),  # reset at the second substep, inside the one call
             30: ("qpos", 7, 7, float("nan"))}
    unstable = 0
    for t in range(40):
        if t in kicks:
            field, robot, cols, value = kicks[t]
            for env in (a, b):
                getattr(env.engine, field)[robot, cols] = value
        unstable += _step_both(a, b, torch.randn(a.num_envs, 12, generator=g))[3]["unstable"]
    assert unstable >= 3


@needs_cc
def test_the_callback_leaves_other_models_and_disarmed_rows_alone():
    assert fused_actuator.install()
    m = load_model(make_terrain("flat"))  # no userdata: not the law's model
    d1, d2 = mujoco.MjData(m), mujoco.MjData(m)
    d1.ctrl[:] = d2.ctrl[:] = 3.0
    mujoco.set_mjcb_control(None)
    mujoco.mj_step(m, d1)
    assert fused_actuator.install()
    mujoco.mj_step(m, d2)
    assert np.array_equal(d1.qpos, d2.qpos) and np.array_equal(d2.ctrl, np.full(m.nu, 3.0))
    m2 = load_model(make_terrain("flat"), nuserdata=fused_actuator.nuserdata(m.nu))
    d = mujoco.MjData(m2)
    d.ctrl[:] = 3.0
    d.userdata[1:] = 1.0  # a row not armed (userdata[0] != MAGIC)
    mujoco.mj_step(m2, d)
    assert np.array_equal(d.ctrl, np.full(m.nu, 3.0))


def test_without_the_fused_law_the_torch_law_runs(monkeypatch):
    monkeypatch.setenv("ECIM_FUSED_ACTUATOR", "0")
    assert not fused_actuator.install() or mujoco.get_mjcb_control() is fused_actuator.function()
    env = AnymalEnv("flat", 4, seed=0)
    assert not env.engine.fused_law
    env.reset()
    env.step(torch.zeros(4, 12))


def test_substep_recording_and_the_ideal_pd_keep_the_reference_path():
    assert AnymalEnv("flat", 2, seed=0, record_substeps=True).model.nuserdata == 0
    assert AnymalEnv("flat", 2, seed=0, cfg=EnvConfig(actuator="pd")).model.nuserdata == 0


def test_the_task_on_one_thread_gives_the_threaded_tasks_bits():
    cfg = dataclasses.replace(EnvConfig(), push_interval_s=0.2)  # training conditions, a push every 10 steps
    one, many = AnymalEnv("rough", 512, seed=4, cfg=cfg), AnymalEnv("rough", 512, seed=4, cfg=cfg)
    many.task_threads = None  # [512, 187] scans and [512, 235] observations: threaded under torch's setting
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert torch.equal(one.reset(), many.reset())
        g = torch.Generator().manual_seed(2)
        for _ in range(30):
            _step_both(one, many, torch.randn(512, 12, generator=g))
            assert torch.get_num_threads() == 2  # restored after each step
    finally:
        torch.set_num_threads(threads)
