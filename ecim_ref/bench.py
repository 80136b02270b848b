"""Benchmarks that print their figures: `python -m ecim_ref bench env|train`.

bench env: policy steps per second of AnymalEnv under constant (zero)
actions against the raw `Batch.step(nstep=decimation)` rate of the very same
model (same terrain, same options) with constant controls; their ratio is the
environment's overhead (observations, rewards, resets) on top of the physics.
With `engine="warp"` the raw rate is `WarpEngine.step(decimation)` (its NaN
and overflow checks included) and both are timed after a CUDA synchronisation;
the warm-up steps compile Warp's kernels and capture the CUDA graph.

bench train: wall time per iteration of each variant at a given budget, split
into collection and learning, and the ratio to PPO.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from . import config as C
from .env import DEFAULT_JOINT_ANGLES, AnymalEnv


def _sync(device) -> None:
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize(device)


def bench_env(terrain: str, num_envs: int, nthread: int, steps: int, warmup: int = 20, chunks: int = 10,
              device="cpu", engine: str = "batch") -> dict:
    """Policy steps/s of the environment and of the raw batch, timed in
    alternating chunks (env, raw, env, raw, ...) so that load from other
    processes on a shared machine falls on both alike."""
    env = AnymalEnv(terrain, num_envs, seed=0, nthread=nthread, device=device, engine=engine)
    env.reset()
    zeros = torch.zeros(num_envs, 12, device=device)
    # raw: the same model, options and batch size, constant controls, no Python work
    raw = AnymalEnv(terrain, num_envs, seed=0, nthread=nthread, device=device, engine=engine)
    raw.reset()
    raw.engine.ctrl[:] = torch.as_tensor(DEFAULT_JOINT_ANGLES, device=raw.sim_device)
    dec = raw.cfg.decimation
    if engine == "batch":
        batch = raw.engine.batch
        raw_step = lambda: batch.step(nstep=dec)  # noqa: E731
    else:
        raw_step = lambda: raw.engine.step(dec)  # noqa: E731
    for _ in range(warmup):
        env.step(zeros)
        raw_step()
    t_env = t_raw = 0.0
    per = max(1, steps // chunks)
    for _ in range(chunks):
        _sync(env.sim_device)
        t0 = time.perf_counter()
        for _ in range(per):
            env.step(zeros)
        _sync(env.sim_device)
        t1 = time.perf_counter()
        for _ in range(per):
            raw_step()
        _sync(env.sim_device)
        t2 = time.perf_counter()
        t_env, t_raw = t_env + t1 - t0, t_raw + t2 - t1
    n = per * chunks * num_envs
    env_rate, raw_rate = n / t_env, n / t_raw
    return dict(terrain=terrain, num_envs=num_envs, nthread=nthread, decimation=dec, engine=engine,
                device=str(env.sim_device),
                env_steps_per_s=env_rate, raw_policy_steps_per_s=raw_rate,
                raw_physics_steps_per_s=raw_rate * dec, ratio=env_rate / raw_rate)


def bench_train(variants, terrain: str, budget: str, iterations: int, nthread: int, torch_threads: int,
                num_envs: int = 0, device: str = "cpu", engine: str = "auto", overrides=()) -> list[dict]:
    """Seconds per iteration (collection, learning) of each variant, after one untimed warm-up
    iteration; overrides ("NAME=VALUE", settings.apply_overrides) apply to every variant."""
    from .settings import apply_overrides, validate
    from .train import Trainer
    import tempfile
    rows = []
    for v in variants:
        cfg = C.TrainConfig(variant=v, terrain=terrain, budget=budget, num_envs=num_envs,
                            nthread=nthread, torch_threads=torch_threads, device=device, engine=engine)
        cfg = validate(apply_overrides(cfg, overrides, ppo_skips_ecim=True))
        with tempfile.TemporaryDirectory() as d:
            tr = Trainer(cfg, d)
            tr.iterate()  # warm-up iteration, not timed
            t = []
            for _ in range(iterations):
                tr.iterate()
                t.append(tr.timing[-1])
        rows.append(dict(variant=v, num_envs=tr.budget.num_envs, num_steps=tr.budget.num_steps,
                         collect_s=float(np.mean([x["collect_s"] for x in t])),
                         learn_s=float(np.mean([x["learn_s"] for x in t]))))
        rows[-1]["iteration_s"] = rows[-1]["collect_s"] + rows[-1]["learn_s"]
    ppo = [r["iteration_s"] for r in rows if r["variant"] == "ppo"]
    base = float(np.mean(ppo)) if ppo else None  # repeat a variant to average out machine load
    for r in rows:
        r["ratio_to_ppo"] = r["iteration_s"] / base if base else float("nan")
    return rows
