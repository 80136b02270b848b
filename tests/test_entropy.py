"""Tests for ecim_ref/entropy.py (AECPOM, Sec. 3.1, eqs (5)-(7))."""

import io
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ecim_ref.entropy import (AdaptiveEntropy, DiscountedReturnTracker, beta_constant,  # noqa: E402
                              beta_decay, beta_paper, entropy_term, moving_average_return,
                              r_max_from_step_bound)

torch.set_num_threads(1)
MODULE = ROOT / "ecim_ref" / "entropy.py"


def test_eq5_window_by_hand():
    G = [1.0, 2.0, 3.0, 4.0, 5.0]
    assert moving_average_return(G, 3) == pytest.approx((3 + 4 + 5) / 3)
    assert moving_average_return(G, 10) == pytest.approx(3.0)  # fewer than tau: mean of all
    assert moving_average_return(torch.tensor(G), 2) == pytest.approx(4.5)
    assert moving_average_return([], 5) == 0.0

    ae = AdaptiveEntropy("decay", beta_max=0.02, beta_min=0.001, tau=3, R_max=10.0)
    assert ae.R_t == 0.0 and ae.beta_t == 0.02  # before any episode completes
    ae.observe(torch.tensor([1.0, 2.0]))
    ae.observe([3.0])
    ae.observe(torch.tensor([]))
    ae.observe(torch.tensor([7.0]))
    assert list(ae.window) == [2.0, 3.0, 7.0]
    assert ae.R_t == pytest.approx(4.0)
    assert ae.beta_t == pytest.approx(0.02 * (1 - 4.0 / 10.0))
    assert ae.num_episodes == 4


@pytest.mark.parametrize("R_t, decay, paper", [
    (0.0, 0.02, 0.0),            # start
    (5.0, 0.01, 0.01),           # half-way: both equal PPO's 0.01
    (10.0, 0.001, 0.02),         # R_t = R_max: decay hits the floor
    (25.0, 0.001, 0.02),         # beyond R_max: clipped
    (-4.0, 0.02, 0.0),           # negative returns: clipped
])
def test_schedules_at_boundaries(R_t, decay, paper):
    assert beta_decay(R_t, 0.02, 0.001, 10.0) == pytest.approx(decay)
    assert beta_paper(R_t, 0.02, 10.0) == pytest.approx(paper)
    assert beta_constant(0.01) == 0.01
    for schedule, expected in (("decay", decay), ("paper", paper), ("constant", 0.01)):
        ae = AdaptiveEntropy(schedule, beta_max=0.02, beta_min=0.001, tau=4, R_max=10.0, beta_const=0.01)
        ae.observe([R_t])
        assert ae.beta_t == pytest.approx(expected)


def test_paper_schedule_is_zero_before_any_episode():
    assert AdaptiveEntropy("paper", 0.02, 0.001, 5, 10.0).beta_t == 0.0
    assert AdaptiveEntropy("constant", beta_const=0.01).beta_t == 0.01
    with pytest.raises(ValueError):
        AdaptiveEntropy("linear")


def test_tracker_hand_computed_episode():
    gamma = 0.9
    tr = DiscountedReturnTracker(num_envs=2, gamma=gamma)
    # env 0: rewards 1, 2, 3 then done; env 1: reward 5 and done at step 1, then 1, 1, ...
    G1 = tr.step(torch.tensor([1.0, 5.0]), torch.tensor([False, True]))
    assert G1.tolist() == pytest.approx([5.0])
    G2 = tr.step(torch.tensor([2.0, 1.0]), torch.tensor([0, 0]))
    assert G2.numel() == 0
    G3 = tr.step(torch.tensor([3.0, 1.0]), torch.tensor([1, 1]))
    assert G3.tolist() == pytest.approx([1 + gamma * 2 + gamma ** 2 * 3, 1 + gamma * 1])  # [5.23, 1.9]
    G4 = tr.step(torch.tensor([4.0, 2.0]), torch.tensor([True, True]))  # both restarted from k = 0
    assert G4.tolist() == pytest.approx([4.0, 2.0])
    assert G3.dtype == torch.float32


def test_tracker_state_dict_resume():
    a = DiscountedReturnTracker(3, 0.99)
    r, d = torch.tensor([1.0, 2.0, 3.0]), torch.tensor([False, False, False])
    a.step(r, d)
    a.step(r, torch.tensor([True, False, False]))
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)
    buf.seek(0)
    b = DiscountedReturnTracker(3, 0.5)
    b.load_state_dict(torch.load(buf, weights_only=False))
    done = torch.tensor([True, True, True])
    assert torch.equal(a.step(r, done), b.step(r, done))


def test_adaptive_entropy_state_dict_round_trip():
    a = AdaptiveEntropy("decay", 0.02, 0.001, tau=3, R_max=8.0)
    a.observe([1.0, 2.0, 3.0, 4.0])
    b = AdaptiveEntropy("paper", 0.5, 0.1, tau=10, R_max=1.0)
    b.load_state_dict(a.state_dict())
    assert (b.beta_t, b.R_t, list(b.window), b.num_episodes) == (a.beta_t, a.R_t, list(a.window), 4)
    a.observe([10.0])
    b.observe([10.0])
    assert b.beta_t == a.beta_t and b.window.maxlen == 3


def test_r_max_formula():
    r, gamma, H = 0.5, 0.99, 1000
    expected = sum(r * gamma ** k for k in range(H))
    assert r_max_from_step_bound(r, gamma, H) == pytest.approx(expected, rel=1e-12)
    assert r_max_from_step_bound(r, gamma, H) == pytest.approx(r * (1 - gamma ** H) / (1 - gamma))
    assert r_max_from_step_bound(0.03, 1.0, 1000) == pytest.approx(30.0)
    assert r_max_from_step_bound(1.0, 0.9, 1) == pytest.approx(1.0)


def test_entropy_term_eq7():
    H = torch.tensor([1.0, 2.0, 3.0, 6.0], requires_grad=True)
    loss = entropy_term(0.02, H)
    assert loss.item() == pytest.approx(-0.02 * 3.0)
    loss.backward()
    # minimising the loss raises every entropy: d loss / d H_i = -beta / n < 0
    assert torch.allclose(H.grad, torch.full((4,), -0.02 / 4))
