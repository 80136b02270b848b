"""PPO with GAE, as legged_gym / rsl_rl ran it for ANYmal C: the ECIM baseline.

Paper section
-------------
Sec. 2.3 "Detailed Explanation of the PPO Objective", eqs (1)-(4), and Table 1
(hyper-parameters). ECIM (Sec. 3) keeps this PPO and adds an adaptive entropy
weight beta_t (passed here as ``entropy_coef``), smoothness losses (its eq.
(16) is the ``loss_fn`` that `ppo_update` receives) and intrinsic rewards
(added to the rewards before ``compute_returns``). This module knows nothing
of those extras.

Key equations
-------------
(1) importance ratio     r_t(theta) = pi_theta(a_t|s_t) / pi_theta_old(a_t|s_t)
                                    = exp(log pi_theta - log pi_theta_old)
(2) clipped surrogate    L^CLIP = E_t[ min(r_t A_hat_t, clip(r_t, 1-epsilon, 1+epsilon) A_hat_t) ]
(3) value loss           L^VF   = E_t[ (V_theta(s_t) - V_target(s_t))^2 ]
(4) PPO objective        L^PPO  = L^CLIP + c1 L^VF
A_hat_t is the GAE estimate (Schulman et al. 2016):
    delta_t = r_t + gamma (1 - d_t) V(s_{t+1}) - V(s_t)
    A_hat_t = delta_t + gamma lam (1 - d_t) A_hat_{t+1},   V_target = A_hat + V.

What the paper leaves open and what we chose
--------------------------------------------
- Sign of eq. (4). As printed, L^CLIP (to maximise) and c1 L^VF (to minimise)
  are added. We minimise  -L^CLIP + c1 L^VF - beta H  (Schulman et al. 2017).
- Eq. (3) has no clipping; the baseline (rsl_rl, use_clipped_value_loss=True)
  clips the value change to +-epsilon and takes the max of both squared
  errors. We follow rsl_rl; ``clipped=False`` gives the plain eq. (3).
- Table 1 lists "Discount factor 0.01" and "GAE discount factor 0.99". We read
  this as garbled and use the legged_gym ANYmal C values gamma=0.99, lam=0.95
  (0.01 is legged_gym's entropy coefficient). Batch 98304 = 4096 envs x 24
  steps in legged_gym; with the paper's 2048 envs it needs 48 steps per env.
  Mini-batch 24576 = batch / 4, so num_mini_batches=4; epochs 5; clip 0.2;
  desired KL 0.01 (adaptive learning rate, rsl_rl's rule, initial lr 1e-3).
- Time-outs: rsl_rl adds gamma * V(s_t) (the value of the *current* state) to
  the reward at a time-out. We bootstrap with V(s_T) of the true, pre-reset
  next observation when the caller supplies it (``terminal_values``); without
  it we fall back to rsl_rl's V(s_t) approximation.
- Policy std: rsl_rl stores std itself as the parameter; we store log_std (std
  stays positive), initialised at log(init_std), init_std=1.0 as rsl_rl.
- Minibatches: rsl_rl draws one permutation and reuses it for all epochs and
  drops the remainder when the batch does not divide; we draw a fresh
  permutation per epoch and split it into near-equal parts (no sample lost).
- Old std for the KL of the adaptive schedule: rsl_rl stores sigma per sample;
  since the std is state-independent and the rollout was taken with the
  parameters at the start of the update, we snapshot std there (identical).
- Advantages are normalised over the whole batch once after GAE (rsl_rl v1),
  not per minibatch. No observation normalisation here (the env's job).
- Network: ELU MLPs (512, 256, 128) for actor and critic, separate, PyTorch's
  default initialisation, as legged_gym's ANYmal C config.

References
----------
- J. Schulman, F. Wolski, P. Dhariwal, A. Radford, O. Klimov, "Proximal Policy
  Optimization Algorithms", arXiv:1707.06347, 2017.
- J. Schulman, P. Moritz, S. Levine, M. Jordan, P. Abbeel, "High-Dimensional
  Continuous Control Using Generalized Advantage Estimation", ICLR 2016.
- N. Rudin, D. Hoeller, P. Reist, M. Hutter, "Learning to Walk in Minutes Using
  Massively Parallel Deep Reinforcement Learning", CoRL 2021 (legged_gym,
  rsl_rl).
"""

from __future__ import annotations

import math
from collections import defaultdict

import torch
from torch import nn

LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _bad_shapes(fn: str, expected: str, **given) -> ValueError:
    """The error of `fn` given tensors of the wrong shapes: the shapes it expects, and those it got."""
    got = ", ".join(f"{k} {tuple(getattr(v, 'shape', ()))}" for k, v in given.items())
    return ValueError(f"{fn}: expected {expected}; got {got}")


# ----------------------------------------------------------------------------
# Gaussian policy helpers (diagonal Gaussian, summed over action dimensions)
# ----------------------------------------------------------------------------
def gaussian_log_prob(mean, std, actions):
    """log pi(a|s) of a diagonal Gaussian, summed over the last dim -> [B]."""
    if mean.dim() < 1 or actions.shape != mean.shape or std.shape[-1:] != mean.shape[-1:]:
        raise _bad_shapes("gaussian_log_prob", "mean [B, A], std [A] or [B, A], actions [B, A]",
                          mean=mean, std=std, actions=actions)
    z = (actions - mean) / std
    return (-0.5 * z.pow(2) - torch.log(std) - LOG_SQRT_2PI).sum(-1)  # sum_i -z_i^2/2 - log s_i - log sqrt(2 pi)


def gaussian_entropy(std, batch_shape):
    """Per-sample entropy H = sum_i (1/2 + log sqrt(2 pi) + log s_i); shape batch_shape."""
    if std.dim() < 1:
        raise _bad_shapes("gaussian_entropy", "std [A]", std=std)
    if isinstance(batch_shape, int):
        batch_shape = (batch_shape,)
    h = (0.5 + LOG_SQRT_2PI + torch.log(std)).sum(-1)  # H(N(mu, s^2)) = 1/2 log(2 pi e s^2)
    return h.expand(*batch_shape)


def gaussian_kl(mu_old, std_old, mu_new, std_new):
    """KL(old || new) of diagonal Gaussians, per sample, summed over dims."""
    if (mu_old.dim() < 1 or mu_new.shape != mu_old.shape or std_old.shape[-1:] != mu_old.shape[-1:]
            or std_new.shape[-1:] != mu_old.shape[-1:]):
        raise _bad_shapes("gaussian_kl", "mu_old, mu_new [B, A], std_old, std_new [A] or [B, A]",
                          mu_old=mu_old, std_old=std_old, mu_new=mu_new, std_new=std_new)
    kl = (torch.log(std_new / std_old)
          + (std_old.pow(2) + (mu_old - mu_new).pow(2)) / (2.0 * std_new.pow(2))
          - 0.5)  # log(s1/s0) + (s0^2 + (m0 - m1)^2) / (2 s1^2) - 1/2
    return kl.sum(-1)


# ----------------------------------------------------------------------------
# Actor-critic
# ----------------------------------------------------------------------------
def _mlp(in_dim, hidden, out_dim):
    layers, d = [], in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), nn.ELU()]
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


class ActorCritic(nn.Module):
    """Separate ELU MLPs for mu_theta(s) and V(s); state-independent log-std."""

    def __init__(self, obs_dim, act_dim, actor_hidden=(512, 256, 128),
                 critic_hidden=(512, 256, 128), init_std=1.0):
        super().__init__()
        self.actor = _mlp(obs_dim, actor_hidden, act_dim)
        self.critic = _mlp(obs_dim, critic_hidden, 1)
        self.log_std = nn.Parameter(torch.full((act_dim,), math.log(init_std)))

    def _check_obs(self, fn: str, obs) -> None:
        """A ValueError unless obs is [..., obs_dim] (one observation per row)."""
        if obs.dim() < 1 or obs.shape[-1] != self.actor[0].in_features:
            raise _bad_shapes(f"ActorCritic.{fn}", f"obs [B, {self.actor[0].in_features}]", obs=obs)

    def policy_mean(self, obs):
        """mu_theta(s), [B, act_dim]."""
        self._check_obs("policy_mean", obs)
        return self.actor(obs)

    @property
    def std(self):
        """sigma = exp(log_std), [act_dim]."""
        return self.log_std.exp()

    def value(self, obs):
        """V(s), [B]."""
        self._check_obs("value", obs)
        return self.critic(obs).squeeze(-1)

    @torch.no_grad()
    def act(self, obs, generator):
        """Sample a = mu + sigma * eps, eps ~ N(0, I) drawn from ``generator``.

        The noise is drawn on the generator's device and moved to obs's
        device, so one seed gives the same actions on CPU and GPU.
        Returns (action, log_prob [B], value [B], mean [B, A]).
        """
        self._check_obs("act", obs)
        mean = self.policy_mean(obs)
        std = self.std
        eps = torch.randn(mean.shape, generator=generator, device=generator.device,
                          dtype=mean.dtype).to(mean.device)
        action = mean + std * eps  # a = mu + sigma * eps
        return action, gaussian_log_prob(mean, std, action), self.value(obs), mean

    def evaluate(self, obs, actions):
        """(log_prob [B], entropy [B], value [B], mean [B, A]), with grad."""
        self._check_obs("evaluate", obs)
        if actions.shape != (*obs.shape[:-1], self.log_std.shape[0]):
            raise _bad_shapes("ActorCritic.evaluate", f"obs [B, {self.actor[0].in_features}], "
                              f"actions [B, {self.log_std.shape[0]}]", obs=obs, actions=actions)
        mean = self.policy_mean(obs)
        std = self.std
        return (gaussian_log_prob(mean, std, actions),
                gaussian_entropy(std, mean.shape[:-1]),
                self.value(obs), mean)

    @torch.no_grad()
    def act_inference(self, obs):
        """Deterministic action: the mean mu_theta(s)."""
        self._check_obs("act_inference", obs)
        return self.policy_mean(obs)


# ----------------------------------------------------------------------------
# Returns and advantages
# ----------------------------------------------------------------------------
def bootstrap_timeouts(rewards, timeouts, terminal_values, gamma):
    """r_t + gamma * V(s_T) where the episode was cut by a time-out, else r_t.

    A time-out is not a true end of the task, so the tail of the return that
    the cut removed is replaced by the critic's estimate V(s_T) of the true
    (pre-reset) next state. The step stays ``done`` for GAE. [T, N].
    """
    if timeouts.shape != rewards.shape or terminal_values.shape != rewards.shape:
        raise _bad_shapes("bootstrap_timeouts", "rewards, timeouts, terminal_values all [T, N]",
                          rewards=rewards, timeouts=timeouts, terminal_values=terminal_values)
    return rewards + gamma * terminal_values * timeouts.to(rewards.dtype)  # r_t + gamma V(s_T) 1[timeout]


def compute_gae(rewards, values, dones, last_values, gamma=0.99, lam=0.95):
    """GAE advantages A_hat (the A_hat_t of eq. (2)) and targets V_target of eq. (3).

    rewards, values, dones: [T, N] (dones = 1 where the episode ended after
    step t, by termination or time-out); last_values: V(s_T) of the state
    after the last step, [N]. Returns (advantages, returns), both [T, N].
    """
    if (rewards.dim() != 2 or values.shape != rewards.shape or dones.shape != rewards.shape
            or last_values.shape != rewards.shape[1:]):
        raise _bad_shapes("compute_gae", "rewards, values, dones [T, N], last_values [N]",
                          rewards=rewards, values=values, dones=dones, last_values=last_values)
    T = rewards.shape[0]
    not_done = 1.0 - dones.to(rewards.dtype)
    advantages = torch.zeros_like(rewards)
    next_adv = torch.zeros_like(last_values)
    next_values = last_values
    for t in reversed(range(T)):
        delta = rewards[t] + gamma * not_done[t] * next_values - values[t]  # delta_t = r_t + gamma (1-d_t) V(s_{t+1}) - V(s_t)
        next_adv = delta + gamma * lam * not_done[t] * next_adv  # A_t = delta_t + gamma lam (1-d_t) A_{t+1}
        advantages[t] = next_adv
        next_values = values[t]
    returns = advantages + values  # V_target = A_hat + V
    return advantages, returns


# ----------------------------------------------------------------------------
# Losses, eqs (1)-(4)
# ----------------------------------------------------------------------------
def importance_ratio(log_prob, old_log_prob):
    """The importance-sampling ratio of eq. (1), from log-probabilities."""
    if old_log_prob.shape != log_prob.shape:
        raise _bad_shapes("importance_ratio", "log_prob and old_log_prob of one shape, [B]",
                          log_prob=log_prob, old_log_prob=old_log_prob)
    return torch.exp(log_prob - old_log_prob)  # eq. (1): r_t = pi_theta / pi_old = exp(log pi - log pi_old)


def surrogate_loss(r_t, advantages, clip_param=0.2):
    """Clipped surrogate, eq. (2), of the ratio r_t of eq. (1); a loss to minimise.

    Returns -mean(min(r A_hat, clip(r, 1-epsilon, 1+epsilon) A_hat)).
    """
    if advantages.shape != r_t.shape:
        raise _bad_shapes("surrogate_loss", "r_t and advantages of one shape, [B]", r_t=r_t, advantages=advantages)
    epsilon = clip_param
    A_hat = advantages
    L_clip = torch.min(r_t * A_hat, torch.clamp(r_t, 1.0 - epsilon, 1.0 + epsilon) * A_hat)  # eq. (2)
    return -L_clip.mean()


def value_loss(values, old_values, returns, clip_param=0.2, clipped=True):
    """Value loss, eq. (3), optionally in rsl_rl's clipped form.

    clipped: mean(max((V - R)^2, (V_old + clip(V - V_old, -epsilon, epsilon) - R)^2));
    else the plain eq. (3): mean((V - R)^2).
    """
    if old_values.shape != values.shape or returns.shape != values.shape:
        raise _bad_shapes("value_loss", "values, old_values, returns of one shape, [B]",
                          values=values, old_values=old_values, returns=returns)
    unclipped = (values - returns).pow(2)  # eq. (3): (V_theta(s_t) - V_target)^2
    if not clipped:
        return unclipped.mean()
    v_clip = old_values + (values - old_values).clamp(-clip_param, clip_param)  # V_old + clip(V - V_old, -eps, eps)
    return torch.max(unclipped, (v_clip - returns).pow(2)).mean()


def ppo_loss(surrogate, value_loss, c1=1.0):
    """Eq. (4), L^PPO = L^CLIP + c1 L^VF, with ``surrogate`` already the loss -L^CLIP."""
    if torch.as_tensor(surrogate).dim() or torch.as_tensor(value_loss).dim():
        raise _bad_shapes("ppo_loss", "two scalars, shape ()", surrogate=surrogate, value_loss=value_loss)
    return surrogate + c1 * value_loss  # eq. (4) in loss-to-minimise sign: -L^CLIP + c1 L^VF


def adaptive_lr(lr, kl, desired_kl=0.01, lr_min=1e-5, lr_max=1e-2):
    """rsl_rl's KL-adaptive learning rate (no paper equation; Table 1's desired KL)."""
    if kl > 2.0 * desired_kl:
        return max(lr_min, lr / 1.5)
    if 0.0 < kl < 0.5 * desired_kl:
        return min(lr_max, lr * 1.5)
    return lr


def explained_variance(values, returns):
    """1 - Var[R - V] / Var[R]; nan when Var[R] = 0."""
    if values.shape != returns.shape:
        raise _bad_shapes("explained_variance", "values and returns of one shape", values=values, returns=returns)
    var_r = returns.float().var()
    if var_r.item() == 0.0:
        return float("nan")
    return float(1.0 - (returns - values).float().var() / var_r)


# ----------------------------------------------------------------------------
# Rollout storage
# ----------------------------------------------------------------------------
class RolloutStorage:
    """On-policy buffer of T = num_steps transitions for N = num_envs envs.

    Tensors are [T, N, ...]. ``next_obs`` is the true next observation (pre-
    reset at episode ends), kept beside ``obs`` so that (s_t, s_{t+1}) pairs
    reach the loss together (ECIM's temporal smoothness L_T needs them).
    """

    FIELDS = ("obs", "next_obs", "actions", "log_probs", "values", "rewards",
              "dones", "timeouts", "means")

    def __init__(self, num_envs, num_steps, obs_dim, act_dim, device="cpu"):
        self.num_envs, self.num_steps, self.device = num_envs, num_steps, torch.device(device)
        T, N = num_steps, num_envs
        z = lambda *shape: torch.zeros(*shape, device=self.device)  # noqa: E731
        self.obs, self.next_obs = z(T, N, obs_dim), z(T, N, obs_dim)
        self.actions, self.means = z(T, N, act_dim), z(T, N, act_dim)
        self.log_probs, self.values, self.rewards = z(T, N), z(T, N), z(T, N)
        self.dones, self.timeouts = z(T, N), z(T, N)
        self.advantages, self.returns = z(T, N), z(T, N)
        self.step = 0
        self.returns_ready = False

    def add(self, obs, next_obs, actions, log_probs, values, rewards, dones, timeouts, means):
        """Write one transition of all envs at the current step: obs, next_obs [N, obs_dim], actions,
        means [N, act_dim], the rest [N]."""
        for name, x in zip(self.FIELDS, (obs, next_obs, actions, log_probs, values, rewards, dones, timeouts, means)):
            if torch.as_tensor(x).numel() != getattr(self, name)[0].numel():
                raise _bad_shapes("RolloutStorage.add", f"{name} {list(getattr(self, name).shape[1:])}", **{name: x})
        if self.step >= self.num_steps:
            raise RuntimeError(f"RolloutStorage is full ({self.num_steps} steps); call clear() first")
        for name, x in zip(self.FIELDS, (obs, next_obs, actions, log_probs, values,
                                         rewards, dones, timeouts, means)):
            getattr(self, name)[self.step].copy_(torch.as_tensor(x).detach().reshape(
                getattr(self, name)[self.step].shape))  # copy_ casts bool/float and moves device
        self.step += 1
        self.returns_ready = False

    def clear(self):
        self.step = 0
        self.returns_ready = False

    def compute_returns(self, last_values, gamma, lam, terminal_values=None):
        """Time-out bootstrap, GAE, then batch-wide advantage normalisation.

        terminal_values: V(next_obs), [T, N], computed by the caller (e.g.
        ``ac.value(storage.next_obs.flatten(0, 1)).view(T, N)``); only its
        entries at time-outs matter. None: rsl_rl's approximation V(s_t).
        Stored rewards are left raw; the bootstrapped ones go to
        ``self.bootstrapped_rewards``.
        """
        T, N = self.num_steps, self.num_envs
        if last_values.numel() != N or (terminal_values is not None and terminal_values.shape != (T, N)):
            raise _bad_shapes("RolloutStorage.compute_returns", f"last_values [{N}], terminal_values [{T}, {N}] or "
                              "None", last_values=last_values, terminal_values=terminal_values)
        if self.step != self.num_steps:
            raise RuntimeError(f"RolloutStorage holds {self.step}/{self.num_steps} steps")
        if terminal_values is None:
            terminal_values = self.values
        self.bootstrapped_rewards = bootstrap_timeouts(
            self.rewards, self.timeouts, terminal_values.to(self.device).detach(), gamma)
        adv, self.returns = compute_gae(self.bootstrapped_rewards, self.values, self.dones,
                                        last_values.to(self.device).detach().reshape(-1), gamma, lam)
        self.advantages = (adv - adv.mean()) / (adv.std() + 1e-8)  # A_hat <- (A_hat - mean) / std
        self.returns_ready = True

    def minibatches(self, num_mini_batches, num_epochs, generator):
        """Yield ``num_epochs * num_mini_batches`` dicts of flattened [B, ...] tensors.

        Each epoch draws a fresh permutation of all T*N samples from
        ``generator`` and splits it into ``num_mini_batches`` near-equal parts.
        """
        if not self.returns_ready:
            raise RuntimeError("call compute_returns() before minibatches()")
        flat = {
            "obs": self.obs, "next_obs": self.next_obs, "pair_valid": 1.0 - self.dones,
            "actions": self.actions, "old_log_probs": self.log_probs,
            "old_values": self.values, "returns": self.returns,
            "advantages": self.advantages, "old_means": self.means,
        }
        flat = {k: v.flatten(0, 1) for k, v in flat.items()}
        batch_size = self.num_steps * self.num_envs
        for _ in range(num_epochs):
            perm = torch.randperm(batch_size, generator=generator,
                                  device=generator.device).to(self.device)
            for idx in torch.tensor_split(perm, num_mini_batches):
                yield {k: torch.index_select(v, 0, idx) for k, v in flat.items()}  # = v[idx], a cheaper copy


# ----------------------------------------------------------------------------
# The update
# ----------------------------------------------------------------------------
def entropy_bonus_loss(L_ppo, entropy, entropy_coef, actor_critic=None, batch=None):
    """PPO's minibatch loss with a constant entropy bonus, L^PPO - c_ent E[H] (rsl_rl).

    The default ``loss_fn`` of `ppo_update`; ECIM passes its eq. (16) instead
    (in ecim_ref: ecim.Objective.loss). Returns (loss, dict of extra logged floats).
    """
    if torch.as_tensor(L_ppo).dim() or entropy.dim() < 1:
        raise _bad_shapes("entropy_bonus_loss", "L_ppo a scalar, shape (), entropy [B]", L_ppo=L_ppo, entropy=entropy)
    return L_ppo - entropy_coef * entropy.mean(), {}  # L^PPO - c_ent E[H]


def ppo_update(actor_critic, optimizer, storage, hp, *, generator, entropy_coef, learning_rate,
               loss_fn=entropy_bonus_loss):
    """Epochs x minibatches of gradient steps on the loss ``loss_fn`` assembles.

    ``hp`` holds the hyper-parameters of Table 1 as attributes (any object
    with them will do, e.g. a ``types.SimpleNamespace``; in ecim_ref:
    config.PPOConfig): num_learning_epochs, num_mini_batches,
    clip_param, value_loss_coef, use_clipped_value_loss, desired_kl, schedule,
    max_grad_norm. ``entropy_coef`` (PPO's constant, or ECIM's beta_t) and
    ``learning_rate`` (the adaptive schedule's current value) change between
    calls and are passed apart.

    Per minibatch: L^PPO = -L^CLIP + c1 L^VF (eqs (2)-(4)), then
    ``loss_fn(L_ppo, entropy, entropy_coef, actor_critic, batch) -> (loss,
    dict of floats)`` builds the loss that is minimised: by default
    `entropy_bonus_loss`, L^PPO - entropy_coef E[H]; ECIM's eq. (16) adds the
    smoothness terms with entropy_coef = beta_t (the batch also holds
    "policy_mean", the minibatch's mu_theta(s) with its graph). With
    schedule="adaptive" the learning rate follows ``adaptive_lr`` on the
    minibatch KL(old || new), set on all param groups before the step.
    ``learning_rate`` is written to the optimizer at the start (the caller
    carries the returned lr to the next call). Returns (stats, new_lr), stats
    being means over minibatches (learning_rate: the final one).
    """
    D, A = actor_critic.actor[0].in_features, actor_critic.log_std.shape[0]
    if storage.obs.shape[-1] != D or storage.actions.shape[-1] != A:
        raise _bad_shapes("ppo_update", f"storage of obs [T, N, {D}] and actions [T, N, {A}], the actor's",
                          obs=storage.obs, actions=storage.actions)
    c1, clip_param, schedule, desired_kl = hp.value_loss_coef, hp.clip_param, hp.schedule, hp.desired_kl
    lr = float(learning_rate)
    for group in optimizer.param_groups:
        group["lr"] = lr
    old_std = actor_critic.std.detach().clone()  # the rollout's sigma (state-independent)
    sums, n = defaultdict(float), 0
    for batch in storage.minibatches(hp.num_mini_batches, hp.num_learning_epochs, generator):
        log_prob, entropy, value, mean = actor_critic.evaluate(batch["obs"], batch["actions"])
        r_t = importance_ratio(log_prob, batch["old_log_probs"])
        with torch.no_grad():
            kl = gaussian_kl(batch["old_means"], old_std, mean, actor_critic.std).mean()
            clip_fraction = ((r_t - 1.0).abs() > clip_param).float().mean()
        if schedule == "adaptive" and desired_kl is not None:
            lr = adaptive_lr(lr, kl.item(), desired_kl)
            for group in optimizer.param_groups:
                group["lr"] = lr

        surrogate = surrogate_loss(r_t, batch["advantages"], clip_param)
        v_loss = value_loss(value, batch["old_values"], batch["returns"], clip_param,
                            clipped=hp.use_clipped_value_loss)
        H = entropy.mean()
        batch["policy_mean"] = mean  # mu_theta(s) with its graph, so the loss need not recompute it
        loss, extra_stats = loss_fn(ppo_loss(surrogate, v_loss, c1), entropy, entropy_coef, actor_critic, batch)

        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(actor_critic.parameters(), hp.max_grad_norm)
        optimizer.step()

        sums["surrogate_loss"] += surrogate.item()
        sums["value_loss"] += v_loss.item()
        sums["entropy"] += H.item()
        sums["kl"] += kl.item()
        sums["clip_fraction"] += clip_fraction.item()
        for k, v in extra_stats.items():
            sums[k] += float(v)
        n += 1
    stats = {k: v / max(n, 1) for k, v in sums.items()}
    stats["learning_rate"] = lr
    return stats, lr
