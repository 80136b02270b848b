"""Command line: `python -m ecim_ref COMMAND ...`, every COMMAND registered in the table COMMANDS.

A command is a module with `add_arguments(parser)` and `run(args) -> int`
(sweep, reproduce, play, export, gait, cut) or, where the module doing the work has no
command line of its own (train, evaluate, bench, audit, plot, report), an
adapter class here with the same two functions. Only the chosen command's
module is imported, so `report`, `plot` and `audit` start without torch or
MuJoCo. `train`, `sweep` and `reproduce` take every configuration field with
`--set NAME=VALUE` (`--help-config` lists them). Bad input (a wrong value, a
missing file, an unreadable checkpoint) prints one line `error: ...` on stderr
and exits 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path


# Adapters: the commands whose working module has no command line of its own.
# Each has the interface of a command module: add_arguments(parser), run(args) -> int.

class Train:
    """`train`: one run of train.train, its configuration from config.py's fields."""

    SHORTHANDS = ("variant", "terrain", "budget", "seed", "num_envs", "iterations", "nthread", "torch_threads",
                  "device", "engine")

    @staticmethod
    def add_arguments(p) -> None:
        from .arguments import add_cli_arguments, positive_int
        add_cli_arguments(p, Train.SHORTHANDS)
        from .run_folder import RESUME_HELP
        p.add_argument("--out", required=True, type=Path,
                       help="the run folder: new (holding nothing of a run), or a run's with --resume; one writer at a time "
                            "(OUT/writer.lock holds its pid and host; one left by a killed process is taken over "
                            "with a warning)")
        p.add_argument("--resume", action="store_true", help=RESUME_HELP)
        p.add_argument("--no-eval", action="store_true", help="skip the periodic evaluations")
        p.add_argument("--no-progress", action="store_true")
        p.add_argument("--keep-policy-at", type=positive_int, action="append", default=[], metavar="N",
                       help="also keep the slim policy at iteration N as OUT/policy_itN.pt (repeatable; for `cut`)")
        p.add_argument("--video-every", type=int, default=0, metavar="K",
                       help="also write a 4 s clip to OUT/videos/ at the evaluation at or after every K iterations")

    @staticmethod
    def run(args) -> int:
        from .arguments import config_from_args
        cfg = config_from_args(args, Train.SHORTHANDS)  # validated before torch and MuJoCo load
        from .evaluate import make_evaluator
        from .train import train
        ev = None if args.no_eval else make_evaluator(args.out)
        if args.video_every:
            from .media.video import video_evaluator
            ev = video_evaluator(ev, args.video_every)
        tr = train(cfg, args.out, resume=args.resume, progress=not args.no_progress, evaluator=ev,
                   keep_policy_at=tuple(args.keep_policy_at))
        print(f"done: {tr.iteration} iterations, {tr.env_steps} env steps -> {args.out}")
        return 0


class Evaluate:
    """`evaluate`: evaluate.evaluate_checkpoint over fixed commands."""

    @staticmethod
    def add_arguments(e) -> None:
        from .config import TrainConfig
        from .arguments import command_arg, engine_arguments, positive_float, positive_int
        e.add_argument("checkpoint", type=Path)
        e.add_argument("--terrain", default=None, help="default: the checkpoint's")
        e.add_argument("--command", type=command_arg, action="append",
                       help="vx,vy,yaw_rate (repeatable; write --command=-0.5,0,0 when it starts with a minus)")
        e.add_argument("--seconds", type=positive_float, default=20.0)
        e.add_argument("--robots", type=positive_int, default=1, help="robots per command")
        e.add_argument("--seed", type=int, default=0)
        e.add_argument("--nthread", type=int, default=TrainConfig().nthread)
        engine_arguments(e)
        e.add_argument("--json", type=Path, help="also write the results here (replaced if it exists; never a run's "
                                                  "own file)")

    @staticmethod
    def run(args) -> int:
        from .evaluate import evaluate_checkpoint
        from .run_folder import refuse_run_file
        if args.json:
            refuse_run_file(args.json, "--json")
        res = evaluate_checkpoint(args.checkpoint, args.terrain, args.command or [[1.0, 0.0, 0.0]], args.seconds,
                                  args.robots, args.seed, args.nthread, args.device, args.engine)
        for r in res:
            print(f"command vx={r['command'][0]:+.2f} vy={r['command'][1]:+.2f} yaw={r['command'][2]:+.2f}: "
                  f"distance {r['distance']:.2f} m in {args.seconds:g} s, mean |v - v_cmd| {r['vel_error']:.3f} m/s, "
                  f"mean |w - w_cmd| {r['yaw_error']:.3f} rad/s, falls {r['falls']}")
        if args.json:
            from .files import atomic_write_text
            atomic_write_text(args.json, json.dumps(res, indent=2) + "\n")
        return 0


class Bench:
    """`bench`: bench.py's figures, printed."""

    @staticmethod
    def add_arguments(b) -> None:
        from .config import TrainConfig
        from .arguments import engine_arguments, non_negative_float, positive_float, positive_int
        b.add_argument("what", choices=["env", "train", "learn", "actuator", "robust"])
        b.add_argument("--policy", type=Path, help="robust: the checkpoint.pt or policy.pt to push around")
        b.add_argument("--robots", type=positive_int, default=256, help="robust: robots (default 256)")
        b.add_argument("--seconds", type=positive_float, default=20.0, help="robust: seconds walked (default 20)")
        b.add_argument("--push-interval", type=non_negative_float, default=5.0,
                       help="robust: seconds between pushes (default 5; 0: no pushes)")
        b.add_argument("--level", type=int, default=None, help="robust: terrain row (default: the middle one)")
        b.add_argument("--json", type=Path, default=None, help="actuator, robust: also write the figures as JSON")
        b.add_argument("--terrain", default="flat")
        b.add_argument("--num-envs", type=int, default=1024)
        b.add_argument("--nthread", type=int, default=TrainConfig().nthread)
        b.add_argument("--torch-threads", type=positive_int, default=TrainConfig().torch_threads,
                       help="train, learn: torch's threads (default 2)")
        b.add_argument("--steps", type=int, default=200, help="policy steps timed (env)")
        b.add_argument("--iterations", type=int, default=3, help="iterations timed (train, learn)")
        b.add_argument("--like", type=Path, default=None, metavar="RUN",
                       help="train, learn: every variant with the configuration of the run in RUN (its config.json: "
                            "terrain, budget, settings), its variant replaced")
        b.add_argument("--budget", default=TrainConfig().budget)
        b.add_argument("--variants", default="ppo,ecim")
        b.add_argument("--plants", default="current",
                       help="train: current, pre (the robot before legged_gym's: config.PRE_PLANT) or current,pre")
        b.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="a setting: env.* (env), or a train setting for every variant (train), "
                            "e.g. ppo.actor_hidden=128,64,32")
        engine_arguments(b)

    @staticmethod
    def run(args) -> int:
        from .tools import bench
        from .engine import resolve_engine
        from .run_folder import refuse_run_file
        if args.json:
            refuse_run_file(args.json, "--json")
        engine = resolve_engine(args.engine, args.device)
        if args.what in ("actuator", "robust"):
            return Bench.run_plant(args)
        if args.what == "env":
            from .settings import apply_overrides, validate
            from .config import TrainConfig
            env_cfg = validate(apply_overrides(TrainConfig(), args.set)).env
            r = bench.bench_env(args.terrain, args.num_envs, args.nthread, args.steps, device=args.device,
                                engine=engine, cfg=env_cfg)
            print(f"terrain {r['terrain']}  N={r['num_envs']}  engine {r['engine']} on {r['device']}  "
                  f"T={r['nthread']}  sim_dt={r['sim_dt']:g}  decimation={r['decimation']}")
            law = " (the torque law inside the engine's step)" if r["fused_law"] else ""
            print(f"  environment : {r['env_steps_per_s']:10.0f} policy steps/s{law}")
            if "ref_env_steps_per_s" in r:
                print(f"  reference   : {r['ref_env_steps_per_s']:10.0f} policy steps/s (the torque law in torch, "
                      f"one engine call per substep; ratio to raw {r['ref_ratio']:.3f})")
            print(f"  raw {'Batch' if engine == 'batch' else 'engine'}  : {r['raw_policy_steps_per_s']:10.0f} "
                  f"policy steps/s ({r['raw_physics_steps_per_s']:.0f} physics steps/s)")
            print(f"  ratio env/raw: {r['ratio']:.3f}")
        elif args.what == "learn":
            rows = bench.profile_learn(args.variants.split(","), args.terrain, args.budget, args.iterations,
                                       args.nthread, args.torch_threads, args.num_envs, device=args.device,
                                       engine=engine, overrides=args.set, like=args.like)
            head = " | ".join(f"{r['variant']} wall | {r['variant']} cpu" for r in rows)
            print(f"seconds per iteration, median of {args.iterations} (wall clock; CPU of every thread), "
                  f"{rows[0]['num_envs']} x {rows[0]['num_steps']}, torch threads {rows[0]['torch_threads']}")
            print(f"| part | {head} |")
            print("|---|" + "---|" * (2 * len(rows)))
            for part, label in bench.LEARN_PARTS:
                cells = " | ".join(f"{r[part + '_wall']:.3f} | {r[part + '_cpu']:.3f}" for r in rows)
                name = "&nbsp;" * (len(label) - len(label.lstrip())) + label.strip()  # nesting, as markdown shows it
                print(f"| {name} | {cells} |")
        else:
            plants = tuple(p.strip() for p in args.plants.split(","))
            if not plants or any(p not in ("current", "pre") for p in plants):
                raise ValueError(f"--plants takes current, pre or both, got {args.plants!r}")
            rows = bench.bench_train(args.variants.split(","), args.terrain, args.budget, args.iterations,
                                     args.nthread, args.torch_threads, args.num_envs, device=args.device,
                                     engine=engine, overrides=args.set, plants=plants, like=args.like)
            print(f"| variant | plant | N x steps | collect s/it | learn s/it | total s/it | ratio to PPO ({plants[0]}) |")
            print("|---|---|---|---|---|---|---|")
            for r in rows:
                print(f"| {r['variant']} | {r['plant']} | {r['num_envs']} x {r['num_steps']} | {r['collect_s']:.2f} | "
                      f"{r['learn_s']:.2f} | {r['iteration_s']:.2f} | {r['ratio_to_ppo']:.3f} |")
        return 0


    @staticmethod
    def run_plant(args) -> int:
        """bench actuator | robust: the plant's figures (bench.bench_actuator, bench.bench_robustness)."""
        from .tools import bench
        from .config import TrainConfig
        from .settings import apply_overrides, validate
        if args.what == "actuator":
            r = bench.bench_actuator(validate(apply_overrides(TrainConfig(), args.set)).env)
            print(f"actuator kp {r['kp']:g}, kd {r['kd']:g}, lag {1000 * r['lag_s']:g} ms at dt {1000 * r['sim_dt']:g} ms "
                  "(the ANYdrive: stiffness 76-85 N m/rad, damping 3.8-5 N m s/rad, 45 % after 5 ms, all after ~20 ms, "
                  "rise 75-85 ms)")
            for f, x in r["frequency_response"].items():
                print(f"  {f}: stiffness {x['stiffness']:.1f} N m/rad, damping {x['damping']:.2f} N m s/rad")
            print(f"  lag: {r['lag']['after_5ms']:.0%} after 5 ms, {r['lag']['after_20ms']:.0%} after 20 ms")
            for a, joints in r["step_response"].items():
                print(f"  step 0.1 rad, {a}: " + ", ".join(f"{j} rise {1000 * x['rise_s']:.0f} ms (overshoot "
                                                        f"{x['overshoot']:.0%})" for j, x in joints.items()))
        else:
            if args.policy is None:
                raise ValueError("bench robust needs --policy")
            r = bench.bench_robustness(args.policy, args.terrain, args.robots, args.seconds,
                                       args.push_interval or None, args.level, nthread=args.nthread)
            pushes = (f"a push of up to {r['max_push_vel_xy']:g} m/s every {r['push_interval_s']:g} s"
                      if r["push_interval_s"] else "no pushes")
            print(f"{r['policy']} on {r['terrain']} row {r['level']}: {r['falls']} falls in {r['robot_episodes']:g} "
                  f"robot-episodes ({r['fall_rate']:.1%}); {r['robots']} robots x {r['seconds']:g} s, training "
                  f"commands, {pushes}")
            for c in r["fall_commands"]:
                print(f"  fell walking vx {c[0]:+.2f} m/s, vy {c[1]:+.2f} m/s, yaw rate {c[2]:+.2f} rad/s")
        if args.json:
            from .files import atomic_write_text
            atomic_write_text(args.json, json.dumps(r, indent=2) + "\n")
        return 0


class Audit:
    """`audit`: paper_audit.main (numpy only)."""

    @staticmethod
    def add_arguments(a) -> None:
        a.add_argument("--out", type=Path, help="write the Markdown report here (replaced if it exists)")

    @staticmethod
    def run(args) -> int:
        from .evidence.paper_audit import main as audit_main
        from .run_folder import refuse_run_file
        if args.out:
            refuse_run_file(args.out)
        return audit_main(["--out", str(args.out)] if args.out else [])


class Plot:
    """`plot`: plot.plot_run."""

    @staticmethod
    def add_arguments(pl) -> None:
        pl.add_argument("run_dir", type=Path)
        pl.add_argument("--out", type=Path, required=True, help="the PNG (replaced if it exists; never a run's own file)")
        pl.add_argument("--title", default=None)

    @staticmethod
    def run(args) -> int:
        from .evidence.plot import plot_run
        from .run_folder import refuse_run_file
        refuse_run_file(args.out)
        print(f"wrote {plot_run(args.run_dir, args.out, args.title)}")
        return 0


class Report:
    """`report`: report.build_report."""

    @staticmethod
    def add_arguments(r) -> None:
        from .arguments import positive_int
        r.add_argument("results", type=Path, nargs="+",
                       help="a folder holding runs/<variant>/<terrain>/seed<k>/; several are merged into one "
                            "report (a run in two of them is an error)")
        r.add_argument("--out", type=Path,
                       help="the report folder (default: RESULTS/report; required with several folders): a report "
                            "there is regenerated (report.md, tables/, figures/ replaced); a folder holding a run or "
                            "a runs/ folder is refused")
        r.add_argument("--r-star-fraction", type=float, default=0.9, help="R* = this x the best final return")
        r.add_argument("--final-evals", type=positive_int, default=3,
                       help="a run's final value = the mean of its last this many evaluations (default 3)")
        r.add_argument("--window", type=int, default=0, help="K of eq. (22), in evaluations; 0: 1")
        r.add_argument("--finished-only", action="store_true",
                       help="analyse finished runs only (as reproduce.sh --quick does); name the others")

    @staticmethod
    def run(args) -> int:
        from .evidence.report import build_report
        results = args.results[0] if len(args.results) == 1 else args.results
        print(build_report(results, args.out, args.r_star_fraction, args.final_evals, args.window or None,
                           finished_only=args.finished_only))
        return 0


COMMANDS = {
    "train": (Train, "train one variant on one terrain"),
    "evaluate": (Evaluate, "run a checkpoint's deterministic policy"),
    "bench": (Bench, "benchmarks that print their figures"),
    "audit": (Audit, "recompute the paper's derived numbers from its own tables"),
    "sweep": ("ecim_ref.evidence.sweep", "grid search over configuration fields, ranked by evaluation reward (Sec. 3.4)"),
    "plot": (Plot, "draw one run's learning curve as a PNG"),
    "report": (Report, "the paper's Tables 2-9 and Figs. 5-9 from a results directory"),
    "reproduce": ("ecim_ref.evidence.reproduce", "train variants x terrains x seeds, then report"),
    "publish": ("ecim_ref.evidence.publish", "write evidence/REPORT.md and README's results block from the "
                "committed runs"),
    "play": ("ecim_ref.media.play", "render a checkpoint's policy walking to a video"),
    "export": ("ecim_ref.media.export", "export a checkpoint's actor (TorchScript or ONNX)"),
    "cut": ("ecim_ref.evidence.cut", "a run's first N iterations as the run folder of N (its policy kept with --keep-policy-at N)"),
    "gait": ("ecim_ref.media.gait", "a policy's gait in numbers: base height, stance, duty, touch-downs, slip, foot pairing"),
}
"""Every subcommand: name -> (module exposing add_arguments(parser) and run(args) -> int,
or an adapter class above with the same two functions; one-line help)."""


class CommandUnavailable(Exception):
    """A registered command whose module cannot be imported or lacks the interface."""


def load_command(name: str):
    """The object with add_arguments and run of command `name` (its module imported now)."""
    target = COMMANDS[name][0]
    if not isinstance(target, str):
        return target
    try:
        mod = importlib.import_module(target)
    except ModuleNotFoundError as e:
        if e.name == target:
            raise CommandUnavailable(f"command {name!r} is not available: module {target} is missing") from None
        raise CommandUnavailable(f"command {name!r} needs the Python package {e.name!r}, which is not installed"
                                 ) from None
    missing = [f for f in ("add_arguments", "run") if not callable(getattr(mod, f, None))]
    if missing:
        raise CommandUnavailable(f"command {name!r}: module {target} has no {' or '.join(missing)}()")
    return mod


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser; only the command named in argv (if any) gets its options, so
    that parsing imports no other command's module."""
    argv = sys.argv[1:] if argv is None else list(argv)
    from .arguments import OneLineParser
    p = OneLineParser(prog="python -m ecim_ref",
                                description="ECIM's reference implementation on a vectorised MuJoCo ANYmal C; "
                                            "`python -m ecim_ref COMMAND --help` for a command's options.")
    sub = p.add_subparsers(dest="cmd", required=True, metavar="{" + ",".join(COMMANDS) + "}")
    chosen = argv[0] if argv and not argv[0].startswith("-") else None
    for name, (_, help_) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_, description=help_)
        if name == chosen:
            load_command(name).add_arguments(sp)
    return p


EXTRAS = {"matplotlib": "report", "PIL": "video", "imageio": "video", "imageio_ffmpeg": "video", "onnx": "export",
          "onnxruntime": "export", "onnxscript": "export", "rsl_rl": "rsl_rl", "tensordict": "rsl_rl",
          "mujoco_warp": "gpu", "warp": "gpu"}
"""The packages outside the reference's four (numpy, torch, mujoco, tqdm) that a command may import, and the
extra of pyproject.toml that installs each: a command that lacks one says which, in one line."""


def _user_errors() -> tuple:
    """The exceptions that mean bad input: one line, exit 2."""
    from .run_folder import CheckpointError  # light: no torch
    return (ValueError, FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError, CheckpointError)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser(argv).parse_args(argv)
        return load_command(args.cmd).run(args)
    except CommandUnavailable as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as e:
        package = (e.name or "").split(".")[0]
        if package not in EXTRAS:
            raise
        print(f"error: this needs the Python package {package!r}: pip install -e '.[{EXTRAS[package]}]'",
              file=sys.stderr)
        return 2
    except Exception as e:
        if isinstance(e, _user_errors()):
            print(f"error: {str(e).splitlines()[0] if str(e) else type(e).__name__}", file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
