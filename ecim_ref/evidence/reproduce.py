"""`bash reproduce.sh [--standard | --tiny | --paper | --smoke] ...`: train a
plan of runs (`plan.py`: variants x terrains x seeds), resumably, then write
the report; `bash reproduce.sh --quick` serves the committed evidence instead
(serve.py).

Paper section
-------------
Sec. 4.1 (protocol: 2048 robots, 2000 iterations, evaluation every 50, six
terrains) and Sec. 4.4 (five variants). The plans are `plan.py`'s, the report
`report.py`'s.

What the paper leaves open and what we chose
--------------------------------------------
* Training a plan: every unfinished run in plan order; a partial run resumes
  from its checkpoint (train(..., resume=True)), bit-identical to an
  uninterrupted one, so an interrupted (even killed) reproduce gives the same
  report. Each run folder follows `train --resume`'s rules (train.open_folder:
  the same run continued, anything else refused, every folder checked before
  any training; one writer per folder), so two reproduce commands on one OUT
  never train one run together. The report covers every run under OUT/runs,
  also runs of other plans, and is regenerated (OUT/report replaced) each time.
* Calibration: on every terrain with an unfinished run, two iterations of
  `ppo` and `ecim` at the run's size in a temporary folder (the second one
  timed) and one evaluation, extrapolated to that terrain's unfinished
  iterations and evaluations (`ecim` for every ablation). A rough figure: it
  ignores curriculum and episode-length effects.
* Progress: one tqdm bar over the plan's iterations, advanced after every
  iteration through train()'s `on_iteration` hook; the per-run bars are off.
* Errors: bad input (an unknown option, name or value, a results folder with
  a run of another configuration) is one line `error: ...` on stderr and exit
  status 2 (`main`, which reproduce.sh calls), raised before anything is
  written.

References
----------
Gong et al., ECIM paper, Sec. 4.1 and 4.4; Rudin et al., CoRL 2021.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

from .. import config as C
from .. import settings as S
from .plan import EVIDENCE_DIR, PLANS, PlannedRun, describe, make_plan, plan_commands, plan_of, refresh_status, summary


def _evals_left(done: int, b: C.Budget) -> int:
    return sum(1 for it in range(done + 1, b.iterations + 1) if it % b.eval_every == 0 or it == b.iterations)


def calibrate(plan: list[PlannedRun]) -> dict:
    """terrain -> seconds per iteration of ppo and ecim, per evaluation and per run setup, at the plan's
    size, for each terrain with an unfinished run (rough ground's collection is slower than flat's)."""
    from ..evaluate import make_evaluator
    from ..train import Trainer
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
    from ..evaluate import make_evaluator
    from ..train import open_folder, train
    for r in plan:  # every folder's refusal (train's rules) before any run trains
        if r.status != "finished":
            open_folder(r.cfg, r.out, resume=True)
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
                       on_iteration=advance, keep_policy_at=r.keep_policy_at)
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
    for name, what in (("standard", f"the evidence set (default): {summary('standard')}"),
                       ("tiny", "5 variants x the paper's 6 terrains at 128 robots x 24 steps x 12 iterations"),
                       ("paper", "5 variants x 6 terrains x 3 seeds at the paper's 2048 x 24 x 2000"),
                       ("smoke", "seconds: ppo, ecim x flat, rough at 8 robots x 8 steps x 3 iterations (tests)")):
        g.add_argument(f"--{name}", dest="budget", action="store_const", const=name, help=what)
    p.set_defaults(budget="standard")
    p.add_argument("--quick", action="store_true",
                   help="train nothing: serve the plan's committed runs (default: the evidence set in evidence/): "
                        "the report, a fresh evaluation and the gait of the final policies of seed 1 and a provenance "
                        "re-run of the first iterations of one run per variant and of one off flat ground")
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
    p.add_argument("--out", type=Path, default=None,
                   help="default: results/<budget>; results/quick with --quick. Its runs (OUT/runs/...) are continued "
                        "where they stopped or, holding another configuration, refused; OUT/report is regenerated")
    p.add_argument("--evidence", type=Path, default=None,
                   help="with --quick: the folder holding runs/ (default: evidence/ for the standard plan, else "
                        "results/<budget>)")
    p.add_argument("--check-iterations", type=int, default=None, metavar="K",
                   help="with --quick: iterations the provenance check re-runs (default: 5; 0: no check)")
    p.add_argument("--eval-seed", type=int, default=None,
                   help="with --quick: seed of the fresh evaluations (default: 31415926)")
    p.add_argument("--fresh-seeds", type=int, default=None, metavar="N",
                   help="with --quick: evaluate anew, and measure the gait of, the final policies of seeds 1..N of "
                        "every variant and terrain (default: 1, a sample; 0: none)")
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


QUICK_ONLY = ("evidence", "check_iterations", "eval_seed", "fresh_seeds")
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
        k = S.CHECK_ITERATIONS if args.check_iterations is None else args.check_iterations
        seed = S.FRESH_EVAL_SEED if args.eval_seed is None else args.eval_seed
        fresh = S.FRESH_SEEDS if args.fresh_seeds is None else args.fresh_seeds
        md = S.serve(plan, args.out, k, seed, optional=plan_of(args.budget).optional, fresh_seeds=fresh)
        paper = EVIDENCE_DIR / "paper"
        if args.budget == "standard" and args.evidence is None and (paper / "runs").is_dir():
            # the paper budget's set beside the evidence set: its own report, provenance and fresh evaluations
            pplan = make_plan("paper", args.variants, args.terrains, args.seeds, paper, args.device,
                              args.nthread, args.torch_threads, args.set, args.engine)
            S.serve(pplan, md.parents[1] / "paper", k, seed, optional=plan_of("paper").optional, fresh_seeds=fresh)
        return 0
    given = [f"--{k.replace('_', '-')}" for k in QUICK_ONLY if getattr(args, k, None) is not None]
    if given:
        raise ValueError(f"{', '.join(given)}: only with --quick")
    md = reproduce(args.budget, args.variants, args.terrains, args.seeds, args.out, args.device,
                   not args.no_calibrate, not args.no_progress, nthread=args.nthread, torch_threads=args.torch_threads,
                   overrides=args.set, engine=args.engine)
    return 0 if md is not None else 1



def main(argv=None) -> int:
    """reproduce.sh: `run` with one-line errors (exit 2) for bad input, no traceback."""
    from ..arguments import OneLineParser
    p = OneLineParser(prog="reproduce.sh", description="Train a plan of runs (variants x terrains x seeds), "
                       "resumably, then write the report; --quick serves the committed evidence instead.")
    add_arguments(p)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    from ..run_folder import CheckpointError
    errors = (ValueError, FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError, CheckpointError)
    try:
        return run(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        if not isinstance(e, errors):
            raise
        print(f"error: {str(e).splitlines()[0] if str(e) else type(e).__name__}", file=sys.stderr)
        return 2
