"""IMDEEM: intrinsic rewards from curiosity (ICM), RND and pseudo-counts.

Paper section
-------------
Sec. 3.3, "Intrinsic Rewards for Improved Exploration-Exploitation and Policy
Diversity", eqs (11)-(14); Sec. 3.4, eq. (15) adds the bonuses to the task
reward before PPO's advantage estimation.

Key equations
-------------
    (11) r^icm_t = eta_icm ||phi(s_{t+1}) - f_psi(phi(s_t), a_t)||^2
    (12) r^rnd_t = eta_rnd ||f_tgt(s_t) - f_pred(s_t)||^2
    (13) N_hat(s) = rho(s)(1 - rho'(s)) / (rho'(s)(1 - rho(s)))      (as printed)
    (14) r^cnt_t = eta_cnt / sqrt(N_hat(s_t))
    (15) r~_t = r_t + r^icm_t + r^rnd_t + r^cnt_t
         with each bonus times k = min(1, cap sum r / sum r_int) over the rollout when cap > 0
         ("the intrinsic reward is dynamically adjusted", Sec. 3.3; `bonus_scale`)

What the paper leaves open and what we chose
--------------------------------------------
* ICM (Pathak et al. 2017) with continuous actions: g regresses a_t (MSE);
  loss (1 - w_F) L_inv + w_F L_fwd, Pathak's forward-loss weight w_F
  (`forward_weight`, his beta; not AECPOM's beta_t) = 0.2; L_fwd = 0.5 mean((f -
  phi(s'))^2) with phi(s') detached.  Done steps: the training loop stores
  the true terminal state as s_{t+1}, so on a done step eq. (11) would
  measure the surprise of the transition into a fall, the most surprising
  transition a walking robot makes: r^icm = 0 there (no curiosity bonus for
  falling) and the pair is not trained on.  RND and the counts score s_t, a
  state the robot really reached before the last step, so they are paid on
  done steps too (only ICM's bonus depends on the terminal transition).
* RND (Burda et al. 2018): fixed random target, predictor one layer deeper,
  inputs whitened by a running mean/std and clipped to +-5, error divided by
  the running std of a per-env discounted sum of intrinsic rewards.  That sum
  is reset at episode ends (Burda's is non-episodic) since eq. (15) feeds one
  episodic stream to PPO.  eta multiplies *after* normalisation (before, it
  would cancel).  IMDEEM normalises the ICM error likewise (normalise_icm):
  the raw feature-space error has an arbitrary scale set by phi.
* Eqs (12) and (14) are written on s_t and we score s_t (Burda: s_{t+1});
  the bonus reaches a_{t-1} through the value bootstrap.
* Density for eq. (13): SimHash (Tang et al. 2017), code = sign(A (s - c)) in
  {0,1}^num_bits, A ~ N(0, 1) fixed by `seed`, and the exact counting density
  rho(x) = N(x)/n over codes.  c = mean of the first batch seen, then frozen:
  legged_gym observations are not centred (gravity ~ (0, 0, -1)) and without
  c most states share a few codes; freezing keeps codes stationary.
  hash_type="identity" (integer states are their own codes) is for tests.
* Eq. (13) as printed is not Bellemare et al.'s pseudo-count.  With rho = N/n,
  rho' = (N+1)/(n+1):  rho (1 - rho') = N (n-N) / (n(n+1)),
  rho' - rho = (n-N) / (n(n+1)),  rho' (1 - rho) = (N+1)(n-N) / (n(n+1)), so
      Bellemare  rho (1 - rho') / (rho' - rho)      = N          (the visit count)
      printed    rho (1 - rho') / (rho' (1 - rho))  = N / (N+1)  (in [0, 1)),
  which does not grow with visits: eq. (14) then stays in (eta/sqrt 2, eta]
  and barely separates rare from common states.  form="bellemare" is the
  default, "paper" the ablation.  Both are computed from integer counts
  (times n(n+1)) because rho' - rho cancels in floats once n ~ 1e8; at N = n
  (0/0) we take the limit, N resp. N/(N+1).
* N_hat = 0 in eq. (14): r^cnt = eta_cnt / sqrt(N_hat + 1), the count
  including the current visit, so an unseen state earns exactly eta_cnt
  (Bellemare's + 0.01 would give 10 eta).  Rewards use the counts from before
  the rollout; `update` adds its states afterwards.
* "The intrinsic reward is dynamically adjusted" (Sec. 3.3, no rule given):
  with cap > 0 (the config's `intrinsic_cap`), a rollout's three bonuses are
  scaled together by k = min(1, cap sum r / sum r_int), so that they never
  sum to more than cap times the task reward of the same rollout
  (`bonus_scale`).  The normalised bonuses have a fixed size while the task
  reward, clipped at 0 per step (legged_gym's only_positive_rewards), starts
  near 0: without the cap, etas meant for 5 % of the task's return gave
  130-160 times it over the first 50 iterations, and the policy learnt to
  fall (in ecim_ref: PAPER_NOTES.md, "IMDEEM's dynamic adjustment").  With
  cap = 1 the etas set the share once the robot walks, and the bonus never
  outweighs the task.  cap = 0 (no adjustment) is the first search's.
* Default eta (eta_icm = eta_rnd = 0.002, eta_cnt = 0.0005; the paper gives
  none): each bonus about 1 % of legged_gym's task reward per policy step;
  ten times larger, the bonuses outweighed the near-zero task reward of the
  first iterations and learning stalled (in ecim_ref: config.ECIMConfig,
  and PAPER_NOTES.md, "Unpublished hyper-parameters").

References
----------
* Pathak et al. 2017, Curiosity-driven Exploration by Self-supervised Prediction.
* Burda et al. 2018, Exploration by Random Network Distillation; rsl_rl's
  modules/rnd.py (the legged_gym setting).
* Bellemare et al. 2016, Unifying Count-Based Exploration and Intrinsic Motivation.
* Tang et al. 2017, #Exploration: A Study of Count-Based Exploration (SimHash).
"""

from __future__ import annotations

import copy
import math

import torch
from torch import nn

__all__ = ["RunningMeanStd", "RewardNormaliser", "ICM", "RND", "PseudoCount", "combined_reward", "bonus_scale", "IMDEEM"]


def _bad_shapes(fn: str, expected: str, **given) -> ValueError:
    """The error of `fn` given tensors of the wrong shapes: the shapes it expects, and those it got."""
    got = ", ".join(f"{k} {tuple(getattr(v, 'shape', ()))}" for k, v in given.items())
    return ValueError(f"{fn}: expected {expected}; got {got}")


class _Keyed:
    """state_dict()/load_state_dict() of the attributes in KEYS; tensors are
    cloned to CPU and follow the next input's device after loading."""

    KEYS: tuple = ()

    def state_dict(self) -> dict:
        return {k: (v.detach().cpu().clone() if isinstance(v, torch.Tensor) else copy.deepcopy(v))
                for k, v in ((k, getattr(self, k)) for k in self.KEYS)}

    def load_state_dict(self, state: dict) -> None:
        for k in self.KEYS:
            v = state[k]
            setattr(self, k, v.clone() if isinstance(v, torch.Tensor) else copy.deepcopy(v))


class RunningMeanStd(_Keyed):
    """Mean and variance of a stream (Chan et al. parallel update), in float64."""

    KEYS = ("mean", "var", "count")

    def __init__(self, shape: tuple = ()):
        self.shape = tuple(shape)
        self.mean = torch.zeros(self.shape, dtype=torch.float64)
        self.var = torch.ones(self.shape, dtype=torch.float64)  # identity while count == 0
        self.count = 0.0

    def _check(self, fn: str, x: torch.Tensor) -> None:
        if self.shape and tuple(x.shape[-len(self.shape):]) != self.shape:
            raise _bad_shapes(f"RunningMeanStd.{fn}", f"x [..., {', '.join(map(str, self.shape))}]", x=x)

    def update(self, x: torch.Tensor) -> None:
        """Add the samples of x [..., *shape] (every leading index one sample)."""
        self._check("update", x)
        x = x.detach().to(torch.float64).reshape(-1, *self.shape)
        if x.shape[0] == 0:
            return
        mean, var = self.mean.to(x.device), self.var.to(x.device)
        b_mean, b_var, b_count = x.mean(0), x.var(0, unbiased=False), float(x.shape[0])
        total = self.count + b_count
        delta = b_mean - mean
        M2 = var * self.count + b_var * b_count + delta ** 2 * self.count * b_count / total  # M2_A + M2_B + d^2 nA nB/n
        self.mean = mean + delta * b_count / total  # mean_A + d nB / n
        self.var, self.count = M2 / total, total

    def normalise(self, x: torch.Tensor, clip: float | None = None) -> torch.Tensor:
        """(x - mean) / std of x [..., *shape], clipped to +-clip if given."""
        self._check("normalise", x)
        y = (x - self.mean.to(x.device, x.dtype)) / torch.sqrt(self.var.to(x.device, x.dtype) + 1e-8)
        return y if clip is None else y.clamp(-clip, clip)


class RewardNormaliser(_Keyed):
    """Burda et al.'s reward scaling: r / std of a per-env running discounted
    sum of r (reset where done), the std tracked by a RunningMeanStd.

    outlier_sigma = k > 0 winsorises, once statistics exist: each raw r at
    mean + k std of the raw rewards seen so far, and each discounted sum G at
    mean +- k std of the sums, before either enters its running statistics.
    The running variance keeps every sample it was ever given, so without this
    one robot whose error is 1e6 times the usual (a robot in free fall off
    the ground, a simulation about to blow up) sets the scale for the rest of
    training and every other robot's bonus falls by as much; the clipped raw
    reward also keeps that robot's own bonus a few times the usual, not a
    reward for falling. k = 0: Burda's normaliser as published.
    """

    KEYS = ("gamma", "G", "outlier_sigma")

    def __init__(self, gamma: float = 0.99, outlier_sigma: float = 5.0):
        self.gamma, self.outlier_sigma = float(gamma), float(outlier_sigma)
        self.G: torch.Tensor | None = None  # [N] per-env discounted intrinsic sum
        self.rms = RunningMeanStd(())
        self.raw_rms = RunningMeanStd(())  # statistics of the (winsorised) raw rewards

    def _winsorise(self, x: torch.Tensor, rms: RunningMeanStd, two_sided: bool) -> torch.Tensor:
        """x clipped at mean + k std of `rms` (and at mean - k std if two_sided), then added to `rms`."""
        k = self.outlier_sigma
        if k > 0 and rms.count > 0:
            m, sd = rms.mean.to(x.device), rms.var.to(x.device).sqrt()
            x = x.clamp(m - k * sd if two_sided else None, m + k * sd)  # min(x, mean + k std)
        rms.update(x)
        return x

    def __call__(self, raw: torch.Tensor, dones: torch.Tensor) -> torch.Tensor:
        """raw, dones: [T, N]; returns raw / sqrt(Var[G] + 1e-8), same shape (raw winsorised if k > 0)."""
        if raw.dim() != 2 or dones is None or dones.shape != raw.shape:
            raise _bad_shapes("RewardNormaliser", "raw and dones [T, N] (a rollout of T steps of N envs)",
                              raw=raw, dones=dones)
        if self.G is None or self.G.shape[0] != raw.shape[1]:
            self.G = torch.zeros(raw.shape[1], dtype=torch.float64)
        if self.outlier_sigma > 0:
            raw = self._winsorise(raw.detach().double(), self.raw_rms, two_sided=False).to(raw.dtype)
        G, done, returns = self.G.to(raw.device), dones.to(raw.device).bool(), []
        for t in range(raw.shape[0]):
            G = self.gamma * G + raw[t].detach().double()  # G <- gamma G + r_t
            returns.append(G)
            G = torch.where(done[t], torch.zeros_like(G), G)
        self.G = G
        returns = torch.stack(returns)
        if self.outlier_sigma > 0:
            self._winsorise(returns, self.rms, two_sided=True)
        else:
            self.rms.update(returns)
        return raw / torch.sqrt(self.rms.var.to(raw.device, raw.dtype) + 1e-8)  # r / std(G)

    def state_dict(self) -> dict:
        return {**super().state_dict(), "rms": self.rms.state_dict(), "raw_rms": self.raw_rms.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        state = {"outlier_sigma": 0.0, **state}  # a checkpoint from before winsorising: Burda's
        super().load_state_dict(state)
        self.rms.load_state_dict(state["rms"])
        if "raw_rms" in state:
            self.raw_rms.load_state_dict(state["raw_rms"])


def _mlp(n_in: int, hidden: int, n_out: int, n_hidden: int = 2) -> nn.Sequential:
    dims = [n_in] + [hidden] * n_hidden
    return nn.Sequential(*[m for i, o in zip(dims, dims[1:]) for m in (nn.Linear(i, o), nn.ELU())],
                         nn.Linear(dims[-1], n_out))


def _batches(n: int, num_steps: int, batch_size: int, generator, device):
    """num_steps random mini-batch index sets (with replacement), drawn from `generator` or a seed."""
    g = generator if isinstance(generator, torch.Generator) else torch.Generator().manual_seed(int(generator))
    for _ in range(num_steps):
        yield torch.randint(n, (min(batch_size, n),), generator=g, device=g.device).to(device)


class _Learned(_Keyed):
    """Device and checkpoint plumbing shared by ICM and RND (nets + own Adam)."""

    nets: nn.ModuleDict
    optimiser: torch.optim.Optimizer

    def to(self, device):
        self.nets.to(device)
        for st in self.optimiser.state.values():
            for k, v in st.items():
                if isinstance(v, torch.Tensor) and v.dim() > 0:
                    st[k] = v.to(device)
        return self

    def _step(self, loss: torch.Tensor) -> None:
        self.optimiser.zero_grad()
        loss.backward()
        self.optimiser.step()

    def state_dict(self) -> dict:
        return {"nets": {k: v.detach().cpu().clone() for k, v in self.nets.state_dict().items()},
                "optimiser": copy.deepcopy(self.optimiser.state_dict()), **super().state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.nets.load_state_dict(state["nets"])
        self.optimiser.load_state_dict(copy.deepcopy(state["optimiser"]))
        super().load_state_dict(state)


class ICM(_Learned):
    """Intrinsic Curiosity Module, eq. (11); owns its Adam optimiser."""

    KEYS = ("forward_weight", "eta_icm")

    def __init__(self, state_dim: int, act_dim: int, feature_dim: int = 64, hidden: int = 128,
                 forward_weight: float = 0.2, eta_icm: float = 0.002, lr: float = 1e-3):
        self.forward_weight, self.eta_icm = float(forward_weight), float(eta_icm)
        self.nets = nn.ModuleDict({"phi": _mlp(state_dim, hidden, feature_dim),
                                   "fwd": _mlp(feature_dim + act_dim, hidden, feature_dim),
                                   "inv": _mlp(2 * feature_dim, hidden, act_dim)})
        self.optimiser = torch.optim.Adam(self.nets.parameters(), lr=lr)

    def _check(self, fn: str, s, a, s_next, dones=None) -> None:
        """A ValueError unless s, s_next are [..., state_dim], a [..., act_dim] and dones [...] on one leading shape."""
        D, A = self.nets["phi"][0].in_features, self.nets["inv"][-1].out_features
        if (s.dim() < 1 or s.shape[-1] != D or s_next.shape != s.shape or a.shape != (*s.shape[:-1], A)
                or (dones is not None and dones.shape != s.shape[:-1])):
            raise _bad_shapes(f"ICM.{fn}", f"s, s_next [..., {D}], a [..., {A}] and dones [...] (one leading shape, "
                              "e.g. [T, N])", s=s, a=a, s_next=s_next, dones=dones)

    def losses(self, s, a, s_next) -> tuple[torch.Tensor, torch.Tensor]:
        """(L_inv, L_fwd) on a batch, with grad."""
        self._check("losses", s, a, s_next)
        phi_s, phi_next = self.nets["phi"](s), self.nets["phi"](s_next)
        a_hat = self.nets["inv"](torch.cat([phi_s, phi_next], -1))  # g(phi(s), phi(s')) -> a
        f = self.nets["fwd"](torch.cat([phi_s, a], -1))  # f_psi(phi(s), a) -> phi(s')
        return ((a_hat - a) ** 2).mean(), 0.5 * ((f - phi_next.detach()) ** 2).mean()

    def combined(self, L_inv: torch.Tensor, L_fwd: torch.Tensor) -> torch.Tensor:
        """The ICM loss from its two parts."""
        if torch.as_tensor(L_inv).dim() or torch.as_tensor(L_fwd).dim():
            raise _bad_shapes("ICM.combined", "L_inv and L_fwd scalars, shape ()", L_inv=L_inv, L_fwd=L_fwd)
        w_F = self.forward_weight
        return (1 - w_F) * L_inv + w_F * L_fwd  # (1 - w_F) L_I + w_F L_F

    def loss(self, s, a, s_next) -> torch.Tensor:
        """(1 - w_F) L_inv + w_F L_fwd on a batch, with grad."""
        self._check("loss", s, a, s_next)
        return self.combined(*self.losses(s, a, s_next))

    @torch.no_grad()
    def error(self, s, a, s_next) -> torch.Tensor:
        """The norm of eq. (11): ||phi(s') - f_psi(phi(s), a)||^2 over features; shape = leading dims."""
        self._check("error", s, a, s_next)
        f = self.nets["fwd"](torch.cat([self.nets["phi"](s), a], -1))
        return ((self.nets["phi"](s_next) - f) ** 2).sum(-1)

    def reward(self, s, a, s_next, dones=None, normaliser=None) -> torch.Tensor:
        """Eq. (11): r^icm = eta_icm ||phi(s_{t+1}) - f_psi(phi(s_t), a_t)||^2, no grad.

        dones [T, N] (optional): the error is 0 on done steps (the transition
        into a terminal state: no curiosity bonus for falling). normaliser
        (optional, a `RewardNormaliser`): the error is divided by the running std
        of its discounted sum before eta multiplies it (IMDEEM's setting).
        """
        self._check("reward", s, a, s_next, dones)
        e = self.error(s, a, s_next)  # ||phi(s') - f(phi(s), a)||^2
        if dones is not None:
            e = e * (~dones.bool()).to(e.dtype)  # 0 on done steps
        if normaliser is not None:
            e = normaliser(e, dones)
        return self.eta_icm * e  # eta_icm ||phi(s') - f(phi(s), a)||^2

    def update(self, s, a, s_next, num_steps: int = 8, batch_size: int = 4096, generator=0,
               valid: torch.Tensor | None = None) -> dict:
        """num_steps Adam steps on (1 - w_F) L_inv + w_F L_fwd; `valid` drops pairs across resets."""
        self._check("update", s, a, s_next)
        if valid is not None and valid.numel() != s[..., 0].numel():
            raise _bad_shapes("ICM.update", "valid [...], one flag per pair of s (s's leading shape)", s=s, valid=valid)
        D = s.shape[-1]
        s, a, s_next = s.reshape(-1, D), a.reshape(-1, a.shape[-1]), s_next.reshape(-1, D)
        if valid is not None:
            keep = valid.reshape(-1).to(s.device).bool()
            s, a, s_next = s[keep], a[keep], s_next[keep]
        logs = {"icm_inverse": 0.0, "icm_forward": 0.0, "icm_loss": 0.0}
        for idx in (_batches(s.shape[0], num_steps, batch_size, generator, s.device) if len(s) else ()):
            L_inv, L_fwd = self.losses(s[idx], a[idx], s_next[idx])
            loss = self.combined(L_inv, L_fwd)
            self._step(loss)
            for k, v in zip(logs, (L_inv, L_fwd, loss)):
                logs[k] += float(v.detach()) / num_steps
        return logs


class RND(_Learned):
    """Random Network Distillation, eq. (12), with Burda's two normalisations."""

    KEYS = ("eta_rnd", "obs_clip")

    def __init__(self, state_dim: int, embed_dim: int = 64, hidden: int = 128, eta_rnd: float = 0.002,
                 lr: float = 1e-3, gamma: float = 0.99, obs_clip: float = 5.0, outlier_sigma: float = 5.0):
        self.eta_rnd, self.obs_clip, self.embed_dim = float(eta_rnd), float(obs_clip), int(embed_dim)
        self.nets = nn.ModuleDict({"target": _mlp(state_dim, hidden, embed_dim),
                                   "predictor": _mlp(state_dim, hidden, embed_dim, n_hidden=3)})
        self.nets["target"].requires_grad_(False)  # f_tgt stays at its random init
        self.optimiser = torch.optim.Adam(self.nets["predictor"].parameters(), lr=lr)
        self.obs_rms = RunningMeanStd((state_dim,))
        self.return_normaliser = RewardNormaliser(gamma, outlier_sigma)

    def _check(self, fn: str, s, dones=None) -> None:
        """A ValueError unless s is [..., state_dim] and dones [...] on its leading shape."""
        D = self.obs_rms.shape[0]
        if s.dim() < 1 or s.shape[-1] != D or (dones is not None and dones.shape != s.shape[:-1]):
            raise _bad_shapes(f"RND.{fn}", f"s [..., {D}] and dones [...] on its leading shape (e.g. [T, N, {D}] "
                              "and [T, N])", s=s, dones=dones)

    def _sq_error(self, s: torch.Tensor) -> torch.Tensor:
        x = self.obs_rms.normalise(s, clip=self.obs_clip)  # clip((s - mean) / std, -5, 5)
        return ((self.nets["target"](x) - self.nets["predictor"](x)) ** 2).sum(-1)

    @torch.no_grad()
    def error(self, s) -> torch.Tensor:
        """The norm of eq. (12): ||f_tgt(s) - f_pred(s)||^2 on the normalised s; shape = leading dims."""
        self._check("error", s)
        return self._sq_error(s)

    def reward(self, s, dones=None) -> torch.Tensor:
        """Eq. (12): r^rnd = eta_rnd ||f_tgt(s_t) - f_pred(s_t)||^2 on the whitened s_t.

        With dones [T, N] (a rollout), Burda's normalisation: the error is divided
        by the running std of its per-env discounted sum (which this updates),
        then eta multiplies it. Without, the raw error times eta.
        """
        self._check("reward", s, dones)
        e = self.error(s)  # ||f_tgt(s) - f_pred(s)||^2
        if dones is not None:
            e = self.return_normaliser(e, dones)  # e / std(G_int)
        return self.eta_rnd * e

    def update(self, s, num_steps: int = 8, batch_size: int = 4096, generator=0,
               update_obs_stats: bool = True) -> dict:
        """Update the observation statistics with s, then num_steps Adam steps on the predictor."""
        self._check("update", s)
        s = s.reshape(-1, s.shape[-1])
        if update_obs_stats:
            self.obs_rms.update(s)
        total = 0.0
        for idx in (_batches(s.shape[0], num_steps, batch_size, generator, s.device) if len(s) else ()):
            loss = self._sq_error(s[idx]).mean() / self.embed_dim  # MSE(f_pred, f_tgt)
            self._step(loss)
            total += float(loss.detach()) / num_steps
        return {"rnd_loss": total}

    def state_dict(self) -> dict:
        return {**super().state_dict(), "obs_rms": self.obs_rms.state_dict(),
                "return_normaliser": self.return_normaliser.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.obs_rms.load_state_dict(state["obs_rms"])
        self.return_normaliser.load_state_dict(state["return_normaliser"])


class PseudoCount(_Keyed):
    """Eqs (13)-(14) with an exact counting density over SimHash (or identity) codes."""

    KEYS = ("A", "center", "counts", "n", "eta_cnt", "form", "hash_type", "count_offset")

    def __init__(self, state_dim: int, num_bits: int = 16, eta_cnt: float = 0.0005, form: str = "bellemare",
                 seed: int = 0, hash_type: str = "simhash", count_offset: float = 1.0):
        if form not in ("bellemare", "paper") or hash_type not in ("simhash", "identity") or not 1 <= num_bits <= 24:
            raise ValueError("form: bellemare|paper, hash_type: simhash|identity, num_bits in [1, 24]")
        self.state_dim, self.num_bits, self.eta_cnt = int(state_dim), int(num_bits), float(eta_cnt)
        self.form, self.hash_type, self.count_offset = form, hash_type, float(count_offset)
        self.A = torch.randn(self.num_bits, self.state_dim, generator=torch.Generator().manual_seed(int(seed)))
        self.center: torch.Tensor | None = None  # frozen mean of the first batch seen
        self.counts = torch.zeros(2 ** self.num_bits, dtype=torch.int64)  # N(x) per code
        self.n = 0  # total number of observations

    def _check(self, fn: str, s) -> None:
        """A ValueError unless s is [..., state_dim] (an identity hash's integer states: any shape)."""
        if self.hash_type != "identity" and (s.dim() < 1 or s.shape[-1] != self.state_dim):
            raise _bad_shapes(f"PseudoCount.{fn}", f"s [..., {self.state_dim}]", s=s)

    def codes(self, s: torch.Tensor) -> torch.Tensor:
        """Hash codes of s [..., state_dim], shape = leading dims (an identity-hash s may omit the last dim)."""
        self._check("codes", s)
        if self.counts.device != s.device:  # follow the input's device
            self.A, self.counts = self.A.to(s.device), self.counts.to(s.device)
            self.center = None if self.center is None else self.center.to(s.device)
        if self.hash_type == "identity":
            c = (s.squeeze(-1) if s.dim() > 1 and s.shape[-1] == 1 else s).long()
            if c.numel() and (c.min() < 0 or c.max() >= self.counts.numel()):
                raise ValueError("identity hash needs integer states in [0, 2^num_bits)")
            return c
        x = s.reshape(-1, self.state_dim).to(self.A.dtype)
        if self.center is None:
            self.center = x.mean(0)
        bits = ((x - self.center) @ self.A.T > 0).long()  # sign(A (s - c)) as 0/1
        return (bits << torch.arange(self.num_bits, device=s.device)).sum(-1).reshape(s.shape[:-1])

    def density(self, s) -> tuple[torch.Tensor, torch.Tensor]:
        """Eq. (13)'s rho(x) = N(x)/n and rho'(x) = (N(x)+1)/(n+1), float64 (rho = 0 while n = 0)."""
        self._check("density", s)
        N = self.counts[self.codes(s)].double()
        return N / max(self.n, 1), (N + 1) / (self.n + 1)

    @staticmethod
    def pseudo_count_from_density(rho, rho_prime, form: str = "bellemare"):
        """Eq. (13) in floating point for any density model (cancels badly for large n)."""
        if getattr(rho, "shape", ()) != getattr(rho_prime, "shape", ()):
            raise _bad_shapes("PseudoCount.pseudo_count_from_density", "rho and rho_prime of one shape",
                              rho=rho, rho_prime=rho_prime)
        if form == "bellemare":
            return rho * (1 - rho_prime) / (rho_prime - rho)  # Bellemare et al. 2016
        return rho * (1 - rho_prime) / (rho_prime * (1 - rho))  # eq. (13) as printed

    def pseudo_count(self, s) -> torch.Tensor:
        """Eq. (13) (per `form`) for the counting density, from integer counts (module docstring)."""
        self._check("pseudo_count", s)
        N = self.counts[self.codes(s)].double()
        rest = self.n - N  # n - N(x)
        num = N * rest  # n(n+1) rho (1 - rho')
        if self.form == "bellemare":
            den, limit = rest, N  # n(n+1)(rho' - rho)
        else:
            den, limit = (N + 1) * rest, N / (N + 1)  # n(n+1) rho' (1 - rho)
        return torch.where(den > 0, num / den.clamp(min=1), limit)  # 0/0 at N = n: the limit

    def reward(self, s) -> torch.Tensor:
        """Eq. (14): r^cnt = eta_cnt / sqrt(N_hat(s) + 1), the +1 counting the current visit."""
        self._check("reward", s)
        return (self.eta_cnt / torch.sqrt(self.pseudo_count(s) + self.count_offset)).float()

    def update(self, s) -> None:
        """Add the states of s to the counts (N(x) += visits, n += number of states)."""
        self._check("update", s)
        c = self.codes(s).reshape(-1)
        self.counts += torch.bincount(c, minlength=self.counts.numel())
        self.n += int(c.numel())


def combined_reward(r, r_icm=0.0, r_rnd=0.0, r_cnt=0.0):
    """Eq. (15): r~_t = r_t + r^icm_t + r^rnd_t + r^cnt_t."""
    if any(getattr(b, "shape", ()) not in ((), getattr(r, "shape", ())) for b in (r_icm, r_rnd, r_cnt)):
        raise _bad_shapes("combined_reward", "r [T, N] and each bonus of its shape (or a scalar)",
                          r=r, r_icm=r_icm, r_rnd=r_rnd, r_cnt=r_cnt)
    return r + r_icm + r_rnd + r_cnt  # r~ = r + r_icm + r_rnd + r_cnt


def bonus_scale(r: torch.Tensor, r_int: torch.Tensor, cap: float) -> float:
    """IMDEEM's dynamic adjustment (module doc): the factor k by which a rollout's bonuses are multiplied
    before eq. (15), k = min(1, cap sum r / sum r_int) over every step and robot (r: the task rewards
    [T, N], r_int: the summed bonuses [T, N]); 0 when the task's sum is not positive; 1 when cap = 0 (off)
    or there is no bonus."""
    if cap < 0 or not math.isfinite(cap):
        raise ValueError(f"bonus_scale: cap must be a finite number >= 0, got {cap}")
    if r.shape != r_int.shape:
        raise _bad_shapes("bonus_scale", "r and r_int of one shape ([T, N])", r=r, r_int=r_int)
    s_int = float(r_int.double().sum())
    if cap == 0 or s_int <= 0:
        return 1.0
    s_ext = float(r.double().sum())
    return min(1.0, cap * s_ext / s_int) if s_ext > 0 else 0.0  # k = min(1, cap sum r / sum r_int)


class IMDEEM:
    """The three bonuses of Sec. 3.3 on [T, N] rollouts, each switchable for ablations.

    Call `rewards` on a rollout (before PPO's advantages), then `update` on the
    same rollout.  ICM and RND nets are initialised from the global torch RNG.
    """

    def __init__(self, state_dim: int, act_dim: int, eta_icm: float = 0.002, eta_rnd: float = 0.002,
                 eta_cnt: float = 0.0005, use_icm: bool = True, use_rnd: bool = True, use_cnt: bool = True,
                 gamma: float = 0.99, num_bits: int = 16, count_form: str = "bellemare", lr: float = 1e-3,
                 normalise_icm: bool = True, batch_size: int = 4096, seed: int = 0,
                 outlier_sigma: float = 5.0):
        self.normalise_icm, self.batch_size = normalise_icm, int(batch_size)
        self.seed, self.num_updates = int(seed), 0
        self.icm = ICM(state_dim, act_dim, eta_icm=eta_icm, lr=lr) if use_icm else None
        self.rnd = RND(state_dim, eta_rnd=eta_rnd, lr=lr, gamma=gamma, outlier_sigma=outlier_sigma) if use_rnd else None
        self.cnt = PseudoCount(state_dim, num_bits, eta_cnt, form=count_form, seed=seed) if use_cnt else None
        self.icm_normaliser = RewardNormaliser(gamma, outlier_sigma)

    def to(self, device):
        for m in (self.icm, self.rnd):
            if m is not None:
                m.to(device)
        return self

    def rewards(self, s, a, s_next, dones) -> dict:
        """Eqs (11), (12), (14) on a [T, N] rollout.

        s, s_next: [T, N, D]; a: [T, N, A]; dones: [T, N] -> r_icm, r_rnd, r_cnt [T, N]
        (zeros for a switched-off bonus); eq. (15) adds them to r_t (`combined_reward`).

        Updates the reward normalisers (and seeds RND's observation statistics
        from this batch while they are empty); counts are not changed.
        """
        if (s.dim() != 3 or s_next.shape != s.shape or a.dim() != 3 or a.shape[:2] != s.shape[:2]
                or dones.shape != s.shape[:2]):
            raise _bad_shapes("IMDEEM.rewards", "a rollout: s, s_next [T, N, D], a [T, N, A], dones [T, N]",
                              s=s, a=a, s_next=s_next, dones=dones)
        zeros = torch.zeros(dones.shape, dtype=s.dtype, device=s.device)
        out = {"r_icm": zeros, "r_rnd": zeros, "r_cnt": zeros}
        if self.icm is not None:
            norm = self.icm_normaliser if self.normalise_icm else None
            out["r_icm"] = self.icm.reward(s, a, s_next, dones, norm)  # eq. (11), 0 on done steps, normalised
        if self.rnd is not None:
            if self.rnd.obs_rms.count == 0:
                self.rnd.obs_rms.update(s)
            out["r_rnd"] = self.rnd.reward(s, dones)  # eq. (12), normalised
        if self.cnt is not None:
            out["r_cnt"] = self.cnt.reward(s).to(s.dtype)  # eq. (14)
        return out

    def update(self, s, a, s_next, dones=None, generator=None, epochs: float = 1.0) -> dict:
        """Train ICM and RND (epochs x len/batch_size Adam steps each) and add s to the counts.

        Any leading shape; dones (same leading shape) drops pairs across resets
        from ICM training.  generator: torch.Generator or None (then seeded from
        seed and the update count, so a resumed run draws the same batches).
        """
        if (s.dim() < 2 or s_next.shape != s.shape or a.shape[:-1] != s.shape[:-1]
                or (dones is not None and dones.shape != s.shape[:-1])):
            raise _bad_shapes("IMDEEM.update", "s, s_next [..., D], a [..., A], dones [...] on one leading shape "
                              "(a rollout: [T, N])", s=s, a=a, s_next=s_next, dones=dones)
        if generator is None:
            generator = torch.Generator().manual_seed(self.seed * 1_000_003 + self.num_updates)
        self.num_updates += 1
        num_steps = max(1, math.ceil(epochs * s[..., 0].numel() / self.batch_size))
        logs = {}
        if self.icm is not None:
            valid = None if dones is None else ~dones.bool()
            logs.update(self.icm.update(s, a, s_next, num_steps, self.batch_size, generator, valid))
        if self.rnd is not None:
            logs.update(self.rnd.update(s, num_steps, self.batch_size, generator))
        if self.cnt is not None:
            self.cnt.update(s)
            logs["cnt_n"] = float(self.cnt.n)
        return logs

    def state_dict(self) -> dict:
        parts = {k: (None if getattr(self, k) is None else getattr(self, k).state_dict())
                 for k in ("icm", "rnd", "cnt", "icm_normaliser")}
        return {**parts, "num_updates": self.num_updates, "seed": self.seed}

    def load_state_dict(self, state: dict) -> None:
        for k in ("icm", "rnd", "cnt", "icm_normaliser"):
            if getattr(self, k) is not None:
                getattr(self, k).load_state_dict(state[k])
        self.num_updates, self.seed = int(state["num_updates"]), int(state["seed"])
