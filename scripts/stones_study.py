"""Why a stepping-stones policy stops: each row's robots walked forward, and what stops each one.

    python scripts/stones_study.py POLICY [POLICY ...] [--robots 16] [--seconds 20] [--speed 1.0]
                                   [--nthread 2] [--json FILE]

Each POLICY (policy.pt or checkpoint.pt of a stepping-stones run) walks its own task (its config.json: plant,
grid, terrain settings) in the evaluation's clean conditions (`config.EVAL_OFF`, the terrain of
`evaluate.EVAL_SEED`, the policy's mean action) with the fixed command (--speed, 0, 0), `--robots` robots on
each of the ten rows. A row's robots start at 16 points of a 4 x 4 lattice of 0.5 m inside its tiles' 4 m
platforms (one lattice point each, cycled when --robots is larger), spread over the grid's columns, so that
they meet different stone alignments; only each robot's first episode (until a fall or the end) is counted.
Per row:

- walked: the median forward distance from the start (at the fall, for a robot that fell);
- fell: robots whose base touched the ground (the task's only termination);
- foot in gap: robots that had a foot's centre more than 5 cm below the stone tops (in a hole); before a
  fall: falls with a foot in a gap in the second before the fall's last 0.2 s (its collapse, LEAD_S);
- leg contact: robots whose thigh or shank touched anything (the collision term); before a fall: in that
  same second;
- stood: robots that did not fall and were still at the end (under 0.15 m/s over the last 5 s); in
  brackets those of them on their own platform (within 0.3 m of its edge);
- promoted: robots whose distance at the end (or the fall) exceeds half a tile (4 m), the curriculum's rule
  for a row up; at 1 m/s every other robot goes a row down (it covered under half of the 20 m asked);
- scan: over the height scan's 11 lines of 17 points (0.1 m apart along the body's x axis), the lines whose
  ground (sampled every 0.01 m along the line) crosses a hole deeper than half the hole's depth, and how many
  of those the scan's own points read as less than 0.1 m deep ("missed") or less than half the depth; beside
  it the same with legged_gym's lookup (the lowest of the sample a point falls in and its +x and +y
  neighbours, on the height samples rather than the surface), which sees every hole at its full depth;
- reward: the mean reward per policy step (as the learner gets it) of robots standing on their platform
  (base under 0.1 m/s), of robots walking on it (over 0.5 m/s) and of robots on the stones (outside the
  platform, any speed), the robot-seconds on the stones and the falls there; V stand = r_stand / (1 - gamma)
  against V on stones = r_stones / (1 - gamma (1 - p)), p the falls per robot-step on the stones: the
  discounted return of standing for ever against that of going on at the stones at the policy's own skill
  (a fall ends the episode with no reward after it), gamma the run's discount.

Not part of the paper. Deterministic from the policy and its config on one machine.
"""
from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LATTICE = np.array([(dx, dy) for dx in (-0.75, -0.25, 0.25, 0.75) for dy in (-0.75, -0.25, 0.25, 0.75)])
"""Start offsets inside a 4 m platform (m, from its centre)."""
FOOT_IN_GAP = -0.05
"""A foot's centre this far below the stone tops (m) is in a hole."""
LEAD_S = 0.2
"""A fall's last this many seconds are its collapse (the thighs hit the stones as the base goes down): "before a
fall" is the second before them."""


def legged_gym_lookup(heights: np.ndarray, border: float, hs: float, x, y) -> np.ndarray:
    """legged_gym's height-scan lookup at world (x, y): the lowest of the height samples (i, j), (i + 1, j)
    and (i, j + 1), where (i, j) is the sample cell the point falls in (clipped to the grid)."""
    i = np.clip(np.floor((np.asarray(x) + border) / hs).astype(np.int64), 0, heights.shape[0] - 2)
    j = np.clip(np.floor((np.asarray(y) + border) / hs).astype(np.int64), 0, heights.shape[1] - 2)
    return np.minimum(np.minimum(heights[i, j], heights[i + 1, j]), heights[i, j + 1])


def scan_lines(terrain, pos, yaw, depth: float) -> dict:
    """Counts over the height scan's 11 lines of every robot at one step (see the module docstring)."""
    from ecim_ref import task
    sx, sy = np.asarray(task.SCAN_X), np.asarray(task.SCAN_Y)
    fine = np.linspace(sx[0], sx[-1], 161)
    c, s = np.cos(yaw)[:, None, None], np.sin(yaw)[:, None, None]

    def world(bx, by):  # body (x [k], y [11]) -> world [N, 11, k]
        bx, by = bx[None, None, :], by[None, :, None]
        return pos[:, 0, None, None] + c * bx - s * by, pos[:, 1, None, None] + s * bx + c * by
    fx, fy = world(fine, sy)
    crosses = terrain.height_at(fx, fy).min(-1) < -0.5 * depth
    px, py = world(sx, sy)
    ours = terrain.height_at(px, py).min(-1)
    theirs = legged_gym_lookup(terrain.heights, terrain.border, terrain.horizontal_scale, px, py).min(-1)
    return dict(lines=int(crosses.sum()), missed=int((crosses & (ours > -0.1)).sum()),
                under_half=int((crosses & (ours > -0.5 * depth)).sum()),
                missed_lg=int((crosses & (theirs > -0.1)).sum()),
                under_half_lg=int((crosses & (theirs > -0.5 * depth)).sum()))


def study(policy_path, robots: int, seconds: float, speed: float, nthread: int) -> dict:
    import mujoco
    import torch
    from ecim_ref import settings as S
    from ecim_ref.config import EVAL_OFF
    from ecim_ref.env import AnymalEnv
    from ecim_ref.evaluate import EVAL_SEED, load_policy
    ac, cfgd = load_policy(policy_path)
    cfg = S.from_dict(cfgd)
    if cfg.terrain != "stepping_stones":
        raise ValueError(f"POLICY {policy_path} was trained on {cfg.terrain}, not stepping_stones")
    env_cfg = dataclasses.replace(cfg.env, **EVAL_OFF)
    rows = env_cfg.num_rows
    n = robots * rows
    env = AnymalEnv("stepping_stones", n, seed=EVAL_SEED, nthread=nthread, cfg=env_cfg)
    t = env.terrain
    depth = -float(t.heights.min())
    row = np.arange(n) // robots
    env.set_levels(row)
    k = np.arange(n) % robots
    env.cols.copy_(torch.as_tensor((k * env_cfg.num_cols) // robots))  # each row's robots over the columns
    env.origins.copy_(env._origins_table[env.levels, env.cols])
    env.origins[:, :2] += torch.as_tensor(LATTICE[k % len(LATTICE)], dtype=env.origins.dtype)
    env.set_commands([speed, 0.0, 0.0])
    obs = env.reset()
    start = env.robot_qpos()[:, :2].copy()
    centre = env._origins_table[env.levels, env.cols].cpu().numpy()[:, :2]  # each robot's platform centre
    half_platform = 2.0
    m = env.model
    d = mujoco.MjData(m)
    feet = [m.site(f"{leg}_FOOT_touch").id for leg in ("LF", "RF", "LH", "RH")]
    steps, per_s = int(round(seconds / env.dt)), int(round(1.0 / env.dt))
    alive = np.ones(n, bool)
    end_pos = np.zeros((n, 2))  # where each robot's first episode ended (before its reset)
    fell, walked = np.zeros(n, bool), np.zeros(n)
    foot_gap, leg_touch = np.zeros(n, bool), np.zeros(n, bool)
    gap_hist, leg_hist, fall_step = np.zeros((steps, n), bool), np.zeros((steps, n), bool), np.full(n, -1)
    speed_hist = []
    acc = {k: np.zeros(rows) for k in ("stand_r", "stand_n", "stones_r", "stones_n", "stones_falls", "walk_r", "walk_n")}
    scan = [dict(lines=0, missed=0, under_half=0, missed_lg=0, under_half_lg=0) for _ in range(rows)]
    with torch.no_grad():
        for i in range(steps):
            q_before = env.robot_qpos()
            obs, rew, done, info = env.step(ac.act_inference(obs))
            q = env.robot_qpos()
            dn = done.cpu().numpy().astype(bool)
            timeout = info["time_outs"].cpu().numpy().astype(bool)
            qq = np.where(dn[:, None], q_before, q)  # a robot reset this step: its pose before the reset
            for e in np.flatnonzero(alive):
                d.qpos[:] = qq[e]
                mujoco.mj_kinematics(m, d)
                gap_hist[i, e] = (d.site_xpos[feet, 2] < FOOT_IN_GAP).any()
            leg_hist[i] = (env._state().knee_contacts.cpu().numpy() > 0) & alive
            v = np.linalg.norm(info["base_lin_vel"].cpu().numpy()[:, :2], axis=1)
            r = rew.cpu().numpy()
            on_stones = np.abs(qq[:, :2] - centre).max(1) > half_platform
            ended = dn & alive
            f = ended & ~timeout
            for key, sel in (("stand", alive & (v < 0.1) & ~on_stones), ("stones", alive & on_stones),
                             ("walk", alive & (v > 0.5) & ~on_stones)):
                np.add.at(acc[f"{key}_r"], row[sel], r[sel])
                np.add.at(acc[f"{key}_n"], row[sel], 1)
            np.add.at(acc["stones_falls"], row[f & on_stones], 1)
            if i % 5 == 0:
                yaw = np.arctan2(2 * (qq[:, 3] * qq[:, 6] + qq[:, 4] * qq[:, 5]),
                                 1 - 2 * (qq[:, 5] ** 2 + qq[:, 6] ** 2))
                for rr in range(rows):
                    sel = alive & (row == rr)
                    if sel.any():
                        for key, val in scan_lines(t, qq[sel, :3], yaw[sel], depth).items():
                            scan[rr][key] += val
            speed_hist.append(np.where(alive, v, np.nan))
            fell |= f
            fall_step[f] = i
            walked[ended] = qq[ended, 0] - start[ended, 0]
            end_pos[ended] = qq[ended, :2]
            alive &= ~dn
    foot_gap, leg_touch = gap_hist.any(0), leg_hist.any(0)
    lead = int(round(LEAD_S / env.dt))  # the steps of the collapse itself, left out of "before a fall"
    fall_gap, fall_leg = np.zeros(n, bool), np.zeros(n, bool)
    for e in np.flatnonzero(fell):
        window = slice(max(0, fall_step[e] - per_s), max(0, fall_step[e] - lead + 1))
        fall_gap[e], fall_leg[e] = gap_hist[window, e].any(), leg_hist[window, e].any()
    q = env.robot_qpos()
    walked[alive] = q[alive, 0] - start[alive, 0]
    end_pos[alive] = q[alive, :2]
    sp = np.stack(speed_hist)[-5 * per_s:]
    still = np.nanmean(np.where(np.isnan(sp), np.inf, sp), axis=0) < 0.15  # under 0.15 m/s over the last 5 s
    on_platform = np.abs(end_pos - centre).max(1) < half_platform + 0.3  # Chebyshev, from the platform's centre
    stood = ~fell & still
    gamma = cfg.ppo.gamma
    out = dict(policy=str(policy_path), robots=robots, seconds=seconds, speed=speed, depth=depth, gamma=gamma,
               grid=f"{env_cfg.num_rows} x {env_cfg.num_cols} tiles inside {env_cfg.border:g} m", rows=[])

    def ratio(a, b):
        return float(a / b) if b else float("nan")
    for rr in range(rows):
        sel = row == rr
        r_stand = ratio(acc["stand_r"][rr], acc["stand_n"][rr])
        r_stones = ratio(acc["stones_r"][rr], acc["stones_n"][rr])
        p = ratio(acc["stones_falls"][rr], acc["stones_n"][rr])  # falls per robot-step on the stones
        out["rows"].append(dict(
            row=rr, difficulty=float(t.difficulties[rr]), walked=float(np.median(walked[sel])),
            fell=int(fell[sel].sum()), foot_in_gap=int(foot_gap[sel].sum()),
            fall_after_foot_in_gap=int(fall_gap[sel].sum()), leg_contact=int(leg_touch[sel].sum()),
            fall_after_leg_contact=int(fall_leg[sel].sum()), stood=int(stood[sel].sum()),
            stood_on_platform=int((stood & on_platform)[sel].sum()),
            promoted=int((walked[sel] > env_cfg.tile_size / 2).sum()), **scan[rr],
            r_stand=r_stand, r_walk=ratio(acc["walk_r"][rr], acc["walk_n"][rr]), r_stones=r_stones,
            seconds_on_stones=float(acc["stones_n"][rr] * env.dt), falls_on_stones=int(acc["stones_falls"][rr]),
            falls_per_s_on_stones=p / env.dt if p == p else p,
            v_stand=r_stand / (1 - gamma) if r_stand == r_stand else r_stand,
            v_stones=r_stones / (1 - gamma * (1 - p)) if r_stones == r_stones and p == p else float("nan")))
    return out


def table(r: dict) -> list[str]:
    """Markdown rows of one policy's study."""
    n = r["robots"]
    head = ("| row | d | walked [m] | fell | foot in gap (before a fall) | leg contact (before a fall) | "
            "stood (on its platform) | promoted | scan lines over a hole | missed, ours / legged_gym's | "
            "under half depth, ours / legged_gym's | r stand | r walk | r on stones | s on stones (falls) | "
            "V stand | V on stones |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]

    def f(v, fmt="{:.3f}"):
        return "—" if v != v else fmt.format(v)
    for x in r["rows"]:
        lines.append(f"| {x['row']} | {x['difficulty']:.1f} | {x['walked']:.2f} | {x['fell']}/{n} | "
                     f"{x['foot_in_gap']} ({x['fall_after_foot_in_gap']}) | {x['leg_contact']} ({x['fall_after_leg_contact']}) | "
                     f"{x['stood']} ({x['stood_on_platform']}) | {x['promoted']} | {x['lines']} | {x['missed']} / {x['missed_lg']} | "
                     f"{x['under_half']} / {x['under_half_lg']} | {f(x['r_stand'], '{:.4f}')} | {f(x['r_walk'], '{:.4f}')} | "
                     f"{f(x['r_stones'], '{:.4f}')} | {x['seconds_on_stones']:.0f} ({x['falls_on_stones']}) | "
                     f"{f(x['v_stand'], '{:.2f}')} | {f(x['v_stones'], '{:.2f}')} |")
    return lines


def main(argv=None) -> int:
    from ecim_ref.arguments import OneLineParser, positive_float, positive_int
    p = OneLineParser(prog="stones_study.py", description=__doc__.split("\n")[0])
    p.add_argument("policy", type=Path, nargs="+", help="policy.pt or checkpoint.pt of stepping-stones runs")
    p.add_argument("--robots", type=positive_int, default=16, help="robots per row")
    p.add_argument("--seconds", type=positive_float, default=20.0)
    p.add_argument("--speed", type=positive_float, default=1.0, help="the forward command, m/s")
    p.add_argument("--nthread", type=positive_int, default=2)
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args(argv)
    for path in a.policy:
        if not path.is_file():
            p.error(f"POLICY: no file {path}")
    if a.json is not None and not a.json.parent.is_dir():
        p.error(f"--json: no folder {a.json.parent}")
    results = []
    for path in a.policy:
        r = study(path, a.robots, a.seconds, a.speed, a.nthread)
        results.append(r)
        print(f"\n{path} ({r['grid']}, holes {r['depth']:g} m deep): {a.robots} robots a row, "
              f"{a.speed:g} m/s forward, {a.seconds:g} s, clean conditions, mean action\n")
        print("\n".join(table(r)))
        if a.json is not None:
            a.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
