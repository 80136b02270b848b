"""How often a trained policy, in training conditions, walks off the edge of the terrain's height field.

    python scripts/edge_study.py POLICY [POLICY ...] [--robots 512] [--seconds 20] [--seed 0] [--mean] [--nthread 2]
                                 [--grid own|new]

The terrain (`terrain.make_terrain`) is `num_rows` x `num_cols` tiles of 8 m inside a flat border
(`EnvConfig.border`), each policy's own grid from its config.json: today's default is legged_gym's, 10 x 20
tiles inside 25 m (130 x 210 m); the runs trained before it had 10 x 4 inside 5 m (90 x 42 m, a config.json
without the border field). A robot that leaves the height field meets no ground: it falls, nothing ends its
episode (legged_gym ends one on base contact only), and the episode runs on until its time-out or until
MuJoCo gives up on the simulation (the task's `unstable`). With 5 m of border, a robot on an outer row or
column that keeps walking away from the centre reaches the edge within 9 m; with 25 m, within 29 m, more
than one episode at the fastest command covers (tests/test_terrain.py).

This rolls each POLICY (a policy.pt or checkpoint.pt) out on its own task in its training conditions
(randomisation, pushes, command resampling, the curriculum; actions sampled from the policy's Gaussian
unless --mean), one episode length by default, with the robots spread evenly over the rows (robot i on
row i mod num_rows; the env gives columns), and counts:

- episodes that ended after their robot had left the height field (x or y outside its extent, or the
  base more than 2 m below the ground's lowest point), and how they ended (time-out or not);
- robot-steps spent off it (samples a training iteration would have learned from);
- the robots that left, by the row they stood on and the side they left by.

--grid new puts a policy trained on the grid before on today's (legged_gym's 10 x 20 tiles inside 25 m), so
that a policy that walks far can show whether the border covers it. The rollout is deterministic from --seed
on one machine. Not part of the paper.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SIDES = ("x-", "x+", "y-", "y+", "below")


def off_terrain(xyz, extent, z_floor) -> np.ndarray:
    """[N] bool: base position outside the height field's xy extent (x0, x1, y0, y1) or below z_floor."""
    xyz = np.asarray(xyz, float).reshape(-1, 3)
    x0, x1, y0, y1 = extent
    return (xyz[:, 0] < x0) | (xyz[:, 0] > x1) | (xyz[:, 1] < y0) | (xyz[:, 1] > y1) | (xyz[:, 2] < z_floor)


def side(xyz, extent) -> np.ndarray:
    """[N] index into SIDES of where each (off-terrain) position lies: the axis it overshoots most."""
    xyz = np.asarray(xyz, float).reshape(-1, 3)
    x0, x1, y0, y1 = extent
    over = np.stack([x0 - xyz[:, 0], xyz[:, 0] - x1, y0 - xyz[:, 1], xyz[:, 1] - y1], axis=1)
    best = over.argmax(axis=1)
    return np.where(over.max(axis=1) > 0, best, SIDES.index("below"))


def on_grid(cfgd: dict, grid: str) -> dict:
    """The policy's config dict on `grid`: "own" (as trained) or "new" (today's default grid, legged_gym's, in
    place of the one it recorded: the keys of config.PRE_GRID at EnvConfig's defaults)."""
    if grid == "own":
        return cfgd
    from ecim_ref import config as C
    from ecim_ref import settings as S
    d = S.with_legacy_values(cfgd)
    d["env"].update({k: getattr(C.EnvConfig(), k) for k in C.PRE_GRID})
    return d


def study(policy_path, robots: int, seconds: float, seed: int, mean: bool, nthread: int, grid: str = "own") -> dict:
    import torch
    from ecim_ref import settings as S
    from ecim_ref.env import AnymalEnv
    from ecim_ref.evaluate import load_policy
    ac, cfgd = load_policy(policy_path)
    cfg = S.from_dict(on_grid(cfgd, grid))
    env = AnymalEnv(cfg.terrain, robots, seed=seed, nthread=nthread, device="cpu", cfg=cfg.env)
    t = env.terrain
    nx, ny = t.heights.shape
    (x0, y0), h = t.corner, t.horizontal_scale
    extent = (x0, x0 + (nx - 1) * h, y0, y0 + (ny - 1) * h)
    z_floor = float(t.heights.min()) - 2.0
    env.set_levels(np.arange(robots) % cfg.env.num_rows)
    obs = env.reset()
    gen = torch.Generator().manual_seed(seed)
    left = np.zeros(robots, bool)
    out = dict(episodes=0, left=0, left_timeout=0, off_steps=0,
               by_row=np.zeros(cfg.env.num_rows, int), by_side=np.zeros(len(SIDES), int))
    steps = int(round(seconds / env.dt))
    with torch.no_grad():
        for _ in range(steps):
            rows = env.levels.cpu().numpy().copy()
            obs, _, done, info = env.step(ac.act_inference(obs) if mean else ac.act(obs, gen)[0])
            q = env.robot_qpos()[:, :3]
            d = done.cpu().numpy().astype(bool)
            off = off_terrain(q, extent, z_floor) & ~d  # a robot reset this step stands at its spawn
            newly = off & ~left
            np.add.at(out["by_row"], rows[newly], 1)
            np.add.at(out["by_side"], side(q[newly], extent), 1)
            left |= off
            out["off_steps"] += int(off.sum())
            timeout = info["time_outs"].cpu().numpy().astype(bool)
            ended_off = d & left
            out["episodes"] += int(d.sum())
            out["left"] += int(ended_off.sum())
            out["left_timeout"] += int((ended_off & timeout).sum())
            left[d] = False
    out["left_other"] = out["left"] - out["left_timeout"]
    out.update(robots=robots, steps=steps, still_off=int(left.sum()), extent=extent, unstable=env.unstable_count)
    return out


def main(argv=None) -> int:
    from ecim_ref.arguments import OneLineParser, positive_float
    p = OneLineParser(prog="edge_study.py", description=__doc__.split("\n")[0])
    p.add_argument("policy", type=Path, nargs="+", help="policy.pt or checkpoint.pt files, studied one after another")
    p.add_argument("--robots", type=int, default=512)
    p.add_argument("--seconds", type=positive_float, default=20.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mean", action="store_true", help="the policy's mean action instead of a sample")
    p.add_argument("--nthread", type=int, default=2)
    p.add_argument("--grid", choices=("own", "new"), default="own",
                   help="the grid the policy recorded (own), or today's default, legged_gym's (new)")
    a = p.parse_args(argv)
    for path in a.policy:
        if not path.is_file():
            p.error(f"POLICY: no file {path}")
    if a.robots < 1:
        p.error(f"--robots must be at least 1, got {a.robots}")
    for path in a.policy:
        report(path, study(path, a.robots, a.seconds, a.seed, a.mean, a.nthread, a.grid), a)
    return 0


def report(path, r: dict, a) -> None:
    """Print one policy's counts."""
    x0, x1, y0, y1 = r["extent"]
    n_ep = max(r["episodes"], 1)
    print(f"{path}{' on the new grid' if a.grid == 'new' else ''}: {r['robots']} robots x {r['steps']} steps "
          f"({a.seconds:g} s), training conditions, "
          f"{'mean' if a.mean else 'sampled'} actions, seed {a.seed}; height field x {x0:g}..{x1:g} m, y {y0:g}..{y1:g} m")
    print(f"episodes ended: {r['episodes']}; after leaving the height field: {r['left']} ({100 * r['left'] / n_ep:.1f} %: "
          f"by time-out {r['left_timeout']}, by instability or base contact {r['left_other']}); "
          f"off it at the end: {r['still_off']}; unstable episodes in all: {r['unstable']}")
    print(f"robot-steps off the height field: {r['off_steps']} ({100 * r['off_steps'] / (r['robots'] * r['steps']):.2f} %)")
    print("robots that left, by row: " + " ".join(f"{i}:{n}" for i, n in enumerate(r["by_row"])))
    print("by side: " + " ".join(f"{s}:{n}" for s, n in zip(SIDES, r["by_side"])))


if __name__ == "__main__":
    sys.exit(main())
