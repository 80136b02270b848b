"""The learner's cheaper gathers copy the very values the plain indexing did (the runs' bits rest on it)."""

import torch

from ecim_ref import ecim
from ecim_ref.ppo import RolloutStorage


def test_the_novelty_state_as_slices_is_the_indexed_copy():
    x = torch.randn(3, 5, 235)
    for name, indices in ecim.NOVELTY_STATES.items():
        ob = ecim.Objective.__new__(ecim.Objective)
        ob.runs = ecim._runs(indices)
        got = ob._novelty(x)
        assert torch.equal(got, x[..., torch.tensor(indices)]), name
        assert got.is_contiguous() and got.data_ptr() != x.data_ptr()
    assert ecim._runs([0, 1, 2, 5, 6, 9]) == [(0, 3), (5, 7), (9, 10)]


def test_the_minibatches_hold_the_indexed_rows():
    st = RolloutStorage(num_envs=6, num_steps=4, obs_dim=5, act_dim=2)
    g = torch.Generator().manual_seed(0)
    for _ in range(4):
        st.add(torch.randn(6, 5, generator=g), torch.randn(6, 5, generator=g), torch.randn(6, 2, generator=g),
               torch.randn(6, generator=g), torch.randn(6, generator=g), torch.randn(6, generator=g),
               torch.rand(6, generator=g) < 0.3, torch.zeros(6), torch.randn(6, 2, generator=g))
    st.compute_returns(torch.zeros(6), 0.99, 0.95)
    flat = {"obs": st.obs, "next_obs": st.next_obs, "actions": st.actions, "old_means": st.means,
            "advantages": st.advantages, "pair_valid": 1.0 - st.dones}
    gen = torch.Generator().manual_seed(1)
    perm = torch.randperm(24, generator=torch.Generator().manual_seed(1))
    batches = list(st.minibatches(3, 1, gen))
    for idx, b in zip(torch.tensor_split(perm, 3), batches):
        for k, v in flat.items():
            assert torch.equal(b[k], v.flatten(0, 1)[idx]), k
