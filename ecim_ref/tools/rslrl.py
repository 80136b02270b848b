"""rsl_rl 5.x on our environment: a `VecEnv` adapter and a PPO cross-check benchmark.

Not part of the paper; the optional extra `rsl_rl` (`pip install 'ecim_ref[rsl_rl]'`,
rsl-rl-lib >= 5). The paper's baseline is rsl_rl's PPO in legged_gym; this
module lets rsl_rl's own `OnPolicyRunner` train on `AnymalEnv`, so that our
PPO (ppo.py) can be checked against theirs on the same task, budget and seeds.

The adapter (`RslRlVecEnv`) gives rsl_rl 5 what its `VecEnv` asks for:
  - observations as a `TensorDict` with the groups "policy" and "critic" (both
    the 235-value observation; the runner config's `obs_groups` maps
    actor -> ["policy"], critic -> ["critic"]);
  - `extras["time_outs"]` (rsl_rl bootstraps time-outs from it);
  - `extras["episode"]`, when robots finished, with legged_gym's per-second
    reward-term means and the episode return and length (logged by rsl_rl's
    Logger as Episode/...), and `extras["log"]` with "/terrain_level" and
    "/unstable" otherwise;
  - `episode_length_buf` (read, and written by `init_at_random_ep_len`, which
    is copied into the environment's own counter when it has one).
It also keeps one row per iteration (`rows`) with the figures our metrics.csv
has for the same iteration: mean return and length of the episodes finished
in it, terrain level, wall time. rsl_rl itself is not changed.

Differences of rsl_rl's PPO from ours, which the cross-check measures (see
ppo.py): time-outs bootstrapped with V(s_t) instead of V(s_T); one shuffle
per epoch vs our fresh permutation; std stored as the parameter (ours log-std).

Cross-check (a benchmark, not a test):
    python -m ecim_ref.tools.rslrl crosscheck --budget standard --seeds 1,2,3 \\
        --out runs/rslrl_crosscheck --figure docs/rslrl_crosscheck.png
trains our PPO and rsl_rl's on flat ground, per seed, at the same budget
(robots x steps x iterations) and seeds (environment seed and network-init
seed derived as train.seeds does), then draws both learning curves (mean
episode return against environment steps; rsl_rl's seeds as a min-max band)
in one PNG and writes a JSON summary beside it. Our runs resume; an
interrupted rsl_rl run starts again.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

try:
    from rsl_rl.env import VecEnv
    from tensordict import TensorDict
except ImportError:  # the optional extra is absent: the module still imports, the adapter does not
    VecEnv, TensorDict = object, None

from ..env import AnymalEnv
from ..files import read_csv, write_csv
from ..task import NUM_ACTIONS

RSL_HINT = "rsl_rl is not installed: pip install 'ecim_ref[rsl_rl]' (rsl-rl-lib >= 5)"


def _require() -> None:
    if TensorDict is None:
        raise ImportError(RSL_HINT)


class RslRlVecEnv(VecEnv):
    """`AnymalEnv` as an rsl_rl 5 `VecEnv` (see the module docstring)."""

    def __init__(self, env: AnymalEnv, steps_per_iteration: int = 0):
        _require()
        self.env = env
        self.num_envs = env.num_envs
        self.num_actions = NUM_ACTIONS
        self.max_episode_length = env.max_episode_length
        self.device = env.device
        self.cfg = dataclasses.asdict(env.cfg)
        self._episode_length = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self.steps_per_iteration = int(steps_per_iteration)
        self.rows: list[dict] = []
        self.runner = None  # set by make_runner: action std per row
        self._steps = 0
        self._t0 = time.perf_counter()
        self._ret, self._len = [], []
        self._obs = env.reset()

    # rsl_rl writes this buffer for init_at_random_ep_len; mirror it into the env's counter
    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self._episode_length

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self._episode_length = value.to(self.device, torch.long).clone()
        own = getattr(self.env, "episode_length", None)
        if torch.is_tensor(own):
            own[:] = self._episode_length.to(own.device, own.dtype)
        elif isinstance(own, np.ndarray):
            own[:] = self._episode_length.cpu().numpy()

    def _group(self, obs: torch.Tensor):
        return TensorDict({"policy": obs, "critic": obs}, batch_size=[self.num_envs], device=obs.device)

    def get_observations(self):
        return self._group(self._obs)

    def step(self, actions: torch.Tensor):
        obs, rew, dones, info = self.env.step(actions)
        self._obs = obs
        done = dones > 0
        self._episode_length += 1
        self._episode_length[done] = 0
        extras = {"time_outs": info["time_outs"],
                  "log": {"/terrain_level": float(info.get("terrain_level", 0.0)),
                          "/unstable": float(info.get("unstable", 0))}}
        if "episode" in info:
            ep = info["episode"]
            secs = float(self.env.cfg.episode_length_s)
            e = {f"rew_{k}": torch.tensor(float(np.mean(v)) / secs) for k, v in ep["terms"].items()}
            e["return"] = torch.tensor(float(np.mean(ep["ret"])))
            e["length"] = torch.tensor(float(np.mean(ep["length"])))
            e["terrain_level"] = torch.tensor(float(info.get("terrain_level", 0.0)))
            extras["episode"] = e
            self._ret.append(np.asarray(ep["ret"], dtype=np.float64))
            self._len.append(np.asarray(ep["length"], dtype=np.float64))
        self._steps += 1
        if self.steps_per_iteration and self._steps % self.steps_per_iteration == 0:
            self._close_row(float(info.get("terrain_level", 0.0)))
        return self._group(obs), rew, dones, extras

    def _close_row(self, level: float) -> None:
        row = dict(iteration=len(self.rows) + 1, env_steps=self._steps * self.num_envs,
                   episodes=int(sum(r.size for r in self._ret)), terrain_level=level)
        if self._ret:
            row["mean_return"] = float(np.concatenate(self._ret).mean())
            row["mean_episode_length"] = float(np.concatenate(self._len).mean())
        if self.runner is not None:
            try:
                row["action_std"] = float(self.runner.alg.get_policy().distribution.std_param.mean())
            except AttributeError:
                pass
        row["wall_s"] = time.perf_counter() - self._t0
        self.rows.append(row)
        self._ret, self._len = [], []


def train_cfg(ppo=None, num_steps: int = 24, save_interval: int = 50) -> dict:
    """rsl_rl 5's runner configuration equal to our PPOConfig (ELU MLPs, Gaussian std, Table 1)."""
    from ..config import PPOConfig
    p = ppo or PPOConfig()
    return {
        "num_steps_per_env": int(num_steps),
        "save_interval": int(save_interval),
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "actor": {"class_name": "MLPModel", "hidden_dims": list(p.actor_hidden), "activation": "elu",
                  "obs_normalization": False,
                  "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": p.init_std,
                                       "std_type": "scalar"}},
        "critic": {"class_name": "MLPModel", "hidden_dims": list(p.critic_hidden), "activation": "elu",
                   "obs_normalization": False},
        "algorithm": {"class_name": "PPO", "num_learning_epochs": p.num_learning_epochs,
                      "num_mini_batches": p.num_mini_batches, "clip_param": p.clip_param, "gamma": p.gamma,
                      "lam": p.lam, "value_loss_coef": p.value_loss_coef, "entropy_coef": p.entropy_coef,
                      "learning_rate": p.learning_rate, "max_grad_norm": p.max_grad_norm,
                      "use_clipped_value_loss": p.use_clipped_value_loss, "schedule": p.schedule,
                      "desired_kl": p.desired_kl, "normalize_advantage_per_mini_batch": False},
        "check_for_nan": True,
        "logger": "tensorboard",
    }


def make_runner(vec: RslRlVecEnv, cfg: dict, log_dir=None, device="cpu"):
    """rsl_rl's OnPolicyRunner on `vec` (its construction prints the two networks; silenced here)."""
    _require()
    import contextlib
    import io
    from rsl_rl.runners import OnPolicyRunner
    with contextlib.redirect_stdout(io.StringIO()):
        runner = OnPolicyRunner(vec, cfg, log_dir=None if log_dir is None else str(log_dir), device=str(device))
    vec.runner = runner
    return runner


def train_rslrl(tcfg, out: Path | None = None, progress: bool = False) -> list[dict]:
    """Train rsl_rl's PPO with our TrainConfig `tcfg` (budget, seeds, env); rows per iteration.

    Seeds as train.Trainer derives them: the environment from seeds(seed)["env"],
    torch's global generator (rsl_rl's network init and action sampling) from
    seeds(seed)["init"]. Writes OUT/metrics.csv and OUT/model.pt when `out` is given.
    """
    _require()
    from ..train import seeds
    b = tcfg.resolved_budget()
    torch.set_num_threads(tcfg.torch_threads)
    s = seeds(tcfg.seed)
    env = AnymalEnv(tcfg.terrain, b.num_envs, seed=s["env"], nthread=tcfg.nthread, device=tcfg.device, cfg=tcfg.env)
    vec = RslRlVecEnv(env, steps_per_iteration=b.num_steps)
    torch.manual_seed(s["init"])
    runner = make_runner(vec, train_cfg(tcfg.ppo, b.num_steps, save_interval=max(1, b.iterations)), None, tcfg.device)
    if progress:
        from tqdm import tqdm
        with tqdm(total=b.iterations, desc=f"rsl_rl/{tcfg.terrain}/s{tcfg.seed}", unit="it", dynamic_ncols=True) as bar:
            for _ in range(b.iterations):
                runner.learn(1)
                bar.update(1)
                r = vec.rows[-1]
                bar.set_postfix(ret=f"{r.get('mean_return', float('nan')):.2f}")
    else:
        runner.learn(b.iterations)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(out / "metrics.csv", vec.rows)
        runner.save(str(out / "model.pt"))
    return vec.rows


# ---------------------------------------------------------------------------- cross-check
def _curve(rows: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    x = np.array([float(r["env_steps"]) for r in rows])
    y = np.array([float(r["mean_return"]) if r.get("mean_return") not in (None, "") else np.nan for r in rows])
    return x, y


def _smooth(y: np.ndarray, k: int) -> np.ndarray:
    if k <= 1:
        return y
    out = np.empty_like(y)
    for i in range(y.size):
        w = y[max(0, i - k + 1):i + 1]
        w = w[np.isfinite(w)]
        out[i] = w.mean() if w.size else np.nan
    return out


def _quiet(f):
    """Run f without numpy's all-NaN warnings (iterations in which no episode ended)."""
    import functools
    import warnings

    @functools.wraps(f)
    def g(*a, **k):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return f(*a, **k)
    return g


@_quiet
def summarize(ours: dict, theirs: dict, final_fraction: float = 0.1, window: int = 10) -> dict:
    """Final returns per seed and the share of iterations where our seed-mean curve lies
    inside rsl_rl's min-max band over seeds (both smoothed over `window` iterations)."""
    def final(y):
        k = max(1, int(round(final_fraction * y.size)))
        return float(np.nanmean(y[-k:]))
    n = min(min(len(v[1]) for v in ours.values()), min(len(v[1]) for v in theirs.values()))
    ours_y = np.stack([_smooth(v[1][:n], window) for v in ours.values()])
    their_y = np.stack([_smooth(v[1][:n], window) for v in theirs.values()])
    om = np.nanmean(ours_y, axis=0)
    lo, hi = np.nanmin(their_y, axis=0), np.nanmax(their_y, axis=0)
    ok = np.isfinite(om) & np.isfinite(lo)
    inside = float(np.mean((om[ok] >= lo[ok]) & (om[ok] <= hi[ok]))) if ok.any() else float("nan")
    return dict(iterations=int(n), ours_final={k: final(v[1]) for k, v in ours.items()},
                rsl_rl_final={k: final(v[1]) for k, v in theirs.items()}, ours_inside_band_share=inside,
                final_fraction=final_fraction, smoothing_window=window)


@_quiet
def plot_crosscheck(ours: dict, theirs: dict, path: Path, title: str, window: int = 10) -> Path:
    """Both learning curves in one PNG: rsl_rl's seeds as a min-max band and mean, ours per seed and mean."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    n = min(min(len(v[1]) for v in ours.values()), min(len(v[1]) for v in theirs.values()))
    for label, runs, color in (("rsl_rl PPO", theirs, "tab:blue"), ("ecim_ref PPO", ours, "tab:orange")):
        x = next(iter(runs.values()))[0][:n] / 1e6
        Y = np.stack([_smooth(v[1][:n], window) for v in runs.values()])
        if len(runs) > 1:
            ax.fill_between(x, np.nanmin(Y, axis=0), np.nanmax(Y, axis=0), color=color, alpha=0.25, lw=0)
        ax.plot(x, np.nanmean(Y, axis=0), color=color, lw=1.8, label=f"{label} ({len(runs)} seed{'s' * (len(runs) > 1)})")
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("mean episode return")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def our_run(results: Path, tcfg) -> Path:
    """The finished run of `tcfg` under a results folder (RESULTS/runs/ppo/<terrain>/seed<k>), so that
    the cross-check reuses a committed run (e.g. the evidence set's) instead of training it again;
    ValueError if it is missing, unfinished or of another configuration (execution settings aside)."""
    from .. import settings as S
    from ..config import EXEC_FIELDS
    run = Path(results) / "runs" / "ppo" / tcfg.terrain / f"seed{tcfg.seed}"
    if not (run / "metrics.csv").is_file():
        raise ValueError(f"--ours: no run at {run}")
    found = S.load_config(run)
    if dataclasses.replace(found, **{f: getattr(tcfg, f) for f in EXEC_FIELDS}) != tcfg:
        raise ValueError(f"--ours: {run} is a run of another configuration (give the same --budget and --set)")
    if len(read_csv(run / "metrics.csv")) < tcfg.resolved_budget().iterations:
        raise ValueError(f"--ours: {run} is unfinished")
    return run


def crosscheck(out: Path, figure: Path, budget: str = "standard", seeds=(1, 2, 3), terrain: str = "flat",
               iterations: int = 0, num_envs: int = 0, nthread: int = 2, torch_threads: int = 2,
               progress: bool = True, overrides=(), ours_from: Path | None = None) -> dict:
    """Train ours and rsl_rl's PPO per seed (skipping finished runs), then plot and summarise.
    `overrides` are `--set NAME=VALUE` settings of both; with `ours_from` (a results folder) our
    runs are read from there instead of trained."""
    _require()
    from .. import config as C
    from .. import settings as S
    from ..train import train
    out = Path(out)
    ours, theirs = {}, {}
    t_start = time.perf_counter()
    for seed in seeds:
        tcfg = C.TrainConfig(variant="ppo", terrain=terrain, budget=budget, seed=seed, num_envs=num_envs,
                             iterations=iterations, nthread=nthread, torch_threads=torch_threads)
        tcfg = S.validate(S.apply_overrides(tcfg, overrides))
        b = tcfg.resolved_budget()
        od = out / "ours" / f"seed{seed}"
        if ours_from is not None:
            od = our_run(ours_from, tcfg)
        elif not (od / "metrics.csv").exists() or len(read_csv(od / "metrics.csv")) < b.iterations:
            train(tcfg, od, resume=True, progress=progress, evaluator=None)
        ours[f"seed{seed}"] = _curve(read_csv(od / "metrics.csv"))
        rd = out / "rsl_rl" / f"seed{seed}"
        if not (rd / "metrics.csv").exists() or len(read_csv(rd / "metrics.csv")) < b.iterations:
            train_rslrl(dataclasses.replace(tcfg), rd, progress=progress)
        theirs[f"seed{seed}"] = _curve(read_csv(rd / "metrics.csv"))
    b = tcfg.resolved_budget()
    title = (f"PPO on {terrain}: ecim_ref vs rsl_rl {_rsl_version()}, {b.num_envs} robots x {b.num_steps} steps x "
             f"{b.iterations} iterations, seeds {','.join(map(str, seeds))}")
    summary = summarize(ours, theirs)
    summary.update(budget=budget, terrain=terrain, seeds=list(seeds), num_envs=b.num_envs, num_steps=b.num_steps,
                   settings=list(overrides), ours_from=None if ours_from is None else str(ours_from),
                   actor_hidden=list(tcfg.ppo.actor_hidden), entropy_coef=tcfg.ppo.entropy_coef,
                   figure=str(figure), wall_s_this_call=time.perf_counter() - t_start, rsl_rl=_rsl_version())
    plot_crosscheck(ours, theirs, figure, title)
    text = json.dumps(_no_nan(summary), indent=2) + "\n"
    (out / "crosscheck.json").write_text(text)
    Path(figure).with_suffix(".json").write_text(text)
    return summary


def _no_nan(x):
    """NaN -> None, recursively (strict JSON)."""
    if isinstance(x, dict):
        return {k: _no_nan(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_no_nan(v) for v in x]
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def _rsl_version() -> str:
    try:
        from importlib.metadata import version
        return version("rsl-rl-lib")
    except Exception:
        return "?"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ecim_ref.tools.rslrl", description="rsl_rl cross-check of our PPO")
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("crosscheck", help="ours vs rsl_rl's PPO at one budget and seeds; one PNG")
    c.add_argument("--budget", default="standard")
    c.add_argument("--seeds", default="1,2,3")
    c.add_argument("--terrain", default="flat")
    c.add_argument("--iterations", type=int, default=0)
    c.add_argument("--num-envs", type=int, default=0)
    c.add_argument("--nthread", type=int, default=2)
    c.add_argument("--torch-threads", type=int, default=2)
    c.add_argument("--out", type=Path, required=True)
    c.add_argument("--figure", type=Path, default=Path("docs/rslrl_crosscheck.png"))
    c.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a configuration field of both runs, e.g. ppo.actor_hidden=128,64,32 (repeatable)")
    c.add_argument("--ours", type=Path, default=None, metavar="RESULTS",
                   help="read our runs from RESULTS/runs/ppo/<terrain>/seed<k> (e.g. evidence) instead of training")
    c.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    try:
        seeds = tuple(int(s) for s in args.seeds.split(","))
        r = crosscheck(args.out, args.figure, args.budget, seeds, args.terrain, args.iterations, args.num_envs,
                       args.nthread, args.torch_threads, progress=not args.no_progress, overrides=args.set,
                       ours_from=args.ours)
    except (ImportError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.figure}: our seed-mean curve inside rsl_rl's band on {100 * r['ours_inside_band_share']:.0f}% "
          f"of {r['iterations']} iterations; final returns ours {r['ours_final']}, rsl_rl {r['rsl_rl_final']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
