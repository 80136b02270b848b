"""`bash reproduce.sh [--quick | --paper | --smoke] ...`: train the whole plan
(variants x terrains x seeds), resumably, then write the report.

Paper section
-------------
Sec. 4.1 (protocol: 2048 robots, 2000 iterations, evaluation every 50, six
terrains) and Sec. 4.4 (five variants). The report is `report.py`'s.

What the paper leaves open and what we chose
--------------------------------------------
* Seeds: the paper does not say how many runs its (fractional) table values
  average. Defaults (PLANS): 1 seed for smoke, quick and standard, 3 for
  paper; `--seeds N` runs seeds 1..N.
* Plans: `--quick` and the default `standard` run all five variants on the
  paper's six terrains; `--smoke` (for CI) 2 variants x 2 terrains x 1 seed.
  The size of every run comes from `config.BUDGETS`, nothing is hard-coded
  here; OUT defaults to results/<budget>.
* A run is finished when its metrics.csv has the budget's iterations and its
  config.json equals the one this plan would write (the execution-only keys
  device, nthread and torch_threads and the recorded code version aside; the
  plan's configuration includes any `--set NAME=VALUE`). A run folder with another
  configuration is an error, never silently mixed in; a partial run resumes
  from its checkpoint (train(..., resume=True)), bit-identical to an
  uninterrupted one, so an interrupted reproduce gives the same report.
  The report covers every run under OUT/runs, also runs of other plans.
* Calibration: two iterations of `ppo` and `ecim` at the budget's size in a
  temporary folder (the second one timed) and one evaluation, extrapolated
  to the unfinished iterations and evaluations (`ecim` for every ablation).
  A rough figure: it ignores curriculum and episode-length effects.
* Progress: one tqdm bar over the plan's iterations, advanced after every
  iteration through train()'s `on_iteration` hook; the per-run bars are off.

References
----------
Gong et al., ECIM paper, Sec. 4.1 and 4.4; Rudin et al., CoRL 2021.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from . import config as C

PAPER_TERRAINS = C.PAPER_TERRAINS  # the one definition lives in config.py
PLANS = {
    "smoke": dict(variants=("ppo", "ecim"), terrains=("flat", "rough"), seeds=1, threads=1),
    "tiny": dict(variants=C.VARIANTS, terrains=PAPER_TERRAINS, seeds=1, threads=2),
    "standard": dict(variants=C.VARIANTS, terrains=PAPER_TERRAINS, seeds=1, threads=2),
    "paper": dict(variants=C.VARIANTS, terrains=PAPER_TERRAINS, seeds=3, threads=2),
}
"""Default plan of each budget: variants, terrains, number of seeds, and physics /
torch threads (1 for smoke's 8 robots: more threads only cost there, and on a
busy 2-core machine they made smoke iterations ten times slower)."""
EXEC_KEYS = ("device", "nthread", "torch_threads", "code")
"""config.json keys that do not make a run another run."""


@dataclass
class PlannedRun:
    cfg: C.TrainConfig
    out: Path
    done: int = 0  # iterations already logged
    status: str = "new"  # new, partial or finished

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
"""Fields the plan itself sets (--variants, --terrains, --seeds, --quick/--paper/--smoke), not --set."""


def make_plan(budget: str = "standard", variants=None, terrains=None, seeds: int | None = None, out=None,
              device: str | None = None, nthread: int | None = None, torch_threads: int | None = None,
              overrides=()) -> list[PlannedRun]:
    """The runs of a plan, with their status read from OUT/runs. `overrides` are
    config.apply_overrides' NAME=VALUE settings, applied to every run (`ecim.*`
    to the ECIM variants only)."""
    if budget not in C.BUDGETS:
        raise ValueError(f"unknown budget {budget!r}; valid: {', '.join(C.BUDGETS)}")
    plan = PLANS[budget] if budget in PLANS else PLANS["standard"]
    variants = _names(variants, plan["variants"], C.VARIANTS, "variant")
    terrains = _names(terrains, plan["terrains"], C.TERRAINS, "terrain")
    seeds = plan["seeds"] if seeds is None else int(seeds)
    nthread, torch_threads = nthread or plan["threads"], torch_threads or plan["threads"]
    device = device or C.TrainConfig().device
    if seeds < 1:
        raise ValueError(f"--seeds must be at least 1, got {seeds}")
    out = Path(out) if out is not None else Path("results") / budget
    overrides = list(overrides)
    for o in overrides:
        if o.partition("=")[0].strip() in PLAN_KEYS:
            raise ValueError(f"--set {o}: the plan sets {', '.join(PLAN_KEYS)} (use --variants, --terrains, "
                             "--seeds or the budget flags)")
    runs = []
    for v in variants:
        for t in terrains:
            for s in range(1, seeds + 1):
                cfg = C.TrainConfig(variant=v, terrain=t, seed=s, budget=budget, device=device, nthread=nthread,
                                    torch_threads=torch_threads, ecim=C.variant_config(v))
                cfg = C.validate(C.apply_overrides(cfg, overrides, ppo_skips_ecim=True))
                runs.append(refresh_status(PlannedRun(cfg, out / "runs" / v / t / f"seed{s}")))
    return runs


def describe(plan: list[PlannedRun]) -> str:
    b = plan[0].cfg.resolved_budget()
    vs = list(dict.fromkeys(r.cfg.variant for r in plan))
    ts = list(dict.fromkeys(r.cfg.terrain for r in plan))
    ns = len({r.cfg.seed for r in plan})
    per = b.num_envs * b.num_steps * b.iterations
    st = {k: sum(r.status == k for r in plan) for k in ("finished", "partial", "new")}
    return "\n".join([
        f"plan: budget {plan[0].cfg.budget}: {b.num_envs} robots x {b.num_steps} steps x {b.iterations} iterations "
        f"= {per:,} env steps per run, evaluation every {b.eval_every} ({b.eval_episodes} episodes of "
        f"{b.eval_seconds:g} s)",
        f"  variants ({len(vs)}): {', '.join(vs)}",
        f"  terrains ({len(ts)}): {', '.join(ts)}",
        f"  seeds ({ns}): 1..{ns}",
        f"  {len(plan)} run{'s' * (len(plan) != 1)}, {len(plan) * b.iterations:,} iterations, "
        f"{len(plan) * per:,} env steps; out: {plan[0].out.parents[3]}",
        f"  status: {st['finished']} finished, {st['partial']} partial (resumed from their checkpoints), "
        f"{st['new']} new"])


def _evals_left(done: int, b: C.Budget) -> int:
    return sum(1 for it in range(done + 1, b.iterations + 1) if it % b.eval_every == 0 or it == b.iterations)


def calibrate(plan: list[PlannedRun]) -> dict:
    """Seconds per iteration of ppo and ecim, per evaluation and per run setup, at the plan's size."""
    from .evaluate import make_evaluator
    from .train import Trainer
    ref = plan[0].cfg
    out = {}
    with tempfile.TemporaryDirectory(prefix="ecim_calibrate_") as tmp:
        for v in ("ppo", "ecim"):  # the plan's settings (--set) kept, ECIM's from an ecim run if there is one
            ecim = None if v == "ppo" else next((r.cfg.ecim for r in plan if r.cfg.variant == "ecim"),
                                                C.variant_config(v))
            cfg = dataclasses.replace(ref, variant=v, seed=1, ecim=ecim)
            t0 = time.perf_counter()
            tr = Trainer(cfg, Path(tmp) / v)
            t1 = time.perf_counter()
            tr.iterate()
            t2 = time.perf_counter()
            tr.iterate()
            out[v] = time.perf_counter() - t2
            out.setdefault("setup", t1 - t0)
            if v == "ppo":
                t3 = time.perf_counter()
                make_evaluator()(tr)
                out["eval"] = time.perf_counter() - t3
    return out


def estimate(plan: list[PlannedRun], cal: dict) -> tuple[float, int, int]:
    """(seconds, iterations left, evaluations left) of the unfinished runs."""
    secs, its, evs = 0.0, 0, 0
    for r in plan:
        if r.status == "finished":
            continue
        b = r.cfg.resolved_budget()
        left, ev = b.iterations - r.done, _evals_left(r.done, b)
        secs += cal["setup"] + left * cal["ppo" if r.cfg.variant == "ppo" else "ecim"] + ev * cal["eval"]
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
              overrides=()) -> Path | None:
    """Plan, calibrate, train and report; the path of report.md (None if stopped early)."""
    from .report import build_report
    plan = make_plan(budget, variants, terrains, seeds, out, device, nthread, torch_threads, overrides)
    if overrides:
        echo(f"settings (--set): {' '.join(overrides)}")
    echo(describe(plan))
    if calibration and any(r.status != "finished" for r in plan):
        echo("calibrating: 2 iterations of ppo and ecim and one evaluation at this size ...")
        cal = calibrate(plan)
        secs, its, evs = estimate(plan, cal)
        echo(f"estimated wall time: {_hms(secs)} ({its:,} iterations and {evs} evaluations left; ppo "
             f"{cal['ppo']:.2f} s/it, ecim {cal['ecim']:.2f} s/it, evaluation {cal['eval']:.1f} s, "
             f"run setup {cal['setup']:.1f} s, on this machine)")
    if not run_plan(plan, progress, stop_after_runs, stop_after_iterations):
        echo("stopped before the plan was complete; run the same command again to resume")
        return None
    md = build_report(plan[0].out.parents[3])
    echo(f"report: {md}")
    return md


def add_arguments(p) -> None:
    """The options of `python -m ecim_ref reproduce` (and reproduce.sh)."""
    g = p.add_mutually_exclusive_group()
    for name in ("tiny", "paper", "smoke"):
        g.add_argument(f"--{name}", dest="budget", action="store_const", const=name, help=f"budget {name}")
    g.add_argument("--quick", dest="budget", action="store_const", const="tiny", help="for now: as --tiny")
    p.set_defaults(budget="standard")
    p.add_argument("--seeds", type=int, default=None, help=f"run seeds 1..N (default: {PLANS['standard']['seeds']}; "
                   f"{PLANS['paper']['seeds']} with --paper)")
    p.add_argument("--terrains", default=None, help="comma-separated (default: the paper's six)")
    p.add_argument("--variants", default=None, help=f"comma-separated (default: all of {', '.join(C.VARIANTS)})")
    p.add_argument("--device", default=None, help=f"torch device (default: {C.TrainConfig().device})")
    p.add_argument("--out", type=Path, default=None, help="default: results/<budget>")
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
        print(C.help_config())
        parser.exit()


def run(args) -> int:
    """`python -m ecim_ref reproduce`: 0 when the plan is complete and reported, 1 if stopped early."""
    md = reproduce(args.budget, args.variants, args.terrains, args.seeds, args.out, args.device,
                   not args.no_calibrate, not args.no_progress, nthread=args.nthread, torch_threads=args.torch_threads,
                   overrides=args.set)
    return 0 if md is not None else 1


main_args = run  # the name of earlier versions
