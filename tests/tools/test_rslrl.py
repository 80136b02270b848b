"""rslrl.py: rsl_rl 5's OnPolicyRunner trains on AnymalEnv through the VecEnv adapter (skipped without rsl_rl)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("rsl_rl")
pytest.importorskip("tensordict")

from ecim_ref import config as C  # noqa: E402
from ecim_ref.tools import rslrl  # noqa: E402
from ecim_ref.env import AnymalEnv  # noqa: E402
from ecim_ref.task import NUM_OBS  # noqa: E402

pytestmark = pytest.mark.mujoco


def _vec(n=8, steps=8, **cfg):
    env = AnymalEnv("flat", n, seed=3, nthread=1, cfg=C.EnvConfig(**cfg))
    return rslrl.RslRlVecEnv(env, steps_per_iteration=steps)


def test_observation_groups_and_extras():
    vec = _vec(4, 0, episode_length_s=0.1)  # 5-step episodes: time-outs and episode logs within a few steps
    obs = vec.get_observations()
    assert set(obs.keys()) == {"policy", "critic"} and obs["policy"].shape == (4, NUM_OBS)
    assert obs.batch_size == torch.Size([4])
    seen_episode = False
    for _ in range(6):
        obs, rew, dones, extras = vec.step(torch.zeros(4, 12))
        assert rew.shape == (4,) and dones.shape == (4,)
        assert extras["time_outs"].shape == (4,)
        assert all(k.startswith("/") for k in extras["log"])
        if "episode" in extras:
            seen_episode = True
            assert bool(extras["time_outs"].all())
            e = extras["episode"]
            assert {"return", "length", "rew_tracking_lin_vel"} <= set(e) and float(e["length"]) == 5.0
            assert torch.equal(vec.episode_length_buf, torch.zeros(4, dtype=torch.long))
    assert seen_episode
    assert vec.max_episode_length == 5 and vec.num_actions == 12


def test_two_rsl_rl_iterations_on_our_env():
    vec = _vec(8, 8)
    torch.manual_seed(0)
    cfg = rslrl.train_cfg(C.PPOConfig(actor_hidden=(32, 32), critic_hidden=(32, 32)), num_steps=8)
    runner = rslrl.make_runner(vec, cfg)
    before = [p.detach().clone() for p in runner.alg.actor.parameters()]
    runner.learn(2)
    assert [r["iteration"] for r in vec.rows] == [1, 2]
    assert [r["env_steps"] for r in vec.rows] == [64, 128]
    changed = [not torch.equal(a, b) for a, b in zip(before, runner.alg.actor.parameters())]
    assert any(changed)  # the update ran
    policy = runner.get_inference_policy()
    with torch.no_grad():
        a = policy(vec.get_observations())
    assert a.shape == (8, 12) and bool(torch.isfinite(a).all())


def test_random_initial_episode_lengths_reach_the_env():
    vec = _vec(4, 8)
    vec.episode_length_buf = torch.tensor([0, 10, 20, 30])
    own = vec.env.episode_length
    got = own.cpu().numpy() if torch.is_tensor(own) else np.asarray(own)
    assert got.tolist() == [0, 10, 20, 30]


def test_crosscheck_summary_and_figure(tmp_path):
    x = np.arange(1, 41) * 100.0
    ours = {"seed1": (x, np.linspace(0, 10, 40)), "seed2": (x, np.linspace(0, 11, 40))}
    theirs = {"seed1": (x, np.linspace(0, 9, 40)), "seed2": (x, np.linspace(0, 12, 40))}
    s = rslrl.summarize(ours, theirs, window=1)
    assert s["ours_inside_band_share"] == 1.0 and s["iterations"] == 40
    assert s["ours_final"]["seed1"] == pytest.approx(np.linspace(0, 10, 40)[-4:].mean())
    out = rslrl.plot_crosscheck(ours, theirs, tmp_path / "cc.png", "test")
    assert out.stat().st_size > 1000


def test_crosscheck_reads_our_committed_runs_and_checks_their_configuration(tmp_path):
    """--ours RESULTS: our curve is the committed run's metrics.csv (nothing of ours is trained);
    a run of another configuration is a one-line error."""
    from ecim_ref.train import train
    sets = ["ppo.actor_hidden=16,16", "ppo.critic_hidden=16,16", "nthread=1", "torch_threads=1"]
    from ecim_ref import settings as S
    cfg = S.apply_overrides(C.TrainConfig(variant="ppo", terrain="flat", budget="smoke", seed=1), sets)
    train(cfg, tmp_path / "res" / "runs" / "ppo" / "flat" / "seed1", progress=False)
    s = rslrl.crosscheck(tmp_path / "cc", tmp_path / "cc.png", budget="smoke", seeds=(1,), nthread=1,
                         torch_threads=1, progress=False, overrides=sets, ours_from=tmp_path / "res")
    assert not (tmp_path / "cc" / "ours").exists() and (tmp_path / "cc" / "rsl_rl" / "seed1" / "metrics.csv").is_file()
    assert s["iterations"] == C.BUDGETS["smoke"].iterations and s["actor_hidden"] == [16, 16]
    assert (tmp_path / "cc.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="is a run of another configuration"):
        rslrl.crosscheck(tmp_path / "cc2", tmp_path / "cc2.png", budget="smoke", seeds=(1,), nthread=1,
                         torch_threads=1, progress=False, overrides=sets[:1], ours_from=tmp_path / "res")
    with pytest.raises(ValueError, match="no run at"):
        rslrl.crosscheck(tmp_path / "cc3", tmp_path / "cc3.png", budget="smoke", seeds=(2,), nthread=1,
                         torch_threads=1, progress=False, overrides=sets, ours_from=tmp_path / "res")
