"""`python -m ecim_ref gait POLICY`: what a policy's gait looks like, in numbers, at every physics step.

Not part of the paper. A video shows a gait to a person; this measures what a
legged-robotics reader looks for, on the deterministic policy in clean
conditions (config.EVAL_OFF), one robot per command, after a settling time,
recorded at every physics step (the policy runs at 50 Hz, contacts bounce
faster than that):

* `contacts_per_s`: contact onsets per foot per second (a foot is in contact
  when its touch sensor reads more than 1 N, the task's own test);
  `short_gap_share`: the share of those onsets that follow a gap of at most
  `BOUNCE_GAP_S` (20 ms) in the air: a foot that bounces or taps;
  `lift_contacts_per_s` and `lift_short_gap_share`: the same for contact by
  geometry (the foot's lowest point within `LIFT_M`, 1 mm, of the ground): a
  soft contact's force can drop under 1 N while the foot stays in the ground,
  which the touch sensor counts as a gap and geometry does not;
* a stance is a run of contact in which gaps of at most 20 ms are bridged (a
  bouncing, dragged foot is one stance); `slip_per_stance_m`: per foot, the
  median over its stances of the horizontal distance slid by the foot's
  lowest point (the point of the sphere that touches flat ground, moving with
  the shank) over the stance's steps in contact; `landing_slip_m`: the same
  over the first `LANDING_S` (60 ms) of each stance; `slip_per_stance_median_m`
  and `landing_slip_median_m`: those medians over every stance of the four
  feet together; `touchdown_speed_mps`:
  that point's horizontal speed at the stance's first contact;
* `penetration_m`: the 95th percentile of how deep the foot sphere reaches
  below the ground surface under its centre, over the steps in contact;
* `stop_time`: per joint with a range, the share of steps within 0.01 rad of
  (or beyond) an end of it; joints without a range never touch a stop;
* `roll_deg`: the mean base roll, degrees; `base_height_m`: the base above
  the ground under it; `duty`: per foot, the share of steps in contact;
* `diagonal_pairing`: the contact correlation (Pearson, over the steps) of
  LF-RH and RF-LH: +1 the diagonal feet touch together (a trot);
  `contact_correlation`: that of more pairs (LF-RF near -1 in a trot);
* `feet`: per foot, its mean position in the base frame while in contact (x
  forward, y left) and the mean HAA angle (rad).

Body positions and velocities come from the recorded qpos and qvel by
`mujoco.mj_kinematics` / `mj_comPos` / `mj_jac` on one MjData (the engines
keep no body positions). `contact_diagram` draws which foot touches when, over
2 s, as a PNG.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..plant import JOINTS, LEGS

PAIRS = (("LF", "RH"), ("RF", "LH"), ("LF", "RF"), ("LH", "RH"), ("LF", "LH"))
"""Foot pairs whose contact correlation is reported: the diagonals, the front, the hind, one side."""
BOUNCE_GAP_S = 0.020
"""A contact onset after at most this long in the air is a bounce (or a tap); stances bridge such gaps."""
LANDING_S = 0.060
"""The landing window of a stance whose slip is `landing_slip_m`."""
STOP_MARGIN = 0.01
"""rad: a joint this close to an end of its range (or beyond it) is at its stop."""
CONTACT_N = 1.0
"""N: a foot touch sensor above this is a contact (the task's threshold)."""
LIFT_M = 0.001
"""m: a foot whose lowest point is more than this above the ground has left it (geometric contact)."""


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    from ..arguments import command_arg, non_negative_float, positive_float
    p.add_argument("checkpoint", help="a checkpoint.pt or policy.pt")
    p.add_argument("--command", type=command_arg, action="append", default=None,
                   help="vx,vy,yaw_rate (default 1,0,0); repeat for several (write --command=-0.5,0,0)")
    p.add_argument("--seconds", type=positive_float, default=6.0, help="measured time after --settle (default 6)")
    p.add_argument("--settle", type=non_negative_float, default=1.0, help="seconds walked before measuring (default 1)")
    p.add_argument("--terrain", default=None, help="default: the checkpoint's")
    p.add_argument("--level", type=int, default=0, help="terrain row (difficulty) to walk on (default 0)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print the figures as JSON instead of tables")
    p.add_argument("--out", type=Path, default=None, help="also write the figures as JSON (a file there is replaced; never a run's own file)")
    p.add_argument("--diagram", type=Path, default=None, help="also draw the first command's contacts over 2 s (PNG; replaced if it exists)")
    return p


def record(ac, env, commands, seconds: float, settle: float) -> dict:
    """Walk robot i of `env` at commands[i] for `settle` + `seconds` with the deterministic policy
    (`ac.act_inference`) and return the physics-step series after `settle`: qpos [T, n, nq],
    qvel [T, n, nv] and the foot touch forces [T, n, 4] (float64 numpy), the physics step h."""
    import torch
    env.record_substeps = True
    m = env.model
    feet = [int(m.sensor_adr[m.sensor(f"{leg}_FOOT_touch").id]) for leg in LEGS]
    env.set_commands(commands)
    obs = env.reset()  # the commands are in this first observation
    skip, steps = int(round(settle / env.dt)), int(round(seconds / env.dt))
    rec = {k: [] for k in ("qpos", "qvel", "touch")}
    with torch.no_grad():
        for t in range(skip + steps):
            obs, _, dones, info = env.step(ac.act_inference(obs))
            if bool(dones.any()):
                raise ValueError(f"a robot fell or timed out at {t * env.dt:.2f} s; gait figures need a walking policy")
            if t < skip:
                continue
            sub = info["substeps"]  # [n, decimation, ...]
            rec["qpos"].append(sub["qpos"].double().numpy().swapaxes(0, 1))
            rec["qvel"].append(sub["qvel"].double().numpy().swapaxes(0, 1))
            rec["touch"].append(sub["sensordata"].double().numpy()[:, :, feet].swapaxes(0, 1))
    out = {k: np.concatenate(v) for k, v in rec.items()}
    out["h"] = float(env.model.opt.timestep)
    return out


def kinematics(model, terrain, qpos: np.ndarray, qvel: np.ndarray) -> dict:
    """Per step and robot: base height above the ground, base roll (rad), the feet in the base frame
    [T, n, 4, 3], the horizontal velocity of each foot's lowest point [T, n, 4, 2], each foot's
    depth below the ground under its centre [T, n, 4] (m, > 0 inside the ground), and which
    joints are at a stop [T, n, 12]."""
    import mujoco
    data = mujoco.MjData(model)
    T, n = qpos.shape[:2]
    geoms = [model.geom(f"{leg}_FOOT").id for leg in LEGS]
    bodies = [int(model.geom_bodyid[g]) for g in geoms]
    radius = np.array([float(model.geom_size[g, 0]) for g in geoms])
    H, roll = np.zeros((T, n)), np.zeros((T, n))
    FB, FW, V = np.zeros((T, n, 4, 3)), np.zeros((T, n, 4, 3)), np.zeros((T, n, 4, 2))
    jacp = np.zeros((3, model.nv))
    for t in range(T):
        for i in range(n):
            data.qpos[:], data.qvel[:] = qpos[t, i], qvel[t, i]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            R, p = data.xmat[1].reshape(3, 3), data.xpos[1]
            roll[t, i] = np.arctan2(R[2, 1], R[2, 2])
            FW[t, i] = data.geom_xpos[geoms]
            FB[t, i] = (FW[t, i] - p) @ R  # base frame: R^T (x - p)
            H[t, i] = p[2]
            for j, (b, r) in enumerate(zip(bodies, radius)):
                mujoco.mj_jac(model, data, jacp, None, FW[t, i, j] - np.array([0.0, 0.0, r]), b)
                V[t, i, j] = (jacp @ qvel[t, i])[:2]
    ground = terrain.height_at(FW[..., 0].ravel(), FW[..., 1].ravel()).reshape(T, n, 4)
    base_xy = qpos[..., :2].reshape(-1, 2)
    H -= terrain.height_at(base_xy[:, 0], base_xy[:, 1]).reshape(T, n)
    depth = ground - (FW[..., 2] - radius)
    dof = [int(model.jnt_qposadr[model.joint(j).id]) for j in JOINTS]
    limited = np.array([bool(model.jnt_limited[model.joint(j).id]) for j in JOINTS])
    lo = np.array([model.jnt_range[model.joint(j).id, 0] for j in JOINTS])
    hi = np.array([model.jnt_range[model.joint(j).id, 1] for j in JOINTS])
    q = qpos[..., dof]
    stop = limited & ((q <= lo + STOP_MARGIN) | (q >= hi - STOP_MARGIN))
    return dict(height=H, roll=roll, feet_b=FB, v_low=V, depth=depth, stop=stop,
                haa=q[..., [JOINTS.index(f"{leg}_HAA") for leg in LEGS]])


def _runs(x: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of every run of True in the 1-D bool array x."""
    d = np.diff(np.concatenate([[0], x.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _short_gaps(runs: list[tuple[int, int]], short: int) -> int:
    """How many of `_runs`' runs after the first follow a gap of at most `short` steps."""
    return sum(s - e <= short for (_, e), (s, _) in zip(runs[:-1], runs[1:]))


def foot_figures(c: np.ndarray, v: np.ndarray, depth: np.ndarray, h: float) -> dict:
    """One foot's contact figures from its contacts c [T] (bool), lowest-point horizontal velocity
    v [T, 2] and depth [T], at physics step h (see the module docstring)."""
    T = c.shape[0]
    runs = _runs(c)
    onsets = [s for s, _ in runs]
    short = int(round(BOUNCE_GAP_S / h))
    n_short = _short_gaps(runs, short)
    lift = _runs(depth > -LIFT_M)
    stances = []  # bridge gaps of at most BOUNCE_GAP_S
    for s, e in runs:
        if stances and s - stances[-1][1] <= short:
            stances[-1][1] = e
        else:
            stances.append([s, e])
    speed = np.linalg.norm(v, axis=-1)
    land = int(round(LANDING_S / h))
    slip = [float((speed[s:e] * c[s:e]).sum() * h) for s, e in stances]
    landing = [float((speed[s:min(e, s + land)] * c[s:min(e, s + land)]).sum() * h) for s, e in stances]
    med = lambda x: float(np.median(x)) if len(x) else float("nan")  # noqa: E731
    return dict(slips=slip, landings=landing, contacts_per_s=len(onsets) / (T * h),
                short_gap_share=float(n_short / len(onsets)) if onsets else 0.0,
                lift_contacts_per_s=len(lift) / (T * h),
                lift_short_gap_share=float(_short_gaps(lift, short) / len(lift)) if lift else 0.0,
                stances=len(stances), slip_per_stance_m=med(slip), landing_slip_m=med(landing),
                touchdown_speed_mps=med([speed[s] for s, _ in stances]), duty=float(c.mean()),
                penetration_m=float(np.percentile(depth[c], 95)) if c.any() else float("nan"))


def _corr(x: np.ndarray, y: np.ndarray) -> float:
    x, y = x.astype(float), y.astype(float)
    return float(np.corrcoef(x, y)[0, 1]) if x.std() > 0 and y.std() > 0 else float("nan")


def figures(C: np.ndarray, kin: dict, h: float, commands) -> list[dict]:
    """The figures of each robot from contacts C [T, n, 4] (bool) and `kinematics`' arrays, at step h."""
    out = []
    for i in range(C.shape[1]):
        c = C[:, i]
        legs = {leg: foot_figures(c[:, j], kin["v_low"][:, i, j], kin["depth"][:, i, j], h)
                for j, leg in enumerate(LEGS)}
        fb = kin["feet_b"][:, i]
        feet = {leg: dict(x=float(fb[c[:, j], j, 0].mean()) if c[:, j].any() else float("nan"),
                          y=float(fb[c[:, j], j, 1].mean()) if c[:, j].any() else float("nan"),
                          haa=float(kin["haa"][:, i, j].mean())) for j, leg in enumerate(LEGS)}
        corr = {f"{a}-{b}": _corr(c[:, LEGS.index(a)], c[:, LEGS.index(b)]) for a, b in PAIRS}
        per = lambda k: {leg: g[k] for leg, g in legs.items()}  # noqa: E731
        pooled = lambda k: float(np.median(sum((g[k] for g in legs.values()), []) or [np.nan]))  # noqa: E731
        out.append(dict(command=list(commands[i]), seconds=C.shape[0] * h, physics_dt=h,
                        slip_per_stance_median_m=pooled("slips"), landing_slip_median_m=pooled("landings"),
                        contacts_per_s=per("contacts_per_s"), short_gap_share=per("short_gap_share"),
                        lift_contacts_per_s=per("lift_contacts_per_s"), lift_short_gap_share=per("lift_short_gap_share"),
                        slip_per_stance_m=per("slip_per_stance_m"), landing_slip_m=per("landing_slip_m"),
                        touchdown_speed_mps=per("touchdown_speed_mps"), penetration_m=per("penetration_m"),
                        duty=per("duty"), stances=per("stances"),
                        stop_time={j: float(kin["stop"][:, i, k].mean()) for k, j in enumerate(JOINTS)},
                        roll_deg=float(np.degrees(kin["roll"][:, i].mean())),
                        base_height_m=float(kin["height"][:, i].mean()),
                        diagonal_pairing={k: corr[k] for k in ("LF-RH", "RF-LH")}, contact_correlation=corr,
                        feet=feet))
    return out


def measure(ac, env, commands, seconds: float, settle: float) -> tuple[list[dict], np.ndarray]:
    """The gait figures of each robot of `env` (robot i walks commands[i]) over `seconds` after
    `settle` seconds, and the contacts [T, n, 4] they came from."""
    rec = record(ac, env, commands, seconds, settle)
    C = rec["touch"] > CONTACT_N
    kin = kinematics(env.model, env.terrain, rec["qpos"], rec["qvel"])
    return figures(C, kin, rec["h"], commands), C


def contact_diagram(C: np.ndarray, h: float, title: str = "", seconds: float = 2.0) -> bytes:
    """PNG bytes: the four feet's contacts [T, 4] over the first `seconds`, one row per foot, black where
    the foot touches the ground (a trot shows LF with RH and RF with LH)."""
    import io
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    k = min(C.shape[0], int(round(seconds / h)))
    fig, ax = plt.subplots(figsize=(6.0, 1.6), dpi=110)
    ax.imshow(C[:k].T, aspect="auto", cmap="Greys", interpolation="nearest", extent=(0, k * h, 3.5, -0.5),
              vmin=0, vmax=1)
    ax.set_yticks(range(4), LEGS)
    ax.set_xlabel("time [s]")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def text(rows: list[dict]) -> str:
    """The figures as a small Markdown table per command."""
    lines = []
    for r in rows:
        stop = max(r["stop_time"].values())
        dp = r["diagonal_pairing"]
        lines += [f"command {tuple(r['command'])}: base height {r['base_height_m']:.3f} m, roll {r['roll_deg']:+.1f} deg, "
                  f"most time at a joint stop {stop:.0%}, diagonal pairing LF-RH {dp['LF-RH']:+.2f}, RF-LH "
                  f"{dp['RF-LH']:+.2f} (physics step {r['physics_dt'] * 1000:g} ms, {r['seconds']:g} s)", "",
                  "| foot | x [m] | y [m] | HAA [rad] | duty | contacts/s | after gaps <= 20 ms | 1 mm up: contacts/s "
                  "| after gaps <= 20 ms | slip per stance [m] | slip in first 60 ms [m] | touch-down speed [m/s] "
                  "| penetration p95 [mm] |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for leg in LEGS:
            f = r["feet"][leg]
            lines.append(f"| {leg} | {f['x']:+.3f} | {f['y']:+.3f} | {f['haa']:+.3f} | {r['duty'][leg]:.2f} | "
                         f"{r['contacts_per_s'][leg]:.1f} | {r['short_gap_share'][leg]:.0%} | "
                         f"{r['lift_contacts_per_s'][leg]:.1f} | {r['lift_short_gap_share'][leg]:.0%} | "
                         f"{r['slip_per_stance_m'][leg]:.3f} | {r['landing_slip_m'][leg]:.3f} | "
                         f"{r['touchdown_speed_mps'][leg]:.2f} | {1000 * r['penetration_m'][leg]:.1f} |")
        lines.append("")
    return "\n".join(lines)


SUMMARY = (("base_height_m", "base height [m]", "{:.3f}"), ("roll_deg", "mean roll [deg]", "{:+.1f}"),
           ("stop_time", "most time at a stop", "{:.0%}"), ("slip_per_stance_m", "median slip per stance [m]", "{:.3f}"),
           ("landing_slip_m", "median slip in first 60 ms [m]", "{:.3f}"),
           ("contacts_per_s", "most contacts/s", "{:.1f}"), ("short_gap_share", "most after gaps <= 20 ms", "{:.0%}"),
           ("lift_short_gap_share", "most after gaps <= 20 ms, 1 mm up", "{:.0%}"),
           ("penetration_m", "deepest p95 [mm]", "{:.1f}"), ("duty", "mean duty", "{:.2f}"),
           ("LF-RH", "LF-RH", "{:+.2f}"), ("RF-LH", "RF-LH", "{:+.2f}"))
"""The columns of the gait table (`summary`'s keys, their labels and formats)."""


def summary(r: dict) -> dict:
    """One robot's figures reduced to one number each (SUMMARY): the worst joint and foot where the
    targets bound the worst one, the pooled medians of slip, the mean duty."""
    return dict(base_height_m=r["base_height_m"], roll_deg=r["roll_deg"], stop_time=max(r["stop_time"].values()),
                slip_per_stance_m=r["slip_per_stance_median_m"], landing_slip_m=r["landing_slip_median_m"],
                contacts_per_s=max(r["contacts_per_s"].values()), short_gap_share=max(r["short_gap_share"].values()),
                lift_short_gap_share=max(r["lift_short_gap_share"].values()),
                penetration_m=1000 * max(r["penetration_m"].values()), duty=float(np.mean(list(r["duty"].values()))),
                **r["diagonal_pairing"])


def summary_table(rows: list[tuple[str, dict]]) -> list[str]:
    """Markdown lines: one row per (name, summary) pair; "—" for an undefined figure."""
    cell = lambda f, x: "—" if x is None or (isinstance(x, float) and np.isnan(x)) else f.format(x)  # noqa: E731
    return (["| run | " + " | ".join(c[1] for c in SUMMARY) + " |", "|---|" + "---|" * len(SUMMARY)]
            + [f"| {name} | " + " | ".join(cell(f, s.get(k)) for k, _, f in SUMMARY) + " |" for name, s in rows])


def measure_policy(policy, command=(1.0, 0.0, 0.0), seconds: float = 6.0, settle: float = 1.0, level: int = 0,
                   terrain: str | None = None, seed: int = 0) -> tuple[dict, np.ndarray]:
    """`measure` of one robot of a policy file on its own plant and terrain (row `level`): (figures, contacts
    [T, 4]); a robot that falls raises ValueError."""
    from ..env import AnymalEnv
    from ..evaluate import load_policy
    from .video import env_config_of
    ac, cfg = load_policy(policy)
    env = AnymalEnv(terrain or cfg["terrain"], 1, seed=seed, nthread=1, cfg=env_config_of(cfg))
    env.set_levels(level)
    (r,), C = measure(ac, env, [command], seconds, settle)
    return r, C[:, 0]


def run(args) -> int:
    from ..env import AnymalEnv
    from ..evaluate import load_policy
    from ..files import atomic_write_bytes, atomic_write_text
    from .video import env_config_of
    from ..run_folder import refuse_run_file
    if not (np.isfinite(args.seconds) and args.seconds > 0) or not (np.isfinite(args.settle) and args.settle >= 0):
        raise ValueError("--seconds must be positive and --settle non-negative")
    for option, path in (("--out", args.out), ("--diagram", args.diagram)):
        if path is not None:
            refuse_run_file(path, option)
    ac, cfg = load_policy(args.checkpoint)
    commands = args.command or [(1.0, 0.0, 0.0)]
    env_cfg = env_config_of(cfg)
    if not 0 <= args.level < env_cfg.num_rows:
        raise ValueError(f"--level must be in 0..{env_cfg.num_rows - 1}, got {args.level}")
    env = AnymalEnv(args.terrain or cfg["terrain"], len(commands), seed=args.seed, nthread=1, cfg=env_cfg)
    env.set_levels(args.level)  # a reset spawns there
    rows, C = measure(ac, env, commands, args.seconds, args.settle)
    print(json.dumps(rows, indent=2) if args.json else text(rows))
    if args.out is not None:
        atomic_write_text(args.out, json.dumps(rows, indent=2) + "\n")
    if args.diagram is not None:
        atomic_write_bytes(args.diagram, contact_diagram(C[:, 0], rows[0]["physics_dt"], f"{args.checkpoint}"))
    return 0
