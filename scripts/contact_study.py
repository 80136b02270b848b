"""The contact study: one walking policy's touch-downs under candidate contact and integration settings.

    python scripts/contact_study.py POLICY [--out docs/contact_study] [--candidates a,b,...]

The same deterministic policy (its own robot and actuator: a config.json without the plant keys
loads with config.PRE_PLANT) walks one robot at 1 m/s on flat ground for 6 s after 1 s of settling under
each candidate (`CANDIDATES`: physics step with the decimation that keeps the policy at 50 Hz, the
feet's solref and solimp, the friction cone, noslip iterations, armature; each on top of the contact
before, on the policy's own robot and actuator), recorded at every physics
step by `ecim_ref.media.gait`. Per candidate: the median slip per stance and in the first 60 ms of a stance
(pooled over the four feet), the largest share of a foot's contacts after gaps <= 20 ms (bounce; by the touch sensor, and by geometry: the foot within 1 mm of the ground),
the most contacts per second of any foot, the deepest foot penetration (p95), the sink of a robot
standing with zero actions between t = 10 s and 19.5 s (feet that creep), and the cost: policy
steps per second of `bench env` on rough (1024 robots, 2 threads, the candidate on the new plant's
robot and actuator; the first row: the whole plant before, the cost reference). Writes OUT.md and OUT.json.
"""
import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
import torch

from ecim_ref.tools import bench

from ecim_ref.media import gait
from ecim_ref.config import EVAL_OFF, PRE_PLANT, EnvConfig
from ecim_ref.env import AnymalEnv
from ecim_ref.evaluate import load_policy
from ecim_ref.files import write_md_json
from ecim_ref.media.video import env_config_of

BEFORE = "dt 5 ms, solref 0.02, pyramidal, noslip 3 (before)"
CANDIDATES = {
    BEFORE: {},
    "dt 5 ms, solref 0.01": dict(foot_solref=(0.01, 1.0)),
    "dt 5 ms, solref 0.01, solimp 0.95-0.99": dict(foot_solref=(0.01, 1.0), foot_solimp=(0.95, 0.99, 0.001, 0.5, 2.0)),
    "dt 5 ms, solref 0.01, elliptic, impratio 100, noslip 0": dict(foot_solref=(0.01, 1.0), cone="elliptic",
                                                                    impratio=100.0, noslip_iterations=0),
    "dt 5 ms, solref 0.01, armature 0.01": dict(foot_solref=(0.01, 1.0), joint_armature=0.01),
    "dt 5 ms, solref 0.01, damping ratio 2": dict(foot_solref=(0.01, 2.0)),
    "dt 2.5 ms, solref 0.005": dict(sim_dt=0.0025, decimation=8, foot_solref=(0.005, 1.0)),
    "dt 2.5 ms, solref 0.005, elliptic, impratio 100, noslip 0": dict(
        sim_dt=0.0025, decimation=8, foot_solref=(0.005, 1.0), cone="elliptic", impratio=100.0, noslip_iterations=0),
    "dt 2.5 ms, solref 0.01, elliptic, impratio 100, noslip 0": dict(
        sim_dt=0.0025, decimation=8, foot_solref=(0.01, 1.0), cone="elliptic", impratio=100.0, noslip_iterations=0),
    "dt 2.5 ms, solref 0.01 damping ratio 2, elliptic, impratio 100, noslip 0 (chosen)": dict(
        sim_dt=0.0025, decimation=8, foot_solref=(0.01, 2.0), cone="elliptic", impratio=100.0, noslip_iterations=0),
    "dt 2.5 ms, solref 0.015 damping ratio 2, elliptic, impratio 100, noslip 0": dict(
        sim_dt=0.0025, decimation=8, foot_solref=(0.015, 2.0), cone="elliptic", impratio=100.0, noslip_iterations=0),
    "dt 5 ms, solref 0.015 damping ratio 2, elliptic, impratio 100, noslip 0": dict(
        foot_solref=(0.015, 2.0), cone="elliptic", impratio=100.0, noslip_iterations=0),
}
"""Candidate contact settings (EnvConfig fields), each on top of the contact before (config.PRE_PLANT's
CONTACT_KEYS), on the policy's own robot and actuator."""
CONTACT_KEYS = ("sim_dt", "decimation", "foot_solref", "foot_solimp", "cone", "impratio", "noslip_iterations",
                "joint_armature")


def sink_mm(cfg: EnvConfig) -> float:
    """mm the base sinks between t = 10 s and 19.5 s standing with zero actions (feet that creep)."""
    env = AnymalEnv("flat", 1, seed=0, nthread=1, cfg=dataclasses.replace(cfg, **EVAL_OFF))
    env.set_commands([0.0, 0.0, 0.0])
    env.reset()
    z, h = torch.zeros(1, 12), []
    for _ in range(int(round(19.5 / env.dt))):
        env.step(z)
        h.append(float(env.engine.qpos[0, 2]))
    return 1000.0 * (h[int(round(10.0 / env.dt)) - 1] - h[-1])


def study(policy: Path, names, cost: bool = True) -> list[dict]:
    ac, saved = load_policy(policy)
    own = env_config_of(saved)
    rows = []
    for name in names:
        base = {k: PRE_PLANT.get(k, getattr(EnvConfig(), k)) for k in CONTACT_KEYS}  # the contact before
        cfg = dataclasses.replace(own, **{**base, **CANDIDATES[name]})
        env = AnymalEnv("flat", 1, seed=0, nthread=1, cfg=cfg)
        (g,), _ = gait.measure(ac, env, [(1.0, 0.0, 0.0)], seconds=6.0, settle=1.0)
        cost_cfg = dataclasses.replace(EnvConfig(), **{k: getattr(cfg, k) for k in CONTACT_KEYS})
        if name == BEFORE:
            cost_cfg = dataclasses.replace(EnvConfig(), **PRE_PLANT)  # the whole plant before: the cost reference
        b = bench.bench_env("rough", 1024, 2, 100, warmup=10, chunks=5, cfg=cost_cfg) if cost else None
        rows.append(dict(candidate=name, settings={k: getattr(cfg, k) for k in CONTACT_KEYS},
                         slip_per_stance_m=g["slip_per_stance_median_m"], landing_slip_m=g["landing_slip_median_m"],
                         short_gap_share=max(g["short_gap_share"].values()),
                         lift_short_gap_share=max(g["lift_short_gap_share"].values()),
                         contacts_per_s=max(g["contacts_per_s"].values()),
                         penetration_mm=1000 * max(g["penetration_m"].values()),
                         touchdown_speed_mps=float(np.nanmedian(list(g["touchdown_speed_mps"].values()))),
                         sink_mm=sink_mm(cfg), env_steps_per_s=b["env_steps_per_s"] if b else float("nan")))
        print(f"{name}: {rows[-1]}", file=sys.stderr, flush=True)
    return rows


def table(rows: list[dict], policy: Path, command: str) -> str:
    base = rows[0]["env_steps_per_s"]
    out = [f"Contact study of `{policy}` at 1 m/s on flat ground, 6 s at every physics step "
           f"(`{command}`); cost: `bench env` on rough, 1024 robots, 2 threads, standing "
           "robots, zero actions, on legged_gym's robot and lagged PD with the row's contact settings, the first "
           "row on the whole plant before (robot, PD and contact), relative to that first row.", "",
           "| candidate | median slip per stance [mm] | median slip in first 60 ms [mm] | most contacts after gaps <= 20 ms "
           "| the same, 1 mm up | most contacts/s | deepest penetration p95 [mm] | touch-down speed [m/s] | standing sink 10-19.5 s [mm] "
           "| policy steps/s on rough | cost per step |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['candidate']} | {1000 * r['slip_per_stance_m']:.1f} | {1000 * r['landing_slip_m']:.1f} | "
                   f"{r['short_gap_share']:.0%} | {r.get('lift_short_gap_share', float('nan')):.0%} | {r['contacts_per_s']:.1f} | {r['penetration_mm']:.1f} | "
                   f"{r['touchdown_speed_mps']:.2f} | {r['sink_mm']:.2f} | " + (
                       f"{r['env_steps_per_s']:.0f} | {base / r['env_steps_per_s']:.2f} |"
                       if np.isfinite(r["env_steps_per_s"]) else "— | — |"))
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("policy", type=Path)
    p.add_argument("--out", type=Path, default=Path("docs/contact_study"))
    p.add_argument("--candidates", default=None, help="comma-separated indices into CANDIDATES (default: all)")
    p.add_argument("--no-cost", action="store_true", help="skip the cost column (it does not depend on the policy)")
    a = p.parse_args(argv)
    names = list(CANDIDATES)
    if a.candidates:
        try:
            names = [names[int(i)] for i in a.candidates.split(",")]
        except (ValueError, IndexError):
            print(f"error: --candidates takes indices 0..{len(names) - 1}, got {a.candidates!r}", file=sys.stderr)
            return 2
    if not a.policy.is_file():
        print(f"error: no policy file {a.policy}", file=sys.stderr)
        return 2
    rows = study(a.policy, names, cost=not a.no_cost)
    md = table(rows, a.policy, "python scripts/contact_study.py " + " ".join(argv if argv is not None else sys.argv[1:]))
    print(md)
    write_md_json(a.out, md, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
