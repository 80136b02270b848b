"""What a policy step costs with each of several policies walking, on one terrain row, in one process.

    python scripts/policy_cost.py POLICY [POLICY ...] --terrain stairs_up --row 6 [--robots 1024]
                                  [--steps 40] [--rounds 3]

Two runs' timing.csv compare only if the machine ran at the same speed for both; this compares the
policies themselves on one machine at one time. `--robots` robots walk each policy's deterministic
action at row `--row` of `--terrain` with its run's training conditions but no pushes; the seconds
per policy step (physics, task and policy, after 10 untimed steps) are timed in `--rounds`
alternating rounds, and the fastest round of each policy is kept beside every round's figure.
"""
from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    import torch
    from ecim_ref.arguments import OneLineParser, positive_int
    from ecim_ref.config import TERRAINS
    from ecim_ref.env import AnymalEnv
    from ecim_ref.evaluate import load_policy
    from ecim_ref.media.video import env_config_of
    p = OneLineParser(prog="policy_cost.py", description=__doc__.split("\n")[0])
    p.add_argument("policies", type=Path, nargs="+", metavar="POLICY")
    p.add_argument("--terrain", choices=TERRAINS, required=True)
    p.add_argument("--row", type=int, default=0)
    p.add_argument("--robots", type=positive_int, default=1024)
    p.add_argument("--steps", type=positive_int, default=40)
    p.add_argument("--rounds", type=positive_int, default=3)
    a = p.parse_args(argv)
    for f in a.policies:
        if not f.is_file():
            p.error(f"POLICY: no file {f}")
    loaded = [load_policy(f) for f in a.policies]
    cfgs = [dataclasses.replace(env_config_of(saved), push_robots=False) for _, saved in loaded]
    if not all(0 <= a.row < c.num_rows for c in cfgs):
        p.error(f"--row must be in 0..{min(c.num_rows for c in cfgs) - 1}, got {a.row}")
    torch.set_num_threads(2)
    times: list[list[float]] = [[] for _ in loaded]
    for _ in range(a.rounds):
        for k, ((ac, _), cfg) in enumerate(zip(loaded, cfgs)):
            env = AnymalEnv(a.terrain, a.robots, seed=0, nthread=2, cfg=cfg)
            env.set_levels(a.row)
            obs = env.reset()
            with torch.no_grad():
                for _ in range(10):
                    obs, *_ = env.step(ac.act_inference(obs))
                t0 = time.perf_counter()
                for _ in range(a.steps):
                    obs, *_ = env.step(ac.act_inference(obs))
            times[k].append((time.perf_counter() - t0) / a.steps)
    print(f"{a.terrain}, row {a.row}, {a.robots} robots, {a.steps} steps a round\n")
    print("| policy | s per policy step (fastest) | every round | x the first |")
    print("|---|---|---|---|")
    for f, v in zip(a.policies, times):
        print(f"| {f} | {min(v):.4f} | {' '.join(f'{x:.4f}' for x in v)} | {min(v) / min(times[0]):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
