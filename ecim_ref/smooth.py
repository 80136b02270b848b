"""MCRF: motion-continuity regularisation of the policy mean.

Paper section
-------------
Sec. 3.2, "Motion Continuity Regularization for Quadrupeds: Ensuring
Smoothness and Stability", eqs (8)-(10).  Two penalties on the policy's
state-to-action map, added to the PPO loss (eq. (16)): a temporal one, which
asks consecutive actions to be close, and a spatial one, which asks nearby
(noise-perturbed) states to map to nearby actions.  This is CAPS (Mysore et
al. 2021) with squared distances.

Key equations
-------------
    (8)   L_T = E_{s_t ~ D} [ ||pi_theta(s_{t+1}) - pi_theta(s_t)||^2 ]
    (9)   L_S = E_{s ~ D, s' ~ N(s, sigma)} [ ||pi_theta(s') - pi_theta(s)||^2 ]
    (10)  L_smooth = lambda_T L_T + lambda_S L_S

What the paper leaves open and what we chose
--------------------------------------------
* pi_theta(s) for a stochastic Gaussian policy: we use the policy *mean*
  mu_theta(s) (CAPS regularises the actor's deterministic output), not a
  sampled action, whose noise would make the penalty mostly measure the
  exploration std; the std is governed by the entropy term of eq. (7).
* ||.||^2 is the squared L2 norm summed over the 12 action dimensions,
  averaged over samples.  (CAPS uses the unsquared Euclidean distance; the
  paper prints a square, which we keep.)
* Eq. (8) across episode boundaries: the observation legged_gym returns on a
  reset step belongs to the new episode, so such (s_t, s_{t+1}) pairs are not
  consecutive states and must be masked out (`pair_valid`); a caller that
  stores the true terminal observation may keep them (ours masks done pairs).
  With no valid pair in a batch, L_T = 0 with the autograd graph intact.
  PPO shuffles transitions into mini-batches, so s_{t+1} must be stored with
  each transition (batch["next_obs"]).
* Gradient flows through both pi(s_{t+1}) and pi(s_t) in eq. (8), and through
  both pi(s') and pi(s) in eq. (9): neither is treated as a fixed target.
* N(s, sigma): read as an isotropic Gaussian with standard deviation sigma in
  every observation dimension, s' = s + sigma * eps, eps ~ N(0, I), one
  perturbation per sample, drawn from an explicit torch.Generator (so a run
  is reproducible).  sigma is in the units of the observation the policy
  sees: our observations are already scaled to O(1) by legged_gym's
  observation scales (lin_vel x2, ang_vel x0.25, dof_vel x0.05, heights x5).
  For a linear policy mu(s) = W s + b, E[L_S] = sigma^2 ||W||_F^2.
* Defaults (the paper says only "grid search"):
  - sigma = 0.05: the order of legged_gym's own sensor-noise model on the
    scaled observations (noise_level 1: uniform noise of half-width 0.01 on
    joint positions, 0.075 on joint velocities, 0.05 on angular velocity and
    gravity, 0.2 on linear velocity), so L_S asks the mean action to be
    insensitive at the scale of sensor noise, not to ignore real state
    changes.  CAPS likewise draws s' close to s, with a small per-task sigma.
  - lambda_T = 0.003, lambda_S = 0.015: our grid search's choice (Sec. 3.4
    gives no values), 0.3 times a first pair set to keep each weighted term
    at 1-10 % of the PPO surrogate, small enough not to flatten the gait
    (in ecim_ref: config.ECIMConfig, and PAPER_NOTES.md, "Unpublished
    hyper-parameters").

References
----------
* Mysore, Mabsout, Mancuso, Saenko 2021, Regularizing Action Policies for
  Smooth Control with Reinforcement Learning (CAPS), ICRA.
* Rudin et al. 2022, legged_gym (observation scales, noise scales,
  action-rate reward).
"""

from __future__ import annotations

from typing import Callable, Mapping

import torch

__all__ = ["temporal_loss", "spatial_loss", "smoothness_loss", "MCRF"]

PolicyMean = Callable[[torch.Tensor], torch.Tensor]


def _bad_shapes(fn: str, expected: str, **given) -> ValueError:
    """The error of `fn` given tensors of the wrong shapes: the shapes it expects, and those it got."""
    got = ", ".join(f"{k} {tuple(getattr(v, 'shape', ()))}" for k, v in given.items())
    return ValueError(f"{fn}: expected {expected}; got {got}")


def _as_generator(generator: torch.Generator | int) -> torch.Generator:
    if isinstance(generator, torch.Generator):
        return generator
    g = torch.Generator()
    g.manual_seed(int(generator))
    return g


def _sq_dist(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Squared L2 distance over the last (action) dimension."""
    return ((x - y) ** 2).sum(dim=-1)


def temporal_loss(policy_mean: PolicyMean, obs: torch.Tensor, next_obs: torch.Tensor,
                  pair_valid: torch.Tensor | None = None, mu_s: torch.Tensor | None = None) -> torch.Tensor:
    """Eq. (8): L_T = E ||mu(s_{t+1}) - mu(s_t)||^2 over valid consecutive pairs.

    obs, next_obs: [B, obs_dim]; pair_valid: [B] bool/0-1 (False for pairs
    that straddle a reset), None = all valid.  mu_s optionally passes a
    precomputed mu(obs) (shared with eq. (9)).  Returns a scalar; 0 (with the
    graph to the policy intact) if no pair is valid.
    """
    B = obs.shape[0] if obs.dim() == 2 else -1
    if (B < 0 or next_obs.shape != obs.shape or (pair_valid is not None and pair_valid.numel() != B)
            or (mu_s is not None and mu_s.shape[:1] != obs.shape[:1])):
        raise _bad_shapes("temporal_loss", "obs, next_obs [B, obs_dim], pair_valid [B] or None, mu_s [B, A] or None",
                          obs=obs, next_obs=next_obs, pair_valid=pair_valid, mu_s=mu_s)
    if mu_s is None:
        mu_s = policy_mean(obs)
    mu_next = policy_mean(next_obs)
    d = _sq_dist(mu_next, mu_s)  # ||mu(s_{t+1}) - mu(s_t)||^2 per pair
    if pair_valid is None:
        return d.mean()
    m = pair_valid.to(device=d.device, dtype=d.dtype).reshape(d.shape)
    return (d * m).sum() / m.sum().clamp(min=1.0)  # mean over valid pairs; 0 * graph if none


def spatial_loss(policy_mean: PolicyMean, obs: torch.Tensor, sigma: float,
                 generator: torch.Generator | int, mu_s: torch.Tensor | None = None) -> torch.Tensor:
    """Eq. (9): L_S = E ||mu(s') - mu(s)||^2, s' = s + sigma * eps, eps ~ N(0, I).

    eps is drawn with `generator` (a torch.Generator, or an int seed) on the
    generator's device and moved to obs.device, so results do not depend on
    the global RNG.  sigma is in the (scaled) observation units the policy sees.
    """
    if obs.dim() != 2 or (mu_s is not None and mu_s.shape[:1] != obs.shape[:1]):
        raise _bad_shapes("spatial_loss", "obs [B, obs_dim], mu_s [B, A] or None", obs=obs, mu_s=mu_s)
    g = _as_generator(generator)
    eps = torch.randn(obs.shape, generator=g, device=g.device, dtype=obs.dtype).to(obs.device)
    s_prime = obs + sigma * eps  # s' ~ N(s, sigma^2 I)
    if mu_s is None:
        mu_s = policy_mean(obs)
    return _sq_dist(policy_mean(s_prime), mu_s).mean()  # E ||mu(s') - mu(s)||^2


def smoothness_loss(L_T: torch.Tensor, L_S: torch.Tensor, lambda_T: float, lambda_S: float) -> torch.Tensor:
    """Eq. (10): L_smooth = lambda_T * L_T + lambda_S * L_S."""
    if torch.as_tensor(L_T).dim() or torch.as_tensor(L_S).dim():
        raise _bad_shapes("smoothness_loss", "L_T and L_S scalars, shape ()", L_T=L_T, L_S=L_S)
    return lambda_T * L_T + lambda_S * L_S  # lambda_T L_T + lambda_S L_S


class MCRF:
    """Eqs (8)-(10) on a PPO mini-batch.

    `mcrf(policy_mean, batch, generator)` with batch = {"obs": [B, D],
    "next_obs": [B, D], "pair_valid": [B]} returns (L_smooth, {"L_T", "L_S"}),
    the dict holding Python floats for logging.  A weight of 0 skips the
    corresponding forward passes (useful for ablations).  Stateless apart from
    its hyper-parameters; state_dict() is provided for uniform checkpointing.
    """

    def __init__(self, lambda_T: float = 0.003, lambda_S: float = 0.015, sigma: float = 0.05,
                 subsample: float = 0.25):
        if sigma < 0 or lambda_T < 0 or lambda_S < 0:
            raise ValueError("lambda_T, lambda_S and sigma must be non-negative")
        if not 0.0 < subsample <= 1.0:
            raise ValueError("subsample must be in (0, 1]")
        self.lambda_T, self.lambda_S, self.sigma = float(lambda_T), float(lambda_S), float(sigma)
        self.subsample = float(subsample)

    def __call__(self, policy_mean: PolicyMean, batch: Mapping[str, torch.Tensor],
                 generator: torch.Generator | int) -> tuple[torch.Tensor, dict]:
        """Eq. (10) from eqs (8) and (9) on one mini-batch; mu(s_t) is evaluated once and shared.

        L_T and L_S are expectations over the data: with subsample < 1 they are
        estimated on the first fraction of the (already shuffled) mini-batch,
        which cuts their cost (two extra actor passes) in proportion. A
        "policy_mean" entry of the batch (mu(s_t) with its graph, from the PPO
        pass) is reused instead of evaluating mu(s_t) again.
        """
        obs, next_obs = batch["obs"], batch["next_obs"]
        if obs.dim() != 2 or next_obs.shape != obs.shape:
            raise _bad_shapes("MCRF", 'batch["obs"], batch["next_obs"] [B, obs_dim]', obs=obs, next_obs=next_obs)
        k = max(1, int(round(self.subsample * batch["obs"].shape[0])))
        obs, next_obs = batch["obs"][:k], batch["next_obs"][:k]
        valid = batch.get("pair_valid")
        valid = None if valid is None else valid[:k]
        mu_s = batch["policy_mean"][:k] if "policy_mean" in batch else policy_mean(obs)  # shared mu(s_t)
        zero = mu_s.sum() * 0.0  # keeps the graph when a term is switched off
        if self.lambda_T > 0:
            L_T = temporal_loss(policy_mean, obs, next_obs, valid, mu_s=mu_s)
        else:
            L_T = zero
        if self.lambda_S > 0:
            L_S = spatial_loss(policy_mean, obs, self.sigma, generator, mu_s=mu_s)
        else:
            L_S = zero
        loss = smoothness_loss(L_T, L_S, self.lambda_T, self.lambda_S)
        return loss, {"L_T": float(L_T.detach()), "L_S": float(L_S.detach())}

    def state_dict(self) -> dict:
        return {"lambda_T": self.lambda_T, "lambda_S": self.lambda_S, "sigma": self.sigma,
                "subsample": self.subsample}

    def load_state_dict(self, state: dict) -> None:
        self.lambda_T, self.lambda_S = float(state["lambda_T"]), float(state["lambda_S"])
        self.sigma, self.subsample = float(state["sigma"]), float(state.get("subsample", 1.0))
