"""How a run's falls, distance and gait change with its training budget: checkpoints of one long run.

    python scripts/budget_study.py RUN CHECKPOINT... [--robots 128] [--seconds 20] [--json FILE]

RUN is a run folder (config.json, metrics.csv, eval.csv); each CHECKPOINT a checkpoint.pt or policy.pt of
that run at some iteration. Per checkpoint: its iteration and env steps, the share of training episodes
that ended in a fall over the 50 iterations before it (metrics.csv: episodes per iteration against the
time-outs that 1024 robots x 24 steps of 1000-step episodes give), the fixed-row evaluation at that
iteration (eval.csv: reward, distance, falls), and `bench.bench_robustness` on flat ground with the
training commands alone and with a push every 5 s (the same seed for every checkpoint, so the robots walk
the same commands); with --gait also the gait at 1 m/s (`gait`: roll, slip, contacts by geometry).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from ecim_ref.files import read_csv as _rows  # noqa: E402



def training_fall_share(metrics: list[dict], iteration: int, cfg: dict, window: int = 50) -> float:
    """Share of the training episodes over the `window` iterations up to `iteration` that ended in a fall."""
    b = cfg["resolved_budget"]
    steps_per_episode = cfg["env"]["episode_length_s"] / (cfg["env"]["sim_dt"] * cfg["env"]["decimation"])
    time_outs = b["num_envs"] * b["num_steps"] / steps_per_episode  # per iteration, when no robot falls
    rows = [r for r in metrics if iteration - window < int(r["iteration"]) <= iteration]
    episodes = sum(float(r["episodes"]) for r in rows) / max(1, len(rows))
    return max(0.0, (episodes - time_outs) / episodes) if episodes else float("nan")


def main(argv=None) -> int:
    from ecim_ref.arguments import OneLineParser, positive_float, positive_int
    from ecim_ref.run_folder import CheckpointError, load_checkpoint
    from ecim_ref.tools import bench
    p = OneLineParser(prog="budget_study.py", description=__doc__.split("\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("checkpoints", type=Path, nargs="+")
    p.add_argument("--robots", type=positive_int, default=128)
    p.add_argument("--seconds", type=positive_float, default=20.0)
    p.add_argument("--gait", action="store_true", help="also the gait at 1 m/s (roll, slip, contacts)")
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args(argv)
    for f in ("config.json", "metrics.csv", "eval.csv"):
        if not (a.run / f).is_file():
            p.error(f"run: no {f} in {a.run}")
    cfg = json.loads((a.run / "config.json").read_text())
    metrics, evals = _rows(a.run / "metrics.csv"), {int(r["iteration"]): r for r in _rows(a.run / "eval.csv")}
    out = []
    for ck in a.checkpoints:
        try:
            it = int(load_checkpoint(ck)["iteration"])
        except CheckpointError as e:
            p.error(f"checkpoints: {e}")
        ev = evals.get(it, {})
        row = dict(checkpoint=str(ck), iteration=it,
                   env_steps=it * cfg["resolved_budget"]["num_envs"] * cfg["resolved_budget"]["num_steps"],
                   training_fall_share=training_fall_share(metrics, it, cfg),
                   eval_reward=float(ev.get("reward", "nan")), eval_distance=float(ev.get("distance", "nan")),
                   eval_falls=float(ev.get("falls", "nan")))
        for name, push in (("commands", None), ("pushes", 5.0)):
            r = bench.bench_robustness(ck, "flat", a.robots, a.seconds, push_interval_s=push)
            fast = sum((vx * vx + vy * vy) ** 0.5 >= 0.8 for vx, vy, _ in r["fall_commands"])
            row |= {f"falls_{name}": r["fall_rate"], f"falls_{name}_n": r["falls"],
                    f"falls_{name}_fast": fast, "robot_episodes": r["robot_episodes"]}
        if a.gait:
            from ecim_ref.media import gait
            s = gait.summary(gait.measure_policy(ck, command=(1.0, 0.0, 0.0))[0])
            row |= {f"gait_{k}": v for k, v in s.items()}
        out.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
    print(f"`python scripts/budget_study.py {a.run} ... --robots {a.robots} --seconds {a.seconds:g}`: {a.robots} "
          f"robots x {a.seconds:g} s per cell on flat ground, training commands, a push of up to 1 m/s every 5 s "
          "or none\n")
    gait_cols = " mean roll [deg] | median slip per stance [cm] | most contacts/s | most after gaps <= 20 ms, 1 mm up |"
    print("| iteration | env steps | training episodes ending in a fall (50 its) | evaluation reward | distance [m] "
          "| evaluation falls | falls, commands only | falls, with pushes | of them at >= 0.8 m/s |"
          + (gait_cols if a.gait else ""))
    print("|---|---|---|---|---|---|---|---|---|" + ("---|---|---|---|" if a.gait else ""))
    for r in out:
        g = (f" {r['gait_roll_deg']:.1f} | {100 * r['gait_slip_per_stance_m']:.1f} | {r['gait_contacts_per_s']:.1f} | "
             f"{r['gait_lift_short_gap_share']:.0%} |") if a.gait else ""
        print(f"| {r['iteration']} | {r['env_steps'] / 1e6:.1f}M | {r['training_fall_share']:.1%} | "
              f"{r['eval_reward']:.2f} | {r['eval_distance']:.2f} | {r['eval_falls']:g} | "
              f"{r['falls_commands_n']} = {r['falls_commands']:.1%} | {r['falls_pushes_n']} = {r['falls_pushes']:.1%} | "
              f"{r['falls_commands_fast'] + r['falls_pushes_fast']} of {r['falls_commands_n'] + r['falls_pushes_n']} |"
              + g)
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
