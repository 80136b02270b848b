"""What a policy step costs on each terrain, relative to rough, with robots that walk.

    python scripts/terrain_cost.py [--policy evidence/mujoco_4.1.0/runs/ppo/rough/seed1/policy.pt] [--robots 1024]
                                   [--steps 60] [--json FILE]

A zero action leaves the robots standing on their spawn platforms, where every terrain costs the same;
a training's robots walk over the terrain's steps and stones. So `--robots` robots walk a trained
policy's deterministic action (by default PPO's on rough ground) at each terrain's middle row with the
training conditions but no pushes, and the seconds per policy step (physics, task and policy, after 10
untimed steps) are timed twice per terrain, in alternating rounds, the faster one kept. The ratios to
rough are `scripts/cost_table.py --terrain-factor`'s figures for terrains that have no run yet.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
TERRAINS = ("rough", "flat", "slope", "stairs_up", "stairs_down", "stepping_stones")


def main(argv=None) -> int:
    import torch
    from ecim_ref.arguments import OneLineParser, positive_int
    from ecim_ref.env import AnymalEnv
    from ecim_ref.evaluate import load_policy
    from ecim_ref.media.video import env_config_of
    p = OneLineParser(prog="terrain_cost.py", description=__doc__.split("\n")[0])
    p.add_argument("--policy", type=Path, default=ROOT / "evidence/mujoco_4.1.0/runs/ppo/rough/seed1/policy.pt")
    p.add_argument("--robots", type=positive_int, default=1024)
    p.add_argument("--steps", type=positive_int, default=60)
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args(argv)
    if not a.policy.is_file():
        p.error(f"--policy: no file {a.policy}")
    ac, saved = load_policy(a.policy)
    cfg = dataclasses.replace(env_config_of(saved), push_robots=False)
    times: dict = {}
    for _ in range(2):
        for t in TERRAINS:
            env = AnymalEnv(t, a.robots, seed=0, nthread=2, cfg=cfg)
            env.set_levels(cfg.num_rows // 2)
            obs = env.reset()
            with torch.no_grad():
                for _ in range(10):
                    obs, *_ = env.step(ac.act_inference(obs))
                t0 = time.perf_counter()
                for _ in range(a.steps):
                    obs, *_ = env.step(ac.act_inference(obs))
            times.setdefault(t, []).append((time.perf_counter() - t0) / a.steps)
    best = {t: min(v) for t, v in times.items()}
    rows = {t: dict(s_per_step=best[t], ratio_to_rough=best[t] / best["rough"]) for t in TERRAINS}
    print(f"`python scripts/terrain_cost.py --policy {a.policy.relative_to(ROOT) if a.policy.is_relative_to(ROOT) else a.policy} "
          f"--robots {a.robots} --steps {a.steps}`\n")
    print("| terrain | s per policy step | x rough |")
    print("|---|---|---|")
    for t, r in rows.items():
        print(f"| {t} | {r['s_per_step']:.4f} | {r['ratio_to_rough']:.2f} |")
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
