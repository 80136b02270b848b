"""The ANYmal C velocity-tracking task on a vectorised MuJoCo simulation.

Paper section: Sec. 4.1 (experimental setup). The paper trains in Isaac Gym on
Rudin et al.'s (2021) legged_gym ANYmal C task; this module rebuilds that task
on `mujoco.batch.Batch` (MuJoCo 4.x), which steps many copies of one model on a
C++ thread pool, bit-identically at any thread count.

Key facts (legged_gym, as facts, not code):
  - 50 Hz policy (sim dt 0.005 s, decimation 4), 20 s episodes;
  - observation (235) = base linear velocity * 2, angular velocity * 0.25,
    projected gravity, commands * (2, 2, 0.25), joint angles - default,
    joint velocities * 0.05, last action, and a 17 x 11 height scan on a
    0.1 m grid around the base: clip(z_base - 0.5 - h, -1, 1) * 5;
  - action: joint target = default + 0.5 * a (PD control in the model);
  - rewards: the terms of config.RewardScales, each times dt, each logged;
  - terminations: base contact or tilt; time-outs reported apart;
  - terrain curriculum over the rows of the terrain grid.

What the paper leaves open and what we chose (PAPER_NOTES.md): every robot
resets to one identical pose at the centre of its tile's spawn platform
(Sec. 4.1 says so; legged_gym randomises, which `EnvConfig.randomize` turns
on); self-collisions are off (each robot is its own simulation, so robots never
meet); an unstable simulation (MuJoCo's NaN/huge-value warning, which makes
MuJoCo reset it silently, or a `SimulationError`) ends that episode only, with
zero reward, and is counted in `info["unstable"]`.

References: Rudin et al., "Learning to Walk in Minutes Using Massively Parallel
Deep RL", CoRL 2021; MuJoCo 4 `mujoco.batch` documentation.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import mujoco.batch as mjb
import numpy as np
import torch

from .config import EnvConfig
from . import terrain as terrain_mod

MODEL_PATH = Path(__file__).resolve().parents[1] / "anymal" / "anymal_c.xml"
LEGS = ("LF", "RF", "LH", "RH")
JOINTS = tuple(f"{leg}_{j}" for leg in LEGS for j in ("HAA", "HFE", "KFE"))
DEFAULT_JOINT_ANGLES = np.array([0.0, 0.4, -0.8, 0.0, 0.4, -0.8, 0.0, -0.4, 0.8, 0.0, -0.4, 0.8])
INIT_BASE_HEIGHT = 0.62
OBS_SCALES = dict(lin_vel=2.0, ang_vel=0.25, dof_pos=1.0, dof_vel=0.05, height=5.0)
NOISE_SCALES = dict(lin_vel=0.1, ang_vel=0.2, gravity=0.05, dof_pos=0.01, dof_vel=1.5, height=0.1)
SCAN_X = np.linspace(-0.8, 0.8, 17)
SCAN_Y = np.linspace(-0.5, 0.5, 11)
NUM_PROPRIO = 48
NUM_SCAN = SCAN_X.size * SCAN_Y.size
_SCAN_GX, _SCAN_GY = (g.ravel() for g in np.meshgrid(SCAN_X, SCAN_Y, indexing="ij"))
NUM_OBS = NUM_PROPRIO + NUM_SCAN
NUM_ACTIONS = 12
MUJOCO_WARNINGS = [0]
"""MuJoCo warnings seen by this process: counted, never printed (an unstable
run prints one per robot and step); `AnymalEnv.step` detects the unstable
simulations themselves from their reset clocks."""


def _count_warning(msg: str) -> None:
    MUJOCO_WARNINGS[0] += 1


mujoco.set_mju_user_warning(_count_warning)


def load_model(terrain: "terrain_mod.Terrain") -> mujoco.MjModel:
    """ANYmal C plus the terrain (a plane for `flat`, else one heightfield)."""
    spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
    if terrain.name == "flat":
        spec.worldbody.add_geom(name="terrain", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                                contype=1, conaffinity=2, friction=[1.0, 0.005, 0.0001])
        return spec.compile()
    terrain.add_to_spec(spec)
    model = spec.compile()
    terrain.write_hfield(model)
    return model


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices [N, 3, 3] (body to world) of unit quaternions (w, x, y, z)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=1).reshape(-1, 3, 3)


def roll_pitch_yaw(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZYX Euler angles of quaternions (w, x, y, z)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


class AnymalEnv:
    """`num_envs` ANYmal C robots on one terrain, stepped by `mujoco.batch.Batch`.

    `reset()` returns the first observation; `step(actions)` returns
    `(obs, rewards, dones, info)` as torch tensors on `device`, where `obs` is
    already the first observation of a new episode for the robots that were
    done, `info["next_obs"]` is the true s_{t+1} before any reset and
    `info["time_outs"]` marks the episodes cut by the time limit.
    """

    def __init__(self, terrain: str = "flat", num_envs: int = 1024, seed: int = 0, nthread: int = 2,
                 device: str | torch.device = "cpu", cfg: EnvConfig | None = None):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if nthread < 1:
            raise ValueError(f"nthread must be >= 1, got {nthread!r}")
        self.cfg = cfg = cfg or EnvConfig()
        self.num_envs, self.device = int(num_envs), torch.device(device)
        self.terrain = terrain_mod.make_terrain(terrain, num_rows=cfg.num_rows, num_cols=cfg.num_cols,
                                                tile_size=cfg.tile_size, seed=seed)
        self.model = load_model(self.terrain)
        self.model.opt.timestep = cfg.sim_dt
        self.dt = cfg.sim_dt * cfg.decimation
        self.max_episode_length = int(math.ceil(cfg.episode_length_s / self.dt))
        self.resample_every = int(round(cfg.resampling_time_s / self.dt))
        self.batch = mjb.Batch(self.model, self.num_envs, nthread)
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 0xE5C1]))
        self.qpos, self.qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        self.ctrl, self.time = self.batch.bind("ctrl"), self.batch.bind("time")
        self.sensordata, self.actuator_force = self.batch.bind("sensordata"), self.batch.bind("actuator_force")
        self._s_base = self.model.sensor_adr[self.model.sensor("base_touch").id]
        self._s_feet = np.array([self.model.sensor_adr[self.model.sensor(f"{l}_FOOT_touch").id] for l in LEGS])
        self._s_knees = np.array([self.model.sensor_adr[self.model.sensor(f"{l}_{p}_touch").id]
                                  for l in LEGS for p in ("THIGH", "SHANK")])
        self.reward_names = [k for k, v in vars(cfg.rewards).items() if v != 0.0]
        self.reward_scales = {k: getattr(cfg.rewards, k) * self.dt for k in self.reward_names}
        self._noise_vec = self._make_noise_vec()
        self.unstable_count = 0
        n = self.num_envs
        self.levels = np.zeros(n, dtype=np.int64)
        self.cols = (np.arange(n) * cfg.num_cols) // n
        if cfg.curriculum:
            self.levels = self.rng.integers(0, min(cfg.max_init_terrain_level, cfg.num_rows - 1) + 1, n)
        self.origins = self.terrain.origins[self.levels, self.cols].astype(np.float64)
        self.commands = np.zeros((n, 4))
        self.actions = np.zeros((n, NUM_ACTIONS))
        self.last_actions = np.zeros((n, NUM_ACTIONS))
        self.last_dof_vel = np.zeros((n, 12))
        self.last_base_vel = np.zeros((n, 3))
        self.feet_air_time = np.zeros((n, 4))
        self.last_contacts = np.zeros((n, 4), dtype=bool)
        self.episode_length = np.zeros(n, dtype=np.int64)
        self.episode_sums = {k: np.zeros(n) for k in self.reward_names}
        self.episode_return = np.zeros(n)
        self.expected_time = np.zeros(n)
        self.friction = None
        if cfg.randomize_reset:
            self.friction = self.batch.expand("geom_friction")

    # ------------------------------------------------------------------ resets
    def reset(self) -> torch.Tensor:
        """Reset every robot; return the first observations [N, 235]."""
        self._reset_envs(np.arange(self.num_envs))
        return self._to_torch(self._observe())

    def _reset_envs(self, ids: np.ndarray) -> None:
        if ids.size == 0:
            return
        self.batch.reset(ids, keyframe=0, stage=int(mujoco.mjtStage.mjSTAGE_NONE))
        qpos = self.qpos[ids]
        qpos[:, :3] = self.origins[ids] + np.array([0.0, 0.0, INIT_BASE_HEIGHT])
        qpos[:, 7:] = DEFAULT_JOINT_ANGLES
        qvel = np.zeros((ids.size, 18))
        if self.cfg.randomize_reset:
            qpos[:, :2] += self.rng.uniform(-1.0, 1.0, (ids.size, 2))
            yaw = self.rng.uniform(-np.pi, np.pi, ids.size)
            qpos[:, 3:7] = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)
            qpos[:, 7:] = DEFAULT_JOINT_ANGLES * self.rng.uniform(0.5, 1.5, (ids.size, 12))
            qvel[:, :6] = self.rng.uniform(-0.5, 0.5, (ids.size, 6))
            feet = [self.model.geom(f"{l}_FOOT").id for l in LEGS]
            self.friction[np.ix_(ids, feet, [0])] = self.rng.uniform(*self.cfg.friction_range, (ids.size, 1, 1))
        self.qpos[ids], self.qvel[ids] = qpos, qvel
        self.ctrl[ids] = qpos[:, 7:]
        self.expected_time[ids] = 0.0
        self.actions[ids] = self.last_actions[ids] = 0.0
        self.last_dof_vel[ids] = 0.0
        self.last_base_vel[ids] = 0.0
        self.feet_air_time[ids] = 0.0
        self.last_contacts[ids] = False
        self.episode_length[ids] = 0
        self.episode_return[ids] = 0.0
        for v in self.episode_sums.values():
            v[ids] = 0.0
        self._resample_commands(ids)

    def _resample_commands(self, ids: np.ndarray) -> None:
        if ids.size == 0:
            return
        r = self.cfg.command_ranges
        cmd = np.stack([self.rng.uniform(lo, hi, ids.size) for lo, hi in r], axis=1)
        cmd[:, :2] *= (np.linalg.norm(cmd[:, :2], axis=1) > self.cfg.min_command_norm)[:, None]
        self.commands[ids] = cmd

    def set_commands(self, commands, heading: bool = False) -> None:
        """Fix every robot's command (vx, vy, yaw rate), e.g. for evaluation; with
        heading=False the yaw rate is used as given and never resampled."""
        c = np.broadcast_to(np.asarray(commands, dtype=np.float64), (self.num_envs, 3))
        self.commands[:, :3] = c
        self.cfg.heading_command = heading
        self.resample_every = 1 << 62

    def update_curriculum(self, ids: np.ndarray, distance: np.ndarray, command_speed: np.ndarray) -> None:
        """legged_gym's terrain curriculum, applied at reset to the robots `ids`:
        farther than half a tile -> one row harder; less than half of the
        distance its command asked for -> one row easier; past the hardest row ->
        a random row."""
        if not self.cfg.curriculum or ids.size == 0:
            return
        up = distance > self.cfg.tile_size / 2
        down = (distance < command_speed * self.cfg.episode_length_s * 0.5) & ~up
        lv = self.levels[ids] + up.astype(np.int64) - down.astype(np.int64)
        past = lv >= self.cfg.num_rows
        lv[past] = self.rng.integers(0, self.cfg.num_rows, past.sum())
        self.levels[ids] = np.clip(lv, 0, self.cfg.num_rows - 1)
        self.origins[ids] = self.terrain.origins[self.levels[ids], self.cols[ids]]

    # ------------------------------------------------------------------ step
    def step(self, actions: torch.Tensor):
        """Advance every robot by one policy step (decimation physics steps)."""
        a = actions.detach().to("cpu", torch.float64).numpy() if torch.is_tensor(actions) else np.asarray(actions, np.float64)
        if a.shape != (self.num_envs, NUM_ACTIONS):
            raise ValueError(f"actions must have shape ({self.num_envs}, {NUM_ACTIONS}), got {tuple(a.shape)}")
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            raise ValueError(f"actions contain NaN or inf for environments {np.flatnonzero(bad)[:10].tolist()}")
        cfg = self.cfg
        self.last_actions[:] = self.actions
        self.actions[:] = np.clip(a, -cfg.clip_actions, cfg.clip_actions)
        self.ctrl[:] = DEFAULT_JOINT_ANGLES + cfg.action_scale * self.actions
        unstable = np.zeros(self.num_envs, dtype=bool)
        try:
            self.batch.step(nstep=cfg.decimation)
        except mjb.SimulationError as e:  # those simulations kept their old state
            unstable[e.ids] = True
        self.expected_time += cfg.decimation * cfg.sim_dt
        unstable |= np.abs(self.time - self.expected_time) > 1e-6  # MuJoCo reset it after a warning
        unstable |= ~np.isfinite(self.qpos).all(axis=1) | ~np.isfinite(self.qvel).all(axis=1)
        self.episode_length += 1
        st = self._state()
        rewards, terms = self._rewards(st)
        terminated = st["base_contact"] | (st["tilt"] > cfg.terminate_tilt_rad)
        time_outs = self.episode_length >= self.max_episode_length
        terminated &= ~unstable
        time_outs &= ~(terminated | unstable)
        rewards = rewards + self.reward_scales.get("termination", 0.0) * (terminated & ~time_outs)
        rewards[unstable] = 0.0
        dones = terminated | time_outs | unstable
        self.episode_return += rewards
        for k, v in terms.items():
            self.episode_sums[k] += v
        info = self._info(st, terms, time_outs, unstable)
        self.last_dof_vel[:] = st["dof_vel"]
        self.last_base_vel[:] = st["base_vel_w"]
        # heading command and command resampling (legged_gym's post-physics order)
        resample = np.flatnonzero(self.episode_length % self.resample_every == 0)
        self._resample_commands(resample)
        if cfg.heading_command:
            self.commands[:, 2] = np.clip(0.5 * wrap_angle(self.commands[:, 3] - st["yaw"]), -1.0, 1.0)
        next_obs = self._observe(st)
        next_obs[unstable] = 0.0
        ids = np.flatnonzero(dones)
        if ids.size:
            info["episode"] = self._finish_episodes(ids, st)
            self._reset_envs(ids)
            obs = next_obs.copy()
            fresh = {k: v[ids] for k, v in self._state().items()}  # only the reset robots
            obs[ids] = self._observe(fresh, ids)
        else:
            obs = next_obs
        info["next_obs"] = self._to_torch(next_obs)
        return (self._to_torch(obs), self._to_torch(rewards), self._to_torch(dones.astype(np.float32)), info)

    def _state(self) -> dict:
        """Everything the rewards, observations and metrics need, in numpy."""
        q, v = self.qpos, self.qvel
        quat = q[:, 3:7] / np.linalg.norm(q[:, 3:7], axis=1, keepdims=True).clip(1e-9)
        R = quat_to_mat(quat)
        base_vel_w = v[:, :3]
        roll, pitch, yaw = roll_pitch_yaw(quat)
        sd = self.sensordata
        contacts = sd[:, self._s_feet] > 1.0
        return dict(
            pos=q[:, :3].copy(), R=R, roll=roll, pitch=pitch, yaw=yaw,
            tilt=np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0)),
            base_vel_w=base_vel_w.copy(),
            lin_vel=np.einsum("nji,nj->ni", R, base_vel_w),  # R^T v: body-frame linear velocity
            ang_vel=v[:, 3:6].copy(),  # MuJoCo's free-joint angular velocity is in the body frame
            gravity=-R[:, 2, :],  # R^T (0, 0, -1)
            dof_pos=q[:, 7:].copy(), dof_vel=v[:, 6:].copy(),
            torques=self.actuator_force.copy(),
            contacts=contacts,
            base_contact=sd[:, self._s_base] > self.cfg.base_contact_force,
            knee_contacts=(sd[:, self._s_knees] > 0.1).sum(axis=1),
        )

    def _rewards(self, st: dict) -> tuple[np.ndarray, dict]:
        """legged_gym's reward terms, each already multiplied by scale * dt."""
        cfg, cmd = self.cfg, self.commands
        contact_filt = st["contacts"] | self.last_contacts
        self.last_contacts = st["contacts"]
        first_contact = (self.feet_air_time > 0.0) & contact_filt
        self.feet_air_time += self.dt
        moving = np.linalg.norm(cmd[:, :2], axis=1) > 0.1
        raw = dict(
            tracking_lin_vel=np.exp(-np.sum((cmd[:, :2] - st["lin_vel"][:, :2]) ** 2, axis=1) / cfg.tracking_sigma),
            tracking_ang_vel=np.exp(-(cmd[:, 2] - st["ang_vel"][:, 2]) ** 2 / cfg.tracking_sigma),
            lin_vel_z=st["lin_vel"][:, 2] ** 2,
            ang_vel_xy=np.sum(st["ang_vel"][:, :2] ** 2, axis=1),
            orientation=np.sum(st["gravity"][:, :2] ** 2, axis=1),
            torques=np.sum(st["torques"] ** 2, axis=1),
            dof_acc=np.sum(((self.last_dof_vel - st["dof_vel"]) / self.dt) ** 2, axis=1),
            feet_air_time=np.sum((self.feet_air_time - cfg.feet_air_time_target) * first_contact, axis=1) * moving,
            collision=st["knee_contacts"].astype(np.float64),
            action_rate=np.sum((self.last_actions - self.actions) ** 2, axis=1),
        )
        self.feet_air_time *= ~contact_filt
        terms = {k: raw[k] * self.reward_scales[k] for k in self.reward_names if k != "termination"}
        total = sum(terms.values()) if terms else np.zeros(self.num_envs)
        if cfg.only_positive_rewards:
            total = np.clip(total, 0.0, None)
        return total, terms

    def _observe(self, st: dict | None = None, ids: np.ndarray | None = None) -> np.ndarray:
        """The 235-value observation of legged_gym (48 proprioceptive + 187 scan),
        of every robot, or of the robots `ids` only (then `st` holds their rows)."""
        st = st or self._state()
        sel = slice(None) if ids is None else ids
        s = OBS_SCALES
        obs = np.concatenate([
            st["lin_vel"] * s["lin_vel"], st["ang_vel"] * s["ang_vel"], st["gravity"],
            self.commands[sel, :3] * np.array([s["lin_vel"], s["lin_vel"], s["ang_vel"]]),
            (st["dof_pos"] - DEFAULT_JOINT_ANGLES) * s["dof_pos"], st["dof_vel"] * s["dof_vel"],
            self.actions[sel], self._height_scan(st),
        ], axis=1)
        if self.cfg.add_noise:
            obs += self._noise_vec * self.rng.uniform(-1.0, 1.0, obs.shape)
        return obs

    def scan_points(self, st: dict) -> tuple[np.ndarray, np.ndarray]:
        """World x, y [N, 187] of the height-scan grid, turned with the base's yaw."""
        gx, gy = _SCAN_GX, _SCAN_GY
        c, s = np.cos(st["yaw"])[:, None], np.sin(st["yaw"])[:, None]
        return st["pos"][:, :1] + c * gx - s * gy, st["pos"][:, 1:2] + s * gx + c * gy

    def _height_scan(self, st: dict) -> np.ndarray:
        if self.terrain.name == "flat":
            h = np.zeros((st["pos"].shape[0], NUM_SCAN))
        else:
            h = self.terrain.height_at(*self.scan_points(st))
        return np.clip(st["pos"][:, 2:3] - 0.5 - h, -1.0, 1.0) * OBS_SCALES["height"]

    def _make_noise_vec(self) -> np.ndarray:
        n, s = NOISE_SCALES, OBS_SCALES
        parts = [np.full(3, n["lin_vel"] * s["lin_vel"]), np.full(3, n["ang_vel"] * s["ang_vel"]),
                 np.full(3, n["gravity"]), np.zeros(3), np.full(12, n["dof_pos"] * s["dof_pos"]),
                 np.full(12, n["dof_vel"] * s["dof_vel"]), np.zeros(12), np.full(NUM_SCAN, n["height"] * s["height"])]
        return np.concatenate(parts) * self.cfg.noise_level

    # ------------------------------------------------------------------ info
    def _info(self, st, terms, time_outs, unstable) -> dict:
        self.unstable_count += int(unstable.sum())
        t = self._to_torch
        return dict(
            time_outs=t(time_outs.astype(np.float32)),
            reward_terms={k: t(v) for k, v in terms.items()},
            torques=t(st["torques"]), joint_vel=t(st["dof_vel"]),
            joint_acc=t((st["dof_vel"] - self.last_dof_vel) / self.dt),
            base_ang_vel=t(st["ang_vel"]),
            base_lin_acc=t((st["base_vel_w"] - self.last_base_vel) / self.dt),
            base_pitch=t(st["pitch"]), base_roll=t(st["roll"]),
            unstable=int(unstable.sum()), unstable_total=self.unstable_count,
            terrain_level=float(self.levels.mean()),
        )

    def _finish_episodes(self, ids: np.ndarray, st: dict) -> dict:
        """Per-episode figures of the robots `ids`, then the curriculum update."""
        distance = np.linalg.norm(st["pos"][ids, :2] - self.origins[ids, :2], axis=1)
        speed = np.linalg.norm(self.commands[ids, :2], axis=1)
        ep = dict(ids=ids, length=self.episode_length[ids].copy(), ret=self.episode_return[ids].copy(),
                  terms={k: v[ids].copy() for k, v in self.episode_sums.items()}, distance=distance)
        self.update_curriculum(ids, distance, speed)
        return ep

    # ------------------------------------------------------------------ state
    _SIM_FIELDS = ("time", "qpos", "qvel", "act", "qacc_warmstart", "ctrl")
    _ARRAYS = ("levels", "origins", "commands", "actions", "last_actions", "last_dof_vel", "last_base_vel",
               "feet_air_time", "last_contacts", "episode_length", "episode_return", "expected_time")

    def state_dict(self) -> dict:
        """Everything a bit-exact resume needs: simulation rows, bookkeeping, RNG."""
        sd = {f"sim.{k}": self.batch.bind(k).copy() for k in self._SIM_FIELDS}
        sd.update({k: getattr(self, k).copy() for k in self._ARRAYS})
        sd.update({f"sum.{k}": v.copy() for k, v in self.episode_sums.items()})
        sd["rng"] = self.rng.bit_generator.state
        sd["unstable_count"] = self.unstable_count
        sd["friction"] = None if self.friction is None else self.friction.copy()
        return sd

    def load_state_dict(self, sd: dict) -> None:
        for k in self._SIM_FIELDS:
            self.batch.bind(k)[:] = sd[f"sim.{k}"]
        for k in self._ARRAYS:
            getattr(self, k)[...] = sd[k]
        for k, v in self.episode_sums.items():
            v[:] = sd[f"sum.{k}"]
        self.rng.bit_generator.state = sd["rng"]
        self.unstable_count = sd["unstable_count"]
        if self.friction is not None:
            self.friction[:] = sd["friction"]

    def robot_qpos(self) -> np.ndarray:
        """A float64 numpy copy [N, nq] of every robot's generalised position (for rendering)."""
        return np.array(self.qpos, dtype=np.float64)

    def observe(self) -> torch.Tensor:
        """The current observation (without advancing the simulation)."""
        return self._to_torch(self._observe())

    def _to_torch(self, x: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32)).to(self.device)
