"""What the task sees of a bouncing foot: contacts at every physics step against the task's 50 Hz view.

    python scripts/bounce_study.py POLICY [POLICY ...] [--seconds 6] [--out docs/plant/bounce_study]

Each deterministic policy walks one robot at 1 m/s on flat ground on its own plant (6 s after 1 s of
settling, recorded at every physics step by `ecim_ref.media.gait`). Per foot:

* physics steps: contact onsets per second and the share of them after gaps <= 20 ms (`gait`'s bounce);
* the task's view: the touch sensor read once per policy step (the last physics step of each, as
  `AnymalEnv.step` reads it), filtered as legged_gym filters it (contact or contact one policy step
  before): touch-downs per second that the feet_air_time term (eq. of legged_gym's reward) counts;
* of the short gaps, the share that the task's filtered contact sees at all (it sees a gap only where
  two policy samples in a row read no contact);
* the clearance in a short gap: the median of the highest point of the foot's lowest point above the
  ground during each gap, mm; the median horizontal speed of that point in the contacts around short
  gaps (a dragged foot slides at about the walking speed; a foot in stance does not move);
* the load in the contacts around short gaps (median touch force, N) against the median peak load of
  the foot's stances, and where in its stance a short gap falls (0 its start, 1 its end);
* bounce stances: the share of the foot's stances (gaps <= 20 ms bridged) that hold a short gap;
* geometric contact (the foot's lowest point within 1 mm of the ground, `gait.LIFT_M`): its onsets per
  second and the share of them after gaps <= 20 ms: a foot that leaves the ground and comes back.

Writes OUT.md and OUT.json.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

from ecim_ref.media import gait
from ecim_ref.env import AnymalEnv
from ecim_ref.evaluate import load_policy
from ecim_ref.files import write_md_json
from ecim_ref.plant import LEGS
from ecim_ref.media.video import env_config_of


def foot_view(f: np.ndarray, v: np.ndarray, depth: np.ndarray, h: float, decimation: int) -> dict:
    """One foot's bounce figures from its physics-step touch force f [T] (N), lowest-point horizontal
    velocity v [T, 2] and depth [T] (m, > 0 inside the ground), T a multiple of decimation."""
    c = f > gait.CONTACT_N
    T = c.shape[0]
    runs = gait._runs(c)
    short = int(round(gait.BOUNCE_GAP_S / h))
    gaps = [(e, s) for (_, e), (s, _) in zip(runs[:-1], runs[1:]) if s - e <= short]  # [e, s): in the air
    sampled = c[decimation - 1::decimation]  # what the task reads after each policy step
    filt = sampled | np.concatenate([[False], sampled[:-1]])  # legged_gym: contact or last contact
    onsets_task = len(gait._runs(filt))
    air = ~filt  # the task's air time grows only where the filtered contact is off
    # policy sample k reads physics step k * decimation + decimation - 1: those in [e, s) are k in
    # [e // decimation, (s - decimation) // decimation]
    seen = [bool(air[e // decimation:(s - decimation) // decimation + 1].any()) for e, s in gaps]
    clear = [float(-depth[e:s].min()) for e, s in gaps]
    speed = np.linalg.norm(v, axis=-1)
    near = [slice(max(e - 4, 0), min(s + 4, T)) for e, s in gaps]  # 10 ms either side
    around = [float(np.median(speed[w][c[w]])) for w in near]
    load = [float(np.median(f[w][c[w]])) for w in near]
    g_runs = gait._runs(depth > -gait.LIFT_M)  # geometric contact: the foot within 1 mm of the ground
    g_short = gait._short_gaps(g_runs, short)
    stances, cur = [], None
    for s, e in runs:
        if cur is not None and s - cur[1] <= short:
            cur[1], cur[2] = e, True
        else:
            cur = [s, e, False]
            stances.append(cur)
    where = [next((e - a) / (b - a) for a, b, _ in stances if a <= e < b) for e, _ in gaps]
    peak = [float(f[a:b].max()) for a, b, _ in stances]
    med = lambda x: float(np.median(x)) if len(x) else float("nan")  # noqa: E731
    return dict(contacts_per_s=len(runs) / (T * h), short_gap_share=len(gaps) / len(runs) if runs else 0.0,
                task_touchdowns_per_s=onsets_task / (T * h), short_gaps_seen_by_task=med([float(x) for x in seen]),
                short_gap_clearance_mm=1000 * med(clear), speed_around_short_gaps_mps=med(around),
                load_around_short_gaps_n=med(load), peak_load_n=med(peak), short_gap_place_in_stance=med(where),
                geometric_contacts_per_s=len(g_runs) / (T * h),
                geometric_short_gap_share=g_short / len(g_runs) if g_runs else 0.0,
                bounce_stance_share=float(np.mean([x[2] for x in stances])) if stances else 0.0,
                stances_per_s=len(stances) / (T * h))


def study(policy: Path, seconds: float, settle: float = 1.0) -> dict:
    ac, cfg = load_policy(policy)
    env_cfg = env_config_of(cfg)
    env = AnymalEnv("flat", 1, seed=0, nthread=1, cfg=env_cfg)
    env.set_levels(0)
    rec = gait.record(ac, env, [(1.0, 0.0, 0.0)], seconds, settle)
    kin = gait.kinematics(env.model, env.terrain, rec["qpos"], rec["qvel"])
    feet = {leg: foot_view(rec["touch"][:, 0, j], kin["v_low"][:, 0, j], kin["depth"][:, 0, j], rec["h"], env_cfg.decimation)
            for j, leg in enumerate(LEGS)}
    return dict(policy=str(policy), seconds=seconds, physics_dt=rec["h"], decimation=env_cfg.decimation, feet=feet)


COLUMNS = (("contacts_per_s", "contacts/s (physics steps)", "{:.1f}"),
           ("short_gap_share", "after gaps <= 20 ms", "{:.0%}"),
           ("task_touchdowns_per_s", "touch-downs/s the task counts", "{:.1f}"),
           ("stances_per_s", "stances/s", "{:.1f}"),
           ("short_gaps_seen_by_task", "short gaps the task sees", "{:.0%}"),
           ("short_gap_clearance_mm", "clearance in a short gap [mm]", "{:.1f}"),
           ("speed_around_short_gaps_mps", "foot speed around short gaps [m/s]", "{:.2f}"),
           ("load_around_short_gaps_n", "load around short gaps [N]", "{:.1f}"),
           ("peak_load_n", "peak load of a stance [N]", "{:.0f}"),
           ("short_gap_place_in_stance", "place of a short gap in its stance (0 start, 1 end)", "{:.2f}"),
           ("bounce_stance_share", "stances with a bounce", "{:.0%}"),
           ("geometric_contacts_per_s", "contacts/s within 1 mm of the ground", "{:.1f}"),
           ("geometric_short_gap_share", "of those after gaps <= 20 ms", "{:.0%}"))


def table(rows: list[dict], command: str) -> str:
    cell = lambda f, x: "—" if isinstance(x, float) and np.isnan(x) else f.format(x)  # noqa: E731
    out = [f"What the task sees of each foot's contacts at 1 m/s on flat ground, {rows[0]['seconds']:g} s at every "
           f"physics step (`{command}`)", "",
           "| policy | foot | " + " | ".join(c[1] for c in COLUMNS) + " |", "|---|---|" + "---|" * len(COLUMNS)]
    for r in rows:
        for leg, f in r["feet"].items():
            out.append(f"| {r['policy']} | {leg} | " + " | ".join(cell(fmt, f[k]) for k, _, fmt in COLUMNS) + " |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("policies", type=Path, nargs="+")
    p.add_argument("--seconds", type=float, default=6.0)
    p.add_argument("--out", type=Path, default=Path("docs/plant/bounce_study"))
    a = p.parse_args(argv)
    missing = [str(q) for q in a.policies if not q.is_file()]
    if missing:
        print(f"error: policies: no file {missing[0]}", file=sys.stderr)
        return 2
    if not (np.isfinite(a.seconds) and a.seconds > 0):
        print(f"error: --seconds must be positive, got {a.seconds}", file=sys.stderr)
        return 2
    rows = [study(q, a.seconds) for q in a.policies]
    command = "python scripts/bounce_study.py " + " ".join(str(q) for q in a.policies)
    md = table(rows, command)
    print(md)
    write_md_json(a.out, md, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
