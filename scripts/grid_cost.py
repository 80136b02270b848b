"""What legged_gym's terrain grid costs against the grid before it: model memory and a training iteration.

    python scripts/grid_cost.py [--terrain stairs_up] [--iterations 8] [--robots 1024] [--json FILE]

Two trainers of one run's configuration (PPO, seed 1, the evidence set's 128-64-32 networks, the standard
budget's robots and steps) live in one process, one on the grid before (config.OLD_GRID: 10 x 4 tiles of 8 m
inside 5 m) and one on today's default (legged_gym's 10 x 20 inside 25 m), and train in alternating
iterations, so a machine that slows down slows both alike. Their first iteration (which builds the height
scan's table) is timed apart; the others give the median wall and CPU seconds per iteration (collection and
update, `Trainer.iterate`), the CPU seconds of all of them and the ratios new / old, also per round (the two
trainers' iterations one after the other). CPU seconds are the process's own, so they are the figure to read
on a machine shared with other work, where the wall seconds measure the other work. Memory: the compiled MjModel's size (mj_sizeModel), the
height scan's table of triangle planes (float32), the terrain's height samples and the growth of the
resident memory of a fresh process of its own while the trainer is built and runs its first iteration (after
a small warm-up trainer has loaded the libraries); and the seconds to build an evaluation's environment
(8 robots; the periodic evaluation builds one every 50 iterations). Not part of the paper.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def rss_mb() -> float:
    """This process's resident memory now, MB (/proc/self/status; NaN where there is none)."""
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def main(argv=None) -> int:
    import mujoco
    import torch
    from ecim_ref import config as C
    from ecim_ref import settings as S
    from ecim_ref.arguments import OneLineParser, positive_int
    from ecim_ref.env import AnymalEnv
    from ecim_ref.run_folder import cpu_clock
    from ecim_ref.train import Trainer
    p = OneLineParser(prog="grid_cost.py", description=__doc__.split("\n")[0])
    p.add_argument("--terrain", choices=[t for t in C.TERRAINS if t != "flat"], default="stairs_up")
    p.add_argument("--iterations", type=positive_int, default=8, help="iterations of each trainer (>= 2)")
    p.add_argument("--robots", type=positive_int, default=1024)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--rss", choices=("old", "new"), default=None, help=argparse.SUPPRESS)  # one grid's memory, alone
    a = p.parse_args(argv)
    if a.iterations < 2:
        p.error(f"--iterations must be at least 2 (the first is timed apart), got {a.iterations}")
    if a.json is not None and not a.json.parent.is_dir():
        p.error(f"--json: no folder {a.json.parent}")
    base = ["ppo.actor_hidden=128,64,32", "ppo.critic_hidden=128,64,32", f"num_envs={a.robots}"]
    grids = {"old": list(C.OLD_GRID), "new": []}
    out, trainers = {}, {}
    tmp = tempfile.TemporaryDirectory(prefix="grid_cost_")
    warm = Trainer(S.apply_overrides(C.TrainConfig(terrain="flat", seed=1), base[:2] + ["num_envs=8"]),
                   Path(tmp.name) / "warm-up")
    warm.iterate()  # the libraries' own first-use memory and time, before anything is measured
    del warm
    if a.rss is not None:
        r0 = rss_mb()
        tr = Trainer(S.apply_overrides(C.TrainConfig(variant="ppo", terrain=a.terrain, seed=1),
                                       base + grids[a.rss]), Path(tmp.name) / a.rss)
        tr.iterate()
        print(json.dumps(dict(rss_growth_mb=rss_mb() - r0)))
        return 0
    for g in grids:  # each grid's resident memory in a process of its own
        args = [sys.executable, __file__, "--rss", g, "--terrain", a.terrain, "--robots", str(a.robots)]
        done = subprocess.run(args, capture_output=True, text=True, check=True)
        out[g] = json.loads(done.stdout.strip().splitlines()[-1])
    for g, sets in grids.items():
        cfg = S.apply_overrides(C.TrainConfig(variant="ppo", terrain=a.terrain, seed=1), base + sets)
        S.validate(cfg)
        t0 = time.perf_counter()
        tr = Trainer(cfg, Path(tmp.name) / g)
        build = time.perf_counter() - t0
        t = tr.env.terrain
        out[g].update(grid=f"{cfg.env.num_rows} x {cfg.env.num_cols} tiles of {cfg.env.tile_size:g} m inside "
                           f"{cfg.env.border:g} m", samples=list(t.heights.shape),
                      model_mb=mujoco.mj_sizeModel(tr.env.model) / 2**20, heights_mb=t.heights.nbytes / 2**20,
                      trainer_build_s=build, wall_s=[], cpu_s=[])
        trainers[g] = tr
    for i in range(a.iterations):
        for g, tr in trainers.items():
            c0, _ = cpu_clock()
            t0 = time.perf_counter()
            tr.iterate()
            wall, cpu = time.perf_counter() - t0, cpu_clock()[0] - c0
            if i == 0:
                planes = tr.env.terrain._torch_planes
                out[g].update(first_wall_s=wall, first_cpu_s=cpu,
                              scan_table_mb=sum(v.numel() * v.element_size() for v in planes.values()) / 2**20)
            else:
                out[g]["wall_s"].append(wall)
                out[g]["cpu_s"].append(cpu)
    for g, sets in grids.items():
        cfg = S.apply_overrides(C.TrainConfig(terrain=a.terrain), sets)
        t0 = time.perf_counter()
        env = AnymalEnv(a.terrain, 8, seed=1, cfg=cfg.env)
        env.reset()
        env.step(torch.zeros(8, 12))
        out[g]["eval_env_s"] = time.perf_counter() - t0
        out[g]["median_wall_s"] = statistics.median(out[g]["wall_s"])
        out[g]["median_cpu_s"] = statistics.median(out[g]["cpu_s"])
    tmp.cleanup()
    o, n = out["old"], out["new"]
    print(f"`python scripts/grid_cost.py --terrain {a.terrain} --iterations {a.iterations} --robots {a.robots}`: "
          f"PPO, {a.robots} robots x 24 steps, {a.iterations - 1} timed iterations each, alternating\n")
    print("| | grid before | legged_gym's grid | new / old |")
    print("|---|---|---|---|")
    rows = [("grid", o["grid"], n["grid"], ""),
            ("height samples", "x".join(map(str, o["samples"])), "x".join(map(str, n["samples"])), "")]
    for key, label, fmt in (("model_mb", "MjModel (mj_sizeModel), MB", "{:.1f}"),
                            ("heights_mb", "height samples (float32), MB", "{:.1f}"),
                            ("scan_table_mb", "height scan's plane table, MB", "{:.1f}"),
                            ("rss_growth_mb", "resident memory of a trainer (own process), MB", "{:.0f}"),
                            ("trainer_build_s", "building a trainer, s", "{:.2f}"),
                            ("first_wall_s", "first iteration, wall s", "{:.2f}"),
                            ("median_wall_s", "iteration, median wall s", "{:.2f}"),
                            ("median_cpu_s", "iteration, median CPU s", "{:.2f}"),
                            ("eval_env_s", "an evaluation's environment (8 robots), s", "{:.2f}")):
        rows.append((label, fmt.format(o[key]), fmt.format(n[key]), f"{n[key] / o[key]:.3f}"))
    paired = [b / a_ for a_, b in zip(o["cpu_s"], n["cpu_s"])]  # the two trainers' iterations of one round
    rows += [("CPU s of all timed iterations", f"{sum(o['cpu_s']):.1f}", f"{sum(n['cpu_s']):.1f}",
              f"{sum(n['cpu_s']) / sum(o['cpu_s']):.3f}"),
             ("CPU ratio of one round, median (min..max)", "", "",
              f"{statistics.median(paired):.3f} ({min(paired):.2f}..{max(paired):.2f})")]
    for r in rows:
        print("| " + " | ".join(r) + " |")
    if a.json is not None:
        a.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
