"""Configuration: every default of ecim_ref lives here.

Paper section: Sec. 4.1 and Table 1 (PPO hyper-parameters, taken from Rudin et
al. 2021, legged_gym's ANYmal C task). Fields carry a one-line docstring each
(the string under the field), CleanRL style.

What the paper leaves open and what we chose: see PAPER_NOTES.md. In short,
Table 1's "discount factor 0.01, GAE discount factor 0.99" is read as gamma =
0.99, lambda = 0.95 (legged_gym) and an entropy coefficient (0.005: legged_gym's
0.01 collapsed one flat seed of three); its
batch of 98304 = 4096 x 24 is legged_gym's; the paper's text says 2048 robots,
which the `paper` budget uses (2048 x 24 = 49152 per iteration).

Setting, loading and checking these fields by name (`--set`, config.json,
`validate`, `--help-config`) is `settings.py`'s job; this file only declares
them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Annotated, Literal, Tuple


@dataclass(frozen=True)
class Bounds:
    """The valid range of a numeric field, written in its annotation (`Annotated[float, Bounds(0)]`);
    `settings.validate` checks it (and that a float is finite)."""

    low: float
    high: float = math.inf
    open_low: bool = False
    """True: `low` itself is outside the range."""

    def holds(self, v) -> bool:
        return (v > self.low if self.open_low else v >= self.low) and v <= self.high

    def __str__(self) -> str:
        if self.high == math.inf:
            return f"{'>' if self.open_low else '>='} {self.low:g}"
        return f"in {'(' if self.open_low else '['}{self.low:g}, {self.high:g}]"


Positive = Annotated[float, Bounds(0, open_low=True)]
NonNegative = Annotated[float, Bounds(0)]
Fraction = Annotated[float, Bounds(0, 1, open_low=True)]
Probability = Annotated[float, Bounds(0, 1)]
NonNegativeInt = Annotated[int, Bounds(0)]
AtLeastOne = Annotated[int, Bounds(1)]


@dataclass
class RewardScales:
    """The weights of legged_gym's reward terms for ANYmal C (rough-terrain task), one per function of
    `task.REWARD_TERMS` (whose docstring says what it computes); each weight is multiplied by the
    policy dt (0.02 s) inside the environment."""

    tracking_lin_vel: float = 1.0
    """weight of `task.tracking_lin_vel`."""
    tracking_ang_vel: float = 0.5
    """weight of `task.tracking_ang_vel`."""
    lin_vel_z: float = -2.0
    """weight of `task.lin_vel_z`."""
    ang_vel_xy: float = -0.05
    """weight of `task.ang_vel_xy`."""
    orientation: float = 0.0
    """weight of `task.orientation` (0 in the rough-terrain task)."""
    torques: float = -1e-5
    """weight of `task.torques`."""
    dof_acc: float = -2.5e-7
    """weight of `task.dof_acc`."""
    feet_air_time: float = 1.0
    """weight of `task.feet_air_time`."""
    collision: float = -1.0
    """weight of `task.collision`."""
    action_rate: float = -0.01
    """weight of `task.action_rate`."""
    termination: float = 0.0
    """weight of `task.termination` (0 in legged_gym's defaults)."""


@dataclass
class EnvConfig:
    """The ANYmal C velocity-tracking task (legged_gym's, on MuJoCo)."""

    sim_dt: Positive = 0.0025
    """physics time step in seconds (legged_gym: 0.005; the contact study in PAPER_NOTES.md chose 0.0025)."""
    decimation: AtLeastOne = 8
    """physics steps per policy step (50 Hz policy: sim_dt * decimation = 0.02 s)."""
    haa_stop: bool = False
    """keep Menagerie's hip-abduction range (-0.72 ... 0.49, mirrored) as a joint stop; legged_gym's URDF has none."""
    base_inertia: Literal["legged_gym", "menagerie"] = "legged_gym"
    """base mass and inertia: "legged_gym" (26.37 kg, the URDF's base with every fixed link) or "menagerie" (19.20 kg)."""
    actuator: Literal["lagged_pd", "pd"] = "lagged_pd"
    """"lagged_pd": PD on a first-order torque lag at every physics step (actuator.py, the ANYdrive's measured response); "pd": MuJoCo's position actuator, kp 80, kv 2."""
    actuator_kp: NonNegative = 80.0
    """stiffness of the lagged PD law, N m/rad."""
    actuator_kd: NonNegative = 4.5
    """damping of the lagged PD law, N m s/rad."""
    actuator_lag_s: NonNegative = 0.0084
    """time constant of the torque lag, s (45 % of a torque step after 5 ms)."""
    joint_damping: NonNegative = 0.0
    """passive damping of every joint, N m s/rad (legged_gym's URDF: 0; Menagerie: 1)."""
    joint_frictionloss: NonNegative = 0.0
    """dry friction of every joint, N m (legged_gym's URDF: 0; Menagerie: 0.1)."""
    joint_armature: NonNegative = 0.0
    """rotor inertia added to every joint, kg m^2."""
    foot_solref: Tuple[float, ...] = (0.01, 2.0)
    """MuJoCo solref (time constant s, damping ratio) of the feet's contacts (the contact study, PAPER_NOTES.md)."""
    foot_solimp: Tuple[float, ...] = (0.9, 0.95, 0.001, 0.5, 2.0)
    """MuJoCo solimp of the feet's contacts."""
    cone: Literal["pyramidal", "elliptic"] = "elliptic"
    """MuJoCo friction cone: "pyramidal" or "elliptic"."""
    impratio: Annotated[float, Bounds(1)] = 100.0
    """MuJoCo impratio (friction-to-normal impedance ratio; elliptic cones only)."""
    noslip_iterations: NonNegativeInt = 0
    """MuJoCo noslip solver iterations (0: off)."""
    episode_length_s: Positive = 20.0
    """episode length before a time-out, seconds."""
    action_scale: Positive = 0.5
    """joint target = default angle + action_scale * action."""
    clip_actions: Positive = 100.0
    """actions are clipped to +-clip_actions (legged_gym)."""
    tracking_sigma: Positive = 0.25
    """sigma of the exponential tracking rewards."""
    only_positive_rewards: bool = True
    """clip the per-step total reward at zero before the termination term (legged_gym)."""
    feet_air_time_target: NonNegative = 0.5
    """seconds of air time that the feet-air-time term rewards beyond."""
    command_ranges: Tuple[Tuple[float, float], ...] = ((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0), (-3.14159, 3.14159))
    """uniform ranges of (vx m/s, vy m/s, yaw rate rad/s, heading rad)."""
    heading_command: bool = True
    """derive the yaw-rate command from a heading command: clip(0.5 * heading error, -1, 1)."""
    resampling_time_s: Positive = 10.0
    """seconds between command resamplings."""
    min_command_norm: NonNegative = 0.2
    """|v_cmd_xy| below this is set to zero (legged_gym)."""
    terminate_tilt_rad: NonNegative = 0.0
    """terminate when the base tilts more than this from upright, rad; 0: off (legged_gym ends episodes on base contact only)."""
    base_contact_force: Positive = 1.0
    """terminate when the base touches anything with more than this force, N."""
    curriculum: bool = True
    """legged_gym's terrain curriculum over the rows of the terrain grid."""
    max_init_terrain_level: NonNegativeInt = 5
    """robots start on a random row in [0, max_init_terrain_level]."""
    num_rows: AtLeastOne = 10
    """terrain rows (difficulty levels)."""
    num_cols: AtLeastOne = 20
    """terrain columns (replicas of the terrain type; legged_gym's 20)."""
    tile_size: Positive = 8.0
    """side of one terrain tile, metres."""
    border: NonNegative = 25.0
    """flat border around the tiles of a height field, metres (legged_gym's 25: wide enough that no robot walks off it within an episode, tests/test_terrain.py)."""
    stone_depth: Positive = 10.0
    """depth of the holes between stepping stones, metres (legged_gym's 10)."""
    randomize_reset: bool = False
    """legged_gym's reset randomisation (xy offset, base velocity, joint angles x U(0.5, 1.5)); off: one identical initial pose (paper Sec. 4.1)."""
    ground_friction: Positive = 1.0
    """friction of the terrain (legged_gym's static friction 1.0)."""
    foot_friction: Positive = 0.8
    """the feet's own friction when it is not randomised; a foot-ground contact gets the mean of the two (PhysX's average rule)."""
    randomize_friction: bool = True
    """draw each robot's foot friction from friction_range once, at construction (legged_gym)."""
    friction_range: Tuple[float, float] = (0.5, 1.25)
    """foot friction range of randomize_friction (legged_gym's ANYmal C)."""
    randomize_base_mass: bool = True
    """add a mass drawn from added_mass_range to each robot's base, once (legged_gym's ANYmal C)."""
    added_mass_range: Tuple[float, float] = (-5.0, 5.0)
    """kg added to the base by randomize_base_mass."""
    push_robots: bool = True
    """every push_interval_s, set every robot's base xy velocity to a random value (legged_gym)."""
    push_interval_s: Positive = 15.0
    """seconds between pushes."""
    max_push_vel_xy: NonNegative = 1.0
    """pushed base xy velocities are uniform in +-this, m/s."""
    add_noise: bool = True
    """add legged_gym's uniform observation noise (training only; evaluation turns it off)."""
    noise_level: NonNegative = 1.0
    """multiplier of the per-term noise scales."""
    rewards: RewardScales = field(default_factory=RewardScales)
    """reward scales."""


@dataclass
class PPOConfig:
    """PPO as rsl_rl ran it for legged_gym (paper Sec. 2.3, Table 1)."""

    actor_hidden: Tuple[int, ...] = (512, 256, 128)
    """actor MLP hidden sizes (ELU)."""
    critic_hidden: Tuple[int, ...] = (512, 256, 128)
    """critic MLP hidden sizes (ELU)."""
    init_std: Positive = 1.0
    """initial action standard deviation (state-independent)."""
    gamma: Fraction = 0.99
    """discount factor (Table 1's "0.01" read as a misprint; PAPER_NOTES.md)."""
    lam: Probability = 0.95
    """GAE lambda."""
    clip_param: Positive = 0.2
    """epsilon of the clipped surrogate, eq. (2) (Table 1)."""
    value_loss_coef: NonNegative = 1.0
    """c1 in eq. (4)."""
    use_clipped_value_loss: bool = True
    """clip the value loss as rsl_rl does."""
    entropy_coef: NonNegative = 0.005
    """constant entropy bonus of plain PPO (legged_gym's 0.01 collapsed one flat seed of three, PAPER_NOTES.md)."""
    num_learning_epochs: AtLeastOne = 5
    """epochs per update (Table 1)."""
    num_mini_batches: AtLeastOne = 4
    """minibatches per epoch (Table 1: 98304 / 24576)."""
    learning_rate: Positive = 1e-3
    """initial Adam learning rate."""
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    """"adaptive" (KL-based, rsl_rl) or "fixed"."""
    desired_kl: Positive = 0.01
    """target KL of the adaptive schedule (Table 1)."""
    max_grad_norm: Positive = 1.0
    """gradient-norm clip."""


@dataclass
class ECIMConfig:
    """The three ECIM modules (paper Sec. 3). Values the paper does not publish
    are ours; see PAPER_NOTES.md and each module's docstring."""

    use_aecpom: bool = True
    """adaptive entropy coefficient (Sec. 3.1); off: constant ppo.entropy_coef."""
    use_mcrf: bool = True
    """temporal and spatial smoothness losses (Sec. 3.2)."""
    use_imdeem: bool = True
    """intrinsic rewards (Sec. 3.3)."""
    entropy_schedule: Literal["decay", "paper", "constant"] = "decay"
    """beta_t schedule: "decay" (matches the text), "paper" (eq. (6) literally) or "constant"."""
    beta_max: NonNegative = 0.005
    """largest entropy coefficient (the grid search's best; 0.02 and above collapse learning, PAPER_NOTES.md)."""
    beta_min: NonNegative = 0.001
    """smallest entropy coefficient (decay schedule)."""
    tau: AtLeastOne = 200
    """moving-average window of completed-episode returns, eq. (5)."""
    R_max: NonNegative = 0.0
    """maximum discounted episode return; 0 = derive from the reward scales."""
    lambda_T: NonNegative = 0.003
    """weight of the temporal smoothness loss L_T, eq. (10) (the grid search's best of 0, 0.003, 0.01, 0.03)."""
    lambda_S: NonNegative = 0.015
    """weight of the spatial smoothness loss L_S, eq. (10) (scaled with lambda_T in the grid search)."""
    sigma: NonNegative = 0.05
    """std of the observation perturbation of L_S, in observation units."""
    mcrf_subsample: Fraction = 0.25
    """fraction of each minibatch on which L_T and L_S are estimated (cost control)."""
    eta_icm: NonNegative = 0.002
    """ICM reward weight, eq. (11) (0.02 swamped the early task reward, PAPER_NOTES.md)."""
    eta_rnd: NonNegative = 0.002
    """RND reward weight, eq. (12)."""
    eta_cnt: NonNegative = 0.0005
    """pseudo-count reward weight, eq. (14)."""
    pseudo_count_form: Literal["bellemare", "paper"] = "bellemare"
    """eq. (13): "bellemare" (Bellemare et al. 2016) or "paper" (as printed)."""
    novelty_state: Literal["proprio", "proprio+scan", "scan"] = "proprio+scan"
    """state used for novelty: "proprio", "proprio+scan" or "scan"."""
    intrinsic_lr: Positive = 1e-3
    """learning rate of the ICM and RND networks."""
    intrinsic_epochs: AtLeastOne = 1
    """passes over the rollout to train ICM and RND per iteration."""
    intrinsic_cap: NonNegative = 0.0
    """IMDEEM's dynamic adjustment (intrinsic.bonus_scale): a rollout's bonuses are scaled so that they sum to at
    most this times its task reward; 0: none (the first search's runs; a config.json without it means 0)."""
    reward_outlier_sigma: NonNegative = 5.0
    """the ICM and RND reward normalisers winsorise each raw error at mean + k std, and each discounted sum at
    mean +- k std, of their running statistics (intrinsic.RewardNormaliser); 0: Burda's as published (the first
    search's runs, whose r_icm a robot falling off the height field silenced; a config.json without it means 0)."""


@dataclass
class Budget:
    """How much to train: robots x steps x iterations, and how often to evaluate."""

    num_envs: int
    """parallel robots."""
    num_steps: int
    """policy steps per robot per iteration."""
    iterations: int
    """PPO iterations."""
    eval_every: int
    """evaluate every this many iterations (and at the end)."""
    eval_episodes: int
    """evaluation episodes per evaluation."""
    eval_seconds: float
    """length of one evaluation episode, seconds."""
    checkpoint_every: int
    """save a checkpoint every this many iterations (and at the end)."""


BUDGETS = {
    "smoke": Budget(num_envs=8, num_steps=8, iterations=3, eval_every=2, eval_episodes=2, eval_seconds=0.4, checkpoint_every=1),
    "tiny": Budget(num_envs=128, num_steps=24, iterations=12, eval_every=6, eval_episodes=4, eval_seconds=4.0, checkpoint_every=6),
    "sweep": Budget(num_envs=1024, num_steps=24, iterations=200, eval_every=25, eval_episodes=8, eval_seconds=20.0, checkpoint_every=25),
    "standard": Budget(num_envs=1024, num_steps=24, iterations=1000, eval_every=50, eval_episodes=8, eval_seconds=20.0, checkpoint_every=50),
    "paper": Budget(num_envs=2048, num_steps=24, iterations=2000, eval_every=50, eval_episodes=8, eval_seconds=20.0, checkpoint_every=50),
}
"""Named budgets. `sweep` is the grid search's short flat-ground budget (the standard robots, 200
iterations, evaluated every 25); `paper` is Sec. 4.1's protocol (2048 robots, 2000 iterations, evaluation every 50),
evaluated as `standard` is (8 episodes of 20 s), so that the two budgets' evaluations are one measurement."""

TERRAINS = ("flat", "slope", "slope_down", "rough", "stairs_up", "stairs_down", "stepping_stones")
"""Every terrain the project builds: Fig. 4's six plus the abstract's downward slope."""

PAPER_TERRAINS = ("flat", "slope", "rough", "stairs_up", "stairs_down", "stepping_stones")
"""The six terrains of Fig. 4 and Tables 3-7, in the paper's column order."""

TERRAIN_GROUPS = {"simple": ("flat",), "medium": ("slope", "rough"),
                  "complex": ("stairs_up", "stairs_down", "stepping_stones")}
"""Table 2's complexity groups (its footnote)."""

PRE_PLANT = dict(haa_stop=True, base_inertia="menagerie", actuator="pd", joint_damping=1.0,
                 joint_frictionloss=0.1, joint_armature=0.0, sim_dt=0.005, decimation=4,
                 foot_solref=(0.02, 1.0), foot_solimp=(0.9, 0.95, 0.001, 0.5, 2.0), cone="pyramidal",
                 impratio=1.0, noslip_iterations=3)
"""The EnvConfig values of the plant before legged_gym's robot was modelled (Menagerie's figures, an ideal
PD): what a config.json without the `actuator` key ran with (settings.from_dict fills them in)."""

PRE_GRID = dict(num_cols=4, border=5.0, stone_depth=1.0)
"""The ground before legged_gym's grid (10 x 4 tiles of 8 m inside a 5 m border, 90 x 42 m; holes 1 m deep between
the stepping stones): what a config.json without the `border` key ran on (settings.from_dict fills them in; one
that records num_cols keeps its own)."""

OLD_GRID = ("env.num_cols=4", "env.border=5", "env.stone_depth=1")
"""PRE_GRID as `--set` settings: the grid of the evidence set's committed runs (plan.EVIDENCE)."""

LEGGED_GYM_FLAT = ("env.rewards.orientation=-5", "env.rewards.torques=-2.5e-5", "env.rewards.feet_air_time=2",
                   "env.heading_command=false", "env.resampling_time_s=4",
                   "env.command_ranges=-1,1;-1,1;-1.5,1.5;-3.14159,3.14159", "env.friction_range=0,1.5")
"""legged_gym's flat-ground overrides of its ANYmal C task (`anymal_c_flat_config.py`) that the flat runs of
every plan take, as `--set` settings: its reward scales (orientation -5, torques -2.5e-5, feet air time 2),
commands (no heading command, resampled every 4 s, yaw rate +-1.5 rad/s) and foot friction range [0, 1.5]. Its
128-64-32 network is the evidence set's for every terrain; the height scan stays in the observation (constant on
flat: one observation layout for every terrain); PAPER_NOTES.md, "The plant"."""

FIRST_SEARCH = ("ecim.beta_max=0.005", "ecim.eta_icm=0.002", "ecim.eta_rnd=0.002", "ecim.eta_cnt=0.0005",
                "ecim.lambda_T=0.003", "ecim.lambda_S=0.015", "ecim.reward_outlier_sigma=0", "ecim.intrinsic_cap=0")
"""`--set` settings that keep the evidence set's runs what they were: ECIM with the weights of the first grid
search (200 iterations on flat ground, one seed a point, on the plant before), Burda's plain normaliser and no
cap on the bonus, written out so that they stay when ECIMConfig's defaults change."""

EVAL_OFF = dict(curriculum=False, add_noise=False, push_robots=False, randomize_friction=False,
                randomize_base_mass=False, randomize_reset=False)
"""EnvConfig fields that every evaluation sets: no curriculum, noise, pushes or randomisation."""

ENGINES = ("auto", "batch", "warp")
"""Physics engines by name (engine.py's, and "auto": warp on a CUDA device, else batch); checked by validate
(not a CHOICES entry: the engine is an execution setting, like the device)."""

VARIANTS = ("ppo", "ecim", "ecim_minus_aecpom", "ecim_minus_mcrf", "ecim_minus_imdeem")
"""The five variants the paper compares (Sec. 4.4)."""


def variant_config(name: str) -> ECIMConfig | None:
    """The ECIM configuration of a variant; None for plain PPO. Each ablation
    differs from `ecim` only in the module it removes."""
    if name not in VARIANTS:
        raise ValueError(f"unknown variant {name!r}; valid: {', '.join(VARIANTS)}")
    if name == "ppo":
        return None
    cfg = ECIMConfig()
    if name == "ecim_minus_aecpom":
        cfg.use_aecpom = False
    elif name == "ecim_minus_mcrf":
        cfg.use_mcrf = False
    elif name == "ecim_minus_imdeem":
        cfg.use_imdeem = False
    return cfg


@dataclass
class TrainConfig:
    """One training run."""

    variant: Literal[VARIANTS] = "ppo"
    """one of VARIANTS."""
    terrain: Literal[TERRAINS] = "flat"
    """terrain name (TERRAINS)."""
    seed: NonNegativeInt = 1
    """root seed; every random stream derives from it."""
    budget: Literal[tuple(BUDGETS)] = "standard"
    """name of the budget in BUDGETS."""
    num_envs: NonNegativeInt = 0
    """override of the budget's robots (0: the budget's)."""
    iterations: NonNegativeInt = 0
    """override of the budget's iterations (0: the budget's)."""
    nthread: AtLeastOne = 2
    """physics threads of mujoco.batch.Batch."""
    torch_threads: AtLeastOne = 2
    """torch intra-op threads."""
    device: str = "cpu"
    """torch device ("cpu", "cuda", ...)."""
    engine: str = "auto"
    """physics engine: "auto" (warp on a CUDA device, else batch), "batch" (mujoco.batch, CPU) or "warp" (MuJoCo Warp on the device; the gpu extra)."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """environment configuration."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO configuration."""
    ecim: ECIMConfig | None = None
    """ECIM configuration (None for plain PPO)."""

    def resolved_budget(self) -> Budget:
        """The budget with the command-line overrides applied."""
        if self.budget not in BUDGETS:
            raise ValueError(f"unknown budget {self.budget!r}; valid: {', '.join(BUDGETS)}")
        b = dataclasses.replace(BUDGETS[self.budget])
        if self.num_envs:
            b.num_envs = self.num_envs
        if self.iterations:
            b.iterations = self.iterations
        return b


EXEC_FIELDS = ("device", "nthread", "torch_threads", "engine")
"""TrainConfig fields that do not make a run another run (it may resume on other threads or an engine)."""


def to_dict(cfg) -> dict:
    """A JSON-ready dict of a (nested) config dataclass."""
    return dataclasses.asdict(cfg)
