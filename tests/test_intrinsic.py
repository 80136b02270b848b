"""Tests for ecim_ref/intrinsic.py (IMDEEM, Sec. 3.3-3.4, eqs (11)-(15))."""

import io
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ecim_ref.intrinsic import (ICM, IMDEEM, RND, PseudoCount, RewardNormaliser,  # noqa: E402
                                RunningMeanStd, bonus_scale, combined_reward)

torch.set_num_threads(1)
MODULE = ROOT / "ecim_ref" / "intrinsic.py"


# ---- RunningMeanStd / reward normalisation ------------------------------------------------------

def test_running_mean_std_matches_numpy_over_chunks():
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, size=(1000, 3)) * np.array([1.0, 10.0, 0.1])
    rms = RunningMeanStd((3,))
    start = 0
    for size in (1, 7, 100, 2, 390, 500):
        rms.update(torch.from_numpy(data[start:start + size]))
        start += size
        np.testing.assert_allclose(rms.mean.numpy(), data[:start].mean(0), rtol=1e-10)
        if start > 1:
            np.testing.assert_allclose(rms.var.numpy(), data[:start].var(0), rtol=1e-10)
    assert rms.count == 1000
    scalar = RunningMeanStd(())
    for chunk in np.array_split(data[:, 0], 9):
        scalar.update(torch.from_numpy(chunk).reshape(3, -1) if chunk.size % 3 == 0 else torch.from_numpy(chunk))
    assert scalar.mean.item() == pytest.approx(data[:, 0].mean(), rel=1e-10)
    assert scalar.var.item() == pytest.approx(data[:, 0].var(), rel=1e-10)
    z = rms.normalise(torch.from_numpy(data), clip=1.0)
    assert z.abs().max() <= 1.0


def test_reward_normaliser_uses_std_of_discounted_returns():
    g = torch.Generator().manual_seed(0)
    T, N, gamma = 6, 3, 0.9
    raw = torch.rand(T, N, generator=g, dtype=torch.float64)
    dones = torch.zeros(T, N, dtype=torch.bool)
    dones[2, 0] = dones[4, 1] = True
    G, returns = np.zeros(N), []
    for t in range(T):  # hand-rolled Burda filter with resets
        G = gamma * G + raw[t].numpy()
        returns.append(G.copy())
        G[dones[t].numpy()] = 0.0
    rn = RewardNormaliser(gamma, outlier_sigma=0)  # Burda's as published
    out = rn(raw, dones)
    var = np.var(np.stack(returns))
    assert rn.rms.var.item() == pytest.approx(var, rel=1e-10)
    assert torch.allclose(out, raw / np.sqrt(var + 1e-8))


def test_reward_normaliser_winsorises_an_outlier_at_k_std_of_what_it_has_seen():
    k, gamma = 5.0, 0.5
    rn = RewardNormaliser(gamma, outlier_sigma=k)
    first = torch.tensor([[1.0, 3.0]], dtype=torch.float64)  # T = 1, N = 2: mean 2, std 1
    rn(first, torch.ones(1, 2, dtype=torch.bool))  # no statistics yet: nothing clipped; G reset after
    assert rn.raw_rms.mean.item() == pytest.approx(2.0) and rn.raw_rms.var.item() == pytest.approx(1.0)
    var_G = rn.rms.var.item()  # G = r on this first step: var 1
    outlier = torch.tensor([[1e6, 2.0]], dtype=torch.float64)
    out = rn(outlier, torch.zeros(1, 2, dtype=torch.bool))
    # the raw 1e6 is clipped at mean + 5 std = 2 + 5 * 1 = 7 before the sum and the scale see it
    clipped = torch.tensor([[7.0, 2.0]], dtype=torch.float64)
    assert rn.raw_rms.mean.item() == pytest.approx((1 + 3 + 7 + 2) / 4)
    # the sums G = (7, 2) are within mean +- 5 std of the first G's (2 +- 5), so they enter as they are
    G = np.array([1.0, 3.0, 7.0, 2.0])
    assert var_G == pytest.approx(1.0) and rn.rms.var.item() == pytest.approx(np.var(G))
    assert torch.allclose(out, clipped / np.sqrt(np.var(G) + 1e-8))
    burda = RewardNormaliser(gamma, outlier_sigma=0)
    burda(first, torch.ones(1, 2, dtype=torch.bool))
    assert burda(outlier, torch.zeros(1, 2, dtype=torch.bool))[0, 1] < 1e-5 * out[0, 1]  # the outlier sets the scale


@pytest.mark.mujoco
def test_a_robot_falling_off_rough_ground_does_not_silence_the_others_icm_bonus():
    """The committed ECIM runs off flat ground lost r_icm (6e-5 to 1e-10..1e-12) within a few iterations of
    robots leaving the height field: a robot in free fall has observations of 1e2 and more, an ICM error 1e6
    times the usual, and the running std of Burda's normaliser kept it. Here one of 16 robots on rough ground
    is put off the field, falling at 98 m/s (10 s of free fall), for the last four of five rollouts."""
    from ecim_ref.ecim import NOVELTY_STATES
    from ecim_ref.env import AnymalEnv

    def others_r_icm(fall: bool, k: float) -> float:
        env = AnymalEnv("rough", 16, seed=3, nthread=1)
        idx = torch.tensor(NOVELTY_STATES["proprio+scan"])
        torch.manual_seed(0)
        im = IMDEEM(len(idx), 12, seed=0, batch_size=256, outlier_sigma=k)
        g, obs = torch.Generator().manual_seed(1), env.reset()
        for j in range(5):
            roll = {"s": [], "a": [], "s2": [], "d": []}
            for t in range(24):
                if fall and j == 1 and t == 0:
                    env.engine.qpos[0, :2] = -100.0  # off the height field
                    env.engine.qvel[0, 2] = -98.0
                a = 0.3 * torch.randn(16, 12, generator=g)
                nobs, _, d, info = env.step(a)
                for key, v in zip(roll, (obs[:, idx], a, info["next_obs"][:, idx], d)):
                    roll[key].append(v)
                obs = nobs
            s, a, s2, d = (torch.stack(v) for v in roll.values())
            r = im.rewards(s, a, s2, d)["r_icm"]
            im.update(s.flatten(0, 1), a.flatten(0, 1), s2.flatten(0, 1), dones=d.flatten(0, 1))
        return float(r[:, 1:].mean())

    assert others_r_icm(True, 5.0) > 0.5 * others_r_icm(False, 5.0)
    assert others_r_icm(True, 0.0) < 0.05 * others_r_icm(False, 0.0)  # Burda's as published: silenced


# ---- RND, eq. (12) ----------------------------------------------------------------------------

def test_rnd_reward_falls_on_a_repeated_state_and_stays_high_elsewhere():
    torch.manual_seed(0)
    D = 8
    rnd = RND(D, embed_dim=16, hidden=64, eta_rnd=1.0, lr=3e-3)
    g = torch.Generator().manual_seed(1)
    rnd.obs_rms.update(torch.randn(4096, D, generator=g))  # broad observation statistics
    s0 = torch.randn(1, D, generator=g)
    unseen = torch.randn(256, D, generator=g)
    before = rnd.reward(s0).item()
    rnd.update(s0.expand(64, D), num_steps=300, batch_size=64, generator=2, update_obs_stats=False)
    after = rnd.reward(s0).item()
    assert after < 0.05 * before
    assert rnd.reward(unseen).mean().item() > 10 * after
    # eta multiplies the error: eq. (12)
    assert torch.allclose(rnd.reward(unseen), rnd.eta_rnd * rnd.error(unseen))


def test_rnd_target_is_fixed_and_eta_applies_after_normalisation():
    torch.manual_seed(0)
    rnd = RND(4, eta_rnd=0.5)
    tgt = {k: v.clone() for k, v in rnd.nets["target"].state_dict().items()}
    assert not any(p.requires_grad for p in rnd.nets["target"].parameters())
    s = torch.randn(5, 3, 4)
    rnd.update(s, num_steps=5, batch_size=8, generator=0)
    assert all(torch.equal(v, rnd.nets["target"].state_dict()[k]) for k, v in tgt.items())
    dones = torch.zeros(5, 3, dtype=torch.bool)
    state = rnd.state_dict()
    r1 = rnd.reward(s, dones)
    rnd.load_state_dict(state)
    rnd.eta_rnd = 1.0
    assert torch.allclose(rnd.reward(s, dones), 2 * r1)  # eta does not cancel


# ---- ICM, eq. (11) ----------------------------------------------------------------------------

def test_icm_forward_error_falls_with_training():
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(3)
    D, A, B = 6, 3, 256
    Adyn, Bdyn = 0.3 * torch.randn(D, D, generator=g), torch.randn(D, A, generator=g)
    s, a = torch.randn(B, D, generator=g), torch.randn(B, A, generator=g)
    s_next = s @ Adyn.T + a @ Bdyn.T
    icm = ICM(D, A, feature_dim=16, hidden=64, eta_icm=0.5)
    before = icm.error(s, a, s_next).mean().item()
    L0 = icm.loss(s, a, s_next).item()
    logs = icm.update(s, a, s_next, num_steps=300, batch_size=B, generator=4)
    after = icm.error(s, a, s_next).mean().item()
    assert after < 0.5 * before
    assert icm.loss(s, a, s_next).item() < L0 and set(logs) == {"icm_inverse", "icm_forward", "icm_loss"}
    r = icm.reward(s, a, s_next)
    assert not r.requires_grad and torch.allclose(r, 0.5 * icm.error(s, a, s_next))


def test_icm_forward_loss_detaches_target_features():
    torch.manual_seed(0)
    icm = ICM(4, 2, feature_dim=8, hidden=16, forward_weight=1.0)  # forward loss only
    s, a, s2 = torch.randn(10, 4), torch.randn(10, 2), torch.randn(10, 4)
    phi = list(icm.nets["phi"].parameters())
    _, L_fwd = icm.losses(s, a, s2)
    g_code = torch.autograd.grad(L_fwd, phi)

    def reference(detach):
        f = icm.nets["fwd"](torch.cat([icm.nets["phi"](s), a], -1))
        target = icm.nets["phi"](s2)
        target = target.detach() if detach else target
        return torch.autograd.grad(0.5 * ((f - target) ** 2).mean(), phi)

    g_detached, g_through = reference(True), reference(False)
    assert all(torch.allclose(x, y) for x, y in zip(g_code, g_detached))  # phi moves only through phi(s)
    assert not all(torch.allclose(x, y) for x, y in zip(g_code, g_through))


# ---- pseudo-counts, eqs (13)-(14) -------------------------------------------------------------

def identity_counter(form="bellemare", eta=1.0):
    return PseudoCount(1, num_bits=4, eta_cnt=eta, form=form, hash_type="identity")


def test_bellemare_pseudo_count_recovers_visit_counts():
    visits = torch.tensor([0, 1, 1, 2, 2, 2, 5, 5, 5, 5, 5]).float().unsqueeze(-1)
    pc = identity_counter()
    pc.update(visits)
    states = torch.arange(8).float().unsqueeze(-1)
    true = torch.tensor([1, 2, 3, 0, 0, 5, 0, 0], dtype=torch.float64)
    assert torch.equal(pc.pseudo_count(states), true)
    rho, rho_p = pc.density(states)
    assert torch.allclose(rho, true / 11) and torch.allclose(rho_p, (true + 1) / 12)
    # the literal float formula of eq. (13) agrees (small n, no cancellation)
    assert torch.allclose(PseudoCount.pseudo_count_from_density(rho, rho_p, "bellemare"), true)


def test_printed_pseudo_count_equals_closed_form():
    visits = torch.tensor([0, 1, 1, 2, 2, 2, 5, 5, 5, 5, 5]).float().unsqueeze(-1)
    pc = identity_counter("paper")
    pc.update(visits)
    states = torch.arange(8).float().unsqueeze(-1)
    N = torch.tensor([1, 2, 3, 0, 0, 5, 0, 0], dtype=torch.float64)
    assert torch.allclose(pc.pseudo_count(states), N / (N + 1))  # derived: N / (N + 1)
    rho, rho_p = pc.density(states)
    assert torch.allclose(PseudoCount.pseudo_count_from_density(rho, rho_p, "paper"), N / (N + 1))


def test_pseudo_count_edge_cases():
    pc = identity_counter()
    s = torch.tensor([[3.0]])
    assert pc.pseudo_count(s).item() == 0.0 and pc.reward(s).item() == 1.0  # nothing seen yet
    pc.update(torch.full((7, 1), 3.0))  # N = n = 7: 0/0, take the limit
    assert pc.pseudo_count(s).item() == 7.0
    pc.form = "paper"
    assert pc.pseudo_count(s).item() == pytest.approx(7 / 8)
    big = identity_counter()  # large n: float rho' - rho would cancel, integer form is exact
    big.counts[1], big.counts[2], big.n = 123_456_789, 200_000_000, 323_456_789
    assert big.pseudo_count(torch.tensor([[1.0], [2.0]])).tolist() == [123_456_789.0, 200_000_000.0]
    with pytest.raises(ValueError):
        pc.codes(torch.tensor([[16.0]]))


def test_eq14_and_eq15_hand_values():
    pc = identity_counter(eta=0.2)
    pc.update(torch.tensor([[1.0]] * 3 + [[2.0]] * 8))
    r = pc.reward(torch.tensor([[0.0], [1.0], [2.0]]))
    assert torch.allclose(r, torch.tensor([0.2 / 1.0, 0.2 / 2.0, 0.2 / 3.0]))  # eta / sqrt(N + 1)
    assert combined_reward(1.0, 0.1, 0.2, 0.3) == pytest.approx(1.6)
    t = combined_reward(torch.ones(2, 3), torch.full((2, 3), 0.5), 0.0, torch.full((2, 3), 0.25))
    assert torch.allclose(t, torch.full((2, 3), 1.75))


def test_bonus_scale_caps_the_rollouts_bonus_at_cap_times_its_task_reward():
    r = torch.tensor([[0.0, 0.02], [0.01, 0.03]])  # sum 0.06
    r_int = torch.tensor([[0.1, 0.0], [0.1, 0.1]])  # sum 0.3
    assert bonus_scale(r, r_int, 1.0) == pytest.approx(0.06 / 0.3)  # min(1, 1 x 0.06 / 0.3) = 0.2
    assert bonus_scale(r, r_int, 0.5) == pytest.approx(0.1)
    assert bonus_scale(r, r_int * 0.01, 1.0) == 1.0  # a bonus under the cap is left alone
    assert bonus_scale(r, r_int, 0.0) == 1.0  # cap 0: no adjustment
    assert bonus_scale(torch.zeros(2, 2), r_int, 1.0) == 0.0  # no task reward, no bonus
    assert bonus_scale(r, torch.zeros(2, 2), 1.0) == 1.0
    with pytest.raises(ValueError, match="bonus_scale"):
        bonus_scale(r, r_int[:1], 1.0)
    with pytest.raises(ValueError, match="cap"):
        bonus_scale(r, r_int, -1.0)


def test_simhash_is_deterministic_and_centred_on_first_batch():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(200, 5, generator=g) + torch.tensor([0.0, 0.0, -1.0, 3.0, 0.0])
    a, b = PseudoCount(5, num_bits=8, seed=7), PseudoCount(5, num_bits=8, seed=7)
    assert torch.equal(a.codes(x), b.codes(x))
    assert torch.allclose(a.center, x.mean(0))
    a.codes(x + 10.0)
    assert torch.allclose(a.center, x.mean(0))  # frozen
    assert torch.equal(a.codes(x[:3]), a.codes(x[:3].clone()))
    assert a.codes(x).unique().numel() > 20  # centring spreads states over many codes
    c = PseudoCount(5, num_bits=8, seed=8)
    assert not torch.equal(c.codes(x), a.codes(x))
    a.update(x.reshape(20, 10, 5))
    assert a.n == 200 and int(a.counts.sum()) == 200


# ---- IMDEEM -----------------------------------------------------------------------------------

def rollout(T=6, N=4, D=5, A=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    s, a, s2 = torch.randn(T, N, D, generator=g), torch.randn(T, N, A, generator=g), torch.randn(T, N, D, generator=g)
    dones = torch.zeros(T, N, dtype=torch.bool)
    dones[2, 1] = dones[4, 3] = True
    return s, a, s2, dones


def test_imdeem_rewards_shapes_masks_and_switches():
    torch.manual_seed(0)
    s, a, s2, dones = rollout()
    im = IMDEEM(5, 3, batch_size=16)
    r = im.rewards(s, a, s2, dones)
    assert set(r) == {"r_icm", "r_rnd", "r_cnt"} and all(v.shape == (6, 4) for v in r.values())
    # no ICM bonus for the transition into a terminal state; RND and counts score s_t, which was reached
    assert torch.all(r["r_icm"][dones] == 0) and torch.all(r["r_icm"][~dones] > 0)
    assert torch.all(r["r_rnd"][dones] > 0)
    assert torch.allclose(r["r_cnt"], torch.full((6, 4), 0.0005))  # nothing counted yet: eta_cnt
    logs = im.update(s, a, s2, dones)
    assert {"icm_loss", "rnd_loss", "cnt_n"} <= set(logs) and logs["cnt_n"] == 24
    only_cnt = IMDEEM(5, 3, use_icm=False, use_rnd=False)
    r = only_cnt.rewards(s, a, s2, dones)
    assert torch.equal(r["r_icm"], torch.zeros(6, 4)) and torch.equal(r["r_rnd"], torch.zeros(6, 4))
    assert set(only_cnt.update(s, a, s2)) == {"cnt_n"}


def test_imdeem_state_dict_round_trip_gives_identical_rewards():
    torch.manual_seed(0)
    s, a, s2, dones = rollout()
    im = IMDEEM(5, 3, batch_size=8)
    for k in range(3):
        im.rewards(s + k, a, s2, dones)
        im.update(s + k, a, s2, dones)
    buf = io.BytesIO()
    torch.save(im.state_dict(), buf)
    buf.seek(0)
    torch.manual_seed(123)
    im2 = IMDEEM(5, 3, batch_size=8)
    im2.load_state_dict(torch.load(buf, weights_only=False))
    r1, r2 = im.rewards(s, a, s2, dones), im2.rewards(s, a, s2, dones)
    assert all(torch.equal(r1[k], r2[k]) for k in r1)
    # the optimisers and batch draws resume exactly too
    assert im.update(s, a, s2, dones) == im2.update(s, a, s2, dones)
    r1, r2 = im.rewards(s, a, s2, dones), im2.rewards(s, a, s2, dones)
    assert all(torch.equal(r1[k], r2[k]) for k in r1)
