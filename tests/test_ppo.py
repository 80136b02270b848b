"""Tests for ecim_ref/ppo.py (Sec. 2.3, eqs (1)-(4)): hand-computed values."""

import importlib.util
import math
import pathlib

import pytest
import torch

from ecim_ref.config import PPOConfig

torch.set_num_threads(1)

PPO_PATH = pathlib.Path(__file__).resolve().parents[1] / "ecim_ref" / "ppo.py"
_spec = importlib.util.spec_from_file_location("ppo_by_path", PPO_PATH)
ppo = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ppo)


def close(a, b, tol=1e-6):
    return torch.allclose(torch.as_tensor(a, dtype=torch.float32),
                          torch.as_tensor(b, dtype=torch.float32), atol=tol, rtol=0)


# --------------------------------------------------------------------- GAE
# gamma = 0.9, lam = 0.8, so gamma * lam = 0.72. T = 3 steps, N = 2 envs.
# env 0: r = [1, 1, 1], V = [0.5, 0.5, 0.5], terminated after t=1, V(s_3) = 2.
#   t=2: delta = 1 + 0.9*2 - 0.5 = 2.3                 A = 2.3
#   t=1: done  -> delta = 1 - 0.5 = 0.5                A = 0.5 (nothing flows back)
#   t=0: delta = 1 + 0.9*0.5 - 0.5 = 0.95              A = 0.95 + 0.72*0.5 = 1.31
#   returns = A + V = [1.81, 1.0, 2.8]
# env 1: r = [0, 1, 2], V = [1, 2, 3], timed out after t=0 with V(true s_1) = 4,
#   V(s_3) = 1. Bootstrap: r_0 <- 0 + 0.9*4 = 3.6 (only at the time-out).
#   t=2: delta = 2 + 0.9*1 - 3 = -0.1                  A = -0.1
#   t=1: delta = 1 + 0.9*3 - 2 = 1.7                   A = 1.7 + 0.72*(-0.1) = 1.628
#   t=0: done  -> delta = 3.6 - 1 = 2.6                A = 2.6
#   returns = [3.6, 3.628, 2.9]
GAMMA, LAM = 0.9, 0.8
REWARDS = torch.tensor([[1.0, 0.0], [1.0, 1.0], [1.0, 2.0]])
VALUES = torch.tensor([[0.5, 1.0], [0.5, 2.0], [0.5, 3.0]])
DONES = torch.tensor([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
TIMEOUTS = torch.tensor([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
TERMINAL_V = torch.tensor([[9.0, 4.0], [7.0, 8.0], [6.0, 5.0]])  # only [0, 1] is a time-out
LAST_V = torch.tensor([2.0, 1.0])
ADV = torch.tensor([[1.31, 2.6], [0.5, 1.628], [2.3, -0.1]])
RET = torch.tensor([[1.81, 3.6], [1.0, 3.628], [2.8, 2.9]])


def test_bootstrap_timeouts_adds_gamma_v_only_at_timeouts():
    r = ppo.bootstrap_timeouts(REWARDS, TIMEOUTS, TERMINAL_V, GAMMA)
    expected = REWARDS.clone()
    expected[0, 1] = 0.0 + 0.9 * 4.0
    assert close(r, expected)
    # a termination (env 0, t=1) gets no bootstrap; bool masks work too
    assert close(ppo.bootstrap_timeouts(REWARDS, TIMEOUTS.bool(), TERMINAL_V, GAMMA), expected)


def test_gae_hand_example():
    r = ppo.bootstrap_timeouts(REWARDS, TIMEOUTS, TERMINAL_V, GAMMA)
    adv, ret = ppo.compute_gae(r, VALUES, DONES, LAST_V, gamma=GAMMA, lam=LAM)
    assert close(adv, ADV, 1e-5)
    assert close(ret, RET, 1e-5)


def test_gae_without_bootstrap_differs_at_timeout():
    adv, _ = ppo.compute_gae(REWARDS, VALUES, DONES, LAST_V, gamma=GAMMA, lam=LAM)
    assert close(adv[0, 1], 0.0 - 1.0)  # r_0 = 0, no future: delta = -V = -1
    assert close(adv[:, 0], ADV[:, 0], 1e-5)  # env 0 has no time-out


def _filled_storage(T=3, N=2):
    st = ppo.RolloutStorage(N, T, obs_dim=1, act_dim=1)
    for t in range(T):
        st.add(torch.zeros(N, 1), torch.zeros(N, 1), torch.zeros(N, 1), torch.zeros(N),
               VALUES[t], REWARDS[t], DONES[t].bool(), TIMEOUTS[t].bool(), torch.zeros(N, 1))
    return st


def test_storage_compute_returns_bootstraps_and_normalises():
    st = _filled_storage()
    st.compute_returns(LAST_V, GAMMA, LAM, terminal_values=TERMINAL_V)
    assert close(st.returns, RET, 1e-5)
    assert close(st.advantages, (ADV - ADV.mean()) / ADV.std(), 1e-5)
    assert abs(st.advantages.mean().item()) < 1e-6 and abs(st.advantages.std().item() - 1) < 1e-5
    assert close(st.rewards, REWARDS)  # raw rewards kept
    # terminal_values=None: rsl_rl's approximation, gamma * V(s_t) = 0.9 * 1.0 at the time-out
    st.compute_returns(LAST_V, GAMMA, LAM)
    assert close(st.returns[0, 1], 0.9 * 1.0, 1e-5)


def test_add_beyond_num_steps_raises():
    st = _filled_storage()
    with pytest.raises(RuntimeError, match="full"):
        st.add(*([torch.zeros(2, 1)] * 9))
    st.clear()
    st.add(torch.zeros(2, 1), torch.zeros(2, 1), torch.zeros(2, 1), torch.zeros(2), torch.zeros(2),
           torch.zeros(2), torch.zeros(2), torch.zeros(2), torch.zeros(2, 1))
    assert st.step == 1


# ---------------------------------------------------------- eqs (1)-(4)
def test_surrogate_loss_hand_values_and_zero_grad_where_clipped():
    # epsilon = 0.2. Per sample: min(r A, clip(r, 0.8, 1.2) A)
    r = torch.tensor([1.1, 1.5, 0.5, 1.1, 1.5, 0.5])
    A = torch.tensor([2.0, 2.0, 2.0, -2.0, -2.0, -2.0])
    # A>0: r=1.1 -> 2.2 (inside); r=1.5 -> min(3.0, 2.4)=2.4 (clipped); r=0.5 -> min(1.0, 1.6)=1.0
    # A<0: r=1.1 -> -2.2 (inside); r=1.5 -> min(-3.0, -2.4)=-3.0; r=0.5 -> min(-1.0, -1.6)=-1.6 (clipped)
    per_sample = torch.tensor([2.2, 2.4, 1.0, -2.2, -3.0, -1.6])
    old = torch.zeros(6)
    logp = torch.log(r).requires_grad_(True)
    loss = ppo.surrogate_loss(ppo.importance_ratio(logp, old), A, clip_param=0.2)
    assert close(loss, -per_sample.mean(), 1e-6)
    loss.backward()
    clipped = torch.tensor([False, True, False, False, False, True])
    assert torch.all(logp.grad[clipped] == 0)
    # unclipped: d/dlogp of -(r A)/n = -r A / n
    assert close(logp.grad[~clipped], (-r * A / 6)[~clipped], 1e-6)
    assert torch.all(logp.grad[~clipped] != 0)


def test_value_loss_clipped_vs_unclipped():
    V = torch.tensor([1.0, 0.6, 0.0])
    V_old = torch.tensor([0.5, 0.5, 0.5])
    R = torch.tensor([1.2, 0.0, 0.4])
    # unclipped (V-R)^2 = [0.04, 0.36, 0.16]
    # V_clip = V_old + clip(V - V_old, +-0.2) = [0.7, 0.6, 0.3] -> (V_clip-R)^2 = [0.25, 0.36, 0.01]
    # max = [0.25, 0.36, 0.16]
    assert close(ppo.value_loss(V, V_old, R, 0.2, clipped=False), 0.56 / 3, 1e-6)
    assert close(ppo.value_loss(V, V_old, R, 0.2, clipped=True), 0.77 / 3, 1e-6)


def test_ppo_loss_eq4():
    assert close(ppo.ppo_loss(torch.tensor(-1.5), torch.tensor(0.4), c1=0.5), -1.3)


def test_adaptive_lr():
    assert math.isclose(ppo.adaptive_lr(1e-3, 0.05, 0.01), 1e-3 / 1.5)   # kl > 2 * desired
    assert math.isclose(ppo.adaptive_lr(1e-3, 0.001, 0.01), 1.5e-3)      # 0 < kl < desired / 2
    assert ppo.adaptive_lr(1e-3, 0.01, 0.01) == 1e-3                     # in band
    assert ppo.adaptive_lr(1e-3, 0.0, 0.01) == 1e-3                      # kl = 0: unchanged
    assert ppo.adaptive_lr(1.2e-5, 0.05, 0.01) == 1e-5                   # floor
    assert ppo.adaptive_lr(9e-3, 0.001, 0.01) == 1e-2                    # cap


# ------------------------------------------------------------- Gaussians
def test_gaussian_helpers_match_closed_forms():
    g = torch.Generator().manual_seed(0)
    mu, std = torch.randn(5, 3, generator=g), torch.rand(3, generator=g) + 0.5
    a = torch.randn(5, 3, generator=g)
    normal = torch.distributions.Normal(mu, std.expand(5, 3))
    assert close(ppo.gaussian_log_prob(mu, std, a), normal.log_prob(a).sum(-1), 1e-5)
    assert close(ppo.gaussian_entropy(std, (5,)), normal.entropy().sum(-1), 1e-5)
    assert ppo.gaussian_entropy(std, 5).shape == (5,)
    assert close(ppo.gaussian_kl(mu, std, mu, std), torch.zeros(5), 1e-6)
    # 1-D: KL(N(0, 1) || N(1, 2^2)) = log 2 + (1 + 1) / 8 - 1/2
    kl = ppo.gaussian_kl(torch.tensor([[0.0]]), torch.tensor([1.0]), torch.tensor([[1.0]]), torch.tensor([2.0]))
    assert close(kl, [math.log(2.0) + 2.0 / 8.0 - 0.5], 1e-6)
    ref = torch.distributions.kl_divergence(normal, torch.distributions.Normal(mu + 0.3, 2 * std)).sum(-1)
    assert close(ppo.gaussian_kl(mu, std, mu + 0.3, 2 * std), ref, 1e-5)


# ----------------------------------------------------------- actor-critic
def test_actor_critic_shapes_and_deterministic_act():
    torch.manual_seed(0)
    ac = ppo.ActorCritic(4, 2, actor_hidden=(16,), critic_hidden=(16,), init_std=0.5)
    assert close(ac.std, [0.5, 0.5]) and close(ac.log_std, [math.log(0.5)] * 2)
    obs = torch.randn(7, 4)
    a1, lp, v, mean = ac.act(obs, torch.Generator().manual_seed(3))
    a2, *_ = ac.act(obs, torch.Generator().manual_seed(3))
    a3, *_ = ac.act(obs, torch.Generator().manual_seed(4))
    assert a1.shape == (7, 2) and lp.shape == (7,) and v.shape == (7,) and mean.shape == (7, 2)
    assert torch.equal(a1, a2) and not torch.equal(a1, a3)
    assert torch.equal(ac.act_inference(obs), mean)
    lp2, ent, v2, mean2 = ac.evaluate(obs, a1)
    assert close(lp2, lp) and ent.shape == (7,) and lp2.requires_grad and v2.requires_grad


# -------------------------------------------------------------- minibatches
def _coded_storage(T=5, N=6):
    """obs[t, n] = (t, n); next_obs = (t + 1, n); done where (t + n) % 4 == 0."""
    st = ppo.RolloutStorage(N, T, obs_dim=2, act_dim=1)
    for t in range(T):
        n = torch.arange(N, dtype=torch.float32)
        obs = torch.stack([torch.full((N,), float(t)), n], -1)
        done = ((t + n) % 4 == 0).float()
        st.add(obs, obs + torch.tensor([1.0, 0.0]), torch.zeros(N, 1), torch.zeros(N), torch.zeros(N),
               torch.randn(N), done, torch.zeros(N), torch.zeros(N, 1))
    st.compute_returns(torch.zeros(N), 0.99, 0.95)
    return st


def code(obs):
    return (obs[:, 0] * 100 + obs[:, 1]).long()


def test_minibatches_cover_each_sample_once_pair_and_repeat():
    st = _coded_storage()  # B = 30; 4 minibatches -> sizes 8, 8, 7, 7
    order = []
    batches = list(st.minibatches(4, 3, torch.Generator().manual_seed(1)))
    assert len(batches) == 12
    all_codes = torch.sort(code(st.obs.flatten(0, 1))).values
    for e in range(3):
        epoch = batches[4 * e: 4 * e + 4]
        codes = torch.cat([code(b["obs"]) for b in epoch])
        assert torch.equal(torch.sort(codes).values, all_codes)
        order.append(codes)
    for b in batches:
        assert close(b["next_obs"] - b["obs"], torch.tensor([1.0, 0.0]).expand_as(b["obs"]))
        expected_valid = 1.0 - ((b["obs"][:, 0] + b["obs"][:, 1]) % 4 == 0).float()
        assert torch.equal(b["pair_valid"], expected_valid)
        assert set(b) >= {"obs", "next_obs", "pair_valid", "actions", "old_log_probs",
                          "old_values", "returns", "advantages", "old_means"}
    assert not torch.equal(order[0], order[1])  # fresh permutation per epoch
    again = [code(b["obs"]) for b in st.minibatches(4, 3, torch.Generator().manual_seed(1))]
    assert torch.equal(torch.cat(again), torch.cat(order))


def test_minibatches_require_returns():
    st = ppo.RolloutStorage(2, 1, 1, 1)
    with pytest.raises(RuntimeError):
        next(st.minibatches(1, 1, torch.Generator()))


# ------------------------------------------------------------- ppo_update
def test_ppo_update_learns_contextual_bandit():
    # one-step episodes, reward -(a - 0.5)^2 whatever the context: optimum mu = 0.5
    torch.manual_seed(0)
    T, N = 4, 64
    ac = ppo.ActorCritic(2, 1, actor_hidden=(32, 32), critic_hidden=(32, 32), init_std=1.0)
    opt = torch.optim.Adam(ac.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    st = ppo.RolloutStorage(N, T, 2, 1)
    probe = torch.randn(256, 2, generator=g)
    err0 = (ac.act_inference(probe) - 0.5).abs().mean().item()
    lr, calls = 1e-3, []

    def loss_fn(L_ppo, entropy, coef, model, batch):
        calls.append(batch["obs"].shape[0])
        return ppo.entropy_bonus_loss(L_ppo, entropy, coef)[0], {"extra_term": 2.0}

    for _ in range(12):
        st.clear()
        for _t in range(T):
            obs = torch.randn(N, 2, generator=g)
            a, lp, v, mu = ac.act(obs, g)
            r = -(a[:, 0] - 0.5) ** 2
            st.add(obs, obs, a, lp, v, r, torch.ones(N), torch.zeros(N), mu)
        st.compute_returns(torch.zeros(N), 0.99, 0.95)
        stats, lr = ppo.ppo_update(ac, opt, st, PPOConfig(), generator=g, entropy_coef=0.005, learning_rate=lr,
                                   loss_fn=loss_fn)
    err1 = (ac.act_inference(probe) - 0.5).abs().mean().item()
    assert err1 < 0.5 * err0, (err0, err1)
    assert set(stats) >= {"surrogate_loss", "value_loss", "entropy", "kl", "clip_fraction",
                          "learning_rate", "extra_term"}
    assert stats["extra_term"] == 2.0 and stats["learning_rate"] == lr == opt.param_groups[0]["lr"]
    assert lr != 1e-3  # the adaptive schedule moved it
    assert len(calls) == 12 * 5 * 4 and calls[0] == T * N // 4


def test_explained_variance():
    R = torch.tensor([1.0, 2.0, 3.0, 4.0])
    assert ppo.explained_variance(R, R) == pytest.approx(1.0)
    assert ppo.explained_variance(torch.full((4,), 2.5), R) == pytest.approx(0.0)
    assert math.isnan(ppo.explained_variance(R, torch.ones(4)))


