"""Evaluation rollouts of a policy -> the metrics of Sec. 4.2.

Paper section: Sec. 4.1 ("performance is evaluated every 50 iterations") and
Sec. 4.2 (the metrics, computed by metrics.py from the arrays collected here).

Each evaluation runs the deterministic policy (the mean action) in a fresh
environment of `E` robots, with fixed commands (`DEFAULT_COMMANDS`, cycled),
for a fixed number of seconds, in clean conditions: no curriculum, no
observation noise, no pushes, no friction, mass or reset randomisation
(`config.EVAL_OFF`). Robot e starts on row floor(e * num_rows / E) of the
terrain, so the E episodes span the difficulties, and the terrain is built
from one fixed seed (`EVAL_SEED`) for every run, variant and seed: every
evaluation of every run walks the same tiles with the same commands. A robot
that falls is counted and reset (its fixed command is in its very first
observation after the reset), and its episode goes on.

Torques, joint accelerations and base accelerations are recorded at every
physics substep (the environment steps one substep at a time here), so that
eq. (20) differences joint velocity at the simulation step, 0.005 s, as the
paper says, and eqs. (24)-(25) see every substep; training keeps stepping
`decimation` substeps per call. The cost is the Python overhead of four
calls instead of one per policy step (PAPER_NOTES.md, "Evaluation").
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from . import settings as S
from . import metrics
from .config import EVAL_OFF, EnvConfig
from .env import AnymalEnv
from .task import NUM_ACTIONS, NUM_OBS
from .ppo import ActorCritic
from .run_folder import load_checkpoint

DEFAULT_COMMANDS = ((1.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.0, 1.0), (-0.5, 0.0, 0.0),
                    (0.0, 0.5, 0.0), (0.7, 0.0, -0.5), (0.3, -0.3, 0.0), (0.0, 0.0, -1.0))
"""The fixed evaluation commands (vx m/s, vy m/s, yaw rate rad/s), cycled over the robots."""

EVAL_SEED = 20261214
"""Seed of the periodic evaluations' environment (terrain): the same for every run,
variant and seed, so every evaluation of every run walks the same tiles."""

SUBSTEP_KEYS = ("torques", "joint_acc", "base_lin_acc")
"""Series at every physics substep (eqs. (25), (20), (24) at the simulation step)."""


def rollout(policy, terrain: str, commands, seconds: float, seed: int, nthread: int = 2,
            device="cpu", env_cfg: EnvConfig | None = None, levels=None, engine: str = "auto") -> dict:
    """Run `policy(obs) -> actions` with one fixed command per robot, every
    training randomisation off (`config.EVAL_OFF`).

    Returns per-robot figures: distance travelled (xy displacement, m), mean
    velocity error |v_xy - v_cmd| (m/s), mean yaw-rate error (rad/s), falls,
    and the time series metrics.summarize_episode needs: per policy step
    (reward, base_ang_vel, base_pitch) and per physics substep
    (torques, joint_acc, base_lin_acc; `sim_dt`).
    """
    commands = np.asarray(commands, dtype=np.float64).reshape(-1, 3)
    cfg = dataclasses.replace(env_cfg or EnvConfig(), **EVAL_OFF)
    env = AnymalEnv(terrain, len(commands), seed=seed, nthread=nthread, device=device, cfg=cfg,
                    record_substeps=True, engine=engine)
    n = env.num_envs
    env.set_levels((np.arange(n) * cfg.num_rows) // n if levels is None else levels)
    env.set_commands(commands)
    obs = env.reset()  # the fixed commands are in this first observation
    steps = int(round(seconds / env.dt))
    start = env.robot_qpos()[:, :2]
    offset = np.zeros((n, 2))  # displacement banked before a fall's reset
    falls = np.zeros(n, dtype=np.int64)
    per_step = ("base_ang_vel", "base_pitch")
    series = {k: [] for k in per_step + SUBSTEP_KEYS + ("reward",)}
    v_err, w_err = [], []
    with torch.no_grad():
        for _ in range(steps):
            before = env.robot_qpos()[:, :2]
            obs, rew, done, info = env.step(policy(obs))
            for k in per_step:
                series[k].append(info[k].cpu().numpy())
            sub = info["substeps"]  # [N, D, ...]
            v = np.moveaxis(np.concatenate([sub["qvel_start"][:, None].cpu().numpy(), sub["qvel"].cpu().numpy()], 1),
                            1, 0)  # the D + 1 velocities [D + 1, N, nv] around the step's D substeps
            series["torques"].extend(np.moveaxis(sub["torques"].cpu().numpy(), 1, 0))  # D rows of [N, 12]
            # eqs. (20) and (24) from the float64 velocities, kept as float32 like every other series
            series["joint_acc"].extend(metrics.joint_acceleration(v[..., 6:], sub["dt"]).astype(np.float32))
            series["base_lin_acc"].extend(metrics.base_acceleration(v[..., :3], sub["dt"]).astype(np.float32))
            series["reward"].append(rew.cpu().numpy())
            lin, ang = info["base_lin_vel"].cpu().numpy(), info["base_ang_vel"].cpu().numpy()
            v_err.append(np.linalg.norm(lin[:, :2] - commands[:, :2], axis=1))
            w_err.append(np.abs(ang[:, 2] - commands[:, 2]))
            d = done.cpu().numpy().astype(bool)
            timeout = info["time_outs"].cpu().numpy().astype(bool)
            falls += d & ~timeout
            if d.any():  # bank the distance walked before the reset, restart from the new spawn
                offset[d] += before[d] - start[d]
                start[d] = env.robot_qpos()[d, :2]
    distance = np.linalg.norm(offset + env.robot_qpos()[:, :2] - start, axis=1)
    out = {k: np.stack(v) for k, v in series.items()}
    out.update(distance=distance, vel_error=np.mean(v_err, axis=0), yaw_error=np.mean(w_err, axis=0),
               falls=falls, commands=commands, dt=env.dt, sim_dt=cfg.sim_dt)
    return out


def evaluate_policy(policy, terrain: str, num_episodes: int, seconds: float, seed: int, nthread: int = 2,
                    device="cpu", env_cfg: EnvConfig | None = None, engine: str = "auto") -> dict:
    """The Sec. 4.2 metrics over `num_episodes` fixed-command evaluation episodes (means)."""
    cmds = [DEFAULT_COMMANDS[i % len(DEFAULT_COMMANDS)] for i in range(num_episodes)]
    r = rollout(policy, terrain, cmds, seconds, seed, nthread, device, env_cfg, engine=engine)
    per_robot = []
    for e in range(num_episodes):
        arrays = {k: r[k][:, e] for k in ("torques", "joint_acc", "base_ang_vel", "base_lin_acc")}
        arrays["pitch"], arrays["reward"] = r["base_pitch"][:, e], r["reward"][:, e]
        m = metrics.summarize_episode(arrays, r["sim_dt"])
        m["steps"] = int(r["reward"].shape[0])  # policy steps (the substep series are decimation times longer)
        per_robot.append(m)
    out = {k: float(np.mean([m[k] for m in per_robot])) for k in per_robot[0]}
    out.update(distance=float(r["distance"].mean()), vel_error=float(r["vel_error"].mean()),
               yaw_error=float(r["yaw_error"].mean()), falls=int(r["falls"].sum()))
    return out


def make_evaluator(out_dir=None):
    """The periodic evaluation of train.train: E fixed-command episodes of the
    deterministic policy on the training terrain, one row per evaluation."""

    def evaluator(trainer) -> dict:
        b, cfg = trainer.budget, trainer.cfg
        ac = trainer.ac
        was_training = ac.training
        ac.eval()
        row = evaluate_policy(ac.act_inference, cfg.terrain, b.eval_episodes, b.eval_seconds,
                              EVAL_SEED, cfg.nthread, trainer.device, cfg.env, engine=cfg.engine)
        ac.train(was_training)
        return {"iteration": trainer.iteration, "env_steps": trainer.env_steps, **row}

    evaluator.settings_for = evaluation_settings  # settings_for(budget): the run's config.json records them
    return evaluator


def evaluation_settings(budget) -> dict:
    """What a run's periodic evaluations are: the environment seed, the fixed commands cycled over the
    episodes, episodes and seconds, how often, and the training conditions switched off (config.EVAL_OFF)."""
    return dict(seed=EVAL_SEED, episodes=budget.eval_episodes, seconds=budget.eval_seconds, every=budget.eval_every,
                commands=[list(DEFAULT_COMMANDS[i % len(DEFAULT_COMMANDS)]) for i in range(budget.eval_episodes)],
                switched_off=dict(EVAL_OFF), policy="deterministic (the actor's mean action)")


def load_policy(path):
    """(actor_critic in eval mode, the run's config dict) of a checkpoint or slim policy.pt;
    the dict loads into the dataclasses with `settings.from_dict`."""
    ck = load_checkpoint(path)
    cfg = ck["config"]
    p = S.from_dict(cfg).ppo
    ac = ActorCritic(NUM_OBS, NUM_ACTIONS, p.actor_hidden, p.critic_hidden, p.init_std)
    ac.load_state_dict(ck["ac"])
    ac.eval()
    return ac, cfg


def evaluate_checkpoint(path, terrain, commands, seconds, robots=1, seed=0, nthread=2, device="cpu",
                        engine: str = "auto") -> list[dict]:
    """Distance, velocity error and falls of a checkpoint's policy, per command."""
    ac, cfg = load_policy(path)
    env_cfg = S.from_dict(cfg).env
    terrain = terrain or cfg["terrain"]
    cmds = [list(c) for c in commands for _ in range(robots)]
    r = rollout(ac.act_inference, terrain, cmds, seconds, seed, nthread, device, env_cfg, engine=engine)
    out = []
    for i, c in enumerate(commands):
        sl = slice(i * robots, (i + 1) * robots)
        out.append(dict(command=list(c), terrain=terrain, seconds=seconds, robots=robots,
                        distance=float(r["distance"][sl].mean()), vel_error=float(r["vel_error"][sl].mean()),
                        yaw_error=float(r["yaw_error"][sl].mean()), falls=int(r["falls"][sl].sum())))
    return out
