"""ECIM's joint objective (Sec. 3.4, eq. (16)): PPO + AECPOM + MCRF + IMDEEM.

Paper section: Sec. 3.4, "Reinforcement Learning Integrated Optimization
Architecture", and Fig. 2 (the data update flow).

Key equations
-------------
(15)  r~_t = r_t + r_icm_t + r_rnd_t + r_cnt_t                  (intrinsic.combined_reward)
      the bonuses scaled by k = min(1, cap sum r / sum r_int)      (intrinsic.bonus_scale, cap > 0)
(16)  L(theta) = E[L^PPO_t(theta; r~_t)] + lambda_T L_T + lambda_S L_S
                 - beta_t E[H(pi_theta(.|s_t))]

This module is where the pieces meet: `ppo.py`, `entropy.py`, `smooth.py` and
`intrinsic.py` know nothing of each other. `Objective` plugs them into the
shared training loop (train.py) through four hooks: the rewards that GAE sees
(eq. 15, `intrinsic.combined_reward`), the entropy weight (beta_t, eqs 5-6),
the loss minimised on each PPO minibatch (eq. 16, `total_loss`, which adds
eq. (10) and eq. (7) to eq. (4)), and the training of the intrinsic models
after the update. Plain PPO is the same object with every module off and a constant
entropy weight (config.PPOConfig.entropy_coef); each ablation switches off exactly one module.

What the paper leaves open and what we chose
--------------------------------------------
- R_max ("the maximum possible episode return under optimal control"): the
  largest discounted return of the extrinsic reward, taking every positive
  per-step term at its maximum: the two tracking terms (exp(.) <= 1) times
  their scales and dt, summed over the 1000-step episode with gamma. The
  feet-air-time term is positive only at touch-down and small; it is left out.
  With legged_gym's scales: (1.0 + 0.5) * 0.02 = 0.03 per step, R_max ~= 3.0.
- G_t in eq. (5) is the discounted extrinsic return of each completed episode
  (intrinsic rewards excluded, so that beta_t tracks the task).
- The novelty state of IMDEEM: proprioception (base velocities, gravity,
  joint angles and velocities; not the commands nor the last action) plus the
  height scan, per `ECIMConfig.novelty_state`.
"""

from __future__ import annotations

import torch

from .config import ECIMConfig, PPOConfig
from .entropy import AdaptiveEntropy, DiscountedReturnTracker, entropy_term, r_max_from_step_bound
from .intrinsic import IMDEEM, bonus_scale, combined_reward
from .smooth import MCRF
from .ppo import compute_gae, entropy_bonus_loss
from .task import obs_indices

PROPRIO_PARTS = ("lin_vel", "ang_vel", "gravity", "dof_pos", "dof_vel")
NOVELTY_STATES = {"proprio": obs_indices(*PROPRIO_PARTS), "scan": obs_indices("height_scan"),
                  "proprio+scan": obs_indices(*PROPRIO_PARTS, "height_scan")}
"""ECIM's novelty state: named parts of task.OBS_LAYOUT (not the commands nor the last action)."""


def total_loss(L_ppo: torch.Tensor, L_smooth: torch.Tensor, entropy: torch.Tensor, beta_t: float) -> torch.Tensor:
    """Eq. (16): L = L^PPO(r~) + lambda_T L_T + lambda_S L_S - beta_t E[H].

    The loss every ECIM variant minimises on each PPO minibatch (`ppo_update`
    receives it as `Objective.loss`). L_ppo is eq. (4) from eqs (2)-(3) on the
    advantages of r~ (eq. 15); L_smooth is eq. (10) (`smooth.MCRF`, 0 without
    MCRF); the entropy term is eq. (7) (`entropy.entropy_term`) with beta_t of
    eq. (6), or the constant coefficient without AECPOM.
    """
    return L_ppo + L_smooth + entropy_term(beta_t, entropy)  # eq. (16)


def grad_norm_ratio(numerator: torch.Tensor, denominator: torch.Tensor, params) -> float:
    """||d numerator / d params|| / ||d denominator / d params||, both norms over all of `params`; the
    graph is kept and no .grad is touched, so the minibatch's own backward pass is unchanged."""
    params = [p for p in params if p.requires_grad]

    def norm(loss):
        grads = torch.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
        return torch.sqrt(sum((g.double() ** 2).sum() for g in grads if g is not None) + 0.0)

    den = float(norm(denominator))
    return float(norm(numerator)) / den if den > 0 else float("nan")


def intrinsic_shares(r_int: torch.Tensor, r_total: torch.Tensor) -> dict:
    """How much of a rollout's reward is intrinsic: int_return_share = sum r_int / sum r~ (the share of the
    rollout's total return, eq. (15)'s r~ = r + r_int) and int_ext_ratio = sum r_int / sum r (against the
    task's), both over every step and robot of the rollout."""
    s_int, s_tot = float(r_int.double().sum()), float(r_total.double().sum())
    s_ext = s_tot - s_int
    return {"int_return_share": s_int / s_tot if s_tot else float("nan"),
            "int_ext_ratio": s_int / s_ext if s_ext else float("nan")}


def advantage_variance_share(r_int: torch.Tensor, rewards: torch.Tensor, values: torch.Tensor,
                             dones: torch.Tensor, last_values: torch.Tensor, gamma: float, lam: float) -> float:
    """Var(A_int) / Var(A): the intrinsic rewards' share of the variance of the GAE advantages PPO sees.

    GAE is linear in the rewards for fixed values, so A(r~) = A(r) + A_int with A_int the GAE of r_int
    alone with every value 0 (the value terms belong to A(r)): A_int_t = r_int_t + gamma lam (1 - d_t)
    A_int_{t+1}. `rewards` are the rollout's (time-out bootstrapped) r~, all [T, N]."""
    zero = torch.zeros_like(last_values)
    A_int, _ = compute_gae(r_int, torch.zeros_like(values), dones, zero, gamma, lam)
    A, _ = compute_gae(rewards, values, dones, last_values, gamma, lam)
    var = float(A.double().var())
    return float(A_int.double().var()) / var if var > 0 else float("nan")


def r_max_for(env, gamma: float) -> float:
    """R_max of eq. (6) from the environment's positive reward scales (see module doc)."""
    r_step = sum(max(env.reward_scales.get(k, 0.0), 0.0) for k in ("tracking_lin_vel", "tracking_ang_vel"))
    return r_max_from_step_bound(r_step, gamma, env.max_episode_length)


class Objective:
    """The hooks train.py calls; ECIM's modules, or plain PPO when cfg is None."""

    def __init__(self, cfg: ECIMConfig | None, env, ppo_cfg: PPOConfig, num_envs: int,
                 device: torch.device, seed: int):
        self.cfg, self.ppo_cfg = cfg, ppo_cfg
        self.generator = torch.Generator(device=device).manual_seed(seed)
        self.aecpom = self.mcrf = self.imdeem = None
        self.r_int, self.grad_ratio, self.measure_grad = None, None, False
        self.tracker = DiscountedReturnTracker(num_envs, ppo_cfg.gamma)
        if cfg is None:
            return
        if cfg.use_aecpom:
            R_max = cfg.R_max or r_max_for(env, ppo_cfg.gamma)
            self.aecpom = AdaptiveEntropy(cfg.entropy_schedule, cfg.beta_max, cfg.beta_min, cfg.tau, R_max,
                                          beta_const=ppo_cfg.entropy_coef)
        if cfg.use_mcrf:
            self.mcrf = MCRF(cfg.lambda_T, cfg.lambda_S, cfg.sigma, cfg.mcrf_subsample)
        if cfg.use_imdeem:
            self.idx = torch.tensor(NOVELTY_STATES[cfg.novelty_state], device=device)
            self.runs = _runs(NOVELTY_STATES[cfg.novelty_state])
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(seed)
                self.imdeem = IMDEEM(len(self.idx), env_action_dim(env), eta_icm=cfg.eta_icm,
                                     eta_rnd=cfg.eta_rnd, eta_cnt=cfg.eta_cnt, lr=cfg.intrinsic_lr,
                                     count_form=cfg.pseudo_count_form, seed=seed,
                                     outlier_sigma=cfg.reward_outlier_sigma).to(device)

    # ---- hooks --------------------------------------------------------------
    def on_step(self, rewards: torch.Tensor, dones: torch.Tensor) -> None:
        """Per policy step: discounted returns G of finished episodes feed eq. (5)."""
        G = self.tracker.step(rewards, dones)
        if self.aecpom is not None and G.numel():
            self.aecpom.observe(G)

    def entropy_coef(self) -> float:
        """beta_t (eq. 6) with AECPOM, else PPO's constant coefficient."""
        return self.aecpom.beta_t if self.aecpom is not None else self.ppo_cfg.entropy_coef

    def loss_fn(self):
        """The minibatch loss `ppo_update` minimises: eq. (16) for the ECIM variants
        (`loss`), PPO's entropy-bonus loss for plain PPO."""
        return entropy_bonus_loss if self.cfg is None else self.loss

    def loss(self, L_ppo: torch.Tensor, entropy: torch.Tensor, beta_t: float, ac, batch) -> tuple[torch.Tensor, dict]:
        """Eq. (16) on one minibatch: `total_loss` with L_smooth from MCRF (eqs (8)-(10))."""
        if self.mcrf is None:
            return total_loss(L_ppo, torch.zeros((), device=L_ppo.device), entropy, beta_t), {}
        L_smooth, stats = self.mcrf(ac.policy_mean, batch, self.generator)  # eq. (10)
        if self.measure_grad:  # the iteration's first minibatch: MCRF's pull on the actor against PPO's
            self.grad_ratio = grad_norm_ratio(L_smooth, L_ppo, ac.actor.parameters())
            self.measure_grad = False
        return total_loss(L_ppo, L_smooth, entropy, beta_t), stats

    def process_rollout(self, storage) -> dict:
        """Eq. (15): add the intrinsic rewards to the stored extrinsic ones (scaled by `bonus_scale` when
        ECIMConfig.intrinsic_cap > 0, its factor logged as int_scale)."""
        logs = {"beta_t": self.entropy_coef()}
        if self.aecpom is not None:
            logs["R_t"] = self.aecpom.R_t
        self.measure_grad = self.mcrf is not None
        if self.imdeem is None:
            return logs
        s, s_next = self._novelty(storage.obs), self._novelty(storage.next_obs)
        with torch.no_grad():
            r = self.imdeem.rewards(s, storage.actions, s_next, storage.dones)
        if self.cfg.intrinsic_cap > 0:  # "the intrinsic reward is dynamically adjusted" (Sec. 3.3)
            scale = bonus_scale(storage.rewards, r["r_icm"] + r["r_rnd"] + r["r_cnt"], self.cfg.intrinsic_cap)
            r = {name: scale * v for name, v in r.items()}
            logs["int_scale"] = scale
        storage.rewards = combined_reward(storage.rewards, r["r_icm"], r["r_rnd"], r["r_cnt"])  # eq. (15)
        for k in ("r_icm", "r_rnd", "r_cnt"):
            if k in r:
                logs[f"{k}_mean"], logs[f"{k}_std"] = float(r[k].mean()), float(r[k].std())
        self.r_int = r["r_icm"] + r["r_rnd"] + r["r_cnt"]
        return logs

    def shares(self, storage, last_values: torch.Tensor, gamma: float, lam: float) -> dict:
        """How much of the iteration each ECIM component was (after GAE; {} for plain PPO): the intrinsic
        return's share and its share of the advantage variance (IMDEEM), beta_t against PPO's coefficient
        (AECPOM); MCRF's gradient ratio comes with `after_update`."""
        if self.cfg is None:
            return {}
        c = self.ppo_cfg.entropy_coef
        out = {"beta_ratio": self.entropy_coef() / c if c > 0 else float("nan")}
        if self.r_int is not None:
            out.update(intrinsic_shares(self.r_int, storage.rewards))
            out["int_adv_var_share"] = advantage_variance_share(
                self.r_int, storage.bootstrapped_rewards, storage.values, storage.dones, last_values, gamma, lam)
            self.r_int = None
        return out

    def after_update(self, storage) -> dict:
        """Train ICM and RND and update the counts on this rollout (and log MCRF's gradient ratio)."""
        logs = {}
        if self.grad_ratio is not None:
            logs["mcrf_grad_ratio"], self.grad_ratio = self.grad_ratio, None
        if self.imdeem is None:
            return logs
        s, s_next = self._novelty(storage.obs), self._novelty(storage.next_obs)
        return logs | self.imdeem.update(s.flatten(0, 1), storage.actions.flatten(0, 1), s_next.flatten(0, 1),
                                  dones=storage.dones.flatten(0, 1), generator=self.generator,
                                  epochs=self.cfg.intrinsic_epochs)

    def _novelty(self, x: torch.Tensor) -> torch.Tensor:
        """x[..., self.idx] (the novelty state, a copy), as slices of the observation: a cheaper gather."""
        return torch.cat([x[..., a:b] for a, b in self.runs], dim=-1)

    # ---- checkpoints --------------------------------------------------------
    def state_dict(self) -> dict:
        return dict(generator=self.generator.get_state(), tracker=self.tracker.state_dict(),
                    aecpom=None if self.aecpom is None else self.aecpom.state_dict(),
                    imdeem=None if self.imdeem is None else self.imdeem.state_dict())

    def load_state_dict(self, sd: dict) -> None:
        self.generator.set_state(sd["generator"])
        self.tracker.load_state_dict(sd["tracker"])
        if self.aecpom is not None:
            self.aecpom.load_state_dict(sd["aecpom"])
        if self.imdeem is not None:
            self.imdeem.load_state_dict(sd["imdeem"])


def _runs(indices) -> list[tuple[int, int]]:
    """The (start, stop) ranges of consecutive indices."""
    runs = []
    for i in indices:
        if runs and runs[-1][1] == i:
            runs[-1] = (runs[-1][0], i + 1)
        else:
            runs.append((i, i + 1))
    return runs


def env_action_dim(env) -> int:
    return env.actions.shape[1]


def make_objective(cfg: ECIMConfig | None, env, ppo_cfg: PPOConfig, num_envs: int,
                   device: torch.device, seed: int) -> Objective:
    """The objective of a variant (cfg from config.variant_config)."""
    return Objective(cfg, env, ppo_cfg, num_envs, device, seed)
