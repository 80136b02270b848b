"""One ECIM update on a tiny batch, observed from inside: what reaches the loss and GAE.

AECPOM's beta_t is the entropy coefficient the loss uses; L_smooth is in the
loss and its gradient reaches the actor's mean; the intrinsic rewards are in
the rewards GAE sees; AECPOM's return G counts extrinsic reward only; each
ablation switches off exactly its module.
"""

import dataclasses
import tempfile

import pytest
import torch

from ecim_ref import config as C
from ecim_ref import ecim, ppo
from ecim_ref.train import Trainer

pytestmark = pytest.mark.mujoco


def one_iteration(variant, monkeypatch, prepare=None):
    """Run one smoke iteration of `variant` (5-step episodes) and record what flowed where."""
    cfg = C.TrainConfig(variant=variant, terrain="flat", budget="smoke", seed=2, nthread=1, torch_threads=1)
    cfg.env = dataclasses.replace(cfg.env, episode_length_s=0.1)  # 5 policy steps: episodes end in the rollout
    rec = {"losses": [], "gae_rewards": None, "env_rewards": [], "dones": [], "bonuses": None}
    tr = Trainer(cfg, tempfile.mkdtemp())
    if prepare:
        prepare(tr)

    real_total_loss = ecim.total_loss

    def total_loss(L_ppo, L_smooth, entropy, beta_t):
        r = dict(L_smooth=L_smooth.detach(), beta_t=beta_t)
        if not rec["losses"] and L_smooth.requires_grad:  # where the gradient of L_smooth goes, first minibatch
            actor, critic = list(tr.ac.actor.parameters()), list(tr.ac.critic.parameters())
            r["g_actor"] = torch.autograd.grad(L_smooth, actor, retain_graph=True, allow_unused=True)
            r["g_critic"] = torch.autograd.grad(L_smooth, critic, retain_graph=True, allow_unused=True)
            r["requires_grad"] = True
        rec["losses"].append(r)
        return real_total_loss(L_ppo, L_smooth, entropy, beta_t)

    monkeypatch.setattr(ecim, "total_loss", total_loss)
    real_bonus = ppo.entropy_bonus_loss

    def entropy_bonus_loss(L_ppo, entropy, coef, actor_critic=None, batch=None):
        rec["losses"].append(dict(L_smooth=None, beta_t=coef))
        return real_bonus(L_ppo, entropy, coef)

    monkeypatch.setattr(ecim, "entropy_bonus_loss", entropy_bonus_loss)  # the name Objective.loss_fn returns
    real_bootstrap = ppo.bootstrap_timeouts

    def bootstrap_timeouts(rewards, *a, **k):  # the rewards GAE sees, before the time-out bootstrap
        rec["gae_rewards"] = rewards.clone()
        return real_bootstrap(rewards, *a, **k)

    monkeypatch.setattr(ppo, "bootstrap_timeouts", bootstrap_timeouts)
    real_step = tr.env.step

    def step(actions):
        out = real_step(actions)
        rec["env_rewards"].append(out[1].clone())
        rec["dones"].append(out[2].clone())
        return out

    tr.env.step = step
    if tr.objective.imdeem is not None:
        real_rewards = tr.objective.imdeem.rewards

        def rewards(*a):
            rec["bonuses"] = real_rewards(*a)
            return rec["bonuses"]

        tr.objective.imdeem.rewards = rewards
    tr.iterate()
    return tr, rec


def test_beta_t_of_aecpom_is_the_entropy_coefficient_the_loss_uses(monkeypatch):
    def half_way(tr):  # R_t = R_max / 2 -> beta_t = beta_max / 2 (decay schedule), whatever the rollout adds
        tr.objective.aecpom.window.extend([tr.objective.aecpom.R_max / 2] * tr.objective.aecpom.tau)

    tr, rec = one_iteration("ecim", monkeypatch, half_way)
    aec = tr.objective.aecpom
    betas = {r["beta_t"] for r in rec["losses"]}
    assert len(rec["losses"]) == 5 * 4  # every minibatch of every epoch went through eq. (16)
    assert betas == {aec.beta_t} and aec.beta_t != C.PPOConfig().entropy_coef
    assert aec.beta_max / 2 * 0.8 < aec.beta_t < aec.beta_max * 0.6


def test_smoothness_loss_is_in_the_loss_and_its_gradient_reaches_the_actor_mean(monkeypatch):
    tr, rec = one_iteration("ecim", monkeypatch)
    r = rec["losses"][0]
    assert r.get("requires_grad") and r["L_smooth"].item() > 0
    assert all(g is not None for g in r["g_actor"]) and sum(g.abs().sum() for g in r["g_actor"]) > 0
    assert all(g is None for g in r["g_critic"])  # MCRF acts on the policy mean only


def test_intrinsic_rewards_reach_gae_and_the_aecpom_return_is_extrinsic(monkeypatch):
    tr, rec = one_iteration("ecim", monkeypatch)
    r_ext = torch.stack(rec["env_rewards"])
    b = rec["bonuses"]
    expected = r_ext + b["r_icm"] + b["r_rnd"] + b["r_cnt"]  # eq. (15)
    assert torch.allclose(rec["gae_rewards"], expected)
    assert (rec["gae_rewards"] - r_ext).abs().max() > 0
    # AECPOM's window holds G = sum_k gamma^k r_k of the extrinsic rewards of each finished episode
    dones = torch.stack(rec["dones"]).bool()
    gamma, G, disc, finished = tr.cfg.ppo.gamma, torch.zeros(r_ext.shape[1]), torch.ones(r_ext.shape[1]), []
    for t in range(r_ext.shape[0]):
        G, disc = G + disc * r_ext[t], disc * gamma
        finished += G[dones[t]].tolist()
        G, disc = torch.where(dones[t], 0.0, G), torch.where(dones[t], 1.0, disc)
    assert finished and list(tr.objective.aecpom.window) == pytest.approx(finished, rel=1e-6)


def test_with_a_cap_gae_sees_the_bonuses_scaled_by_bonus_scale_and_the_factor_is_logged(monkeypatch):
    def capped(tr):
        tr.objective.cfg = dataclasses.replace(tr.objective.cfg, intrinsic_cap=0.5)

    tr, rec = one_iteration("ecim", monkeypatch, capped)
    r_ext = torch.stack(rec["env_rewards"])
    b = rec["bonuses"]
    r_int = b["r_icm"] + b["r_rnd"] + b["r_cnt"]
    k = tr.rows[-1]["int_scale"]
    assert k == pytest.approx(min(1.0, 0.5 * float(r_ext.double().sum()) / float(r_int.double().sum())))
    assert 0 <= k < 1  # a smoke run's task reward is far below its bonuses
    assert torch.allclose(rec["gae_rewards"], r_ext + k * r_int)  # eq. (15) with the bonuses scaled


@pytest.mark.parametrize("variant, aecpom, mcrf, imdeem", [
    ("ppo", False, False, False), ("ecim", True, True, True), ("ecim_minus_aecpom", False, True, True),
    ("ecim_minus_mcrf", True, False, True), ("ecim_minus_imdeem", True, True, False)])
def test_each_ablation_switches_off_exactly_its_module(variant, aecpom, mcrf, imdeem, monkeypatch):
    tr, rec = one_iteration(variant, monkeypatch)
    obj = tr.objective
    assert (obj.aecpom is not None, obj.mcrf is not None, obj.imdeem is not None) == (aecpom, mcrf, imdeem)
    betas = {r["beta_t"] for r in rec["losses"]}
    if aecpom:
        assert betas == {obj.aecpom.beta_t}
    else:
        assert betas == {C.PPOConfig().entropy_coef}  # PPO's constant coefficient
    smooth = [r["L_smooth"] for r in rec["losses"]]
    if variant == "ppo":
        assert smooth == [None] * len(smooth)  # plain PPO's loss, not eq. (16)
    elif mcrf:
        assert all(s.item() > 0 for s in smooth)
    else:
        assert all(s.item() == 0 for s in smooth)
    r_ext = torch.stack(rec["env_rewards"])
    if imdeem:
        assert (rec["gae_rewards"] - r_ext).abs().max() > 0
    else:
        assert torch.equal(rec["gae_rewards"], r_ext)
