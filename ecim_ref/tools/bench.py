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

import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from .. import config as C
from ..env import DEFAULT_JOINT_ANGLES, AnymalEnv


def _sync(device) -> None:
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize(device)


def bench_env(terrain: str, num_envs: int, nthread: int, steps: int, warmup: int = 20, chunks: int = 10,
              device="cpu", engine: str = "batch", cfg: C.EnvConfig | None = None) -> dict:
    """Policy steps/s of the environment and of the raw batch, timed in
    alternating chunks (env, raw, env, raw, ...) so that load from other
    processes on a shared machine falls on both alike. With the lagged PD
    actuator the raw batch holds the pose with MuJoCo's position actuators
    (the same model and options otherwise): the torque law's work before
    every substep is part of the environment's cost. Where the law runs
    inside the engine's step (`Engine.fused_law`, fused_actuator.py), the
    reference path (the law in torch, one engine call per substep; the same
    bits) is timed in the same chunks too (`ref_*`)."""
    cfg = cfg or C.EnvConfig()
    env = AnymalEnv(terrain, num_envs, seed=0, nthread=nthread, device=device, engine=engine, cfg=cfg)
    env.reset()
    envs = {"env": env}
    if env.engine.fused_law:
        ref = AnymalEnv(terrain, num_envs, seed=0, nthread=nthread, device=device, engine=engine, cfg=cfg)
        ref.engine.fused_law = False
        ref.reset()
        envs["ref"] = ref
    zeros = torch.zeros(num_envs, 12, device=device)
    # raw: the same model, options and batch size, constant controls, no Python work
    raw = AnymalEnv(terrain, num_envs, seed=0, nthread=nthread, device=device, engine=engine,
                    cfg=dataclasses.replace(cfg, actuator="pd"))
    raw.reset()
    raw.engine.ctrl[:] = torch.as_tensor(DEFAULT_JOINT_ANGLES, device=raw.sim_device)
    dec = raw.cfg.decimation
    if engine == "batch":
        batch = raw.engine.batch
        raw_step = lambda: batch.step(nstep=dec)  # noqa: E731
    else:
        raw_step = lambda: raw.engine.step(dec)  # noqa: E731
    steppers = {k: (lambda e=e: e.step(zeros)) for k, e in envs.items()}
    steppers["raw"] = raw_step
    for _ in range(warmup):
        for f in steppers.values():
            f()
    t = dict.fromkeys(steppers, 0.0)
    per = max(1, steps // chunks)
    for _ in range(chunks):
        for k, f in steppers.items():
            _sync(env.sim_device)
            t0 = time.perf_counter()
            for _ in range(per):
                f()
            _sync(env.sim_device)
            t[k] += time.perf_counter() - t0
    n = per * chunks * num_envs
    env_rate, raw_rate = n / t["env"], n / t["raw"]
    out = dict(terrain=terrain, num_envs=num_envs, nthread=nthread, decimation=dec, sim_dt=cfg.sim_dt, engine=engine,
               device=str(env.sim_device), fused_law=bool(env.engine.fused_law),
               env_steps_per_s=env_rate, raw_policy_steps_per_s=raw_rate,
               raw_physics_steps_per_s=raw_rate * dec, ratio=env_rate / raw_rate)
    if "ref" in t:
        out.update(ref_env_steps_per_s=n / t["ref"], ref_ratio=n / t["ref"] / raw_rate)
    return out


def _variant_config(v: str, terrain: str, budget: str, num_envs: int, nthread: int, torch_threads: int, device: str,
                    engine: str, overrides=(), like=None) -> C.TrainConfig:
    """The configuration bench train and bench learn time for variant `v`: a fresh one of these settings, or
    with `like` (a run folder) that run's own configuration (its terrain and budget) with the variant replaced;
    overrides ("NAME=VALUE", settings.apply_overrides) on top."""
    from ..settings import apply_overrides, load_config, validate
    if like is not None:
        cfg = load_config(like)
        cfg.nthread, cfg.torch_threads, cfg.device, cfg.engine = nthread, torch_threads, device, engine
        if num_envs:
            cfg.num_envs = num_envs
        return validate(apply_overrides(cfg, (f"variant={v}", *overrides), ppo_skips_ecim=True))
    cfg = C.TrainConfig(variant=v, terrain=terrain, budget=budget, num_envs=num_envs,
                        nthread=nthread, torch_threads=torch_threads, device=device, engine=engine)
    return validate(apply_overrides(cfg, overrides, ppo_skips_ecim=True))


def _rounds(trainers: list, iterations: int):
    """(round, index) of `iterations` rounds over `trainers`, each round in another order (round r starts
    at trainer r mod n), so that a slower or faster stretch of a shared machine, and a trainer's place in
    the round, fall on every trainer alike: the variants are timed in one sitting, iteration by iteration."""
    n = len(trainers)
    for r in range(iterations):
        for k in range(n):
            yield r, (r + k) % n


def bench_train(variants, terrain: str, budget: str, iterations: int, nthread: int, torch_threads: int,
                num_envs: int = 0, device: str = "cpu", engine: str = "auto", overrides=(),
                plants=("current",), like=None) -> list[dict]:
    """Seconds per iteration (collection, learning) of each variant: every variant's trainer is built and
    warmed up by one untimed iteration, then they take turns, one iteration each, for `iterations` rounds
    (`_rounds`), and each figure is the mean over its rounds. overrides ("NAME=VALUE",
    settings.apply_overrides) apply to every variant; `like`: a run folder whose configuration every
    variant takes (`_variant_config`). With plants ("current", "pre") each variant is timed on each plant
    ("pre": config.PRE_PLANT, the robot before legged_gym's was modelled), so both are measured in one run."""
    from ..settings import format_value
    from ..train import Trainer
    import tempfile
    pre = tuple(f"env.{k}={format_value(v)}" for k, v in C.PRE_PLANT.items())
    keys = [(v, p) for v in variants for p in plants]
    with tempfile.TemporaryDirectory() as d:
        trainers = []
        for i, (v, plant) in enumerate(keys):
            cfg = _variant_config(v, terrain, budget, num_envs, nthread, torch_threads, device, engine,
                                  (*(pre if plant == "pre" else ()), *overrides), like)
            (Path(d) / str(i)).mkdir()
            trainers.append(Trainer(cfg, Path(d) / str(i)))
            trainers[-1].iterate()  # warm-up iteration, not timed
        t = [[] for _ in keys]
        for _, i in _rounds(trainers, iterations):
            trainers[i].iterate()
            t[i].append(trainers[i].timing[-1])
    rows = []
    for (v, plant), tr, ti in zip(keys, trainers, t):
        rows.append(dict(variant=v, plant=plant, num_envs=tr.budget.num_envs, num_steps=tr.budget.num_steps,
                         collect_s=float(np.mean([x["collect_s"] for x in ti])),
                         learn_s=float(np.mean([x["learn_s"] for x in ti]))))
        rows[-1]["iteration_s"] = rows[-1]["collect_s"] + rows[-1]["learn_s"]
    ppo = [r["iteration_s"] for r in rows if r["variant"] == "ppo" and r["plant"] == plants[0]]
    base = float(np.mean(ppo)) if ppo else None
    for r in rows:
        r["ratio_to_ppo"] = r["iteration_s"] / base if base else float("nan")
    return rows


LEARN_PARTS = (
    ("learn", "the learning phase (train.Trainer.learn)"),
    ("process_rollout", "  IMDEEM's rewards, eq. (15) (ecim.Objective.process_rollout)"),
    ("icm.reward", "    ICM, eq. (11): phi(s), phi(s'), the forward model on the rollout"),
    ("rnd.reward", "    RND, eq. (12): target and predictor on the rollout"),
    ("cnt.reward", "    pseudo-counts, eqs (13)-(14): SimHash codes and counts"),
    ("values", "  V(s_T) of the last and the terminal states (train.Trainer.learn)"),
    ("compute_returns", "  GAE and the advantages' normalisation (ppo.RolloutStorage.compute_returns)"),
    ("ppo_update", "  the update, 5 epochs x 4 minibatches (ppo.ppo_update)"),
    ("minibatches", "    the minibatches' gathers (ppo.RolloutStorage.minibatches)"),
    ("evaluate", "    the actor and critic forward passes (ppo.ActorCritic.evaluate)"),
    ("loss", "    the minibatch loss: PPO's entropy bonus, or eq. (16) with beta_t's entropy term (ecim.Objective.loss)"),
    ("mcrf", "      MCRF's forward passes, eqs (8)-(10) (smooth.MCRF)"),
    ("backward_step", "    the rest: backward, gradient clipping, Adam, KL and logs"),
    ("after_update", "  training ICM and RND, adding the counts (ecim.Objective.after_update)"),
    ("icm.update", "    ICM: phi, the inverse and forward models, 6 Adam steps of 4096"),
    ("rnd.update", "    RND: observation statistics, the predictor, 6 Adam steps of 4096"),
    ("cnt.update", "    pseudo-counts: codes and bincount"),
    ("on_step", "in the collection: the episodes' returns G for AECPOM, eq. (5) (ecim.Objective.on_step)"),
)
"""The parts `profile_learn` times, in the order it prints them (nested by indentation)."""


def profile_learn(variants, terrain: str, budget: str, iterations: int, nthread: int, torch_threads: int,
                  num_envs: int = 0, device: str = "cpu", engine: str = "auto", overrides=(), like=None) -> list[dict]:
    """Where the learning phase's time goes: each part of LEARN_PARTS, in wall-clock seconds and in the
    process's CPU seconds (every thread) per iteration, the median over `iterations` timed iterations
    after an untimed warm-up one, for each variant (`_variant_config`). The variants' trainers take turns,
    one iteration each (`_rounds`), so that the machine's drift falls on all alike. The parts are timed by
    wrapping the methods named in LEARN_PARTS on the run's own objects (nothing in the package changes);
    "values" and "backward_step" are the remainders of learn and ppo_update. MCRF's backward pass lies
    in "backward_step": ECIM's backward_step less PPO's is its cost (the same networks and batches)."""
    import tempfile
    from .. import train as train_mod
    from ..train import Trainer
    current: dict = {"acc": {}}  # the parts' seconds of the iteration being timed

    def timed(name, f):
        def g(*a, **k):
            w0, c0 = time.perf_counter(), time.process_time()
            try:
                return f(*a, **k)
            finally:
                acc = current["acc"]
                w, c = acc.setdefault(name, [0.0, 0.0])
                acc[name] = [w + time.perf_counter() - w0, c + time.process_time() - c0]
        return g

    def timed_iter(name, gen_fn):
        def g(*a, **k):
            it = gen_fn(*a, **k)
            while True:
                try:
                    item = timed(name, lambda: next(it))()
                except StopIteration:
                    return
                yield item
        return g

    def wrap(tr) -> None:
        ob, im = tr.objective, tr.objective.imdeem
        for name, o in (("icm", im and im.icm), ("rnd", im and im.rnd), ("cnt", im and im.cnt)):
            if o is not None:
                o.reward, o.update = timed(f"{name}.reward", o.reward), timed(f"{name}.update", o.update)
        ob.on_step = timed("on_step", ob.on_step)
        ob.process_rollout = timed("process_rollout", ob.process_rollout)
        ob.after_update = timed("after_update", ob.after_update)
        if ob.mcrf is not None:
            mcrf = ob.mcrf
            ob.mcrf = type("TimedMCRF", (), {"__call__": lambda self, *a: timed("mcrf", mcrf)(*a)})()
        loss_fn = ob.loss_fn()
        ob.loss_fn = lambda: timed("loss", loss_fn)
        tr.ac.evaluate = timed("evaluate", tr.ac.evaluate)
        tr.storage.minibatches = timed_iter("minibatches", tr.storage.minibatches)
        tr.storage.compute_returns = timed("compute_returns", tr.storage.compute_returns)

    update = train_mod.ppo_update
    with tempfile.TemporaryDirectory() as d:
        trainers, cfgs = [], []
        for i, v in enumerate(variants):
            cfgs.append(_variant_config(v, terrain, budget, num_envs, nthread, torch_threads, device, engine,
                                        overrides, like))
            (Path(d) / str(i)).mkdir()
            trainers.append(Trainer(cfgs[-1], Path(d) / str(i)))
            trainers[-1].iterate()  # warm-up iteration, not timed
            wrap(trainers[-1])
        per_it = [[] for _ in trainers]
        train_mod.ppo_update = timed("ppo_update", update)
        try:
            for _, i in _rounds(trainers, iterations):
                current["acc"] = {}
                trainers[i].collect()
                timed("learn", trainers[i].learn)()
                per_it[i].append(current["acc"])
        finally:
            train_mod.ppo_update = update
    rows = []
    for v, tr, cfg, its in zip(variants, trainers, cfgs, per_it):
        row = dict(variant=v, num_envs=tr.budget.num_envs, num_steps=tr.budget.num_steps, torch_threads=cfg.torch_threads)
        for part, _ in LEARN_PARTS:
            for j, unit in enumerate(("wall", "cpu")):
                vals = []
                for a in its:
                    g = lambda k: a.get(k, [0.0, 0.0])[j]  # noqa: E731
                    if part == "values":
                        x = g("learn") - g("process_rollout") - g("compute_returns") - g("ppo_update") - g("after_update")
                    elif part == "backward_step":
                        x = g("ppo_update") - g("minibatches") - g("evaluate") - g("loss")
                    else:
                        x = g(part)
                    vals.append(x)
                row[f"{part}_{unit}"] = float(np.median(vals))
        rows.append(row)
    return rows


def drive_response(pd, freq_hz: float, sim_dt: float, amplitude: float = 0.05, periods: int = 6) -> tuple[float, float]:
    """Effective (stiffness, damping) of an actuator law `pd.torque(target, q, qdot)` driven by a
    sinusoidal position error e = amplitude sin(w t) at every physics step (the target held at 0,
    the joint moved): the least-squares fit tau = k e + d de/dt over the last `periods` - 1 periods."""
    w = 2.0 * np.pi * freq_hz
    t = np.arange(int(round(periods / freq_hz / sim_dt))) * sim_dt
    e, de = amplitude * np.sin(w * t), amplitude * w * np.cos(w * t)
    tau = np.array([float(pd.torque(torch.zeros(1, 1, dtype=torch.float64), torch.tensor([[-x]]),
                                    torch.tensor([[-dx]]))[0, 0]) for x, dx in zip(e, de)])
    keep = t >= 1.0 / freq_hz  # after the first period the lag's start has died out
    (k, d), *_ = np.linalg.lstsq(np.stack([e[keep], de[keep]], 1), tau[keep], rcond=None)
    return float(k), float(d)


def step_response(cfg: C.EnvConfig, joint: str = "LF_HFE", step_rad: float = 0.1, seconds: float = 0.4) -> dict:
    """The robot's base fixed in the air, every joint holding the default pose; at t = 0 the target of
    `joint` steps by `step_rad`. Returns the 10-90 % rise time of that joint (s), the overshoot, and
    the applied torque at 5 and 20 ms as a share of the PD law's torque at the step (the lag)."""
    import mujoco
    from .. import plant
    from ..actuator import LaggedPD
    from ..env import MODEL_PATH
    spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
    plant.apply(spec, cfg)
    spec.delete(spec.body("base").first_joint())  # the base welded to the world
    for k in list(spec.keys):
        spec.delete(k)
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[:] = DEFAULT_JOINT_ANGLES
    target = DEFAULT_JOINT_ANGLES.copy()
    j = plant.JOINTS.index(joint)
    lag = None
    if cfg.actuator == "lagged_pd":
        lag = LaggedPD(1, 12, cfg.actuator_kp, cfg.actuator_kd, cfg.actuator_lag_s, float(m.actuator_forcerange[0, 1]),
                       cfg.sim_dt)
    def settle_step(tgt):
        if lag is None:
            d.ctrl[:] = tgt
        else:
            d.ctrl[:] = lag.torque(torch.from_numpy(tgt)[None], torch.from_numpy(d.qpos.copy())[None],
                                   torch.from_numpy(d.qvel.copy())[None])[0].numpy()
        mujoco.mj_step(m, d)
    for _ in range(int(round(1.0 / cfg.sim_dt))):  # settle under gravity
        settle_step(target)
    q0 = float(d.qpos[j])
    tau0 = float(d.actuator_force[j])
    target[j] += step_rad
    kp = cfg.actuator_kp if lag is not None else float(m.actuator_gainprm[j, 0])
    tau_step = kp * step_rad  # the PD law's change of torque at the step, before the joint moves
    q, tau = [], []
    for _ in range(int(round(seconds / cfg.sim_dt))):
        settle_step(target)
        q.append(float(d.qpos[j]) - q0)
        tau.append(float(d.actuator_force[j]) - tau0)
    q, t = np.array(q), (np.arange(len(q)) + 1) * cfg.sim_dt
    final = q[-1]
    t10, t90 = t[np.argmax(q >= 0.1 * final)], t[np.argmax(q >= 0.9 * final)]
    at = lambda s: tau[int(round(s / cfg.sim_dt)) - 1] / tau_step  # noqa: E731
    return dict(joint=joint, actuator=cfg.actuator, rise_s=float(t90 - t10), overshoot=float(q.max() / final - 1.0),
                final_rad=float(final), torque_share_5ms=float(at(0.005)), torque_share_20ms=float(at(0.020)))


def lag_shares(cfg: C.EnvConfig) -> dict:
    """The torque lag alone: the share of a held position-error step's torque that the actuator applies
    after 5 ms and after 20 ms (the joint does not move)."""
    from ..actuator import LaggedPD
    pd = LaggedPD(1, 1, cfg.actuator_kp, cfg.actuator_kd, cfg.actuator_lag_s, 1e9, cfg.sim_dt)
    one, zero = torch.ones(1, 1, dtype=torch.float64), torch.zeros(1, 1, dtype=torch.float64)
    shares = [float(pd.torque(one, zero, zero)[0, 0]) / cfg.actuator_kp for _ in range(int(round(0.02 / cfg.sim_dt)))]
    return dict(after_5ms=shares[int(round(0.005 / cfg.sim_dt)) - 1], after_20ms=shares[-1])


def bench_actuator(cfg: C.EnvConfig | None = None) -> dict:
    """The actuator's figures against the ANYdrive's measured response (actuator.py): effective stiffness
    and damping at 1, 1.5, 2 and 3 Hz, the torque lag, and each joint type's step-response rise time,
    for the configured actuator and for the ideal PD ("pd") on the same robot."""
    from ..actuator import LaggedPD
    cfg = cfg or C.EnvConfig()
    pd = lambda: LaggedPD(1, 1, cfg.actuator_kp, cfg.actuator_kd, cfg.actuator_lag_s, 1e9, cfg.sim_dt)  # noqa: E731
    freq = {f: drive_response(pd(), f, cfg.sim_dt) for f in (1.0, 1.5, 2.0, 3.0)}
    steps = {a: {j: step_response(dataclasses.replace(cfg, actuator=a), j) for j in ("LF_HAA", "LF_HFE", "LF_KFE")}
             for a in (cfg.actuator, "pd")}
    return dict(kp=cfg.actuator_kp, kd=cfg.actuator_kd, lag_s=cfg.actuator_lag_s, sim_dt=cfg.sim_dt,
                frequency_response={f"{f:g} Hz": dict(stiffness=k, damping=d) for f, (k, d) in freq.items()},
                lag=lag_shares(cfg), step_response=steps)


def bench_robustness(policy, terrain: str, robots: int = 256, seconds: float = 20.0,
                     push_interval_s: float | None = 5.0, level: int | None = None, seed: int = 0,
                     nthread: int = 2) -> dict:
    """Falls of a policy under the training's commands and pushes: `robots` robots walk `seconds` with
    commands drawn from the run's training ranges (resampled as in training, the slow ones zeroed by
    min_command_norm included) and a push of the training's size (base xy velocity set to U(+-max_push_vel_xy))
    every `push_interval_s` (None: no pushes, the commands alone), on `terrain` at row `level` (default: the
    middle row), no observation noise; a fall is an episode ended by base contact. Returns the falls per
    robot-episode of the run's length, and the command (vx, vy, yaw rate) each fallen robot walked."""
    from ..evaluate import load_policy
    from ..media.video import env_config_of
    ac, saved = load_policy(policy)
    pushes = push_interval_s is not None
    cfg = dataclasses.replace(env_config_of(saved), push_robots=pushes,
                              **({"push_interval_s": push_interval_s} if pushes else {}))
    env = AnymalEnv(terrain, robots, seed=seed, nthread=nthread, cfg=cfg)
    env.set_levels(cfg.num_rows // 2 if level is None else level)
    obs = env.reset()
    fell = []
    with torch.no_grad():
        for _ in range(int(round(seconds / env.dt))):
            walked = env.commands[:, :3].clone()  # a fall resets (and resamples) the robot's command
            obs, _, dones, info = env.step(ac.act_inference(obs))
            down = dones.bool() & ~info["time_outs"].bool()
            fell += [[round(float(x), 3) for x in walked[i]] for i in torch.nonzero(down).flatten().tolist()]
    falls, episodes = len(fell), robots * seconds / cfg.episode_length_s
    return dict(policy=str(policy), terrain=terrain, level=int(env.levels[0]), robots=robots, seconds=seconds,
                push_interval_s=push_interval_s, max_push_vel_xy=cfg.max_push_vel_xy if pushes else 0.0,
                falls=falls, robot_episodes=episodes, fall_rate=falls / episodes, fall_commands=fell)
