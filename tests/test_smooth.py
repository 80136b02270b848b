"""Tests for ecim_ref/smooth.py (MCRF, Sec. 3.2, eqs (8)-(10))."""

import sys
from pathlib import Path

import pytest
import torch

from ecim_ref.config import ECIMConfig

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ecim_ref.smooth import MCRF, smoothness_loss, spatial_loss, temporal_loss  # noqa: E402

torch.set_num_threads(1)
MODULE = ROOT / "ecim_ref" / "smooth.py"
OBS, ACT = 6, 4


def linear_policy(seed=0):
    g = torch.Generator().manual_seed(seed)
    W = torch.randn(ACT, OBS, generator=g).requires_grad_(True)
    b = torch.randn(ACT, generator=g).requires_grad_(True)
    return (lambda s: s @ W.T + b), W, b


def batch(B=8, seed=1):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(B, OBS, generator=g), torch.randn(B, OBS, generator=g)


def test_temporal_zero_for_constant_policy():
    c = torch.randn(ACT, requires_grad=True)
    s, s2 = batch()
    L_T = temporal_loss(lambda x: c.expand(x.shape[0], ACT), s, s2, torch.ones(len(s), dtype=torch.bool))
    assert L_T.item() == 0.0
    L_T.backward()
    assert torch.equal(c.grad, torch.zeros(ACT))


def test_temporal_hand_value_linear_policy_and_mask():
    mu, W, b = linear_policy()
    s, s2 = batch(B=5)
    valid = torch.tensor([1, 0, 1, 1, 0], dtype=torch.bool)
    L_T = temporal_loss(mu, s, s2, valid)
    with torch.no_grad():
        d = (s2 - s)[valid] @ W.T  # mu(s') - mu(s) = W (s' - s); b cancels
        expected = (d ** 2).sum(-1).mean()
    assert L_T.item() == pytest.approx(expected.item(), rel=1e-6)
    # changing the next observation of a masked pair changes nothing
    s2_mod = s2.clone()
    s2_mod[1] += 100.0
    s2_mod[4] -= 7.0
    assert temporal_loss(mu, s, s2_mod, valid).item() == pytest.approx(L_T.item(), rel=1e-7)
    # ... while changing a valid one does
    s2_mod[0] += 1.0
    assert temporal_loss(mu, s, s2_mod, valid).item() != pytest.approx(L_T.item())
    # 0/1 float mask works too; None = all valid
    assert temporal_loss(mu, s, s2, valid.float()).item() == pytest.approx(L_T.item(), rel=1e-7)
    all_pairs = ((s2 - s) @ W.T).pow(2).sum(-1).mean()
    assert temporal_loss(mu, s, s2).item() == pytest.approx(all_pairs.item(), rel=1e-6)


def test_temporal_gradient_through_both_terms():
    mu, W, _ = linear_policy()
    s, s2 = batch(B=16)
    temporal_loss(mu, s, s2, None).backward()
    d = s2 - s
    expected = 2 * W.detach() @ (d.T @ d) / len(s)  # d/dW mean ||W d||^2, needs both mu(s') and mu(s)
    assert torch.allclose(W.grad, expected, rtol=1e-5, atol=1e-6)


def test_temporal_no_valid_pair_is_zero_with_graph():
    mu, W, _ = linear_policy()
    s, s2 = batch()
    L_T = temporal_loss(mu, s, s2, torch.zeros(len(s), dtype=torch.bool))
    assert L_T.item() == 0.0 and L_T.requires_grad
    L_T.backward()
    assert torch.equal(W.grad, torch.zeros_like(W))


def test_spatial_vanishes_with_sigma():
    mu, _, _ = linear_policy()
    s, _ = batch(B=64)
    assert spatial_loss(mu, s, 0.0, 0).item() == 0.0
    L = [spatial_loss(mu, s, sig, 3).item() for sig in (1e-1, 1e-2, 1e-3)]
    assert L[0] > L[1] > L[2] > 0
    assert L[1] / L[0] == pytest.approx(1e-2, rel=1e-3)  # same eps: exactly quadratic in sigma


def test_spatial_expectation_linear_policy():
    mu, W, _ = linear_policy()
    s = torch.randn(20000, OBS, generator=torch.Generator().manual_seed(5))
    sigma = 0.05
    L_S = spatial_loss(mu, s, sigma, torch.Generator().manual_seed(7))
    expected = sigma ** 2 * (W.detach() ** 2).sum()  # E ||W sigma eps||^2 = sigma^2 ||W||_F^2
    assert L_S.item() == pytest.approx(expected.item(), rel=0.05)
    L_S.backward()
    assert W.grad is not None and W.grad.abs().sum() > 0


def test_spatial_deterministic_with_generator():
    mu, _, _ = linear_policy()
    s, _ = batch(B=32)
    a = spatial_loss(mu, s, 0.1, torch.Generator().manual_seed(11))
    b = spatial_loss(mu, s, 0.1, torch.Generator().manual_seed(11))
    c = spatial_loss(mu, s, 0.1, torch.Generator().manual_seed(12))
    assert a.item() == b.item() and a.item() != c.item()
    assert spatial_loss(mu, s, 0.1, 11).item() == a.item()  # an int seed is accepted
    torch.manual_seed(0)
    x = spatial_loss(mu, s, 0.1, 11).item()
    torch.manual_seed(1)
    assert spatial_loss(mu, s, 0.1, 11).item() == x  # the global RNG plays no part


def test_eq10_weighted_sum_and_mcrf():
    L_T, L_S = torch.tensor(0.3), torch.tensor(0.7)
    assert smoothness_loss(L_T, L_S, 0.1, 2.0).item() == pytest.approx(0.1 * 0.3 + 2.0 * 0.7)

    mu, W, _ = linear_policy()
    s, s2 = batch(B=10)
    valid = torch.arange(10) % 3 != 0
    m = MCRF(lambda_T=0.5, lambda_S=3.0, sigma=0.2, subsample=1.0)  # the whole batch
    loss, logs = m(mu, {"obs": s, "next_obs": s2, "pair_valid": valid}, torch.Generator().manual_seed(4))
    L_T = temporal_loss(mu, s, s2, valid).item()
    L_S = spatial_loss(mu, s, 0.2, torch.Generator().manual_seed(4)).item()
    assert logs["L_T"] == pytest.approx(L_T, rel=1e-6) and logs["L_S"] == pytest.approx(L_S, rel=1e-6)
    assert loss.item() == pytest.approx(0.5 * L_T + 3.0 * L_S, rel=1e-6)
    loss.backward()
    assert W.grad.abs().sum() > 0

    # switching a term off skips it but keeps a differentiable zero
    off = MCRF(lambda_T=0.0, lambda_S=0.0, sigma=0.2)
    loss0, logs0 = off(mu, {"obs": s, "next_obs": s2, "pair_valid": valid}, 0)
    assert loss0.item() == 0.0 and loss0.requires_grad and logs0 == {"L_T": 0.0, "L_S": 0.0}
    e = ECIMConfig()  # the module's own defaults follow the training defaults
    assert MCRF().state_dict() == {"lambda_T": e.lambda_T, "lambda_S": e.lambda_S, "sigma": e.sigma,
                                    "subsample": e.mcrf_subsample}
    assert (e.lambda_T, e.lambda_S) == (0.003, 0.015)


def test_mcrf_subsample_estimates_on_the_first_fraction_and_reuses_the_ppo_mean():
    mu, W, _ = linear_policy()
    s, s2 = batch(B=10)
    valid = torch.arange(10) % 3 != 0
    half = MCRF(lambda_T=0.5, lambda_S=3.0, sigma=0.2, subsample=0.5)
    calls = []
    counted = lambda x: (calls.append(x.shape[0]), mu(x))[1]  # noqa: E731
    b = {"obs": s, "next_obs": s2, "pair_valid": valid, "policy_mean": mu(s)}
    _, logs = half(counted, b, torch.Generator().manual_seed(4))
    assert logs["L_T"] == pytest.approx(temporal_loss(mu, s[:5], s2[:5], valid[:5]).item(), rel=1e-6)
    assert logs["L_S"] == pytest.approx(spatial_loss(mu, s[:5], 0.2, torch.Generator().manual_seed(4)).item(),
                                        rel=1e-6)
    assert calls == [5, 5]  # mu(s_t) came from the batch; only mu(s_t+1) and mu(s') were evaluated
