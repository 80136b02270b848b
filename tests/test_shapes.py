"""The algorithm modules' public functions check the shapes they are given: a wrong one is a ValueError
that names the function and the shape it expects, raised before any computation (not an IndexError
from deep inside)."""
import numpy as np
import pytest
import torch

from ecim_ref import entropy as E
from ecim_ref import intrinsic as I
from ecim_ref import metrics as M
from ecim_ref import ppo as P
from ecim_ref import smooth as S
from ecim_ref import terrain as T

torch.manual_seed(0)
z = torch.zeros
AC = P.ActorCritic(4, 2, (8,), (8,))
IM = I.IMDEEM(3, 2, batch_size=8)
RND = I.RND(3)
ICM = I.ICM(3, 2)
CNT = I.PseudoCount(3)
STORE = P.RolloutStorage(2, 3, 4, 2)
TERRAIN = T.make_terrain("flat", num_rows=1, num_cols=1)
mean_fn = AC.policy_mean

CASES = {
    # intrinsic: IMDEEM.rewards wants a rollout [T, N, D]; given a batch [B, D] it says so
    "IMDEEM.rewards": (lambda: IM.rewards(z(5, 3), z(5, 2), z(5, 3), z(5, dtype=torch.bool)), "[T, N, D]"),
    "IMDEEM.update": (lambda: IM.update(z(4, 2, 3), z(4, 2, 2), z(4, 3, 3)), "[..., D]"),
    "ICM.reward": (lambda: ICM.reward(z(4, 2, 3), z(4, 2, 5), z(4, 2, 3)), "[..., 2]"),
    "ICM.error": (lambda: ICM.error(z(4, 7), z(4, 2), z(4, 7)), "[..., 3]"),
    "ICM.losses": (lambda: ICM.losses(z(4, 3), z(4, 2), z(5, 3)), "s, s_next [..., 3]"),
    "ICM.loss": (lambda: ICM.loss(z(4, 3), z(3, 2), z(4, 3)), "a [..., 2]"),
    "ICM.combined": (lambda: ICM.combined(z(2), z(())), "shape ()"),
    "ICM.update": (lambda: ICM.update(z(4, 3), z(4, 2), z(4, 3), valid=z(5)), "one flag per pair"),
    "RND.reward": (lambda: RND.reward(z(4, 2, 3), z(4, 3)), "[T, N, 3]"),
    "RND.error": (lambda: RND.error(z(4, 5)), "s [..., 3]"),
    "RND.update": (lambda: RND.update(z(4, 5)), "s [..., 3]"),
    "RewardNormaliser": (lambda: I.RewardNormaliser()(z(6), z(6)), "[T, N]"),
    "RunningMeanStd.update": (lambda: I.RunningMeanStd((3,)).update(z(4, 2)), "x [..., 3]"),
    "RunningMeanStd.normalise": (lambda: I.RunningMeanStd((3,)).normalise(z(4, 2)), "x [..., 3]"),
    "PseudoCount.codes": (lambda: CNT.codes(z(4, 2)), "s [..., 3]"),
    "PseudoCount.density": (lambda: CNT.density(z(4, 2)), "s [..., 3]"),
    "PseudoCount.pseudo_count": (lambda: CNT.pseudo_count(z(4, 2)), "s [..., 3]"),
    "PseudoCount.reward": (lambda: CNT.reward(z(4, 2)), "s [..., 3]"),
    "PseudoCount.update": (lambda: CNT.update(z(4, 2)), "s [..., 3]"),
    "PseudoCount.pseudo_count_from_density": (lambda: I.PseudoCount.pseudo_count_from_density(z(3), z(4)),
                                              "of one shape"),
    "combined_reward": (lambda: I.combined_reward(z(4, 2), z(4, 3)), "[T, N]"),
    # ppo
    "gaussian_log_prob": (lambda: P.gaussian_log_prob(z(5, 2), torch.ones(2), z(5, 3)), "actions [B, A]"),
    "gaussian_entropy": (lambda: P.gaussian_entropy(torch.tensor(1.0), (5,)), "std [A]"),
    "gaussian_kl": (lambda: P.gaussian_kl(z(5, 2), torch.ones(2), z(4, 2), torch.ones(2)), "mu_new [B, A]"),
    "ActorCritic.policy_mean": (lambda: AC.policy_mean(z(3, 5)), "obs [B, 4]"),
    "ActorCritic.value": (lambda: AC.value(z(3, 5)), "obs [B, 4]"),
    "ActorCritic.act": (lambda: AC.act(z(3, 5), torch.Generator()), "obs [B, 4]"),
    "ActorCritic.evaluate": (lambda: AC.evaluate(z(3, 4), z(3, 3)), "actions [B, 2]"),
    "ActorCritic.act_inference": (lambda: AC.act_inference(z(3, 5)), "obs [B, 4]"),
    "bootstrap_timeouts": (lambda: P.bootstrap_timeouts(z(3, 2), z(3, 2), z(2, 3), 0.99), "[T, N]"),
    "compute_gae": (lambda: P.compute_gae(z(3, 2), z(3, 2), z(3, 2), z(3)), "last_values [N]"),
    "importance_ratio": (lambda: P.importance_ratio(z(4), z(5)), "[B]"),
    "surrogate_loss": (lambda: P.surrogate_loss(z(4), z(4, 1)), "[B]"),
    "value_loss": (lambda: P.value_loss(z(4), z(4), z(3)), "[B]"),
    "ppo_loss": (lambda: P.ppo_loss(z(4), z(())), "shape ()"),
    "explained_variance": (lambda: P.explained_variance(z(4), z(5)), "of one shape"),
    "entropy_bonus_loss": (lambda: P.entropy_bonus_loss(z(4), z(4), 0.01), "shape ()"),
    "RolloutStorage.add": (lambda: STORE.add(z(2, 5), z(2, 4), z(2, 2), z(2), z(2), z(2), z(2), z(2), z(2, 2)),
                           "obs [2, 4]"),
    "RolloutStorage.compute_returns": (lambda: _full_store().compute_returns(z(3), 0.99, 0.95), "last_values [2]"),
    "ppo_update": (lambda: P.ppo_update(P.ActorCritic(5, 2, (8,), (8,)), None, STORE, None, generator=None,
                                        entropy_coef=0.0, learning_rate=1e-3), "obs [T, N, 5]"),
    # entropy
    "DiscountedReturnTracker.step": (lambda: E.DiscountedReturnTracker(4, 0.99).step(z(3), z(3)), "[4]"),
    "moving_average_return": (lambda: E.moving_average_return(z(2, 2), 5), "G_history [K]"),
    "AdaptiveEntropy.observe": (lambda: E.AdaptiveEntropy().observe(z(2, 2)), "completed_G [num_done]"),
    # smooth
    "temporal_loss": (lambda: S.temporal_loss(mean_fn, z(3, 4), z(2, 4)), "obs, next_obs [B, obs_dim]"),
    "spatial_loss": (lambda: S.spatial_loss(mean_fn, z(2, 3, 4), 0.05, 0), "obs [B, obs_dim]"),
    "smoothness_loss": (lambda: S.smoothness_loss(z(3), z(()), 0.1, 0.1), "shape ()"),
    "MCRF": (lambda: S.MCRF()(mean_fn, {"obs": z(3, 4), "next_obs": z(3, 5)}, 0), "[B, obs_dim]"),
    # metrics
    "episode_reward": (lambda: M.episode_reward(1.0), "rewards [T, ...]"),
    "angular_velocity_loss": (lambda: M.angular_velocity_loss(np.zeros((4, 2))), "omega [T, ..., 3]"),
    "joint_acceleration": (lambda: M.joint_acceleration(np.zeros(4), 0.01), "qdot [T, ..., J]"),
    "base_acceleration": (lambda: M.base_acceleration(np.zeros((4, 2)), 0.01), "v [T, ..., 3]"),
    "joint_acc_rms": (lambda: M.joint_acc_rms(np.zeros(4)), "acc [T, ..., J]"),
    "torque_rms": (lambda: M.torque_rms(np.zeros(4)), "tau [T, ..., J]"),
    "pitch_rms": (lambda: M.pitch_rms(0.1), "theta [T, ...]"),
    "acc_rms": (lambda: M.acc_rms(np.zeros((4, 2))), "a [T, ..., 3]"),
    "normalised_torque": (lambda: M.normalised_torque(1.0), "tau [T, ..., J]"),
    "normalised_acc": (lambda: M.normalised_acc(1.0), "a [T, ..., 3]"),
    "steps_to_r_star": (lambda: M.steps_to_r_star(np.zeros((2, 2)), 1.0), "returns [n]"),
    "attribution_gain": (lambda: M.attribution_gain([1.0, 2.0], [1.0]), "one shape, [E, ...]"),
    "cross_terrain_std": (lambda: M.cross_terrain_std(1.0), "values [E, ...]"),
    "summarize_episode": (lambda: M.summarize_episode({"torques": np.zeros(4)}, 0.01), "torques [T, 12]"),
    # terrain
    "Terrain.height_at": (lambda: TERRAIN.height_at(np.zeros(3), np.zeros(4)), "x and y of one shape"),
    "Terrain.height_at_torch": (lambda: TERRAIN.height_at_torch(z(3), z(4)), "x and y of one shape"),
    "Terrain.tile_of": (lambda: TERRAIN.tile_of(np.zeros(3), np.zeros(4)), "x and y of one shape"),
    "make_terrain": (lambda: T.make_terrain("flat", num_rows=2, num_cols=1, difficulties=[0.1]), "shape [2]"),
}


def _full_store():
    s = P.RolloutStorage(2, 3, 4, 2)
    for _ in range(3):
        s.add(z(2, 4), z(2, 4), z(2, 2), z(2), z(2), z(2), z(2), z(2), z(2, 2))
    return s


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_wrong_shape_is_a_value_error_naming_the_function_and_the_shape_it_expects(name):
    call, expected = CASES[name]
    with pytest.raises(ValueError) as e:
        call()
    assert name.split(".")[-1] in str(e.value) and expected in str(e.value), str(e.value)
    assert "got" in str(e.value)


def test_imdeem_rewards_takes_its_rollout_and_names_the_batch_it_was_given():
    s = torch.randn(4, 2, 3)
    r = IM.rewards(s, torch.randn(4, 2, 2), s, z(4, 2, dtype=torch.bool))
    assert r["r_icm"].shape == r["r_rnd"].shape == r["r_cnt"].shape == (4, 2)
    with pytest.raises(ValueError, match=r"IMDEEM\.rewards: expected a rollout: s, s_next \[T, N, D\].*got s \(8, 3\)"):
        IM.rewards(s.reshape(8, 3), torch.randn(8, 2), s.reshape(8, 3), z(8, dtype=torch.bool))
