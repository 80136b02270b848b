"""`bash reproduce.sh [--standard | --tiny | --paper | --smoke] ...`: train a
plan of runs (variants x terrains x seeds), resumably, then write the report;
`bash reproduce.sh --quick` serves the committed evidence instead (serve.py).

Paper section
-------------
Sec. 4.1 (protocol: 2048 robots, 2000 iterations, evaluation every 50, six
terrains) and Sec. 4.4 (five variants). The report is `report.py`'s.

What the paper leaves open and what we chose
--------------------------------------------
* The plans (PLANS), one per budget, each defined once here: per terrain the
  variants it trains, the seeds 1..N, the thread counts and the `--set`
  settings of every run. `--standard` (the default) is the evidence set
  (EVIDENCE, issue 11): flat ground with all five variants, rough (the
  medium terrain) and stairs_up (the complex one, optional: "if the time
  allows") with PPO and ECIM, seeds 1, 2, 3, at the standard budget (flat
  ground stopped at 500 iterations, EVIDENCE's reason), with the 128-64-32
  actor and critic for every variant (a CPU budget choice; the paper's is
  512-256-128). The committed evidence/ folder holds this plan's
  runs, and `--quick` reads it to know what to find. `--tiny` (128 robots x
  24 steps x 12 iterations) and `--paper` run all five variants on the
  paper's six terrains (1 and 3 seeds); `--smoke` (for CI) PPO and ECIM on
  flat and rough, 1 seed. `--seeds N` runs seeds 1..N; `--variants` and
  `--terrains` pick from the plan (a terrain the plan lacks gets every variant
  of the plan). The size of every run comes from `config.BUDGETS`; OUT
  defaults to results/<budget>.
* A run is finished when its metrics.csv has the budget's iterations and its
  config.json equals the one this plan would write (the execution-only keys
  device, nthread and torch_threads and the recorded code version aside; the
  plan's configuration includes its settings and any `--set NAME=VALUE`). A
  run folder with another configuration is an error, never silently mixed in;
  a partial run resumes from its checkpoint (train(..., resume=True)),
  bit-identical to an uninterrupted one, so an interrupted reproduce gives the
  same report. The report covers every run under OUT/runs, also runs of other
  plans.
* Calibration: two iterations of `ppo` and `ecim` at the budget's size in a
  temporary folder (the second one timed) and one evaluation, extrapolated
  to the unfinished iterations and evaluations (`ecim` for every ablation).
  A rough figure: it ignores curriculum, terrain and episode-length effects.
* Progress: one tqdm bar over the plan's iterations, advanced after every
  iteration through train()'s `on_iteration` hook; the per-run bars are off.
* Errors: bad input (an unknown option, name or value, a results folder with
  a run of another configuration) is one line `error: ...` on stderr and exit
  status 2 (`main`, which reproduce.sh calls), raised before anything is
  written.
* Beyond one machine: `--plan` trains nothing and prints the plan as one
  shell command per line (`plan_commands`): `python -m ecim_ref train` with
  the run's variant, terrain, seed, budget, threads, device, engine and
  `--set` settings, `--out OUT/runs/<variant>/<terrain>/seed<k> --resume`.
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

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import config as C
from . import settings as S

PAPER_TERRAINS = C.PAPER_TERRAINS  # the one definition lives in config.py


@dataclass(frozen=True)
class Plan:
    """What a budget's plan trains."""

    runs: dict
    """terrain -> the variants trained on it, in run order."""
    seeds: int
    """seeds 1..seeds of every (variant, terrain)."""
    threads: int = 2
    """physics and torch threads of every run."""
    overrides: tuple = ()
    """`--set NAME=VALUE` settings of every run (`ecim.*`: the ECIM variants only)."""
    optional: tuple = ()
    """terrains that may stay unrun ("if the time allows")."""
    terrain_overrides: dict = field(default_factory=dict)
    """terrain -> `--set` settings of that terrain's runs, after `overrides` (the user's come last)."""


EVIDENCE = Plan(runs={"flat": C.VARIANTS, "rough": ("ppo", "ecim"), "stairs_up": ("ppo", "ecim")}, seeds=3,
                overrides=("ppo.actor_hidden=128,64,32", "ppo.critic_hidden=128,64,32"), optional=("stairs_up",),
                terrain_overrides={"flat": ("iterations=500",)})
"""The evidence set (issue 11), trained by `--standard` and served from evidence/ by `--quick`.
Flat ground stops at 500 iterations: PPO's evaluation reward there had reached 97 % of its
1000-iteration value (evidence/README.md), and the set then fits the machine's 16 hours."""
EVIDENCE_DIR = Path(__file__).resolve().parents[1] / "evidence"
"""The committed evidence: EVIDENCE_DIR/runs/<variant>/<terrain>/seed<k>/."""
ALL = Plan(runs={t: C.VARIANTS for t in PAPER_TERRAINS}, seeds=1)
"""Every variant on the paper's six terrains (the plan of a budget without one of its own)."""
PLANS = {
    "smoke": Plan(runs={"flat": ("ppo", "ecim"), "rough": ("ppo", "ecim")}, seeds=1, threads=1),
    "tiny": ALL,
    "standard": EVIDENCE,
    "paper": dataclasses.replace(ALL, seeds=3),
}
"""The plan of each budget (threads 1 for smoke's 8 robots: more threads only cost there, and on a
busy 2-core machine they made smoke iterations ten times slower)."""
EXEC_KEYS = ("device", "engine", "nthread", "torch_threads", "code", "resumed")
"""config.json keys that do not make a run another run."""


@dataclass
class PlannedRun:
    cfg: C.TrainConfig
    out: Path
    done: int = 0  # iterations already logged
    status: str = "new"  # new, partial or finished
    settings: tuple = ()  # the --set settings that made cfg (plan, terrain, user)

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


def expected_config(cfg: C.TrainConfig) -> dict:
    """The config.json that train() writes for cfg, as JSON would read it back."""
    d = C.to_dict(cfg)
    d["resolved_budget"] = C.to_dict(cfg.resolved_budget())
    return json.loads(json.dumps(d, sort_keys=True))


def _diff(a: dict, b: dict, prefix="") -> list[str]:
    keys = sorted(set(a) | set(b))
    out = []
    for k in keys:
        if not prefix and k in EXEC_KEYS:
            continue
        if isinstance(a.get(k), dict) and isinstance(b.get(k), dict):
            out += _diff(a[k], b[k], f"{prefix}{k}.")
        elif a.get(k) != b.get(k):
            out.append(prefix + k)
    return out


def refresh_status(run: PlannedRun) -> PlannedRun:
    """Set run.done and run.status from its folder; ValueError if it holds another configuration."""
    cfg_path, metrics = run.out / "config.json", run.out / "metrics.csv"
    run.done, run.status = 0, "new"
    if not cfg_path.is_file():
        return run
    try:
        found = json.loads(cfg_path.read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"cannot read {cfg_path}: {e}")
    diff = _diff(found, expected_config(run.cfg))
    if diff:
        raise ValueError(f"{run.out} holds a run with another configuration (differs in {', '.join(diff[:4])}"
                         f"{', ...' if len(diff) > 4 else ''}); use another --out or remove that folder")
    if metrics.is_file():
        with open(metrics) as f:
            run.done = max(0, sum(1 for line in f if line.strip()) - 1)
    iters = run.cfg.resolved_budget().iterations
    run.status = "finished" if run.done == iters else "partial" if run.done or (run.out / "checkpoint.pt").is_file() \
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
    ordered terrain, seed, variant. `variants` / `terrains` pick from the plan;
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
    runs = []
    for t in terrains:
        for s in range(1, seeds + 1):
            for v in variants:
                if v not in plan.runs.get(t, plan_variants):
                    continue
                cfg = C.TrainConfig(variant=v, terrain=t, seed=s, budget=budget, device=device, nthread=nthread,
                                    torch_threads=torch_threads, engine=engine, ecim=C.variant_config(v))
                sets = (*plan.overrides, *plan.terrain_overrides.get(t, ()), *user)
                cfg = S.validate(S.apply_overrides(cfg, sets, ppo_skips_ecim=True))
                runs.append(PlannedRun(cfg, out / "runs" / v / t / f"seed{s}", settings=sets))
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
        argv += ["--no-progress", "--out", str(r.out), "--resume"]
        lines.append(shlex.join(argv))
    return lines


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


def _evals_left(done: int, b: C.Budget) -> int:
    return sum(1 for it in range(done + 1, b.iterations + 1) if it % b.eval_every == 0 or it == b.iterations)


def calibrate(plan: list[PlannedRun]) -> dict:
    """terrain -> seconds per iteration of ppo and ecim, per evaluation and per run setup, at the plan's
    size, for each terrain with an unfinished run (rough ground's collection is slower than flat's)."""
    from .evaluate import make_evaluator
    from .train import Trainer
    out = {}
    with tempfile.TemporaryDirectory(prefix="ecim_calibrate_") as tmp:
        for r in plan:
            if r.status == "finished" or r.cfg.terrain in out:
                continue
            ref, cal = r.cfg, {}
            for v in ("ppo", "ecim"):  # the run's settings (--set) kept, ECIM's from an ecim run if there is one
                ecim = None if v == "ppo" else next((q.cfg.ecim for q in plan if q.cfg.variant == "ecim"),
                                                    C.variant_config(v))
                cfg = dataclasses.replace(ref, variant=v, seed=1, ecim=ecim)
                t0 = time.perf_counter()
                tr = Trainer(cfg, Path(tmp) / ref.terrain / v)
                t1 = time.perf_counter()
                tr.iterate()
                t2 = time.perf_counter()
                tr.iterate()
                cal[v] = time.perf_counter() - t2
                cal.setdefault("setup", t1 - t0)
                if v == "ppo":
                    t3 = time.perf_counter()
                    make_evaluator()(tr)
                    cal["eval"] = time.perf_counter() - t3
            out[ref.terrain] = cal
    return out


def estimate(plan: list[PlannedRun], cal: dict) -> tuple[float, int, int]:
    """(seconds, iterations left, evaluations left) of the unfinished runs; cal as `calibrate` returns it."""
    secs, its, evs = 0.0, 0, 0
    for r in plan:
        if r.status == "finished":
            continue
        b, c = r.cfg.resolved_budget(), cal[r.cfg.terrain]
        left, ev = b.iterations - r.done, _evals_left(r.done, b)
        secs += c["setup"] + left * c["ppo" if r.cfg.variant == "ppo" else "ecim"] + ev * c["eval"]
        its, evs = its + left, evs + ev
    return secs, its, evs


def _hms(s: float) -> str:
    s = int(round(s))
    if s < 60:
        return f"{s} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min" if s >= 3600 else f"{s // 60} min {s % 60:02d} s"


def run_plan(plan: list[PlannedRun], progress: bool = True, stop_after_runs: int | None = None,
             stop_after_iterations: int | None = None) -> bool:
    """Train every unfinished run (resuming partial ones); True if the plan is complete.
    stop_after_runs / stop_after_iterations end this call early (to test interruptions)."""
    from tqdm import tqdm
    from .evaluate import make_evaluator
    from .train import train
    total = sum(r.cfg.resolved_budget().iterations for r in plan)
    bar = tqdm(total=total, initial=sum(r.done for r in plan), unit="it", desc="reproduce", disable=not progress,
               dynamic_ncols=True)
    trained, its_left = 0, stop_after_iterations
    evaluate = make_evaluator()
    try:
        for r in plan:
            if r.status == "finished":
                continue
            if (stop_after_runs is not None and trained >= stop_after_runs) or its_left == 0:
                return False
            bar.set_postfix_str(r.name)
            seen = [r.done]

            def advance(tr, row, seen=seen):  # train()'s on_iteration hook
                if tr.iteration > seen[0]:
                    bar.update(tr.iteration - seen[0])
                    seen[0] = tr.iteration
            tr = train(r.cfg, r.out, resume=True, progress=False, evaluator=evaluate, stop_after=its_left,
                       on_iteration=advance)
            advance(tr, None)  # a no-op unless the checkpoint was ahead of metrics.csv
            if its_left is not None:
                its_left -= tr.iteration - r.done
            refresh_status(r)
            trained += r.status == "finished"
        return all(r.status == "finished" for r in plan)
    finally:
        bar.close()


def reproduce(budget: str = "standard", variants=None, terrains=None, seeds: int | None = None, out=None,
              device: str | None = None, calibration: bool = True, progress: bool = True,
              stop_after_runs: int | None = None, stop_after_iterations: int | None = None,
              nthread: int | None = None, torch_threads: int | None = None, echo=print,
              overrides=(), engine: str | None = None) -> Path | None:
    """Plan, calibrate, train and report; the path of report.md (None if stopped early)."""
    from .report import build_report
    plan = make_plan(budget, variants, terrains, seeds, out, device, nthread, torch_threads, overrides, engine)
    settings = [*plan_of(budget).overrides, *overrides]
    if settings:
        echo(f"settings (--set): {' '.join(settings)}")
    for t, sets in plan_of(budget).terrain_overrides.items():
        if any(r.cfg.terrain == t for r in plan):
            echo(f"settings of {t} (--set): {' '.join(sets)}")
    echo(describe(plan))
    if calibration and any(r.status != "finished" for r in plan):
        echo("calibrating: 2 iterations of ppo and ecim and one evaluation at this size, per terrain ...")
        cal = calibrate(plan)
        secs, its, evs = estimate(plan, cal)
        per = "; ".join(f"{t}: ppo {c['ppo']:.2f} s/it, ecim {c['ecim']:.2f} s/it, evaluation {c['eval']:.1f} s"
                        for t, c in cal.items())
        echo(f"estimated wall time: {_hms(secs)} ({its:,} iterations and {evs} evaluations left; {per}; run setup "
             f"{next(iter(cal.values()))['setup']:.1f} s, on this machine)")
    if not run_plan(plan, progress, stop_after_runs, stop_after_iterations):
        echo("stopped before the plan was complete; run the same command again to resume")
        return None
    md = build_report(plan[0].out.parents[3])
    echo(f"report: {md}")
    return md


def add_arguments(p) -> None:
    """The options of `python -m ecim_ref reproduce` (and reproduce.sh)."""
    g = p.add_mutually_exclusive_group()
    for name, what in (("standard", "the evidence set (default): flat x 5 variants, rough and stairs_up x ppo, ecim; "
                        "seeds 1-3; 1024 robots x 24 steps x 1000 iterations (500 on flat); 128-64-32 actor and critic"),
                       ("tiny", "5 variants x the paper's 6 terrains at 128 robots x 24 steps x 12 iterations"),
                       ("paper", "5 variants x 6 terrains x 3 seeds at the paper's 2048 x 24 x 2000"),
                       ("smoke", "seconds: ppo, ecim x flat, rough at 8 robots x 8 steps x 3 iterations (tests)")):
        g.add_argument(f"--{name}", dest="budget", action="store_const", const=name, help=what)
    p.set_defaults(budget="standard")
    p.add_argument("--quick", action="store_true",
                   help="train nothing: serve the plan's committed runs (default: the evidence set in evidence/): "
                        "the report, a fresh evaluation of every final policy and a provenance re-run of the first "
                        "iterations of one run per variant")
    p.add_argument("--seeds", type=int, default=None, help=f"run seeds 1..N (default: {PLANS['standard'].seeds}; "
                   f"{PLANS['tiny'].seeds} with --tiny, {PLANS['smoke'].seeds} with --smoke)")
    p.add_argument("--terrains", default=None, help="comma-separated, from the plan's (default: all of them)")
    p.add_argument("--variants", default=None, help="comma-separated, from the plan's (default: all of them)")
    p.add_argument("--device", default=None, help=f"torch device (default: {C.TrainConfig().device})")
    p.add_argument("--engine", default=None, choices=C.ENGINES,
                   help="physics engine: batch (mujoco.batch, CPU), warp (MuJoCo Warp on --device; pip install "
                        "-e '.[gpu]'), auto (default: warp on a CUDA device, else batch)")
    p.add_argument("--plan", action="store_true",
                   help="train nothing: print the plan as one resumable `python -m ecim_ref train ... --out DIR "
                        "--resume` command per line (for GNU parallel, a Slurm job array, submitit); then "
                        "`python -m ecim_ref report DIR1 DIR2 ... --out R` merges the results folders")
    p.add_argument("--out", type=Path, default=None, help="default: results/<budget>; results/quick with --quick")
    p.add_argument("--evidence", type=Path, default=None,
                   help="with --quick: the folder holding runs/ (default: evidence/ for the standard plan, else "
                        "results/<budget>)")
    p.add_argument("--check-iterations", type=int, default=None, metavar="K",
                   help="with --quick: iterations the provenance check re-runs (default: 10; 0: no check)")
    p.add_argument("--eval-seed", type=int, default=None,
                   help="with --quick: seed of the fresh evaluations (default: 31415926)")
    p.add_argument("--no-calibrate", action="store_true", help="skip the wall-time estimate")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--nthread", type=int, default=None, help="physics threads (default: 1 for smoke, else 2)")
    p.add_argument("--torch-threads", type=int, default=None, help="torch threads (default: as --nthread)")
    p.add_argument("--set", dest="set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a configuration field of every run, e.g. env.push_robots=false (repeatable; ecim.* "
                        "applies to the ECIM variants; --help-config lists the fields)")
    p.add_argument("--help-config", action=_HelpConfig, help="list every configuration field and exit")


class _HelpConfig(argparse.Action):
    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        print(S.help_config())
        parser.exit()


QUICK_ONLY = ("evidence", "check_iterations", "eval_seed")
"""Options that only --quick takes."""


def run(args) -> int:
    """`python -m ecim_ref reproduce`: 0 when the plan is complete and reported (or served, with
    --quick), 1 if stopped early."""
    if args.plan:
        if args.quick:
            raise ValueError("--plan and --quick: choose one")
        given = [f"--{k.replace('_', '-')}" for k in QUICK_ONLY if getattr(args, k, None) is not None]
        if given:
            raise ValueError(f"{', '.join(given)}: only with --quick")
        plan = make_plan(args.budget, args.variants, args.terrains, args.seeds, args.out, args.device,
                         args.nthread, args.torch_threads, args.set, args.engine)
        for line in plan_commands(plan):
            print(line)
        return 0
    if args.quick:
        from . import serve as S
        evidence = args.evidence or (EVIDENCE_DIR if args.budget == "standard" else Path("results") / args.budget)
        if not Path(evidence).is_dir():
            raise ValueError(f"no evidence folder at {evidence} (give --evidence DIR)")
        plan = make_plan(args.budget, args.variants, args.terrains, args.seeds, evidence, args.device,
                         args.nthread, args.torch_threads, args.set, args.engine)
        S.serve(plan, args.out, S.CHECK_ITERATIONS if args.check_iterations is None else args.check_iterations,
                S.FRESH_EVAL_SEED if args.eval_seed is None else args.eval_seed,
                optional=plan_of(args.budget).optional)
        return 0
    given = [f"--{k.replace('_', '-')}" for k in QUICK_ONLY if getattr(args, k, None) is not None]
    if given:
        raise ValueError(f"{', '.join(given)}: only with --quick")
    md = reproduce(args.budget, args.variants, args.terrains, args.seeds, args.out, args.device,
                   not args.no_calibrate, not args.no_progress, nthread=args.nthread, torch_threads=args.torch_threads,
                   overrides=args.set, engine=args.engine)
    return 0 if md is not None else 1


main_args = run  # the name of earlier versions


class _OneLineParser(argparse.ArgumentParser):
    """argparse whose errors (an unknown option, a bad value) are one line `error: ...`, exit 2."""

    def error(self, message):
        self.exit(2, f"error: {message}\n")


def main(argv=None) -> int:
    """reproduce.sh: `run` with one-line errors (exit 2) for bad input, no traceback."""
    p = _OneLineParser(prog="reproduce.sh", description="Train a plan of runs (variants x terrains x seeds), "
                       "resumably, then write the report; --quick serves the committed evidence instead.")
    add_arguments(p)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    errors = [ValueError, FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError]
    try:
        return run(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        train = sys.modules.get("ecim_ref.train")
        if train is not None:
            errors.append(train.CheckpointError)
        if not isinstance(e, tuple(errors)):
            raise
        print(f"error: {str(e).splitlines()[0] if str(e) else type(e).__name__}", file=sys.stderr)
        return 2
