"""The plans of runs (variants x terrains x seeds) that `reproduce` trains and
`--quick` serves, each run's folder and status, and `--plan`'s commands.

Paper section
-------------
Sec. 4.1 (protocol: 2048 robots, 2000 iterations, evaluation every 50, six
terrains) and Sec. 4.4 (five variants). `reproduce.py` trains a plan,
`serve.py` serves a committed one.

What the paper leaves open and what we chose
--------------------------------------------
* The plans (PLANS), one per budget, each defined once here: the Waves of
  runs (terrain -> variants) in training order, the seeds 1..N, the thread
  counts and the `--set` settings of every run. Within a wave, seed 1 goes
  across all its runs before seed 2, so a wave cut short still holds
  comparable pairs. `--standard` (the default) is the evidence set
  (EVIDENCE): flat ground with all five variants; then the complex terrains
  (stairs up, stairs down, stepping stones) and then the medium ones (slope,
  rough) with PPO and ECIM; then, optional ("if time remains"), the three
  ablations on stairs up; seeds 1, 2, 3 at the standard budget (flat ground
  stopped at 500 iterations, EVIDENCE's reason), with the 128-64-32 actor
  and critic for every variant (a CPU budget choice; the paper's is
  512-256-128). The committed evidence/ folder holds this plan's
  runs, and `--quick` reads it to know what to find. `--tiny` (128 robots x
  24 steps x 12 iterations) and `--paper` run all five variants on the
  paper's six terrains (1 and 3 seeds), one wave per terrain; `--smoke` (for
  CI) PPO and ECIM on
  flat and rough, 1 seed. `--seeds N` runs seeds 1..N; `--variants` and
  `--terrains` pick from the plan (a terrain the plan lacks gets every variant
  of the plan). The size of every run comes from `config.BUDGETS`; OUT
  defaults to results/<budget>.
* A run is finished when its metrics.csv has the budget's iterations and its
  config.json equals the one this plan would write (the execution-only keys
  device, nthread and torch_threads and the recorded code version aside; the
  plan's configuration includes its settings and any `--set NAME=VALUE`). A
  run folder with another configuration is an error, never silently mixed in
  (`refresh_status`).
* Beyond one machine: `--plan` trains nothing and prints the plan as one
  shell command per line (`plan_commands`): `python -m ecim_ref train` with
  the run's variant, terrain, seed, budget, threads, device, engine,
  `--set` settings and policies to keep (`--keep-policy-at`), `--out OUT/runs/<variant>/<terrain>/seed<k> --resume`.
  Each line is a resumable run of its own folder with the very configuration
  this plan checks (refresh_status finds it finished), so GNU parallel, a
  Slurm job array or submitit can spread the lines over machines or GPUs;
  `python -m ecim_ref report DIR1 DIR2 ... --out R` merges the results
  directories afterwards.
* `--engine` (batch, warp, auto: warp with a CUDA `--device`) is an
  execution key like the device: a run trained on one engine is the same run
  of the plan on the other (EXEC_KEYS), never bit-identical to it.

References
----------
Gong et al., ECIM paper, Sec. 4.1 and 4.4; Rudin et al., CoRL 2021.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from .. import config as C
from .. import settings as S

PAPER_TERRAINS = C.PAPER_TERRAINS  # the one definition lives in config.py


@dataclass(frozen=True)
class Wave:
    """Runs trained together: every (terrain, variant) of the wave for one seed before the next seed."""

    runs: dict
    """terrain -> the variants trained on it, in run order."""
    optional: bool = False
    """the wave may stay unrun ("if time remains")."""


@dataclass(frozen=True)
class Plan:
    """What a budget's plan trains."""

    waves: tuple
    """the Waves, trained in this order; within a wave the order is seed, terrain, variant."""
    seeds: int
    """seeds 1..seeds of every (variant, terrain)."""
    threads: int = 2
    """physics and torch threads of every run."""
    overrides: tuple = ()
    """`--set NAME=VALUE` settings of every run (`ecim.*`: the ECIM variants only)."""
    terrain_overrides: dict = field(default_factory=dict)
    """terrain -> `--set` settings of that terrain's runs, after `overrides` (the user's come last)."""
    keep_policy_at: dict = field(default_factory=dict)
    """terrain -> iterations at which that terrain's runs also keep their slim policy (`train
    --keep-policy-at`), so that `cut` can make the shorter budget's run of them; changes no result."""
    hours: tuple = ()
    """(the required waves, the optional ones): the plan's estimated wall time in hours on the project's
    machine, one training at a time, as measured from its runs; () where none is measured."""

    @property
    def runs(self) -> dict:
        """terrain -> every variant the plan trains on it (C.VARIANTS order), terrains in wave order."""
        out = {}
        for w in self.waves:
            for t, vs in w.runs.items():
                out[t] = tuple(v for v in C.VARIANTS if v in vs or v in out.get(t, ()))
        return out

    @property
    def optional(self) -> frozenset:
        """The (variant, terrain) pairs of the optional waves."""
        return frozenset((v, t) for w in self.waves if w.optional for t, vs in w.runs.items() for v in vs)


def per_terrain(runs: dict) -> tuple:
    """One Wave per terrain of `runs` (terrain -> variants), in its order."""
    return tuple(Wave({t: vs}) for t, vs in runs.items())


PAIR = ("ppo", "ecim")
ABLATIONS = tuple(v for v in C.VARIANTS if v.startswith("ecim_minus_"))
EVIDENCE = Plan(waves=(Wave({"flat": C.VARIANTS}),
                       Wave({t: PAIR for t in C.TERRAIN_GROUPS["complex"]}),
                       Wave({t: PAIR for t in C.TERRAIN_GROUPS["medium"]}),
                       Wave({"stairs_up": ABLATIONS}, optional=True)),
                seeds=3, overrides=("ppo.actor_hidden=128,64,32", "ppo.critic_hidden=128,64,32",
                                    *C.FIRST_SEARCH, *C.OLD_GRID),
                terrain_overrides={"flat": ("iterations=500", *C.LEGGED_GYM_FLAT)},
                keep_policy_at={}, hours=(52, 14))
"""The evidence set, trained by `--standard` and served from evidence/ by `--quick`, in four waves:
flat ground with all five variants; the complex terrains (Table 2's group: stairs up, stairs down,
stepping stones) with PPO and ECIM; the medium ones (slope, rough) with PPO and ECIM; and, if time
remains, the three ablations on stairs up. Seed 1 goes across a wave before seed 2, so a wave cut
short still holds comparable PPO/ECIM pairs. Flat ground stops at 500 iterations: PPO's evaluation
reward there had reached 97 % of its 1000-iteration value on the plant before (evidence/archive/README.md).
Slope and rough kept their policy at iteration 500 as well (`keep_policy_at`), so that their runs
could be cut to 500 (`cut`) if both methods plateaued by then (evidence/README.md's rule); seed 1
failed that rule on both (slope: ECIM's final reward 2.9 % below its 1000-iteration value; rough:
PPO's 2.4 %), so they train 1000 iterations and keep no policy at 500. Its hours are those of the
committed runs' timing.csv on a 2-core AMD EPYC (AVX512 type; `python scripts/cost_table.py evidence`,
2026-12-24): 53.5 h for the 46 finished runs, the 45 required and one optional, and 12.1 h estimated
for the 8 optional runs left. Every run of it is on the grid it was trained on, 10 x 4 tiles inside a
5 m border (config.OLD_GRID; today's default is legged_gym's 10 x 20 inside 25 m), so that its runs stay
comparable among themselves."""
EVIDENCE_DIR = Path(__file__).resolve().parents[2] / "evidence"
"""The committed evidence: EVIDENCE_DIR/runs/<variant>/<terrain>/seed<k>/."""
ALL = Plan(waves=per_terrain({t: C.VARIANTS for t in PAPER_TERRAINS}), seeds=1,
           terrain_overrides={"flat": C.LEGGED_GYM_FLAT})
"""Every variant on the paper's six terrains (the plan of a budget without one of its own)."""
PAPER = Plan(waves=(Wave({"flat": PAIR}),
                    *(Wave({t: PAIR}, optional=True) for t in PAPER_TERRAINS if t != "flat")),
             seeds=3, overrides=("ppo.actor_hidden=128,64,32", "ppo.critic_hidden=128,64,32"),
             terrain_overrides={"flat": (*C.LEGGED_GYM_FLAT, *C.OLD_GRID)}, keep_policy_at={"flat": (500, 1000)},
             hours=(21, 0))
"""The paper's own budget (Sec. 4.1: 2048 robots x 24 steps x 2000 iterations, evaluated every 50), PPO and
ECIM with seeds 1-3, flat ground first: the evidence set's flat configuration (legged_gym's flat-ground
settings, the 128-64-32 networks) at the paper's samples. Every run also keeps its slim policy at
iterations 500 and 1000, so the same runs are measured at 25 % and 50 % of the budget. ECIM takes
config.ECIMConfig's defaults: the weights the second search (docs/tuning_protocol.md) chooses, so its runs
wait for them (`--variants ppo` trains PPO's meanwhile). The other five terrains follow on the grid new
runs use (optional waves, no estimate yet). Flat ground is a plane, so the grid's fields change nothing
there: its runs keep the evidence set's values (config.OLD_GRID), so that both budgets' flat runs differ in
their budget alone. Hours: PPO seed 1's first 50 iterations (5.39 s each, 2-core AMD
EPYC, 2026-12-25) x 2000, and ECIM's at the standard budget's 1.32 x PPO's, for three pairs
(evidence/README.md, "The paper budget's estimate")."""
PLANS = {
    "smoke": Plan(waves=per_terrain({"flat": PAIR, "rough": PAIR}), seeds=1, threads=1,
                  terrain_overrides={"flat": C.LEGGED_GYM_FLAT}),
    "tiny": ALL,
    "standard": EVIDENCE,
    "paper": PAPER,
}
"""The plan of each budget (threads 1 for smoke's 8 robots: more threads only cost there, and on a
busy 2-core machine they made smoke iterations ten times slower)."""
EXEC_KEYS = S.EXEC_KEYS
"""config.json keys that do not make a run another run (settings.EXEC_KEYS, the one list)."""


@dataclass
class PlannedRun:
    cfg: C.TrainConfig
    out: Path
    done: int = 0  # iterations already logged
    status: str = "new"  # new, partial or finished
    settings: tuple = ()  # the --set settings that made cfg (plan, terrain, user)
    keep_policy_at: tuple = ()  # iterations at which the run also keeps its slim policy (Plan.keep_policy_at)

    @property
    def name(self) -> str:
        return f"{self.cfg.variant}/{self.cfg.terrain}/seed{self.cfg.seed}"


def _names(given, default, valid, what) -> list[str]:
    if given is None:
        return list(default)
    names = [n.strip() for n in (given.split(",") if isinstance(given, str) else given) if n.strip()]
    bad = [n for n in names if n not in valid]
    if bad or not names:
        raise ValueError(f"unknown {what} {', '.join(map(repr, bad)) or '(none given)'}; valid: {', '.join(valid)}")
    return list(dict.fromkeys(names))


expected_config = S.expected_config  # the config.json that train() writes for a configuration


def refresh_status(run: PlannedRun) -> PlannedRun:
    """Set run.done and run.status from its folder; ValueError if it holds another configuration."""
    from ..run_folder import CHECKPOINT, CONFIG, logged_iterations
    cfg_path = run.out / CONFIG
    run.done, run.status = 0, "new"
    if not cfg_path.is_file():
        return run
    try:
        found = json.loads(cfg_path.read_text())
        diff = S.config_differences(found, run.cfg)
    except (OSError, ValueError) as e:
        raise ValueError(f"cannot read {cfg_path}: {e}")
    if diff:
        raise ValueError(f"{run.out} holds a run with another configuration (differs in {', '.join(list(diff)[:4])}"
                         f"{', ...' if len(diff) > 4 else ''}); use another --out or remove that folder")
    run.done = logged_iterations(run.out)
    iters = run.cfg.resolved_budget().iterations
    run.status = "finished" if run.done == iters else "partial" if run.done or (run.out / CHECKPOINT).is_file() \
        else "new"
    return run


PLAN_KEYS = ("variant", "terrain", "seed", "budget")
"""Fields the plan itself sets (--variants, --terrains, --seeds, --standard/--tiny/--paper/--smoke), not --set."""


def plan_of(budget: str) -> Plan:
    """The Plan of a budget (ALL for a budget without one of its own)."""
    if budget not in C.BUDGETS:
        raise ValueError(f"unknown budget {budget!r}; valid: {', '.join(C.BUDGETS)}")
    return PLANS.get(budget, ALL)


def make_plan(budget: str = "standard", variants=None, terrains=None, seeds: int | None = None, out=None,
              device: str | None = None, nthread: int | None = None, torch_threads: int | None = None,
              overrides=(), engine: str | None = None) -> list[PlannedRun]:
    """The runs of a budget's plan (PLANS), with their status read from OUT/runs,
    in the plan's wave order (per wave: seed, terrain, variant). `variants` / `terrains` pick from the plan;
    `overrides` are settings.apply_overrides' NAME=VALUE settings, applied to every
    run after the plan's own (`ecim.*` to the ECIM variants only)."""
    plan = plan_of(budget)
    plan_variants = [v for v in C.VARIANTS if any(v in vs for vs in plan.runs.values())]
    variants = _names(variants, plan_variants, C.VARIANTS, "variant")
    terrains = _names(terrains, plan.runs, C.TERRAINS, "terrain")
    seeds = plan.seeds if seeds is None else int(seeds)
    nthread, torch_threads = nthread or plan.threads, torch_threads or plan.threads
    device = device or C.TrainConfig().device
    engine = engine or C.TrainConfig().engine
    if seeds < 1:
        raise ValueError(f"--seeds must be at least 1, got {seeds}")
    out = Path(out) if out is not None else Path("results") / budget
    user = list(overrides)
    for o in [*plan.overrides, *user]:
        if o.partition("=")[0].strip() in PLAN_KEYS:
            raise ValueError(f"--set {o}: the plan sets {', '.join(PLAN_KEYS)} (use --variants, --terrains, "
                             "--seeds or the budget flags)")
    lacking = [t for t in terrains if t not in plan.runs]  # a terrain the plan lacks: every variant of the plan
    waves = [*plan.waves, *per_terrain({t: plan_variants for t in lacking})]
    runs = []
    for w in waves:
        for s in range(1, seeds + 1):
            for t in (t for t in w.runs if t in terrains):
                for v in (v for v in variants if v in w.runs[t]):
                    cfg = C.TrainConfig(variant=v, terrain=t, seed=s, budget=budget, device=device,
                                        nthread=nthread, torch_threads=torch_threads, engine=engine,
                                        ecim=C.variant_config(v))
                    sets = (*plan.overrides, *plan.terrain_overrides.get(t, ()), *user)
                    cfg = S.validate(S.apply_overrides(cfg, sets, ppo_skips_ecim=True))
                    keep = tuple(i for i in plan.keep_policy_at.get(t, ()) if i < cfg.resolved_budget().iterations)
                    runs.append(PlannedRun(cfg, out / "runs" / v / t / f"seed{s}", settings=sets, keep_policy_at=keep))
    if not runs:
        raise ValueError(f"the {budget} plan has no run of variant {', '.join(variants)} on terrain "
                         f"{', '.join(terrains)}")
    return [refresh_status(r) for r in runs]


def _is_ecim(name: str) -> bool:
    return name == "ecim" or name.startswith("ecim.")


def plan_commands(plan: list[PlannedRun], python: str = "python") -> list[str]:
    """One shell command per run of the plan (`--plan`): `train` with the run's configuration and
    `--out <run folder> --resume`, with the --set settings make_plan applied to that run (ecim.*
    only for the ECIM variants)."""
    import shlex
    lines = []
    for r in plan:
        c = r.cfg
        sets = [s for s in r.settings if c.variant != "ppo" or not _is_ecim(s.partition("=")[0].strip())]
        argv = [python, "-m", "ecim_ref", "train", "--variant", c.variant, "--terrain", c.terrain,
                "--seed", str(c.seed), "--budget", c.budget, "--nthread", str(c.nthread),
                "--torch-threads", str(c.torch_threads), "--device", c.device, "--engine", c.engine]
        argv += [a for s in sets for a in ("--set", s)]
        argv += [a for i in r.keep_policy_at for a in ("--keep-policy-at", str(i))]
        argv += ["--no-progress", "--out", str(r.out), "--resume"]
        lines.append(shlex.join(argv))
    return lines


def summary(budget: str) -> str:
    """A budget's plan in one line, for `--help`: each wave's terrains x variants and iterations, the
    seeds, the size of an iteration, the settings of every run and the plan's estimated hours."""
    plan, b = plan_of(budget), C.BUDGETS[budget]

    def its(t: str) -> int:
        cfg = S.apply_overrides(C.TrainConfig(terrain=t, budget=budget), plan.terrain_overrides.get(t, ()))
        return cfg.resolved_budget().iterations
    waves = []
    for w in plan.waves:
        ts = list(w.runs)
        vs = list(dict.fromkeys(v for t in ts for v in w.runs[t]))
        n = sorted({its(t) for t in ts})
        waves.append(("optional: " if w.optional else "") + f"{', '.join(ts)} x "
                     + (f"{len(vs)} variants" if len(vs) == len(C.VARIANTS) else ", ".join(vs))
                     + f" ({'/'.join(map(str, n))} iterations)")
    seeds = f"seeds 1-{plan.seeds}" if plan.seeds > 1 else "seed 1"
    text = (f"{'; '.join(waves)}; {seeds}; {b.num_envs} robots x {b.num_steps} steps an iteration"
            + (f"; --set {' '.join(plan.overrides)}" if plan.overrides else ""))
    if plan.hours:
        text += (f"; about {plan.hours[0]:g} h on a 2-core CPU, one run at a time"
                 + (f" (the optional wave {plan.hours[1]:g} h more)" if len(plan.hours) > 1 and plan.hours[1] else ""))
    return text


def describe(plan: list[PlannedRun]) -> str:
    b = plan[0].cfg.resolved_budget()
    ts = list(dict.fromkeys(r.cfg.terrain for r in plan))
    ns = sorted({r.cfg.seed for r in plan})
    its = {t: next(r.cfg.resolved_budget().iterations for r in plan if r.cfg.terrain == t) for t in ts}
    step = b.num_envs * b.num_steps
    total_its = sum(r.cfg.resolved_budget().iterations for r in plan)
    st = {k: sum(r.status == k for r in plan) for k in ("finished", "partial", "new")}
    lines = [f"plan: budget {plan[0].cfg.budget}: {b.num_envs} robots x {b.num_steps} steps per iteration, "
             f"evaluation every {b.eval_every} ({b.eval_episodes} episodes of {b.eval_seconds:g} s)"]
    for t in ts:
        vs = list(dict.fromkeys(r.cfg.variant for r in plan if r.cfg.terrain == t))
        lines.append(f"  {t} ({len(vs)} variant{'s' * (len(vs) != 1)}, {its[t]} iterations = "
                     f"{step * its[t]:,} env steps per run): {', '.join(vs)}")
    lines += [f"  seeds ({len(ns)}): {', '.join(map(str, ns))}",
              f"  {len(plan)} run{'s' * (len(plan) != 1)}, {total_its:,} iterations, "
              f"{step * total_its:,} env steps; out: {plan[0].out.parents[3]}",
              f"  status: {st['finished']} finished, {st['partial']} partial (resumed from their checkpoints), "
              f"{st['new']} new"]
    return "\n".join(lines)
