"""`python -m ecim_ref gait POLICY`: what a policy's gait looks like, in numbers.

Not part of the paper. A video shows a gait to a person; this measures what a
legged-robotics reader looks for, on the deterministic policy in clean
conditions (config.EVAL_OFF), one robot per command, after a settling time:

* base height above the ground under it (m);
* per foot (LF, RF, LH, RH): its mean position in the base frame while it
  touches the ground (x forward, y left; the stance width is |y|), the hip
  abduction angle (HAA, rad), the duty factor (share of steps in contact),
  touch-downs per second and the foot's mean horizontal speed while in contact
  (slip, m/s; a planted foot has 0);
* the contact correlation of foot pairs (Pearson, over the steps): +1 the two
  feet touch together, -1 they alternate. A trot pairs the diagonals (LF-RH,
  RF-LH near +1) and alternates the others (LF-RF near -1).

Foot positions come from the robot's qpos by `mujoco.mj_kinematics` on one
MjData (the engines keep no body positions); contacts are the task's own
(foot touch sensor above 1 N, `task.State.contacts`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

PAIRS = (("LF", "RH"), ("RF", "LH"), ("LF", "RF"), ("LH", "RH"), ("LF", "LH"))
"""Foot pairs whose contact correlation is reported: the diagonals, the front, the hind, one side."""


def _command(text: str) -> tuple:
    try:
        c = tuple(float(x) for x in text.split(","))
    except ValueError:
        c = ()
    if len(c) != 3:
        raise argparse.ArgumentTypeError(f"a command is vx,vy,yaw_rate, got {text!r}")
    return c


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("checkpoint", help="a checkpoint.pt or policy.pt")
    p.add_argument("--command", type=_command, action="append", default=None,
                   help="vx,vy,yaw_rate (default 1,0,0); repeat for several (write --command=-0.5,0,0)")
    p.add_argument("--seconds", type=float, default=6.0, help="measured time after --settle (default 6)")
    p.add_argument("--settle", type=float, default=1.0, help="seconds walked before measuring (default 1)")
    p.add_argument("--terrain", default=None, help="default: the checkpoint's")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="also write the figures as JSON")
    return p


def measure(ac, env, commands, seconds: float, settle: float) -> list[dict]:
    """The gait figures of each robot of `env` (robot i walks commands[i]) over `seconds`
    after `settle` seconds; `ac.act_inference` is the deterministic policy."""
    import mujoco
    import torch
    from .env import JOINTS, LEGS
    model = env.engine.model
    data = mujoco.MjData(model)
    feet = [model.geom(f"{leg}_FOOT").id for leg in LEGS]
    haa = [JOINTS.index(f"{leg}_HAA") for leg in LEGS]
    env.set_commands(commands)
    obs = env.reset()  # the commands are in this first observation
    n, dt = env.num_envs, env.dt
    skip, steps = int(round(settle / dt)), int(round(seconds / dt))
    rec = {k: [] for k in ("height", "foot_b", "foot_w", "contact", "haa")}
    with torch.no_grad():
        for t in range(skip + steps):
            obs, _, dones, _ = env.step(ac.act_inference(obs))
            if bool(dones.any()):
                raise ValueError(f"a robot fell or timed out at {t * dt:.2f} s; gait figures need a walking policy")
            if t < skip:
                continue
            qpos = env.engine.qpos.detach().cpu().double().numpy()
            fb, fw, h = np.zeros((n, 4, 3)), np.zeros((n, 4, 3)), np.zeros(n)
            for i in range(n):
                data.qpos[:] = qpos[i]
                mujoco.mj_kinematics(model, data)
                R = data.xmat[1].reshape(3, 3)  # body 1: the base
                p = data.xpos[1]
                fw[i] = data.geom_xpos[feet]
                fb[i] = (fw[i] - p) @ R  # base frame: R^T (x - p)
                h[i] = p[2] - float(env.terrain.height_at(np.array([p[0]]), np.array([p[1]]))[0])
            rec["height"].append(h)
            rec["foot_b"].append(fb)
            rec["foot_w"].append(fw)
            rec["contact"].append(env.last_contacts.detach().cpu().numpy().astype(bool))
            rec["haa"].append(env.engine.qpos.detach().cpu().numpy()[:, 7:][:, haa])
    return figures(np.stack(rec["height"]), np.stack(rec["foot_b"]), np.stack(rec["foot_w"]),
                   np.stack(rec["contact"]), np.stack(rec["haa"]), dt, commands)


def figures(H, FB, FW, C, A, dt: float, commands) -> list[dict]:
    """The figures of each robot from T recorded policy steps: base heights H [T, n], feet in the
    base frame FB and the world FW [T, n, 4, 3], contacts C [T, n, 4] (bool), HAA angles A [T, n, 4]."""
    from .env import LEGS
    T = H.shape[0]
    seconds = T * dt
    speed = np.linalg.norm(np.diff(FW[..., :2], axis=0), axis=-1) / dt  # [T-1, n, 4]
    out = []
    for i in range(H.shape[1]):
        c = C[:, i]
        down = (c[1:] & ~c[:-1]).sum(axis=0)  # touch-downs: contact after a step without
        legs = {}
        for j, leg in enumerate(LEGS):
            st = c[:, j]
            slip = speed[:, i, j][st[1:] & st[:-1]]  # both ends of the step in contact
            legs[leg] = dict(x=float(FB[st, i, j, 0].mean()) if st.any() else float("nan"),
                             y=float(FB[st, i, j, 1].mean()) if st.any() else float("nan"),
                             haa=float(A[:, i, j].mean()), duty=float(st.mean()),
                             touchdowns_per_s=float(down[j] / seconds),
                             slip=float(slip.mean()) if slip.size else float("nan"))
        corr = {}
        for a, b in PAIRS:
            x, y = c[:, LEGS.index(a)].astype(float), c[:, LEGS.index(b)].astype(float)
            corr[f"{a}-{b}"] = float(np.corrcoef(x, y)[0, 1]) if x.std() > 0 and y.std() > 0 else float("nan")
        out.append(dict(command=list(commands[i]), base_height=float(H[:, i].mean()), legs=legs,
                        contact_correlation=corr))
    return out


def text(rows: list[dict]) -> str:
    """The figures as a small Markdown table per command."""
    lines = []
    for r in rows:
        lines += [f"command {tuple(r['command'])}: base height {r['base_height']:.3f} m; contact correlation "
                  + ", ".join(f"{k} {v:+.2f}" for k, v in r["contact_correlation"].items()), "",
                  "| foot | x [m] | y [m] | HAA [rad] | duty | touch-downs/s | slip [m/s] |", "|---|---|---|---|---|---|---|"]
        for leg, g in r["legs"].items():
            lines.append(f"| {leg} | {g['x']:+.3f} | {g['y']:+.3f} | {g['haa']:+.3f} | {g['duty']:.2f} | "
                         f"{g['touchdowns_per_s']:.1f} | {g['slip']:.3f} |")
        lines.append("")
    return "\n".join(lines)


def run(args) -> int:
    from .env import AnymalEnv
    from .evaluate import load_policy
    from .files import atomic_write_text
    from .video import env_config_of
    if args.seconds <= 0 or args.settle < 0:
        raise ValueError("--seconds must be positive and --settle non-negative")
    ac, cfg = load_policy(args.checkpoint)
    commands = args.command or [(1.0, 0.0, 0.0)]
    env = AnymalEnv(args.terrain or cfg["terrain"], len(commands), seed=args.seed, nthread=1, cfg=env_config_of(cfg))
    rows = measure(ac, env, commands, args.seconds, args.settle)
    print(text(rows))
    if args.out is not None:
        atomic_write_text(args.out, json.dumps(rows, indent=2) + "\n")
    return 0
