"""The ANYmal C velocity-tracking task, in torch, over a physics-engine seam.

Paper section: Sec. 4.1 (experimental setup). The paper trains in Isaac Gym on
Rudin et al.'s (2021) legged_gym ANYmal C task; this module rebuilds that task
in torch over `engine.py` (today `mujoco.batch.Batch`), with the reward terms,
the observation layout and the state in `task.py`.

Key facts (legged_gym, as facts, not code)
  - 50 Hz policy (sim dt 0.005 s, decimation 4), 20 s episodes;
  - observation (235) and rewards: task.py; action: joint target = default +
    0.5 * a (PD control in the model);
  - training conditions of legged_gym's ANYmal C task: observation noise,
    pushes every 15 s (base xy velocity set to U(-1, 1) m/s), foot friction
    drawn from [0.5, 1.25] and the base mass changed by U(-5, 5) kg, each with
    its own `EnvConfig` flag; evaluation turns them all off (`config.EVAL_OFF`);
  - terminations: base contact; time-outs reported apart;
  - terrain curriculum over the rows of the terrain grid.

What the paper leaves open and what we chose (PAPER_NOTES.md)
  - Every robot resets to one identical pose at the centre of its tile's
    spawn platform (Sec. 4.1 says so; legged_gym randomises, which
    `EnvConfig.randomize_reset` turns on).
  - Friction: PhysX (legged_gym) averages the friction of the two touching
    shapes, MuJoCo takes the larger. The feet get contact priority and the
    mean (foot + ground) / 2 as their friction, so a foot friction f acts as
    it did in Isaac Gym.
  - No tilt termination by default (legged_gym has none); `terminate_tilt_rad`
    > 0 adds one.
  - Self-collisions are off (each robot is its own simulation, robots never
    meet). An unstable simulation ends that episode only, with zero reward,
    and is counted in `info["unstable"]`.
  - With `set_commands` the commands are fixed: a robot that is reset sees the
    fixed command in its very first observation.
  - `record_substeps=True` (evaluation) steps one physics substep at a time
    and returns every substep's torques and state (and the velocities before
    the first) in `info["substeps"]`, so that the accelerations of eqs. (20)
    and (24) (`metrics.joint_acceleration`, `metrics.base_acceleration`)
    difference at the simulation step.

References: Rudin et al., "Learning to Walk in Minutes Using Massively Parallel
Deep RL", CoRL 2021; MuJoCo 4 `mujoco.batch` documentation.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import torch

from . import fused_actuator, plant, task
from . import terrain as terrain_mod
from .actuator import LaggedPD
from .config import EnvConfig
from .engine import make_engine, resolve_engine
from .task import NUM_ACTIONS, NUM_SCAN, roll_pitch_yaw, quat_to_mat, wrap_angle

MODEL_PATH = Path(__file__).resolve().parents[1] / "anymal" / "anymal_c.xml"
LEGS, JOINTS = plant.LEGS, plant.JOINTS
DEFAULT_JOINT_ANGLES = np.array([0.0, 0.4, -0.8, 0.0, 0.4, -0.8, 0.0, -0.4, 0.8, 0.0, -0.4, 0.8])
INIT_BASE_HEIGHT = 0.62


def load_model(terrain: "terrain_mod.Terrain", cfg: EnvConfig | None = None, nuserdata: int = 0) -> mujoco.MjModel:
    """ANYmal C plus the terrain (a plane for `flat`, else one heightfield), with
    the feet's contact priority and friction of the module docstring; `nuserdata`
    values of userdata per simulation (fused_actuator.py: the lagged PD law's inputs)."""
    cfg = cfg or EnvConfig()
    spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
    plant.apply(spec, cfg)
    if nuserdata:
        spec.nuserdata = nuserdata
    if terrain.name == "flat":
        spec.worldbody.add_geom(name="terrain", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                                contype=1, conaffinity=2, friction=[1.0, 0.005, 0.0001])
        model = spec.compile()
    else:
        terrain.add_to_spec(spec)
        model = spec.compile()
        terrain.write_hfield(model)
    model.geom_friction[model.geom("terrain").id, 0] = cfg.ground_friction
    for leg in LEGS:
        g = model.geom(f"{leg}_FOOT").id
        model.geom_priority[g] = 1  # the foot's parameters decide its contacts
        model.geom_friction[g, 0] = 0.5 * (cfg.foot_friction + cfg.ground_friction)  # PhysX's average
    return model


class AnymalEnv:
    """`num_envs` ANYmal C robots on one terrain.

    `reset()` returns the first observation; `step(actions)` returns
    `(obs, rewards, dones, info)` as torch tensors on `device`, where `obs` is
    already the first observation of a new episode for the robots that were
    done, `info["next_obs"]` is the true s_{t+1} before any reset and
    `info["time_outs"]` marks the episodes cut by the time limit.
    """

    def __init__(self, terrain: str = "flat", num_envs: int = 1024, seed: int = 0, nthread: int = 2,
                 device: str | torch.device = "cpu", cfg: EnvConfig | None = None, engine: str = "auto",
                 record_substeps: bool = False):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if nthread < 1:
            raise ValueError(f"nthread must be >= 1, got {nthread!r}")
        self.cfg = cfg = cfg or EnvConfig()
        self.num_envs, self.device = int(num_envs), torch.device(device)
        self.terrain = terrain_mod.make_terrain(terrain, num_rows=cfg.num_rows, num_cols=cfg.num_cols,
                                                tile_size=cfg.tile_size, border=cfg.border, seed=seed,
                                                stone_depth=cfg.stone_depth)
        engine = resolve_engine(engine, device)  # "auto": warp on a CUDA device, else batch
        fused = engine == "batch" and cfg.actuator == "lagged_pd" and not record_substeps
        self.model = load_model(self.terrain, cfg, fused_actuator.nuserdata(NUM_ACTIONS) if fused else 0)
        self.engine = make_engine(engine, self.model, self.num_envs, nthread, "cpu" if engine == "batch" else device)
        self.sim_device, self.record_substeps = self.engine.device, bool(record_substeps)
        self.task_threads: int | None = 1
        """torch threads of `step`'s own work (None: torch's setting); see `step`."""
        self.dt = cfg.sim_dt * cfg.decimation
        self.max_episode_length = int(math.ceil(cfg.episode_length_s / self.dt))
        self.resample_every = int(round(cfg.resampling_time_s / self.dt))
        self.push_every = max(1, int(round(cfg.push_interval_s / self.dt)))
        self.rng = torch.Generator().manual_seed(int(np.random.SeedSequence([seed, 0xE5C1]).generate_state(1)[0]))
        m, dev, f64 = self.model, self.sim_device, self.engine.qpos.dtype
        adr = lambda name: int(m.sensor_adr[m.sensor(name).id])  # noqa: E731
        self._s_base = adr("base_touch")
        self._s_feet = torch.tensor([adr(f"{leg}_FOOT_touch") for leg in LEGS], device=dev)
        self._s_knees = torch.tensor([adr(f"{leg}_{p}_touch") for leg in LEGS for p in ("THIGH", "SHANK")], device=dev)
        self.reward_scales = task.reward_scales(cfg.rewards, self.dt)
        self.reward_names = list(self.reward_scales)
        self.obs_scales = task.scale_vector(torch.float32, dev)
        self.noise_vec = task.noise_vector(cfg.noise_level, torch.float32, dev)
        self.default_dof_pos = torch.tensor(DEFAULT_JOINT_ANGLES, dtype=f64, device=dev)
        gx, gy = torch.meshgrid(torch.tensor(task.SCAN_X, dtype=f64), torch.tensor(task.SCAN_Y, dtype=f64),
                                indexing="ij")
        self.scan_grid = (gx.reshape(-1).to(dev, torch.float32), gy.reshape(-1).to(dev, torch.float32))
        self.unstable_count = 0
        n = self.num_envs
        z = lambda *shape, dtype=f64: torch.zeros(*shape, dtype=dtype, device=dev)  # noqa: E731
        self.levels = z(n, dtype=torch.long)
        self.cols = (torch.arange(n, device=dev) * cfg.num_cols) // n
        if cfg.curriculum:
            top = min(cfg.max_init_terrain_level, cfg.num_rows - 1) + 1
            self.levels = torch.randint(0, top, (n,), generator=self.rng).to(dev)
        self._origins_table = torch.tensor(self.terrain.origins, dtype=f64, device=dev)  # a copy (float32 on warp)
        self.origins = self._origins_table[self.levels, self.cols].clone()
        self.commands, self.fixed_commands = z(n, 4), None
        self.actions, self.last_actions = z(n, NUM_ACTIONS), z(n, NUM_ACTIONS)
        self.last_dof_vel = z(n, 12)
        self.feet_air_time, self.last_contacts = z(n, 4), z(n, 4, dtype=torch.bool)
        self.episode_length = z(n, dtype=torch.long)
        self.episode_sums = {k: z(n) for k in self.reward_names}
        self.episode_return = z(n)
        self.common_step = 0
        self.actuator = None  # "pd": MuJoCo's position actuators; else the task's lagged PD law
        if cfg.actuator == "lagged_pd":
            self.actuator = LaggedPD(n, NUM_ACTIONS, cfg.actuator_kp, cfg.actuator_kd, cfg.actuator_lag_s,
                                     float(m.actuator_forcerange[0, 1]), cfg.sim_dt, f64, dev)
        all_ids = torch.arange(n, device=dev)
        self.foot_friction = self.added_mass = None
        if cfg.randomize_friction:  # once per robot, as legged_gym's shape properties
            f = self._uniform(*cfg.friction_range, (n, 1)).expand(n, 4)
            self.foot_friction = 0.5 * (f + cfg.ground_friction)
            self.engine.set_geom_friction(all_ids, [m.geom(f"{leg}_FOOT").id for leg in LEGS], self.foot_friction)
        if cfg.randomize_base_mass:
            self.added_mass = self._uniform(*cfg.added_mass_range, (n,))
            self.engine.add_body_mass(all_ids, m.body("base").id, self.added_mass)

    # ------------------------------------------------------------------ helpers
    def _uniform(self, lo: float, hi: float, shape) -> torch.Tensor:
        """U(lo, hi) of `shape` from the env's generator (drawn on the CPU, so every device agrees)."""
        u = torch.rand(shape, generator=self.rng, dtype=torch.float64)
        return (lo + (hi - lo) * u).to(self.sim_device, self.engine.qpos.dtype)

    def _out(self, x: torch.Tensor) -> torch.Tensor:
        """A float32 copy on the output device."""
        return x.to(device=self.device, dtype=torch.float32, copy=True)

    # ------------------------------------------------------------------ resets
    def reset(self) -> torch.Tensor:
        """Reset every robot; return the first observations [N, 235]."""
        self._reset_envs(torch.arange(self.num_envs, device=self.sim_device))
        return self._out(self._observe(self._state()))

    def _reset_envs(self, ids: torch.Tensor) -> None:
        if ids.numel() == 0:
            return
        k = ids.numel()
        qpos = torch.zeros(k, self.model.nq, dtype=self.engine.qpos.dtype, device=self.sim_device)
        qpos[:, :3] = self.origins[ids]
        qpos[:, 2] += INIT_BASE_HEIGHT
        qpos[:, 3] = 1.0
        qpos[:, 7:] = self.default_dof_pos
        qvel = torch.zeros(k, self.model.nv, dtype=qpos.dtype, device=self.sim_device)
        if self.cfg.randomize_reset:  # legged_gym's _reset_root_states and _reset_dofs
            qpos[:, :2] += self._uniform(-1.0, 1.0, (k, 2))
            qpos[:, 7:] = self.default_dof_pos * self._uniform(0.5, 1.5, (k, 12))
            qvel[:, :6] = self._uniform(-0.5, 0.5, (k, 6))
        self.engine.reset(ids, qpos, qvel)
        if self.actuator is None:
            self.engine.ctrl[ids] = qpos[:, 7:]
        else:
            self.actuator.reset(ids)
            self.engine.ctrl[ids] = 0.0
        for t in (self.actions, self.last_actions, self.last_dof_vel, self.feet_air_time,
                  self.episode_return, *self.episode_sums.values()):
            t[ids] = 0.0
        self.last_contacts[ids] = False
        self.episode_length[ids] = 0
        self._resample_commands(ids)

    def _resample_commands(self, ids: torch.Tensor) -> None:
        if ids.numel() == 0:
            return
        if self.fixed_commands is not None:
            self.commands[ids, :3] = self.fixed_commands[ids]
            return
        cmd = torch.stack([self._uniform(lo, hi, (ids.numel(),)) for lo, hi in self.cfg.command_ranges], dim=1)
        cmd[:, :2] *= (cmd[:, :2].norm(dim=1) > self.cfg.min_command_norm)[:, None]
        self.commands[ids] = cmd

    def set_commands(self, commands, heading: bool = False) -> None:
        """Fix every robot's command (vx, vy, yaw rate), e.g. for evaluation: it is
        never resampled, robots that are reset get it at once (in their very first
        observation), and the yaw rate is used as given (heading=True, a heading
        command, is not supported for fixed commands)."""
        if heading:
            raise ValueError("fixed commands give the yaw rate; heading=True is not supported")
        c = torch.as_tensor(np.asarray(commands, dtype=np.float64), device=self.sim_device)
        self.fixed_commands = c.to(self.commands.dtype).expand(self.num_envs, 3).clone()
        self.commands[:, :3] = self.fixed_commands

    def set_levels(self, levels) -> None:
        """Put robot i on terrain row levels[i] (its next reset spawns there)."""
        lv = torch.as_tensor(np.asarray(levels), dtype=torch.long, device=self.sim_device).expand(self.num_envs)
        self.levels.copy_(lv.clamp(0, self.cfg.num_rows - 1))
        self.origins.copy_(self._origins_table[self.levels, self.cols])

    def update_curriculum(self, ids: torch.Tensor, distance: torch.Tensor, command_speed: torch.Tensor) -> None:
        """legged_gym's terrain curriculum, applied at reset to the robots `ids`:
        farther than half a tile -> one row harder; less than half of the
        distance its command asked for -> one row easier; past the hardest row ->
        a random row."""
        if not self.cfg.curriculum or ids.numel() == 0:
            return
        up = distance > self.cfg.tile_size / 2
        down = (distance < command_speed * self.cfg.episode_length_s * 0.5) & ~up
        lv = self.levels[ids] + up.long() - down.long()
        past = lv >= self.cfg.num_rows
        if past.any():
            lv[past] = torch.randint(0, self.cfg.num_rows, (int(past.sum()),), generator=self.rng).to(lv.device)
        self.levels[ids] = lv.clamp(0, self.cfg.num_rows - 1)
        self.origins[ids] = self._origins_table[self.levels[ids], self.cols[ids]]

    # ------------------------------------------------------------------ step
    def step(self, actions):
        """Advance every robot by one policy step (decimation physics steps).

        The task's torch work runs on `task_threads` of torch's CPU threads (1; None: torch's setting):
        its tensors are small ([N, 235] at most) and, threaded, they wait on the cores the physics threads
        hold. Its results do not depend on the thread count: elementwise operations, reductions within a
        robot's row, and random draws from the env's own generator, which torch makes serially."""
        n = torch.get_num_threads()
        if self.task_threads is None or n == self.task_threads or self.sim_device.type != "cpu":
            return self._step(actions)
        torch.set_num_threads(self.task_threads)
        try:
            return self._step(actions)
        finally:
            torch.set_num_threads(n)

    def _step(self, actions):
        eng, cfg = self.engine, self.cfg
        a = torch.as_tensor(actions).detach().to(self.sim_device, eng.qpos.dtype)
        if tuple(a.shape) != (self.num_envs, NUM_ACTIONS):
            raise ValueError(f"actions must have shape ({self.num_envs}, {NUM_ACTIONS}), got {tuple(a.shape)}")
        bad = ~torch.isfinite(a).all(dim=1)
        if bad.any():
            raise ValueError(f"actions contain NaN or inf for environments {bad.nonzero()[:10, 0].tolist()}")
        self.last_actions.copy_(self.actions)
        self.actions.copy_(a.clamp(-cfg.clip_actions, cfg.clip_actions))
        if cfg.push_robots and self.common_step % self.push_every == 0 and self.common_step > 0:
            eng.qvel[:, :2] = self._uniform(-cfg.max_push_vel_xy, cfg.max_push_vel_xy, (self.num_envs, 2))
        target = self.default_dof_pos + cfg.action_scale * self.actions
        unstable, substeps = self._physics(target)
        self.common_step += 1
        self.episode_length += 1
        st = self._state()
        contact_filt = st.contacts | self.last_contacts  # legged_gym filters contacts over two steps
        self.last_contacts = st.contacts.clone()
        st.first_contact = (self.feet_air_time > 0.0) & contact_filt
        self.feet_air_time += self.dt
        st.feet_air_time = self.feet_air_time
        terminated = st.extra["base_contact"]
        if cfg.terminate_tilt_rad > 0:
            terminated = terminated | (st.extra["tilt"] > cfg.terminate_tilt_rad)
        time_outs = self.episode_length >= self.max_episode_length
        terminated = terminated & ~unstable
        time_outs = time_outs & ~(terminated | unstable)
        st.terminated = terminated
        rewards, terms = task.compute_rewards(st, self.reward_scales, cfg)
        self.feet_air_time *= ~contact_filt
        rewards = torch.where(unstable, torch.zeros_like(rewards), rewards)
        dones = terminated | time_outs | unstable
        self.episode_return += rewards
        for k, v in terms.items():
            self.episode_sums[k] += v
        info = self._info(st, time_outs, unstable, substeps)
        self.last_dof_vel.copy_(st.dof_vel)
        # command resampling and the heading command (legged_gym's post-physics order)
        self._resample_commands((self.episode_length % self.resample_every == 0).nonzero()[:, 0])
        if cfg.heading_command and self.fixed_commands is None:
            self.commands[:, 2] = (0.5 * wrap_angle(self.commands[:, 3] - st.extra["yaw"])).clamp(-1.0, 1.0)
        next_obs = self._observe(st)
        if unstable.any():
            next_obs[unstable] = 0.0
        ids = dones.nonzero()[:, 0]
        obs = next_obs
        if ids.numel():
            info["episode"] = self._finish_episodes(ids, st)
            self._reset_envs(ids)
            obs = next_obs.clone()
            obs[ids] = self._observe(self._state(ids), ids)
        info["next_obs"] = self._out(next_obs)
        obs = info["next_obs"] if obs is next_obs else self._out(obs)  # no reset: the same observation
        return obs, self._out(rewards), self._out(dones), info

    def _physics(self, target: torch.Tensor):
        """`decimation` physics steps towards the joint targets: (unstable [N], substeps or None).

        With MuJoCo's position actuators ("pd") the targets go to ctrl and the engine runs all substeps in
        one call; with the lagged PD law the torque is computed before every substep: inside the engine's one
        call where it can (`Engine.fused_law`, fused_actuator.py), else here, one engine call per substep (the
        reference path; the same bits). `record_substeps` (evaluation) returns every substep's torques and
        state, and qvel_start, the velocities before the first."""
        eng, h = self.engine, self.model.opt.timestep
        if self.actuator is None:
            eng.ctrl[:] = target
            if not self.record_substeps:
                return eng.step(self.cfg.decimation).to(self.sim_device), None
        elif eng.fused_law and not self.record_substeps:
            return eng.step_law(self.cfg.decimation, target, self.actuator), None
        unstable = torch.zeros(self.num_envs, dtype=torch.bool, device=self.sim_device)
        rec = {k: [] for k in ("torques", "qpos", "qvel", "sensordata")}
        qvel_start = eng.qvel.clone() if self.record_substeps else None
        for _ in range(self.cfg.decimation):
            if self.actuator is not None:
                eng.ctrl[:] = self.actuator.torque(target, eng.qpos[:, 7:], eng.qvel[:, 6:])
            unstable |= eng.step(1).to(self.sim_device)
            if self.record_substeps:
                rec["torques"].append(eng.actuator_force.clone())
                rec["qpos"].append(eng.qpos.clone())
                rec["qvel"].append(eng.qvel.clone())
                rec["sensordata"].append(eng.sensordata.clone())
        if not self.record_substeps:
            return unstable, None
        return unstable, dict({k: torch.stack(v, 1) for k, v in rec.items()}, qvel_start=qvel_start, dt=h)

    def _state(self, ids: torch.Tensor | None = None) -> task.State:
        """A `task.State` of every robot, or of the robots `ids` (then every field holds their rows)."""
        eng = self.engine
        sel = (lambda x: x) if ids is None else (lambda x: x[ids])  # noqa: E731
        q, v, sd = sel(eng.qpos), sel(eng.qvel), sel(eng.sensordata)
        quat = q[:, 3:7] / q[:, 3:7].norm(dim=1, keepdim=True).clamp(min=1e-9)
        R = quat_to_mat(quat)
        roll, pitch, yaw = roll_pitch_yaw(quat)
        base_vel_w = v[:, :3]
        return task.State(
            lin_vel=torch.einsum("nji,nj->ni", R, base_vel_w),  # R^T v: body-frame linear velocity
            ang_vel=v[:, 3:6],  # MuJoCo's free-joint angular velocity is in the body frame
            gravity=-R[:, 2, :],  # R^T (0, 0, -1)
            dof_pos=q[:, 7:], dof_vel=v[:, 6:], torques=sel(eng.actuator_force),
            contacts=sd[:, self._s_feet] > 1.0,
            knee_contacts=(sd[:, self._s_knees] > 0.1).sum(dim=1),
            commands=sel(self.commands), actions=sel(self.actions), last_actions=sel(self.last_actions),
            last_dof_vel=sel(self.last_dof_vel), feet_air_time=sel(self.feet_air_time),
            first_contact=torch.zeros_like(sel(self.last_contacts)), dt=self.dt,
            extra=dict(pos=q[:, :3], roll=roll, pitch=pitch, yaw=yaw, base_vel_w=base_vel_w,
                       tilt=torch.arccos(R[:, 2, 2].clamp(-1.0, 1.0)), base_contact=sd[:, self._s_base] > self.cfg.base_contact_force),
        )

    def height_scan(self, st: task.State) -> torch.Tensor:
        """Terrain heights under the scan grid around each robot, [N, 187] (MuJoCo's surface),
        in float32 (the scan is the largest array of a step; float32 halves its cost)."""
        f32 = torch.float32
        pos = st.extra["pos"]
        if self.terrain.constant_height is not None:  # flat: no lookup needed
            return torch.full((pos.shape[0], NUM_SCAN), self.terrain.constant_height, dtype=f32, device=pos.device)
        x, y = task.scan_points(pos.to(f32), st.extra["yaw"].to(f32), *self.scan_grid)
        return self.terrain.height_at_torch(x, y)

    def _observe(self, st: task.State, ids: torch.Tensor | None = None) -> torch.Tensor:
        """The 235-value observation of the robots in `st`, with noise when add_noise."""
        scan = task.height_scan(st.extra["pos"][:, 2].to(torch.float32), self.height_scan(st))
        obs = task.observation(st, scan, self.obs_scales, self.default_dof_pos)
        if self.cfg.add_noise:
            u = torch.rand(obs.shape, generator=self.rng, dtype=torch.float32).to(obs.device)
            obs += self.noise_vec * (2.0 * u - 1.0)
        return obs

    # ------------------------------------------------------------------ info
    def _info(self, st: task.State, time_outs, unstable, substeps) -> dict:
        """What the callers read: time-outs, the base velocities and pitch (evaluation), instability, the
        terrain level (training), every physics substep when recorded (evaluation, gait)."""
        self.unstable_count += int(unstable.sum())
        o = self._out
        info = dict(
            time_outs=o(time_outs),
            base_lin_vel=o(st.lin_vel), base_ang_vel=o(st.ang_vel), base_pitch=o(st.extra["pitch"]),
            unstable=int(unstable.sum()), unstable_total=self.unstable_count,
            terrain_level=float(self.levels.double().mean()),
        )
        if substeps is not None:  # the velocities at full precision, so that accelerations difference exactly
            info["substeps"] = {k: (v if not torch.is_tensor(v) else v.to(self.device, copy=True)
                                    if k in ("qvel", "qvel_start") else o(v)) for k, v in substeps.items()}
        return info

    def _finish_episodes(self, ids: torch.Tensor, st: task.State) -> dict:
        """Per-episode figures of the robots `ids` (numpy), then the curriculum update."""
        distance = (st.extra["pos"][ids, :2] - self.origins[ids, :2]).norm(dim=1)
        speed = self.commands[ids, :2].norm(dim=1)
        np_ = lambda x: x.cpu().numpy().copy()  # noqa: E731
        ep = dict(ids=np_(ids), length=np_(self.episode_length[ids]), ret=np_(self.episode_return[ids]),
                  terms={k: np_(v[ids]) for k, v in self.episode_sums.items()}, distance=np_(distance))
        self.update_curriculum(ids, distance, speed)
        return ep

    # ------------------------------------------------------------------ state
    _TENSORS = ("levels", "origins", "commands", "actions", "last_actions", "last_dof_vel",
                "feet_air_time", "last_contacts", "episode_length", "episode_return")

    def state_dict(self) -> dict:
        """Everything a bit-exact resume needs: simulation rows, bookkeeping, RNG."""
        sd = {f"sim.{k}": v for k, v in self.engine.state_dict().items()}
        sd.update({k: getattr(self, k).cpu().clone() for k in self._TENSORS})
        sd.update({f"sum.{k}": v.cpu().clone() for k, v in self.episode_sums.items()})
        if self.actuator is not None:
            sd["actuator_tau"] = self.actuator.tau.cpu().clone()
        sd.update(rng=self.rng.get_state(), unstable_count=self.unstable_count, common_step=self.common_step,
                  fixed_commands=None if self.fixed_commands is None else self.fixed_commands.cpu().clone())
        return sd

    def load_state_dict(self, sd: dict) -> None:
        self.engine.load_state_dict({k[4:]: v for k, v in sd.items() if k.startswith("sim.")})
        for k in self._TENSORS:
            getattr(self, k).copy_(sd[k])
        for k, v in self.episode_sums.items():
            v.copy_(sd[f"sum.{k}"])
        self.rng.set_state(sd["rng"])
        if self.actuator is not None:
            self.actuator.tau.copy_(sd["actuator_tau"])
        self.unstable_count, self.common_step = sd["unstable_count"], sd["common_step"]
        fc = sd["fixed_commands"]
        self.fixed_commands = None if fc is None else fc.to(self.sim_device)

    def robot_qpos(self) -> np.ndarray:
        """A float64 numpy copy [N, nq] of every robot's generalised position (for rendering)."""
        return self.engine.qpos.detach().cpu().numpy().astype(np.float64, copy=True)

    def observe(self) -> torch.Tensor:
        """The current observation (without advancing the simulation)."""
        return self._out(self._observe(self._state()))
