"""Command line: `python -m ecim_ref {train,evaluate,bench,audit,sweep,plot,report,reproduce} ...`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _floats(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")
    if len(vals) != 3:
        raise argparse.ArgumentTypeError(f"expected vx,vy,yaw_rate, got {text!r}")
    return vals


def build_parser() -> argparse.ArgumentParser:
    from .config import BUDGETS, VARIANTS
    p = argparse.ArgumentParser(prog="python -m ecim_ref", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True, metavar="{train,evaluate,bench,audit,sweep,plot,report,reproduce}")

    t = sub.add_parser("train", help="train one variant on one terrain")
    t.add_argument("--variant", default="ppo", help=f"one of {', '.join(VARIANTS)}")
    t.add_argument("--terrain", default="flat")
    t.add_argument("--budget", default="standard", help=f"one of {', '.join(BUDGETS)}")
    t.add_argument("--seed", type=int, default=1)
    t.add_argument("--out", required=True, type=Path)
    t.add_argument("--num-envs", type=int, default=0)
    t.add_argument("--iterations", type=int, default=0)
    t.add_argument("--nthread", type=int, default=2)
    t.add_argument("--torch-threads", type=int, default=2)
    t.add_argument("--device", default="cpu")
    t.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    t.add_argument("--no-eval", action="store_true", help="skip the periodic evaluations")
    t.add_argument("--no-progress", action="store_true")

    e = sub.add_parser("evaluate", help="run a checkpoint's deterministic policy")
    e.add_argument("checkpoint", type=Path)
    e.add_argument("--terrain", default=None, help="default: the checkpoint's")
    e.add_argument("--command", type=_floats, action="append", help="vx,vy,yaw_rate (repeatable; write --command=-0.5,0,0 when it starts with a minus)")
    e.add_argument("--seconds", type=float, default=20.0)
    e.add_argument("--robots", type=int, default=1, help="robots per command")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--nthread", type=int, default=2)
    e.add_argument("--json", type=Path, help="also write the results here")

    b = sub.add_parser("bench", help="benchmarks that print their figures")
    b.add_argument("what", choices=["env", "train"])
    b.add_argument("--terrain", default="flat")
    b.add_argument("--num-envs", type=int, default=1024)
    b.add_argument("--nthread", type=int, default=2)
    b.add_argument("--steps", type=int, default=200, help="policy steps timed (env)")
    b.add_argument("--iterations", type=int, default=3, help="iterations timed (train)")
    b.add_argument("--budget", default="standard")
    b.add_argument("--variants", default="ppo,ecim")

    a = sub.add_parser("audit", help="recompute the paper's derived numbers from its own tables")
    a.add_argument("--out", type=Path)

    pl = sub.add_parser("plot", help="draw one run's learning curve as a PNG")
    pl.add_argument("run_dir", type=Path)
    pl.add_argument("--out", type=Path, required=True)
    pl.add_argument("--title", default=None)

    s = sub.add_parser("sweep", help="grid search over ECIM's unpublished hyper-parameters (Sec. 3.4)")
    s.add_argument("--terrain", default="rough")
    s.add_argument("--budget", default="quick")
    s.add_argument("--iterations", type=int, default=0)
    s.add_argument("--num-envs", type=int, default=0)
    s.add_argument("--seed", type=int, default=1)
    s.add_argument("--grid", action="append", default=[],
                   help="NAME=V1,V2,... for beta_max, tau, eta (all three etas), lambda (both), sigma; repeatable")
    s.add_argument("--out", type=Path, required=True)
    s.add_argument("--nthread", type=int, default=2)
    s.add_argument("--torch-threads", type=int, default=2)

    r = sub.add_parser("report", help="the paper's Tables 2-9 and Figs. 5-9 from a results directory")
    r.add_argument("results", type=Path, help="a folder holding runs/<variant>/<terrain>/seed<k>/")
    r.add_argument("--out", type=Path, help="default: RESULTS/report")
    r.add_argument("--r-star-fraction", type=float, default=0.9, help="R* = this x the best final return")
    r.add_argument("--final-fraction", type=float, default=0.1, help="final return = mean over this last share")
    r.add_argument("--window", type=int, default=0, help="K of eq. (22); 0: iterations // 20")

    from .reproduce import add_arguments as reproduce_arguments
    reproduce_arguments(sub.add_parser("reproduce", help="train variants x terrains x seeds, then report"))
    return p


def cmd_train(args) -> int:
    from . import config as C
    from .train import train
    from .evaluate import make_evaluator
    cfg = C.TrainConfig(variant=args.variant, terrain=args.terrain, budget=args.budget, seed=args.seed,
                        num_envs=args.num_envs, iterations=args.iterations, nthread=args.nthread,
                        torch_threads=args.torch_threads, device=args.device)
    C.variant_config(cfg.variant)  # validates the name
    cfg.resolved_budget()
    ev = None if args.no_eval else make_evaluator(args.out)
    tr = train(cfg, args.out, resume=args.resume, progress=not args.no_progress, evaluator=ev)
    print(f"done: {tr.iteration} iterations, {tr.env_steps} env steps -> {args.out}")
    return 0


def cmd_evaluate(args) -> int:
    from .evaluate import evaluate_checkpoint
    res = evaluate_checkpoint(args.checkpoint, args.terrain, args.command or [[1.0, 0.0, 0.0]], args.seconds,
                              args.robots, args.seed, args.nthread)
    for r in res:
        print(f"command vx={r['command'][0]:+.2f} vy={r['command'][1]:+.2f} yaw={r['command'][2]:+.2f}: "
              f"distance {r['distance']:.2f} m in {args.seconds:g} s, mean |v - v_cmd| {r['vel_error']:.3f} m/s, "
              f"mean |w - w_cmd| {r['yaw_error']:.3f} rad/s, falls {r['falls']}")
    if args.json:
        from .train import atomic_write_text
        atomic_write_text(args.json, json.dumps(res, indent=2) + "\n")
    return 0


def cmd_bench(args) -> int:
    from . import bench
    if args.what == "env":
        r = bench.bench_env(args.terrain, args.num_envs, args.nthread, args.steps)
        print(f"terrain {r['terrain']}  N={r['num_envs']}  T={r['nthread']}  decimation={r['decimation']}")
        print(f"  environment : {r['env_steps_per_s']:10.0f} policy steps/s")
        print(f"  raw Batch   : {r['raw_policy_steps_per_s']:10.0f} policy steps/s "
              f"({r['raw_physics_steps_per_s']:.0f} physics steps/s)")
        print(f"  ratio env/raw: {r['ratio']:.3f}")
    else:
        rows = bench.bench_train(args.variants.split(","), args.terrain, args.budget, args.iterations,
                                 args.nthread, 2, args.num_envs)
        print("| variant | N x steps | collect s/it | learn s/it | total s/it | ratio to PPO |")
        print("|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['variant']} | {r['num_envs']} x {r['num_steps']} | {r['collect_s']:.2f} | "
                  f"{r['learn_s']:.2f} | {r['iteration_s']:.2f} | {r['ratio_to_ppo']:.3f} |")
    return 0


def cmd_audit(args) -> int:
    from .paper_audit import main as audit_main
    return audit_main(["--out", str(args.out)] if args.out else [])


def cmd_plot(args) -> int:
    from .plot import plot_run
    print(f"wrote {plot_run(args.run_dir, args.out, args.title)}")
    return 0


def cmd_sweep(args) -> int:
    from .sweep import run_sweep
    run_sweep(args)
    return 0


def cmd_report(args) -> int:
    from .report import build_report
    print(build_report(args.results, args.out, args.r_star_fraction, args.final_fraction, args.window or None))
    return 0


def cmd_reproduce(args) -> int:
    from .reproduce import main_args
    return main_args(args)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from .train import CheckpointError
    try:
        return {"train": cmd_train, "evaluate": cmd_evaluate, "bench": cmd_bench, "audit": cmd_audit,
                "sweep": cmd_sweep, "plot": cmd_plot, "report": cmd_report, "reproduce": cmd_reproduce}[args.cmd](args)
    except (ValueError, CheckpointError, FileNotFoundError, PermissionError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
