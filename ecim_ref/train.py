"""The training loop every variant shares: collect -> intrinsic -> GAE -> update.

Paper section: Sec. 3.4 and Fig. 2 (the data flow of one ECIM iteration) and
Sec. 4.1 (the protocol: robots x steps x iterations, evaluation every 50).

One iteration, as data:
    for t < num_steps: a ~ pi(.|s); env.step(a) -> s', r, done, time_out
    objective.process_rollout(storage)      IMDEEM: r~ = r + r_icm + r_rnd + r_cnt (eq. 15)
    storage.compute_returns(...)            GAE, time-outs bootstrapped with V(s_T)
    ppo_update(..., entropy_coef=beta_t, loss_fn=objective.loss_fn())   eq. (16)
    objective.after_update(storage)         train ICM / RND, update counts
    one row of metrics.csv (deterministic) and one of timing.csv (wall clock)

Determinism (README, Determinism): one root seed; the env, policy sampling,
minibatch shuffles and the objective's own randomness each draw from their
own generator derived from it; torch's thread count is fixed. Checkpoints hold
every RNG state, the whole simulation state and the log position, so an
interrupted run resumed with `--resume` ends bit-identical to an uninterrupted
one. Files are written atomically (temp file + os.replace).
"""

from __future__ import annotations

import dataclasses
import io
import json
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from . import config as C
from .ecim import make_objective
from .files import atomic_write_bytes, atomic_write_text, write_csv
from .env import AnymalEnv
from .task import NUM_ACTIONS, NUM_OBS
from .ppo import ActorCritic, RolloutStorage, explained_variance, ppo_update
from .run_folder import (CHECKPOINT, CONFIG, EVAL, METRICS, POLICY, TIMING, CheckpointError, code_version,
                         cpu_clock, is_finished, load_checkpoint, logged_iterations, policy_at)

def seeds(root: int) -> dict:
    """Independent seeds for each random stream, derived from the root seed."""
    names = ("env", "init", "act", "minibatch", "objective", "eval")
    children = np.random.SeedSequence(root).spawn(len(names))
    return {n: int(c.generate_state(1, dtype=np.uint32)[0]) for n, c in zip(names, children)}


class Trainer:
    """Holds the environment, networks, optimiser, objective and logs of one run."""

    def __init__(self, cfg: C.TrainConfig, out_dir: Path):
        self.cfg, self.out = cfg, Path(out_dir)
        if cfg.ecim is None:
            cfg.ecim = C.variant_config(cfg.variant)
        self.budget = cfg.resolved_budget()
        torch.set_num_threads(cfg.torch_threads)
        self.device = torch.device(cfg.device)
        s = seeds(cfg.seed)
        self.env = AnymalEnv(cfg.terrain, self.budget.num_envs, seed=s["env"], nthread=cfg.nthread,
                             device=self.device, cfg=cfg.env, engine=cfg.engine)
        torch.manual_seed(s["init"])
        p = cfg.ppo
        self.ac = ActorCritic(NUM_OBS, NUM_ACTIONS, p.actor_hidden, p.critic_hidden, p.init_std).to(self.device)
        self.optimizer = torch.optim.Adam(self.ac.parameters(), lr=p.learning_rate)
        self.lr = p.learning_rate
        self.gen_act = torch.Generator(device=self.device).manual_seed(s["act"])
        self.gen_mb = torch.Generator(device=self.device).manual_seed(s["minibatch"])
        self.objective = make_objective(cfg.ecim, self.env, p, self.budget.num_envs, self.device, s["objective"])
        self.storage = RolloutStorage(self.budget.num_envs, self.budget.num_steps, NUM_OBS, NUM_ACTIONS, self.device)
        self.iteration = 0
        self.env_steps = 0
        self.obs = self.env.reset()
        self.eval_seed = s["eval"]
        self.rows: list[dict] = []
        self.timing: list[dict] = []
        self.evals: list[dict] = []

    # ------------------------------------------------------------------ one iteration
    def collect(self) -> dict:
        """Run num_steps policy steps of every robot into the storage."""
        st, env = self.storage, self.env
        st.clear()
        ep_ret, ep_len, ep_terms, unstable = [], [], {}, 0
        with torch.no_grad():
            for _ in range(self.budget.num_steps):
                actions, log_probs, values, means = self.ac.act(self.obs, self.gen_act)
                obs, rewards, dones, info = env.step(actions)
                st.add(self.obs, info["next_obs"], actions, log_probs, values, rewards, dones,
                       info["time_outs"], means)
                self.objective.on_step(rewards, dones)
                unstable += info["unstable"]
                if "episode" in info:
                    ep = info["episode"]
                    ep_ret.append(ep["ret"])
                    ep_len.append(ep["length"])
                    for k, v in ep["terms"].items():
                        ep_terms.setdefault(k, []).append(v)
                self.obs = obs
        self.env_steps += self.budget.num_steps * self.budget.num_envs
        row = dict(episodes=int(sum(len(r) for r in ep_ret)), unstable=unstable,
                   terrain_level=float(env.levels.double().mean()))
        if ep_ret:
            row["mean_return"] = float(np.concatenate(ep_ret).mean())
            row["mean_episode_length"] = float(np.concatenate(ep_len).mean())
            for k, v in ep_terms.items():  # legged_gym logs episode sums per second of episode
                row[f"rew_{k}"] = float(np.concatenate(v).mean() / env.cfg.episode_length_s)
        return row

    def learn(self) -> dict:
        """Intrinsic rewards, GAE and the PPO/ECIM update."""
        st, p = self.storage, self.cfg.ppo
        row = dict(self.objective.process_rollout(st))
        with torch.no_grad():
            last_values = self.ac.value(self.obs)
            terminal_values = self.ac.value(st.next_obs.flatten(0, 1)).view(st.num_steps, st.num_envs)
        st.compute_returns(last_values, p.gamma, p.lam, terminal_values=terminal_values)
        stats, self.lr = ppo_update(self.ac, self.optimizer, st, p, generator=self.gen_mb,
                                    entropy_coef=self.objective.entropy_coef(), learning_rate=self.lr,
                                    loss_fn=self.objective.loss_fn())
        row.update(stats)
        row["explained_variance"] = explained_variance(st.values.flatten(), st.returns.flatten())
        row["action_std"] = float(self.ac.std.detach().mean())
        row.update(self.objective.after_update(st))
        return row

    def iterate(self) -> dict:
        c0, s0 = cpu_clock()
        t0 = time.perf_counter()
        row = self.collect()
        t1 = time.perf_counter()
        row.update(self.learn())
        t2 = time.perf_counter()
        c2, s2 = cpu_clock()
        self.iteration += 1
        row = {"iteration": self.iteration, "env_steps": self.env_steps, **row}
        n = self.budget.num_envs * self.budget.num_steps
        self.rows.append(row)
        self.timing.append(dict(iteration=self.iteration, collect_s=t1 - t0, learn_s=t2 - t1,
                                 collect_steps_per_s=n / (t1 - t0), total_steps_per_s=n / (t2 - t0),
                                 cpu_s=c2 - c0, steal_s=s2 - s0))
        return row

    # ------------------------------------------------------------------ files
    def state_dict(self) -> dict:
        return dict(iteration=self.iteration, env_steps=self.env_steps, lr=self.lr,
                    ac=self.ac.state_dict(), optimizer=self.optimizer.state_dict(),
                    gen_act=self.gen_act.get_state(), gen_mb=self.gen_mb.get_state(),
                    objective=self.objective.state_dict(), env=self.env.state_dict(),
                    obs=self.obs.cpu(), rows=list(self.rows), timing=list(self.timing), evals=list(self.evals),
                    config=C.to_dict(self.cfg))

    def load_state_dict(self, sd: dict) -> None:
        if sd.get("config", {}).get("variant") != self.cfg.variant or sd["config"].get("terrain") != self.cfg.terrain:
            raise CheckpointError("checkpoint belongs to another variant or terrain")
        from .settings import from_dict
        saved = from_dict(sd["config"]).env  # a checkpoint before a field: the value it ran with (with_legacy_values)
        if saved != self.cfg.env:  # the robots' rows, origins and simulation state are of the saved environment
            diff = [f.name for f in dataclasses.fields(saved) if getattr(saved, f.name) != getattr(self.cfg.env, f.name)]
            raise CheckpointError(f"checkpoint's environment differs in env.{', env.'.join(diff[:4])}: resume with "
                                  f"the settings it was trained with (before legged_gym's grid: "
                                  f"{' '.join('--set ' + o for o in C.OLD_GRID)})")
        self.iteration, self.env_steps, self.lr = sd["iteration"], sd["env_steps"], sd["lr"]
        self.ac.load_state_dict(sd["ac"])
        self.optimizer.load_state_dict(sd["optimizer"])
        self.gen_act.set_state(sd["gen_act"])
        self.gen_mb.set_state(sd["gen_mb"])
        self.objective.load_state_dict(sd["objective"])
        self.env.load_state_dict(sd["env"])
        self.obs = sd["obs"].to(self.device)
        self.rows, self.timing, self.evals = list(sd["rows"]), list(sd["timing"]), list(sd["evals"])

    def save(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        torch.save(self.state_dict(), buf)
        atomic_write_bytes(self.out / CHECKPOINT, buf.getvalue())
        write_csv(self.out / METRICS, self.rows)
        write_csv(self.out / TIMING, self.timing)
        if self.evals:
            write_csv(self.out / EVAL, self.evals)

    def save_policy(self, name: str = POLICY) -> None:
        """OUT/policy.pt: the slim final policy (config, networks, position in the run;
        no optimiser, simulation or log), small enough to commit; loads with
        `evaluate.load_policy`. `name`: another file (a policy kept on the way, `policy_at`)."""
        self.out.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        torch.save(dict(iteration=self.iteration, env_steps=self.env_steps, ac=self.ac.state_dict(),
                        config=C.to_dict(self.cfg)), buf)
        atomic_write_bytes(self.out / name, buf.getvalue())

    def write_config(self, evaluation: dict | None = None) -> None:
        """OUT/config.json: the configuration, the resolved budget and the code version. A run
        resumed from a checkpoint keeps the commit it started at under `code` and appends
        {iteration, commit, dirty} of this resume to `resumed`, so a run trained over several
        commits (resumed processes) says so. `evaluation`: how the periodic evaluations are made (the
        evaluator's `settings_for(budget)`), recorded under "evaluation"."""
        self.out.mkdir(parents=True, exist_ok=True)
        d = C.to_dict(self.cfg)
        d["resolved_budget"] = C.to_dict(self.budget)
        if evaluation is not None:
            d["evaluation"] = evaluation
        d["code"], resumed = code_version(), []
        old = self.out / CONFIG
        if self.iteration > 0 and old.is_file():
            try:
                prev = json.loads(old.read_text())
            except ValueError:
                prev = {}
            d["code"], resumed = prev.get("code", d["code"]), list(prev.get("resumed", []))
            if self.iteration < self.budget.iterations:  # a finished run opened again is not a resume
                resumed.append({"iteration": self.iteration, **code_version()})
        if resumed:
            d["resumed"] = resumed
        atomic_write_text(self.out / CONFIG, json.dumps(d, indent=2, sort_keys=True) + "\n")


def _finished_without_checkpoint(cfg: C.TrainConfig, out: Path):
    """For `resume` without OUT/checkpoint.pt: None if OUT holds no logged iteration (start
    afresh); a Trainer standing at the end if OUT holds the whole run as committed (slim
    policy.pt, every metrics row, this configuration), so nothing is trained or overwritten;
    CheckpointError if OUT holds iterations that cannot be resumed."""
    rows = logged_iterations(out)
    if rows <= 0:
        return None
    b = cfg.resolved_budget()
    if not is_finished(out, b.iterations):
        raise CheckpointError(f"{out} holds {rows} logged iterations but no {CHECKPOINT}; refusing to overwrite "
                              "them (restore the checkpoint, or remove the folder to start again)")
    from .settings import load_config
    found = load_config(out)
    if dataclasses.replace(found, **{f: getattr(cfg, f) for f in C.EXEC_FIELDS}) != cfg:
        raise CheckpointError(f"{out} holds a finished run of another configuration")
    trainer = Trainer(cfg, out)
    trainer.iteration, trainer.env_steps = b.iterations, b.iterations * b.num_envs * b.num_steps
    return trainer


def train(cfg: C.TrainConfig, out_dir: Path, resume: bool = False, progress: bool = True,
          stop_after: int | None = None, evaluator=None, on_iteration=None,
          keep_policy_at: tuple[int, ...] = ()) -> Trainer:
    """Train one variant on one terrain; returns the trainer at the end.

    `stop_after` ends the run after that many iterations of this call (to test
    interruption); `evaluator(trainer)` is called every `eval_every` iterations
    and at the end; `on_iteration(trainer, row)` after every iteration, once its
    evaluation and checkpoint are done (e.g. to move a progress bar).
    `keep_policy_at`: iterations at which the slim policy is also kept, as
    OUT/policy_itN.pt (changes nothing else: `cut` makes a run of N iterations from it).
    """
    ck = Path(out_dir) / CHECKPOINT
    if resume and not ck.exists():
        finished = _finished_without_checkpoint(cfg, Path(out_dir))
        if finished is not None:
            return finished
    trainer = Trainer(cfg, out_dir)
    if resume and ck.exists():
        trainer.load_state_dict(load_checkpoint(ck))
    settings_for = getattr(evaluator, "settings_for", None)  # how the evaluator evaluates, for config.json
    trainer.write_config(settings_for(trainer.budget) if settings_for else None)
    b = trainer.budget
    done_here = 0
    bar = tqdm(total=b.iterations, initial=trainer.iteration, disable=not progress, dynamic_ncols=True,
               desc=f"{cfg.variant}/{cfg.terrain}/s{cfg.seed}", unit="it")
    while trainer.iteration < b.iterations:
        row = trainer.iterate()
        done_here += 1
        it = trainer.iteration
        bar.update(1)
        bar.set_postfix(ret=f"{row.get('mean_return', float('nan')):.2f}", lvl=f"{row['terrain_level']:.1f}",
                        std=f"{row['action_std']:.2f}")
        if evaluator is not None and (it % b.eval_every == 0 or it == b.iterations):
            t0 = time.perf_counter()
            trainer.evals.append(evaluator(trainer))
            trainer.timing[-1]["eval_s"] = time.perf_counter() - t0  # wall clock stays out of eval.csv
        if it % b.checkpoint_every == 0 or it == b.iterations:
            trainer.save()
        if it == b.iterations:
            trainer.save_policy()
        elif it in keep_policy_at:
            trainer.save_policy(policy_at(it))
        if on_iteration is not None:
            on_iteration(trainer, row)
        if stop_after is not None and done_here >= stop_after:
            break
    bar.close()
    return trainer
