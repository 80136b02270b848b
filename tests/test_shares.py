"""The component shares every ECIM run logs (ecim.py; PAPER_NOTES.md, "How much of ECIM acts")."""

import pytest
import torch

from ecim_ref.ecim import advantage_variance_share, grad_norm_ratio, intrinsic_shares
from ecim_ref.ppo import compute_gae


def test_intrinsic_shares_are_sums_over_the_rollout():
    r_int = torch.tensor([[0.1, 0.0], [0.1, 0.2]])
    r_ext = torch.tensor([[1.0, 0.5], [0.5, 0.0]])
    s = intrinsic_shares(r_int, r_ext + r_int)
    assert s["int_return_share"] == pytest.approx(0.4 / 2.4)
    assert s["int_ext_ratio"] == pytest.approx(0.4 / 2.0)


def test_advantage_share_is_the_intrinsic_part_of_gae_by_linearity():
    g = torch.Generator().manual_seed(0)
    T, N, gamma, lam = 6, 5, 0.9, 0.8
    r_ext, r_int = torch.rand(T, N, generator=g), 0.3 * torch.rand(T, N, generator=g)
    values, last = torch.rand(T, N, generator=g), torch.rand(N, generator=g)
    dones = torch.rand(T, N, generator=g) < 0.2
    share = advantage_variance_share(r_int, r_ext + r_int, values, dones, last, gamma, lam)
    A, _ = compute_gae(r_ext + r_int, values, dones, last, gamma, lam)
    A_ext, _ = compute_gae(r_ext, values, dones, last, gamma, lam)
    # by hand: A_int_t = r_int_t + gamma lam (1 - d_t) A_int_{t+1}, zero after the last step
    A_int, nxt = torch.zeros(T, N), torch.zeros(N)
    for t in reversed(range(T)):
        nxt = r_int[t] + gamma * lam * (~dones[t]) * nxt
        A_int[t] = nxt
    assert torch.allclose(A - A_ext, A_int, atol=1e-6)
    assert share == pytest.approx(float(A_int.double().var() / A.double().var()), rel=1e-6)
    assert advantage_variance_share(torch.zeros(T, N), r_ext, values, dones, last, gamma, lam) == 0.0


def test_grad_norm_ratio_is_the_ratio_of_gradient_norms_and_leaves_grad_alone():
    w = torch.nn.Parameter(torch.tensor([1.0, 2.0]))
    a = 3.0 * (w ** 2).sum()  # grad 6 w = (6, 12), norm sqrt(180)
    b = (w * torch.tensor([1.0, 0.0])).sum()  # grad (1, 0)
    assert grad_norm_ratio(a, b, [w]) == pytest.approx(180 ** 0.5)
    assert w.grad is None
    (a + b).backward()  # the graph is still there for the minibatch's own step
    assert torch.allclose(w.grad, torch.tensor([7.0, 12.0]))
