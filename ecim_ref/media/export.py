"""`python -m ecim_ref export CHECKPOINT --format torchscript|onnx --out FILE`: take a policy out.

Not part of the paper. Writes the actor's mean action a = mu_theta(obs) as a
function of the 235-value observation ([B, 235] float32 -> [B, 12] float32),
the deterministic policy the evaluations run, and beside it FILE.json with
what a deployment needs to build that observation and use that action: the
observation layout (name, first index, size, scale per part), the height-scan
grid, the action scale and clip, the joint order, default joint angles and PD
gains, and the control timing.

TorchScript needs nothing beyond torch; ONNX needs the `export` extra (onnx;
onnxruntime to check it). Load them with
    torch.jit.load("policy.ts")(obs)
    onnxruntime.InferenceSession("policy.onnx").run(None, {"obs": obs})[0]
The joint target is `default_joint_angles + action_scale * clip(a, -clip, clip)`.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import warnings
from pathlib import Path

FORMATS = ("torchscript", "onnx")


def mean_policy(ac):
    """An nn.Module: obs [B, 235] -> the actor's mean action [B, 12] (a copy of `ac.actor`, eval mode, CPU)."""
    import torch

    class _MeanPolicy(torch.nn.Module):
        def __init__(self, actor):
            super().__init__()
            self.actor = actor

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return self.actor(obs)

    m = _MeanPolicy(copy.deepcopy(ac.actor).cpu().float())
    m.eval()
    for p in m.parameters():
        p.requires_grad_(False)
    return m


def observation_layout() -> list[dict]:
    """The observation's parts in order: name, start, size, scale (per entry or one for all), noise."""
    from ..task import OBS_LAYOUT  # the layout is named once, in task.py
    parts = [(n, size, list(scale), noise) for n, size, scale, noise in OBS_LAYOUT]
    meaning = {
        "lin_vel": "base linear velocity in the base frame, m/s",
        "ang_vel": "base angular velocity in the base frame, rad/s",
        "gravity": "gravity direction (0, 0, -1) in the base frame",
        "commands": "command (vx m/s, vy m/s, yaw rate rad/s), base frame",
        "dof_pos": "joint angles minus default_joint_angles, rad, in joint order",
        "dof_vel": "joint velocities, rad/s, in joint order",
        "actions": "the previous policy output a, clipped to +-clip_actions (not multiplied by the action scale)",
        "height_scan": "clip(base_z - 0.5 - terrain_height, -1, 1) at the scan grid points (see height_scan)",
    }
    out, start = [], 0
    for name, size, scale, noise in parts:
        out.append(dict(name=name, start=start, size=int(size), scale=[float(x) for x in scale],
                        train_noise=float(noise), meaning=meaning.get(name, "")))
        start += int(size)
    return out


def _scan_grid() -> tuple[list[float], list[float]]:
    from ..task import SCAN_X, SCAN_Y
    return [round(float(x), 6) for x in SCAN_X], [round(float(y), 6) for y in SCAN_Y]


def _pd_gains(e) -> dict:
    """kp, kd and torque limit of the 12 joints' PD law as the run's EnvConfig `e` sets it: the lagged PD
    (actuator.py, with its lag) or the model's position actuators."""
    import mujoco
    from ..env import MODEL_PATH
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    out = dict(torque_limit=[float(m.actuator_forcerange[i, 1]) for i in range(m.nu)],
               actuators=[m.actuator(i).name for i in range(m.nu)])
    if e.actuator == "lagged_pd":
        return dict(out, model="lagged_pd", kp=[e.actuator_kp] * m.nu, kd=[e.actuator_kd] * m.nu,
                    lag_s=e.actuator_lag_s,
                    law="before every physics step h: tau_cmd = kp (target - q) - kd qdot; "
                        "tau += (1 - exp(-h / lag_s)) (tau_cmd - tau); tau = clip(tau, -limit, limit)")
    return dict(out, model="pd", kp=[float(m.actuator_gainprm[i, 0]) for i in range(m.nu)],
                kd=[float(-m.actuator_biasprm[i, 2]) for i in range(m.nu)])


def policy_spec(cfg: dict, checkpoint=None, fmt: str | None = None) -> dict:
    """The JSON written beside an exported policy (everything from the env's constants and the run's config)."""
    from .. import env as E
    env = cfg.get("env", {})
    xs, ys = _scan_grid()
    layout = observation_layout()
    num_obs = sum(p["size"] for p in layout)
    from ..settings import from_dict
    e = from_dict({"env": env}).env  # a config written before the plant settings gets config.PRE_PLANT's
    sim_dt, decimation = e.sim_dt, e.decimation
    return {
        "format": fmt,
        "checkpoint": None if checkpoint is None else str(checkpoint),
        "variant": cfg.get("variant"), "terrain": cfg.get("terrain"), "seed": cfg.get("seed"),
        "input": {"name": "obs", "shape": ["batch", num_obs], "dtype": "float32"},
        "output": {"name": "actions", "shape": ["batch", E.NUM_ACTIONS], "dtype": "float32",
                   "meaning": "the actor's mean action (deterministic policy)"},
        "observation": layout,
        "height_scan": {"x": xs, "y": ys, "order": "x-major: index = ix * len(y) + iy",
                        "frame": "grid turned with the base yaw only, centred on the base",
                        "offset_m": 0.5, "clip": [-1.0, 1.0]},
        "action": {"scale": e.action_scale, "clip": e.clip_actions,
                   "joint_target": "default_joint_angles + scale * clip(a, -clip, clip)"},
        "joints": list(E.JOINTS),
        "default_joint_angles": [float(x) for x in E.DEFAULT_JOINT_ANGLES],
        "pd": _pd_gains(e),
        "timing": {"policy_dt_s": sim_dt * decimation, "sim_dt_s": sim_dt, "decimation": decimation},
        "command_ranges": [list(r) for r in e.command_ranges],
    }


def export_policy(checkpoint, fmt: str, out) -> tuple[Path, Path]:
    """Export `checkpoint`'s mean action to `out` (TorchScript or ONNX) and out.json; returns both paths."""
    import torch
    from ..evaluate import load_policy
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; one of {', '.join(FORMATS)}")
    from ..files import atomic_write_text
    from ..run_folder import refuse_run_file
    out = Path(out)
    js = out.with_name(out.name + ".json")
    refuse_run_file(out)
    refuse_run_file(js, given=out)
    ac, cfg = load_policy(checkpoint)
    spec = policy_spec(cfg, checkpoint, fmt)
    m = mean_policy(ac)
    num_obs = spec["input"]["shape"][1]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    try:
        if fmt == "torchscript":
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                torch.jit.save(torch.jit.script(m), str(tmp))
        else:
            _export_onnx(m, num_obs, tmp)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    atomic_write_text(js, json.dumps(spec, indent=2) + "\n")
    return out, js


def _export_onnx(m, num_obs: int, path: Path) -> None:
    import torch
    try:
        import onnx  # noqa: F401
    except ImportError:
        raise ValueError("ONNX export needs the onnx package: pip install 'ecim_ref[export]'") from None
    dummy = (torch.zeros(1, num_obs),)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:  # the TorchScript-based exporter: quiet, needs only onnx
            torch.onnx.export(m, dummy, str(path), input_names=["obs"], output_names=["actions"], opset_version=17,
                              dynamic_axes={"obs": {0: "batch"}, "actions": {0: "batch"}}, dynamo=False)
            return
        except (TypeError, RuntimeError, AttributeError, ImportError):
            pass  # a torch without it: the torch.export-based exporter (needs onnxscript)
        torch.onnx.export(m, dummy, str(path), input_names=["obs"], output_names=["actions"],
                          dynamic_shapes=({0: torch.export.Dim("batch")},), dynamo=True, verbose=False)


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The `export` subcommand's options."""
    p.add_argument("checkpoint", type=Path, help="a checkpoint.pt or policy.pt")
    p.add_argument("--format", choices=FORMATS, default="torchscript")
    p.add_argument("--out", type=Path, required=True,
                   help="e.g. policy.ts or policy.onnx; FILE.json is written beside it. Both are replaced if they "
                        "exist (generated artefacts); a run's own file (config.json, policy.pt, ...) never")
    return p


def run(args) -> int:
    """The `export` subcommand: 0 on success, 2 on bad input."""
    from ..run_folder import CheckpointError
    try:
        out, js = export_policy(args.checkpoint, args.format, args.out)
    except (ValueError, CheckpointError, FileNotFoundError, PermissionError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({args.format}: obs [B, 235] -> mean action [B, 12]) and {js}")
    return 0
