"""AECPOM: adaptive entropy regularisation driven by the moving-average return.

Paper section
-------------
Sec. 3.1, "Adaptive Entropy Regularization: Achieving a Balance between
Exploration and Exploitation", eqs (5)-(7).  The entropy weight beta_t is
tied to training progress, measured by the moving average R_t of recent
discounted episode returns, instead of being PPO's fixed coefficient.

Key equations
-------------
    (5)  R_t    = 1/tau * sum_{k=0}^{tau-1} G_{t-k}
    (6)  beta_t = beta_max * R_t / R_max                       (as printed)
    (7)  L_t(theta) = L^PPO_t(theta) - beta_t * E[ H(pi_theta(.|s_t)) ]

with G the discounted return of one episode, G = sum_k gamma^k r_k.

What the paper leaves open and what we chose
--------------------------------------------
* Eq. (6) contradicts the text.  The text asks for beta_t "large at first"
  and "gradual decay ... as the policy matures"; as printed, beta_t grows in
  proportion to R_t, i.e. it is ~0 early and largest late.  We implement both:
  `beta_paper` (eq. (6) literally) and `beta_decay`,
  beta_t = beta_max * (1 - R_t / R_max), which matches the text.  `beta_decay`
  is the default; `beta_constant` is the no-AECPOM ablation (PPO's constant).
* Clipping.  R_t can leave [0, R_max] (negative task rewards early; R_max is
  an estimate).  `beta_paper` is clipped to [0, beta_max] (a negative entropy
  weight would reward determinism, and beta_t should never exceed beta_max);
  `beta_decay` is clipped to [beta_min, beta_max] so that exploration never
  switches off completely.
* Index of eq. (5).  The sum runs over episodes, not environment steps: we
  read G_{t-k} as the return of the k-th most recently *completed* episode
  (pooled over all parallel environments, in completion order).  Before any
  episode has completed, R_t := 0, i.e. beta_decay starts at beta_max and
  beta_paper at 0.  While fewer than tau episodes have completed, R_t is the
  mean of those available.
* Which return.  G is computed from the extrinsic (task) reward only: R_max is
  a bound on the task return, and folding in the intrinsic rewards of eq. (15)
  would make R_t drift as the novelty bonuses change.
* G is discounted from the start of each episode with the PPO gamma (0.99).
  With gamma = 0.99, gamma^300 ~ 0.05, so G (and hence R_t) mostly reflects the
  first few hundred steps of a 1000-step episode.  R_max must be computed with
  the same gamma and horizon (`r_max_from_step_bound`) so that R_t / R_max is
  a consistent fraction.  gamma = 1 (undiscounted sum) is also supported.
* R_max "based on the maximum possible episode return under optimal control":
  we bound it by receiving the largest possible per-step reward on every step,
  R_max = r_step_max * (1 - gamma^H) / (1 - gamma).  The caller derives
  r_step_max from the environment's positive reward scales.  This bound is
  loose, so R_t / R_max stays well below 1 in practice.
* Defaults (`AdaptiveEntropy`'s; the paper says only that {beta_max, tau}
  were found by grid search): beta_max = 0.005, the best of 0.005, 0.01, 0.02
  and 0.04 on flat ground (from 0.02 up the action std grew until learning
  collapsed; in ecim_ref: config.ECIMConfig, and PAPER_NOTES.md, "Unpublished
  hyper-parameters");
  beta_min = 0.001 (keeps the Gaussian's std from collapsing); tau = 200
  episodes (with 1024-4096 environments and 1000-step episodes, tens of
  episodes end per 24-step PPO iteration, so the window spans a few
  iterations; early on, when falls end episodes quickly, it spans less).
* R_t's returns come from the training episodes (the discounted extrinsic
  return of every episode that ends, pooled over the robots), not from the
  periodic evaluations: beta_t must follow the policy every iteration, and
  evaluations run every 50.  Under the terrain curriculum a promotion to a
  harder row lowers these returns and so raises beta_t again: more
  exploration when the task gets harder, which is the text's intent.  The
  learning-speed metrics, by contrast, come from the evaluations, where the
  rows are fixed.
* Sign convention.  Eq. (4) writes L^PPO = L^CLP + c1 L^VF, mixing an objective
  to maximise with a loss to minimise.  We treat every term as a loss to
  minimise; `entropy_term` returns -beta_t * mean(H), which, when minimised,
  increases the entropy as eq. (7) intends.

References
----------
* Schulman et al. 2017, Proximal Policy Optimization Algorithms (entropy bonus).
* Rudin et al. 2022, Learning to Walk in Minutes Using Massively Parallel Deep
  RL (legged_gym / rsl_rl; entropy coefficient 0.01, gamma 0.99).
"""

from __future__ import annotations

from collections import deque
from typing import Iterable

import torch

__all__ = [
    "DiscountedReturnTracker",
    "moving_average_return",
    "beta_paper",
    "beta_decay",
    "beta_constant",
    "r_max_from_step_bound",
    "AdaptiveEntropy",
    "entropy_term",
]


def _bad_shapes(fn: str, expected: str, **given) -> ValueError:
    """The error of `fn` given tensors of the wrong shapes: the shapes it expects, and those it got."""
    got = ", ".join(f"{k} {tuple(getattr(v, 'shape', ()))}" for k, v in given.items())
    return ValueError(f"{fn}: expected {expected}; got {got}")


class DiscountedReturnTracker:
    """Per-environment discounted episode return G = sum_k gamma^k r_k.

    Feeds the G_{t-k} of eq. (5).  Call `step` once per environment step with
    the (extrinsic) rewards and the done flags of that step; a done flag marks
    the reward of that step as the last one of its episode.
    """

    def __init__(self, num_envs: int, gamma: float):
        self.num_envs = int(num_envs)
        self.gamma = float(gamma)
        self.G = torch.zeros(self.num_envs, dtype=torch.float64)  # running sum
        self.discount = torch.ones(self.num_envs, dtype=torch.float64)  # gamma^k

    def _follow(self, device: torch.device) -> None:
        if self.G.device != device:
            self.G = self.G.to(device)
            self.discount = self.discount.to(device)

    def step(self, rewards: torch.Tensor, dones: torch.Tensor) -> torch.Tensor:
        """Accumulate one step; return the G of the episodes that ended now.

        rewards, dones: [num_envs].  Returns a float tensor [num_done] on the
        rewards' device, in environment order.
        """
        if rewards.numel() != self.num_envs or dones.numel() != self.num_envs:
            raise _bad_shapes("DiscountedReturnTracker.step", f"rewards and dones [{self.num_envs}]",
                              rewards=rewards, dones=dones)
        self._follow(rewards.device)
        dones = dones.to(device=rewards.device).bool().reshape(-1)
        self.G += self.discount * rewards.reshape(-1).to(torch.float64)  # G += gamma^k r_k
        self.discount *= self.gamma  # gamma^k -> gamma^(k+1)
        completed = self.G[dones].to(rewards.dtype if rewards.is_floating_point() else torch.float32)
        self.G[dones] = 0.0
        self.discount[dones] = 1.0
        return completed

    def state_dict(self) -> dict:
        return {"G": self.G.detach().cpu().clone(), "discount": self.discount.detach().cpu().clone(),
                "gamma": self.gamma, "num_envs": self.num_envs}

    def load_state_dict(self, state: dict) -> None:
        device = self.G.device
        self.num_envs, self.gamma = int(state["num_envs"]), float(state["gamma"])
        self.G = state["G"].clone().to(device=device, dtype=torch.float64)
        self.discount = state["discount"].clone().to(device=device, dtype=torch.float64)


def moving_average_return(G_history: Iterable[float] | torch.Tensor, tau: int) -> float:
    """Eq. (5): R_t = 1/tau * sum_{k=0}^{tau-1} G_{t-k}.

    G_history is ordered oldest -> newest; the mean is taken over the last
    min(tau, len) entries.  Returns 0.0 for an empty history (no episode has
    completed yet).
    """
    if isinstance(G_history, torch.Tensor) and G_history.dim() > 1:
        raise _bad_shapes("moving_average_return", "G_history [K], oldest first", G_history=G_history)
    if isinstance(G_history, torch.Tensor):
        values = [float(v) for v in G_history.reshape(-1).tolist()]
    else:
        values = [float(v) for v in G_history]
    window = values[-int(tau):] if tau > 0 else []
    if not window:
        return 0.0
    return sum(window) / len(window)  # R_t = (1/tau) sum_k G_{t-k}


def _clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


def beta_paper(R_t: float, beta_max: float, R_max: float) -> float:
    """Eq. (6) as printed: beta_t = beta_max * R_t / R_max, clipped to [0, beta_max].

    Note: this grows with the return, the opposite of what Sec. 3.1's text
    describes; see the module docstring.
    """
    return _clip(beta_max * R_t / R_max, 0.0, beta_max)  # beta_t = beta_max R_t / R_max


def beta_decay(R_t: float, beta_max: float, beta_min: float, R_max: float) -> float:
    """Eq. (6) reworked to match the text: beta_t = beta_max * (1 - R_t / R_max).

    Large (beta_max) while R_t ~ 0, decaying as returns approach R_max; clipped
    to [beta_min, beta_max].  Default schedule.
    """
    return _clip(beta_max * (1.0 - R_t / R_max), beta_min, beta_max)  # beta_t = beta_max (1 - R_t/R_max)


def beta_constant(beta: float = 0.005) -> float:
    """Ablation without AECPOM: a constant entropy coefficient, PPO's (in ecim_ref: config.PPOConfig.entropy_coef)."""
    return float(beta)


def r_max_from_step_bound(r_step_max: float, gamma: float, horizon: int) -> float:
    """R_max for eq. (6): discounted return of r_step_max on each of `horizon` steps.

    R_max = sum_{k=0}^{H-1} gamma^k r = r (1 - gamma^H) / (1 - gamma)  (r * H if gamma = 1).
    """
    if gamma == 1.0:
        return float(r_step_max) * int(horizon)
    return float(r_step_max) * (1.0 - gamma ** int(horizon)) / (1.0 - gamma)  # r (1-gamma^H)/(1-gamma)


class AdaptiveEntropy:
    """The entropy weight beta_t of eqs (5)-(6), updated from completed episodes.

    schedule: "decay" (default, text of Sec. 3.1), "paper" (eq. (6) as
    printed) or "constant" (beta_const, the ablation).  `observe` appends the
    returns of newly completed episodes to a window of the last tau returns;
    `R_t` is their mean (0 before any episode has completed) and `beta_t` the
    resulting weight.
    """

    SCHEDULES = ("decay", "paper", "constant")

    def __init__(self, schedule: str = "decay", beta_max: float = 0.005, beta_min: float = 0.001,
                 tau: int = 200, R_max: float = 1.0, beta_const: float = 0.005):
        if schedule not in self.SCHEDULES:
            raise ValueError(f"schedule must be one of {self.SCHEDULES}, got {schedule!r}")
        if R_max <= 0:
            raise ValueError("R_max must be positive")
        if not 0.0 <= beta_min <= beta_max:
            raise ValueError("need 0 <= beta_min <= beta_max")
        self.schedule = schedule
        self.beta_max, self.beta_min = float(beta_max), float(beta_min)
        self.tau, self.R_max, self.beta_const = int(tau), float(R_max), float(beta_const)
        self.window: deque[float] = deque(maxlen=self.tau)  # last tau completed-episode returns
        self.num_episodes = 0  # total completed episodes observed (for logging)

    def observe(self, completed_G: torch.Tensor | Iterable[float]) -> None:
        """Append the returns of newly completed episodes (any order-preserving iterable)."""
        if isinstance(completed_G, torch.Tensor) and completed_G.dim() > 1:
            raise _bad_shapes("AdaptiveEntropy.observe", "completed_G [num_done]", completed_G=completed_G)
        if isinstance(completed_G, torch.Tensor):
            values = completed_G.detach().reshape(-1).cpu().tolist()
        else:
            values = list(completed_G)
        for g in values:
            self.window.append(float(g))
        self.num_episodes += len(values)

    @property
    def R_t(self) -> float:
        """Eq. (5) over the current window; 0.0 before any episode completes."""
        return moving_average_return(self.window, self.tau)

    @property
    def beta_t(self) -> float:
        """Eq. (6) (per `schedule`) evaluated at the current R_t."""
        if self.schedule == "constant":
            return beta_constant(self.beta_const)
        if self.schedule == "paper":
            return beta_paper(self.R_t, self.beta_max, self.R_max)
        return beta_decay(self.R_t, self.beta_max, self.beta_min, self.R_max)

    def state_dict(self) -> dict:
        return {"schedule": self.schedule, "beta_max": self.beta_max, "beta_min": self.beta_min,
                "tau": self.tau, "R_max": self.R_max, "beta_const": self.beta_const,
                "window": list(self.window), "num_episodes": self.num_episodes}

    def load_state_dict(self, state: dict) -> None:
        self.schedule = state["schedule"]
        self.beta_max, self.beta_min = float(state["beta_max"]), float(state["beta_min"])
        self.tau, self.R_max = int(state["tau"]), float(state["R_max"])
        self.beta_const = float(state["beta_const"])
        self.window = deque((float(g) for g in state["window"]), maxlen=self.tau)
        self.num_episodes = int(state["num_episodes"])


def entropy_term(beta_t: float, entropy: torch.Tensor) -> torch.Tensor:
    """Eq. (7)'s added term as a loss to minimise: -beta_t * E[H(pi_theta(.|s_t))].

    entropy: per-sample policy entropies (any shape); the mean is taken.
    """
    return -beta_t * entropy.mean()  # - beta_t E[H(pi(.|s_t))]
