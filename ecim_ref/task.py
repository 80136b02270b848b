"""The ANYmal C task's pure-torch pieces: the state, the observation layout and the reward terms.

Paper section: Sec. 4.1 (the task of Rudin et al. that the paper trains on) and
Sec. 4.2 (the per-step quantities its metrics are computed from).

Nothing here knows MuJoCo: every function takes torch tensors, on any device,
so a test can call one reward term with a hand-made `State`, and the same code
runs beside a CPU or a GPU simulation (`engine.py`). `env.py` fills a `State`
from the simulator once per policy step and calls these functions.

Key facts (legged_gym's ANYmal C task, as facts, not code)
----------------------------------------------------------
- Observation (235 values), in the order of `OBS_LAYOUT`: base linear
  velocity x2, base angular velocity x0.25, projected gravity, commands x(2, 2,
  0.25), joint angles - default, joint velocities x0.05, last action, and a
  17 x 11 height scan on a 0.1 m grid around the base, clip(z - 0.5 - h, -1, 1) x5.
- Observation noise: uniform in +-(noise scale x observation scale x level)
  per entry (zero on commands and actions).
- Rewards: one function per term (legged_gym's `_reward_<name>`), each scaled
  by its `RewardScales` value times the policy dt; the sum is clipped at zero
  (`only_positive_rewards`) before the termination term is added.

What the paper leaves open and what we chose: see env.py and PAPER_NOTES.md.

References: Rudin et al., "Learning to Walk in Minutes Using Massively Parallel
Deep RL", CoRL 2021.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import torch

NUM_ACTIONS = 12
SCAN_X = tuple(-0.8 + 0.1 * i for i in range(17))
SCAN_Y = tuple(-0.5 + 0.1 * j for j in range(11))
NUM_SCAN = len(SCAN_X) * len(SCAN_Y)

OBS_LAYOUT = (
    # name,         size,      observation scale,  noise scale (before the observation scale)
    ("lin_vel",     3,         (2.0,),             0.1),
    ("ang_vel",     3,         (0.25,),            0.2),
    ("gravity",     3,         (1.0,),             0.05),
    ("commands",    3,         (2.0, 2.0, 0.25),   0.0),
    ("dof_pos",     12,        (1.0,),             0.01),
    ("dof_vel",     12,        (0.05,),            1.5),
    ("actions",     12,        (1.0,),             0.0),
    ("height_scan", NUM_SCAN,  (5.0,),             0.1),
)
"""The observation, named once: its parts in order, their sizes, scales and noise."""

OBS_SLICES = {}
_start = 0
for _name, _size, _scale, _noise in OBS_LAYOUT:
    OBS_SLICES[_name] = slice(_start, _start + _size)
    _start += _size
NUM_OBS = _start
NUM_PROPRIO = OBS_SLICES["height_scan"].start
OBS_SCALES = {name: scale for name, _, scale, _ in OBS_LAYOUT}
NOISE_SCALES = {name: noise for name, _, _, noise in OBS_LAYOUT}
HEIGHT_OFFSET = 0.5
"""m: the scan reports z_base - 0.5 - h (legged_gym)."""


def obs_indices(*names: str) -> list[int]:
    """Indices of the named observation parts, in layout order (e.g. ECIM's novelty state)."""
    return [i for n, _, _, _ in OBS_LAYOUT if n in names for i in range(OBS_SLICES[n].start, OBS_SLICES[n].stop)]


def scale_vector(dtype=torch.float32, device="cpu") -> torch.Tensor:
    """The 235 observation scales, one per entry."""
    parts = [torch.tensor(s, dtype=dtype).expand(n) if len(s) == 1 else torch.tensor(s, dtype=dtype)
             for _, n, s, _ in OBS_LAYOUT]
    return torch.cat(parts).to(device)


def noise_vector(level: float = 1.0, dtype=torch.float32, device="cpu") -> torch.Tensor:
    """Half-widths of legged_gym's uniform observation noise: noise x observation scale x level."""
    noise = torch.cat([torch.full((n,), z, dtype=dtype) for _, n, _, z in OBS_LAYOUT])
    return (noise * scale_vector(dtype) * level).to(device)


# --------------------------------------------------------------------------- rotations
def quat_to_mat(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices [N, 3, 3] (body to world) of unit quaternions (w, x, y, z) [N, 4]."""
    w, x, y, z = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], dim=-1).reshape(-1, 3, 3)


def roll_pitch_yaw(q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """ZYX Euler angles of quaternions (w, x, y, z) [N, 4]."""
    w, x, y, z = q.unbind(-1)
    roll = torch.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = torch.asin((2 * (w * y - z * x)).clamp(-1.0, 1.0))
    yaw = torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    """Angles wrapped to [-pi, pi)."""
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi


# --------------------------------------------------------------------------- the state
@dataclass
class State:
    """What the rewards, observations, terminations and metrics need at one policy step.

    Tensors have a leading robot dimension N. The simulator part is filled from
    qpos, qvel, actuator forces and contact sensors (env.py); the bookkeeping
    part (commands, previous action and joint velocity, feet air time) from the
    task. Any field can be set by hand in a test.
    """

    lin_vel: torch.Tensor
    """[N, 3] base linear velocity in the base frame, m/s."""
    ang_vel: torch.Tensor
    """[N, 3] base angular velocity in the base frame (roll, pitch, yaw rates), rad/s."""
    gravity: torch.Tensor
    """[N, 3] unit gravity vector in the base frame ((0, 0, -1) upright)."""
    dof_pos: torch.Tensor
    """[N, 12] joint angles, rad."""
    dof_vel: torch.Tensor
    """[N, 12] joint velocities, rad/s."""
    torques: torch.Tensor
    """[N, 12] actuator torques, N m."""
    contacts: torch.Tensor
    """[N, 4] bool, foot touch force above 1 N (LF, RF, LH, RH)."""
    knee_contacts: torch.Tensor
    """[N] number of thigh and shank bodies touching something."""
    commands: torch.Tensor
    """[N, >=3] (vx, vy, yaw rate[, heading]) command."""
    actions: torch.Tensor
    """[N, 12] this step's (clipped) action."""
    last_actions: torch.Tensor
    """[N, 12] the previous step's action."""
    last_dof_vel: torch.Tensor
    """[N, 12] joint velocities one policy step earlier, rad/s."""
    feet_air_time: torch.Tensor
    """[N, 4] seconds each foot has been in the air, this step included."""
    first_contact: torch.Tensor
    """[N, 4] bool, the foot touches down at this step (after an air phase)."""
    dt: float = 0.02
    """policy time step, s."""
    terminated: torch.Tensor | None = None
    """[N] bool, the episode ended by a fall at this step (not a time-out)."""
    extra: dict = field(default_factory=dict)
    """kinematics not used by the rewards (position, Euler angles, world velocity)."""


# --------------------------------------------------------------------------- reward terms
def tracking_lin_vel(s: State, cfg) -> torch.Tensor:
    """exp(-|v_cmd,xy - v_xy|^2 / sigma): linear velocity tracking."""
    err = (s.commands[:, :2] - s.lin_vel[:, :2]).pow(2).sum(-1)
    return torch.exp(-err / cfg.tracking_sigma)


def tracking_ang_vel(s: State, cfg) -> torch.Tensor:
    """exp(-(w_cmd,z - w_z)^2 / sigma): yaw-rate tracking."""
    return torch.exp(-(s.commands[:, 2] - s.ang_vel[:, 2]).pow(2) / cfg.tracking_sigma)


def lin_vel_z(s: State, cfg) -> torch.Tensor:
    """v_z^2: vertical base velocity."""
    return s.lin_vel[:, 2].pow(2)


def ang_vel_xy(s: State, cfg) -> torch.Tensor:
    """w_x^2 + w_y^2: roll and pitch rates."""
    return s.ang_vel[:, :2].pow(2).sum(-1)


def orientation(s: State, cfg) -> torch.Tensor:
    """|g_xy|^2 of the projected gravity: base tilt."""
    return s.gravity[:, :2].pow(2).sum(-1)


def torques(s: State, cfg) -> torch.Tensor:
    """sum_j tau_j^2."""
    return s.torques.pow(2).sum(-1)


def dof_acc(s: State, cfg) -> torch.Tensor:
    """sum_j ((qdot_{t-1} - qdot_t) / dt)^2 at the policy step."""
    return ((s.last_dof_vel - s.dof_vel) / s.dt).pow(2).sum(-1)


def feet_air_time(s: State, cfg) -> torch.Tensor:
    """sum over feet touching down of (air time - target), only while |v_cmd,xy| > 0.1."""
    r = ((s.feet_air_time - cfg.feet_air_time_target) * s.first_contact).sum(-1)
    return r * (s.commands[:, :2].norm(dim=-1) > 0.1)


def collision(s: State, cfg) -> torch.Tensor:
    """Number of thigh and shank bodies in contact."""
    return s.knee_contacts.to(s.lin_vel.dtype)


def action_rate(s: State, cfg) -> torch.Tensor:
    """sum_j (a_{t-1} - a_t)^2."""
    return (s.last_actions - s.actions).pow(2).sum(-1)


def termination(s: State, cfg) -> torch.Tensor:
    """1 on a fall (an episode end that is not a time-out)."""
    return s.terminated.to(s.lin_vel.dtype)


REWARD_TERMS = {f.__name__: f for f in (tracking_lin_vel, tracking_ang_vel, lin_vel_z, ang_vel_xy, orientation,
                                        torques, dof_acc, feet_air_time, collision, action_rate, termination)}
"""Every reward term by its `RewardScales` name (legged_gym's one function per term)."""


def reward_scales(scales, dt: float) -> dict:
    """{name: scale * dt} of the non-zero terms of a RewardScales (legged_gym multiplies by dt)."""
    out = {}
    for f in fields(scales):
        v = getattr(scales, f.name)
        if v != 0.0:
            if f.name not in REWARD_TERMS:
                raise ValueError(f"no reward term named {f.name!r}")
            out[f.name] = v * dt
    return out


def compute_rewards(s: State, scales: dict, cfg) -> tuple[torch.Tensor, dict]:
    """(total [N], {name: scaled term [N]}) of one step.

    total = max(sum of the scaled terms, 0) if cfg.only_positive_rewards, then
    + the termination term (legged_gym adds it after the clip). `scales` is
    `reward_scales(...)`; `s.terminated` is needed only when "termination" is in it.
    """
    terms = {k: REWARD_TERMS[k](s, cfg) * v for k, v in scales.items() if k != "termination"}
    total = sum(terms.values()) if terms else torch.zeros_like(s.lin_vel[:, 0])
    if cfg.only_positive_rewards:
        total = total.clamp(min=0.0)
    if "termination" in scales:
        terms["termination"] = termination(s, cfg) * scales["termination"]
        total = total + terms["termination"]
    return total, terms


# --------------------------------------------------------------------------- observation
def height_scan(base_z: torch.Tensor, heights: torch.Tensor) -> torch.Tensor:
    """clip(z_base - 0.5 - h, -1, 1), unscaled: [N] base heights, [N, 187] terrain heights."""
    return (base_z[:, None] - HEIGHT_OFFSET - heights).clamp(-1.0, 1.0)


def scan_points(pos: torch.Tensor, yaw: torch.Tensor, grid_x: torch.Tensor, grid_y: torch.Tensor):
    """World x, y [N, 187] of the height-scan grid around the base, turned with its yaw."""
    c, s = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
    return pos[:, :1] + c * grid_x - s * grid_y, pos[:, 1:2] + s * grid_x + c * grid_y


def observation(s: State, scan: torch.Tensor, scales: torch.Tensor, default_dof_pos: torch.Tensor) -> torch.Tensor:
    """The 235-value observation [N, NUM_OBS] in `OBS_LAYOUT` order, scaled by `scales`
    (`scale_vector()`); `scan` is `height_scan(...)`. Noise is the caller's."""
    dof_pos0 = default_dof_pos
    parts = (s.lin_vel, s.ang_vel, s.gravity, s.commands[:, :3], s.dof_pos - dof_pos0, s.dof_vel, s.actions, scan)
    dtype = scales.dtype
    return torch.cat([p.to(dtype) for p in parts], dim=-1) * scales
