"""The MuJoCo Warp engine (engine_warp.py) on Warp's CPU device, against the mujoco.batch engine.

Skipped when the gpu extra (mujoco-warp, warp-lang) is not installed, except
the test of the one-line error without it. Tolerances, after 100 physics
steps (25 policy steps) of 4 robots with their own foot friction and base
mass, from one start state and one control sequence (MJWarp is float32):

- flat plane, random actions (std 0.5): base position 1e-4 m, quaternion
  1e-4, joint angles 1e-4 rad, foot contacts identical at every policy step
  (measured: 1.0e-5 m, 1.1e-6, 6.1e-6 rad).
- rough tile (the spawn platform of the height field), dropped 2 cm and
  standing under the default controls: base position 1e-2 m, quaternion
  1e-2, joint angles 0.05 rad, foot contacts identical at the end (during
  the touch-down a foot's 1 N threshold may be crossed one policy step
  apart) (measured: 3.3e-3 m, 1.5e-3, 2.5e-2 rad).
  MJWarp's height-field collision keeps fewer contacts per foot than CPU
  MuJoCo's (e.g. 8 against 10 for four feet on one flat patch), so the two
  part after touch-down; under random actions on this tile they differ by
  4 cm and 0.15 rad after 100 steps, which no tolerance test could pin.

The kernels compile on the first use in a process (about 45 s for flat and
rough on one core, cached by Warp in ~/.cache/warp for later runs).
"""

import dataclasses
import sys

import numpy as np
import pytest
import torch

from ecim_ref import config as C
from ecim_ref import settings as S
from ecim_ref import task
from ecim_ref.config import EnvConfig
from ecim_ref.engine import make_engine
from ecim_ref.env import AnymalEnv, load_model
from ecim_ref.terrain import make_terrain

pytestmark = pytest.mark.mujoco

torch.set_num_threads(1)
N = 4
TOL = {  # terrain: (actions std, base position m, quaternion, joints rad)
    "flat": (0.5, 1e-4, 1e-4, 1e-4),
    "rough": (0.0, 1e-2, 1e-2, 0.05),
}


@pytest.fixture(scope="module")
def warp():
    pytest.importorskip("warp")
    return pytest.importorskip("mujoco_warp")


def _pair(terrain, **kw):
    cfg = dataclasses.replace(EnvConfig(), **kw)
    b = AnymalEnv(terrain, N, seed=3, nthread=1, cfg=cfg, engine="batch")
    w = AnymalEnv(terrain, N, seed=3, nthread=1, cfg=cfg, engine="warp", device="cpu")
    return b, w


def test_the_warp_engine_has_the_seams_interface(warp):
    import inspect
    from ecim_ref.engine import Engine
    from ecim_ref.engine_warp import WarpEngine
    for name, f in vars(Engine).items():
        if callable(f) and not name.startswith("_"):
            got = list(inspect.signature(getattr(WarpEngine, name)).parameters)
            assert got == list(inspect.signature(f).parameters), name
    w = AnymalEnv("flat", 2, seed=0, engine="warp", device="cpu").engine
    for name in Engine.__annotations__:
        assert hasattr(w, name), name


def test_a_missing_extra_is_a_one_line_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "warp", None)  # import warp raises ImportError
    monkeypatch.setitem(sys.modules, "mujoco_warp", None)
    monkeypatch.delitem(sys.modules, "ecim_ref.engine_warp", raising=False)
    model = load_model(make_terrain("flat"))
    with pytest.raises(ValueError, match=r"pip install -e '\.\[gpu\]'") as e:
        make_engine("warp", model, 2)
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="unknown engine"):
        make_engine("physx", model, 2)


@pytest.mark.parametrize("terrain", ["flat", "rough"])
def test_both_engines_agree_over_100_physics_steps(warp, terrain):
    std, tol_pos, tol_quat, tol_joint = TOL[terrain]
    b, w = _pair(terrain)
    assert w.engine.qpos.dtype == torch.float32 and w.sim_device.type == "cpu"
    ob, ow = b.reset(), w.reset()
    assert torch.allclose(ob, ow, atol=1e-5)
    g = torch.Generator().manual_seed(0)
    for _ in range(25):  # 25 policy steps = 100 physics steps
        a = torch.randn(N, 12, generator=g) * std
        _, _, db, ib = b.step(a)
        _, _, dw, iw = w.step(a)
        cb, cw = (e.engine.sensordata[:, e._s_feet] > 1.0 for e in (b, w))
        assert torch.equal(cb, cw) or terrain != "flat"  # on the height field: once they stand (below)
        assert not db.any() and not dw.any() and ib["unstable"] == iw["unstable"] == 0
    assert torch.equal(cb, cw)
    qb, qw = b.engine.qpos.double(), w.engine.qpos.double()
    err = [(qb[:, s] - qw[:, s]).abs().max().item() for s in (slice(0, 3), slice(3, 7), slice(7, None))]
    assert err[0] < tol_pos and err[1] < tol_quat and err[2] < tol_joint, err
    assert cb.any()  # the feet do touch the ground


def test_observations_and_rewards_from_one_state_agree(warp):
    b, w = _pair("rough")
    b.reset(), w.reset()
    g = torch.Generator().manual_seed(1)
    for _ in range(8):  # some motion, the feet on the ground
        b.step(torch.randn(N, 12, generator=g) * 0.3)
    w.load_state_dict(b.state_dict())  # the batch engine's state, bookkeeping and RNG (float64 -> float32)
    w.engine.sensordata[:] = b.engine.sensordata.float()  # the outputs of the last step
    w.engine.actuator_force[:] = b.engine.actuator_force.float()
    sb, sw = b._state(), w._state()
    # the observation, noise included (one RNG state), height scan of the tile: measured 3e-8
    assert torch.allclose(b._observe(sb).float(), w._observe(sw), atol=1e-6)
    for s, e in ((sb, b), (sw, w)):
        s.terminated, s.feet_air_time = s.extra["base_contact"], e.feet_air_time
        s.first_contact = (e.feet_air_time > 0) & (s.contacts | e.last_contacts)
    rb, tb = task.compute_rewards(sb, b.reward_scales, b.cfg)
    rw, tw = task.compute_rewards(sw, w.reward_scales, w.cfg)
    assert torch.allclose(rb.float(), rw, atol=1e-7)
    for k in tb:  # every reward term, before the clip at zero: measured relative 8e-7 at most
        assert torch.allclose(tb[k].float(), tw[k], rtol=1e-5, atol=1e-9), k
    assert torch.allclose(sum(tb.values()).float(), sum(tw.values()), rtol=1e-5, atol=1e-8)
    a = torch.randn(N, 12, generator=g) * 0.3  # and one policy step (4 physics steps) from that state:
    ob, rb1, _, _ = b.step(a)  # the feet's height-field contacts differ (module docstring): measured 0.04
    ow, rw1, _, _ = w.step(a)
    assert (ob - ow).abs().max() < 0.1 and (rb1 - rw1).abs().max() < 1e-3


def test_per_robot_friction_and_mass_and_an_unstable_robot_alone_is_reset(warp):
    w = AnymalEnv("flat", N, seed=3, nthread=1, engine="warp", device="cpu")
    m, eng = w.model, w.engine
    feet = [m.geom(f"{leg}_FOOT").id for leg in ("LF", "RF", "LH", "RH")]
    fr = warp_model_field(eng, "geom_friction")
    assert fr.shape[0] == N and torch.allclose(fr[:, feet, 0], w.foot_friction.float())
    mass = warp_model_field(eng, "body_mass")
    base = m.body("base").id
    assert torch.allclose(mass[:, base] - float(m.body_mass[base]), w.added_mass.float(), atol=1e-4)
    sub = warp_model_field(eng, "body_subtreemass")  # derived by mjw.set_const, per robot
    assert torch.allclose(sub[:, 0], mass.sum(1), atol=1e-3) and sub[:, 0].unique().numel() == N
    w.reset()
    w.step(torch.zeros(N, 12))
    eng.qvel[1, 2] = float("nan")
    _, rew, done, info = w.step(torch.zeros(N, 12))
    assert info["unstable"] == 1 and done.bool().tolist() == [False, True, False, False] and rew[1] == 0
    assert w.episode_length.tolist() == [2, 0, 2, 2] and torch.isfinite(eng.qpos).all()
    _, _, done, info = w.step(torch.zeros(N, 12))
    assert info["unstable"] == 0 and not done.any()


def warp_model_field(eng, name):
    import warp as wp
    return wp.to_torch(getattr(eng.m, name))


def test_buffer_sizes_come_from_a_probe_of_the_terrain(warp):
    from ecim_ref.engine_warp import MIN_NCONMAX, MIN_NJMAX, probe_sizes
    model = load_model(make_terrain("stepping_stones", seed=0))
    p = probe_sizes(model)
    assert p["points"] == 24 and p["ncon"] > 4 and p["nefc"] >= 4 * p["ncon"]
    assert probe_sizes(load_model(make_terrain("flat")))["ncon"] <= MIN_NCONMAX // 2
    assert 4 * (MIN_NCONMAX // 2) < MIN_NJMAX


def test_two_iterations_of_training_on_the_warp_engine_and_a_bit_exact_resume(warp, tmp_path):
    from ecim_ref.files import read_csv
    from ecim_ref.train import train
    cfg = S.validate(C.TrainConfig(variant="ppo", terrain="flat", budget="smoke", num_envs=N, iterations=2,
                                   nthread=1, torch_threads=1, engine="warp"))
    tr = train(cfg, tmp_path / "a", progress=False)
    assert tr.iteration == 2 and tr.env.engine.__class__.__name__ == "WarpEngine"
    rows = read_csv(tmp_path / "a" / "metrics.csv")
    assert len(rows) == 2 and all(np.isfinite(float(r["value_loss"])) for r in rows)
    train(cfg, tmp_path / "b", progress=False, stop_after=1)  # interrupted after one iteration ...
    train(cfg, tmp_path / "b", resume=True, progress=False)  # ... and resumed: Warp's CPU device is serial
    assert (tmp_path / "a" / "metrics.csv").read_text() == (tmp_path / "b" / "metrics.csv").read_text()
