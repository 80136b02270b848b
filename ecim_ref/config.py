"""Configuration: every default of ecim_ref lives here.

Paper section: Sec. 4.1 and Table 1 (PPO hyper-parameters, taken from Rudin et
al. 2021, legged_gym's ANYmal C task). Fields carry a one-line docstring each
(the string under the field), CleanRL style.

What the paper leaves open and what we chose: see PAPER_NOTES.md. In short,
Table 1's "discount factor 0.01, GAE discount factor 0.99" is read as gamma =
0.99, lambda = 0.95 (legged_gym) and an entropy coefficient of 0.01; its
batch of 98304 = 4096 x 24 is legged_gym's; the paper's text says 2048 robots,
which the `paper` budget uses (2048 x 24 = 49152 per iteration).

One source (the end of this file): `apply_overrides(cfg, ["ppo.learning_rate=3e-4", ...])`
sets any field by its dotted name, typed by its annotation (the command line's
`--set`); `from_dict` / `load_config` read a saved config.json back; `validate`
checks every value with one-line errors; `help_config` lists every field with
its default and docstring (`--help-config`).
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import difflib
import inspect
import json
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Tuple


@dataclass
class RewardScales:
    """legged_gym's reward terms for ANYmal C (rough-terrain task); each scale is
    multiplied by the policy dt (0.02 s) inside the environment."""

    tracking_lin_vel: float = 1.0
    """exp(-|v_cmd_xy - v_xy|^2 / sigma): linear velocity tracking."""
    tracking_ang_vel: float = 0.5
    """exp(-(w_cmd_z - w_z)^2 / sigma): yaw rate tracking."""
    lin_vel_z: float = -2.0
    """v_z^2: vertical base velocity."""
    ang_vel_xy: float = -0.05
    """w_x^2 + w_y^2: roll and pitch rate."""
    orientation: float = 0.0
    """|g_xy|^2 of the projected gravity (0 in the rough-terrain task)."""
    torques: float = -1e-5
    """sum tau^2 over the 12 joints."""
    dof_acc: float = -2.5e-7
    """sum ((qdot_t - qdot_{t-1}) / dt)^2."""
    feet_air_time: float = 1.0
    """sum over feet of (air time - 0.5 s) at touch-down, when |v_cmd_xy| > 0.1."""
    collision: float = -1.0
    """number of thigh and shank bodies in contact."""
    action_rate: float = -0.01
    """sum (a_{t-1} - a_t)^2."""
    termination: float = 0.0
    """1 on a termination that is not a time-out (0 in legged_gym's defaults)."""


@dataclass
class EnvConfig:
    """The ANYmal C velocity-tracking task (legged_gym's, on MuJoCo)."""

    sim_dt: float = 0.005
    """physics time step in seconds."""
    decimation: int = 4
    """physics steps per policy step (50 Hz policy)."""
    episode_length_s: float = 20.0
    """episode length before a time-out, seconds."""
    action_scale: float = 0.5
    """joint target = default angle + action_scale * action."""
    clip_actions: float = 100.0
    """actions are clipped to +-clip_actions (legged_gym)."""
    tracking_sigma: float = 0.25
    """sigma of the exponential tracking rewards."""
    only_positive_rewards: bool = True
    """clip the per-step total reward at zero before the termination term (legged_gym)."""
    feet_air_time_target: float = 0.5
    """seconds of air time that the feet-air-time term rewards beyond."""
    command_ranges: Tuple[Tuple[float, float], ...] = ((-1.0, 1.0), (-1.0, 1.0), (-1.0, 1.0), (-3.14159, 3.14159))
    """uniform ranges of (vx m/s, vy m/s, yaw rate rad/s, heading rad)."""
    heading_command: bool = True
    """derive the yaw-rate command from a heading command: clip(0.5 * heading error, -1, 1)."""
    resampling_time_s: float = 10.0
    """seconds between command resamplings."""
    min_command_norm: float = 0.2
    """|v_cmd_xy| below this is set to zero (legged_gym)."""
    terminate_tilt_rad: float = 0.0
    """terminate when the base tilts more than this from upright, rad; 0: off (legged_gym ends episodes on base contact only)."""
    base_contact_force: float = 1.0
    """terminate when the base touches anything with more than this force, N."""
    curriculum: bool = True
    """legged_gym's terrain curriculum over the rows of the terrain grid."""
    max_init_terrain_level: int = 5
    """robots start on a random row in [0, max_init_terrain_level]."""
    num_rows: int = 10
    """terrain rows (difficulty levels)."""
    num_cols: int = 4
    """terrain columns (replicas of the terrain type)."""
    tile_size: float = 8.0
    """side of one terrain tile, metres."""
    randomize_reset: bool = False
    """legged_gym's reset randomisation (xy offset, base velocity, joint angles x U(0.5, 1.5)); off: one identical initial pose (paper Sec. 4.1)."""
    ground_friction: float = 1.0
    """friction of the terrain (legged_gym's static friction 1.0)."""
    foot_friction: float = 0.8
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
    push_interval_s: float = 15.0
    """seconds between pushes."""
    max_push_vel_xy: float = 1.0
    """pushed base xy velocities are uniform in +-this, m/s."""
    add_noise: bool = True
    """add legged_gym's uniform observation noise (training only; evaluation turns it off)."""
    noise_level: float = 1.0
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
    init_std: float = 1.0
    """initial action standard deviation (state-independent)."""
    gamma: float = 0.99
    """discount factor (Table 1's "0.01" read as a misprint; PAPER_NOTES.md)."""
    lam: float = 0.95
    """GAE lambda."""
    clip_param: float = 0.2
    """epsilon of the clipped surrogate, eq. (2) (Table 1)."""
    value_loss_coef: float = 1.0
    """c1 in eq. (4)."""
    use_clipped_value_loss: bool = True
    """clip the value loss as rsl_rl does."""
    entropy_coef: float = 0.01
    """constant entropy bonus of plain PPO."""
    num_learning_epochs: int = 5
    """epochs per update (Table 1)."""
    num_mini_batches: int = 4
    """minibatches per epoch (Table 1: 98304 / 24576)."""
    learning_rate: float = 1e-3
    """initial Adam learning rate."""
    schedule: str = "adaptive"
    """"adaptive" (KL-based, rsl_rl) or "fixed"."""
    desired_kl: float = 0.01
    """target KL of the adaptive schedule (Table 1)."""
    max_grad_norm: float = 1.0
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
    entropy_schedule: str = "decay"
    """beta_t schedule: "decay" (matches the text), "paper" (eq. (6) literally) or "constant"."""
    beta_max: float = 0.01
    """largest entropy coefficient (= PPO's constant; 0.02 made the action std grow early, PAPER_NOTES.md)."""
    beta_min: float = 0.001
    """smallest entropy coefficient (decay schedule)."""
    tau: int = 200
    """moving-average window of completed-episode returns, eq. (5)."""
    R_max: float = 0.0
    """maximum discounted episode return; 0 = derive from the reward scales."""
    lambda_T: float = 0.01
    """weight of the temporal smoothness loss L_T, eq. (10)."""
    lambda_S: float = 0.05
    """weight of the spatial smoothness loss L_S, eq. (10)."""
    sigma: float = 0.05
    """std of the observation perturbation of L_S, in observation units."""
    mcrf_subsample: float = 0.25
    """fraction of each minibatch on which L_T and L_S are estimated (cost control)."""
    eta_icm: float = 0.002
    """ICM reward weight, eq. (11) (0.02 swamped the early task reward, PAPER_NOTES.md)."""
    eta_rnd: float = 0.002
    """RND reward weight, eq. (12)."""
    eta_cnt: float = 0.0005
    """pseudo-count reward weight, eq. (14)."""
    pseudo_count_form: str = "bellemare"
    """eq. (13): "bellemare" (Bellemare et al. 2016) or "paper" (as printed)."""
    novelty_state: str = "proprio+scan"
    """state used for novelty: "proprio", "proprio+scan" or "scan"."""
    intrinsic_lr: float = 1e-3
    """learning rate of the ICM and RND networks."""
    intrinsic_epochs: int = 1
    """passes over the rollout to train ICM and RND per iteration."""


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
    "paper": Budget(num_envs=2048, num_steps=24, iterations=2000, eval_every=50, eval_episodes=16, eval_seconds=20.0, checkpoint_every=50),
}
"""Named budgets. `sweep` is the grid search's short flat-ground budget (the standard robots, 200
iterations, evaluated every 25); `paper` is Sec. 4.1's protocol (2048 robots, 2000 iterations, evaluation every 50)."""

TERRAINS = ("flat", "slope", "slope_down", "rough", "stairs_up", "stairs_down", "stepping_stones")
"""Every terrain the project builds: Fig. 4's six plus the abstract's downward slope."""

PAPER_TERRAINS = ("flat", "slope", "rough", "stairs_up", "stairs_down", "stepping_stones")
"""The six terrains of Fig. 4 and Tables 3-7, in the paper's column order."""

TERRAIN_GROUPS = {"simple": ("flat",), "medium": ("slope", "rough"),
                  "complex": ("stairs_up", "stairs_down", "stepping_stones")}
"""Table 2's complexity groups (its footnote)."""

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

    variant: str = "ppo"
    """one of VARIANTS."""
    terrain: str = "flat"
    """terrain name (ecim_ref.terrain.TERRAINS)."""
    seed: int = 1
    """root seed; every random stream derives from it."""
    budget: str = "standard"
    """name of the budget in BUDGETS."""
    num_envs: int = 0
    """override of the budget's robots (0: the budget's)."""
    iterations: int = 0
    """override of the budget's iterations (0: the budget's)."""
    nthread: int = 2
    """physics threads of mujoco.batch.Batch."""
    torch_threads: int = 2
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


def to_dict(cfg) -> dict:
    """A JSON-ready dict of a (nested) config dataclass."""
    return dataclasses.asdict(cfg)


# ---------------------------------------------------------------------------
# One source: every field above can be set by name (`--set ppo.learning_rate=3e-4`),
# saved and loaded back (config.json), checked (validate) and listed with its
# docstring (--help-config). The types come from the field annotations.

CHOICES = {
    "variant": VARIANTS,
    "terrain": TERRAINS,
    "budget": tuple(BUDGETS),
    "ppo.schedule": ("adaptive", "fixed"),
    "ecim.entropy_schedule": ("decay", "paper", "constant"),
    "ecim.pseudo_count_form": ("bellemare", "paper"),
    "ecim.novelty_state": ("proprio", "proprio+scan", "scan"),
}
"""The string fields that take one of a few names (checked by validate, listed by --help-config)."""

LEGACY_KEYS = {"env.randomize": "env.randomize_reset"}
"""config.json keys of older versions that from_dict still reads: old name -> today's field."""

DERIVED_KEYS = ("resolved_budget", "code")
"""config.json keys that train.py writes beside the fields (the budget they resolve to, the code
version that ran); from_dict skips them."""


def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _group_of(tp):
    """The dataclass a field's annotation names (also inside `X | None`), else None."""
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return tp
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        inner = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(inner) == 1 and dataclasses.is_dataclass(inner[0]):
            return inner[0]
    return None


def _describe_type(tp) -> str:
    if tp is bool:
        return "true/false"
    if tp in (int, float, str):
        return {int: "integer", float: "number", str: "string"}[tp]
    args = typing.get_args(tp)
    if len(args) == 2 and args[1] is Ellipsis:
        if typing.get_origin(args[0]) is tuple:
            return "pairs lo,hi;lo,hi;..."
        return f"comma-separated {_describe_type(args[0])}s"
    return f"{len(args)} comma-separated {_describe_type(args[0])}s"


def _convert(tp, value, name: str):
    """`value` (as Python or JSON holds it) as the annotated type `tp`, or ValueError."""
    bad = ValueError(f"{name} must be {_describe_type(tp)}, got {value!r}")
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise bad
        if len(args) == 2 and args[1] is Ellipsis:
            elems = [args[0]] * len(value)
        elif len(value) == len(args):
            elems = list(args)
        else:
            raise bad
        return tuple(_convert(t, v, name) for t, v in zip(elems, value))
    raise TypeError(f"{name}: no conversion for the annotation {tp!r}")


def _parse(tp, text: str, name: str):
    """A command-line string as the annotated type `tp`: true/false, 3, 3e-4, text,
    512,256,128 for a tuple, -1,1;-1,1 for a tuple of pairs (or a Python literal)."""
    text = text.strip()
    if tp is bool:
        low = text.lower()
        if low in ("true", "1", "yes", "on"):
            return True
        if low in ("false", "0", "no", "off"):
            return False
        raise ValueError(f"{name} must be true or false, got {text!r}")
    if tp in (int, float):
        try:
            value = tp(text)
        except ValueError:
            raise ValueError(f"{name} must be {'an integer' if tp is int else 'a number'}, got {text!r}") from None
        return _convert(tp, value, name)
    if tp is str:
        return text
    if typing.get_origin(tp) is tuple:
        if text[:1] in "([":
            try:
                return _convert(tp, ast.literal_eval(text), name)
            except (ValueError, SyntaxError):
                raise ValueError(f"{name} must be {_describe_type(tp)}, got {text!r}") from None
        args = typing.get_args(tp)
        nested = typing.get_origin(args[0]) is tuple
        parts = [p for p in text.split(";" if nested else ",")] if text else []
        if len(args) == 2 and args[1] is Ellipsis:
            elems = [args[0]] * len(parts)
        elif len(parts) == len(args):
            elems = list(args)
        else:
            raise ValueError(f"{name} must be {_describe_type(tp)}, got {text!r}")
        return tuple(_parse(t, p, name) for t, p in zip(elems, parts))
    raise ValueError(f"{name} is a group of settings: set its fields ({name}.FIELD=VALUE)")


def format_value(value) -> str:
    """The command-line form of a field's value (the inverse of the --set parser)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        if value and isinstance(value[0], tuple):
            return ";".join(format_value(v) for v in value)
        return ",".join(format_value(v) for v in value)
    return str(value)


def field_names(cls=None, prefix: str = "") -> list[str]:
    """Every settable dotted name, in declaration order (ECIM's under `ecim.`)."""
    cls = cls or TrainConfig
    out = []
    for f in dataclasses.fields(cls):
        group = _group_of(_hints(cls)[f.name])
        out += field_names(group, f"{prefix}{f.name}.") if group else [prefix + f.name]
    return out


def _lookup(cfg, name: str):
    """(object holding the field, field name, its annotation) of a dotted name, or ValueError."""
    obj, parts = cfg, name.split(".")
    for i, part in enumerate(parts):
        hints = _hints(type(obj))
        if part not in hints:
            close = difflib.get_close_matches(name, field_names(), n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ValueError(f"unknown setting {name!r}{hint} (--help-config lists them)")
        if i == len(parts) - 1:
            return obj, part, hints[part]
        obj = getattr(obj, part)
        if not dataclasses.is_dataclass(obj):
            raise ValueError(f"unknown setting {name!r}: {'.'.join(parts[:i + 1])} has no fields")


def field_type(name: str):
    """The annotation of a dotted field name (ECIM's under `ecim.`), or ValueError."""
    return _lookup(TrainConfig(variant="ecim", ecim=ECIMConfig()), name)[2]


def parse_value(name: str, text: str, tp=None):
    """A command-line string as the value of field `name` (of type tp if given)."""
    return _parse(field_type(name) if tp is None else tp, text, name)


def apply_overrides(cfg: TrainConfig, overrides, ppo_skips_ecim: bool = False) -> TrainConfig:
    """A copy of cfg with "NAME=VALUE" overrides applied (`env.push_robots=false`,
    `ppo.actor_hidden=128,64,32`, `env.command_ranges=-1,1;-1,1;-1,1;-3.14,3.14`).

    `variant` is applied first and resets `ecim` to that variant's ECIMConfig;
    `ecim.*` then changes that ECIMConfig. For plain PPO an `ecim.*` override is
    an error (or skipped, with ppo_skips_ecim: a plan that mixes variants).
    Types come from the field annotations; the values are checked by validate().
    """
    cfg = copy.deepcopy(cfg)
    items = []
    for item in overrides:
        name, sep, text = str(item).partition("=")
        name = name.strip()
        if not sep or not name:
            raise ValueError(f"bad setting {item!r}: use NAME=VALUE, e.g. ppo.learning_rate=3e-4")
        items.append((name, text))
    for name, text in sorted(items, key=lambda it: it[0] != "variant"):  # stable: the variant first
        if name == "variant":
            cfg.variant = text.strip()
            cfg.ecim = variant_config(cfg.variant)
            continue
        if name == "ecim" or name.startswith("ecim."):
            if cfg.variant == "ppo":
                if ppo_skips_ecim:
                    continue
                raise ValueError(f"{name}: variant 'ppo' has no ECIM configuration (choose an ECIM variant)")
            if cfg.ecim is None:
                cfg.ecim = variant_config(cfg.variant)
        obj, attr, tp = _lookup(cfg, name)
        setattr(obj, attr, _parse(tp, text, name))
    return cfg


def _build(cls, d, prefix: str):
    if not isinstance(d, dict):
        raise ValueError(f"config key {prefix.rstrip('.') or '(top)'} must be a mapping, got {d!r}")
    hints, names = _hints(cls), [f.name for f in dataclasses.fields(cls)]
    unknown = [k for k in d if k not in names]
    if unknown:
        raise ValueError(f"unknown config key {prefix}{unknown[0]} (a config of another version of ecim_ref?)")
    kw = {}
    for name in names:
        if name not in d:  # an older file: today's default
            continue
        tp, v, where = hints[name], d[name], prefix + name
        group = _group_of(tp)
        if group is None:
            kw[name] = _convert(tp, v, where)
        elif v is None and group is not tp:  # `ecim: null` for plain PPO
            kw[name] = None
        else:
            kw[name] = _build(group, v, where + ".")
    return cls(**kw)


def from_dict(d: dict) -> TrainConfig:
    """The TrainConfig of a saved config.json (or to_dict) dict, validated: tuples
    and nested dataclasses restored, `ecim` None or an ECIMConfig. Keys of
    LEGACY_KEYS are renamed, DERIVED_KEYS skipped, any other unknown key is an
    error; fields missing from an older file take today's defaults."""
    if not isinstance(d, dict):
        raise ValueError(f"a config must be a mapping, got {type(d).__name__}")
    d = copy.deepcopy(d)
    for k in DERIVED_KEYS:
        d.pop(k, None)
    for old, new in LEGACY_KEYS.items():
        *path, old_leaf = old.split(".")
        holder = d
        for p in path:
            holder = holder.get(p) if isinstance(holder, dict) else None
        if isinstance(holder, dict) and old_leaf in holder:
            new_leaf = new.split(".")[-1]
            if new_leaf in holder:
                raise ValueError(f"config has both {old} (legacy) and {new}")
            holder[new_leaf] = holder.pop(old_leaf)
    return validate(_build(TrainConfig, d, ""))


def load_config(path) -> TrainConfig:
    """from_dict of a config.json (or of the config.json inside a run folder)."""
    path = Path(path)
    if path.is_dir():
        path = path / "config.json"
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"no config file {path}") from None
    except (OSError, ValueError) as e:
        raise ValueError(f"cannot read {path}: {e}") from None
    try:
        return from_dict(d)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def _check_types(obj, prefix: str) -> None:
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        v, tp, where = getattr(obj, f.name), hints[f.name], prefix + f.name
        group = _group_of(tp)
        if group is None:
            if _convert(tp, v, where) != v:  # e.g. a list where the field is a tuple
                raise ValueError(f"{where} must be {_describe_type(tp)}, got {v!r}")
        elif v is None and group is not tp:
            continue
        elif not isinstance(v, group):
            raise ValueError(f"{where} must be a {group.__name__}, got {v!r}")
        else:
            _check_types(v, where + ".")


_POS, _NONNEG = (lambda v: v > 0, "> 0"), (lambda v: v >= 0, ">= 0")
_AT_LEAST_1 = (lambda v: v >= 1, ">= 1")
_UNIT = (lambda v: 0 < v <= 1, "in (0, 1]")
RANGES = {
    "seed": _NONNEG, "num_envs": _NONNEG, "iterations": _NONNEG, "nthread": _AT_LEAST_1,
    "torch_threads": _AT_LEAST_1,
    "env.sim_dt": _POS, "env.decimation": _AT_LEAST_1, "env.episode_length_s": _POS, "env.action_scale": _POS,
    "env.clip_actions": _POS, "env.tracking_sigma": _POS, "env.feet_air_time_target": _NONNEG,
    "env.resampling_time_s": _POS, "env.min_command_norm": _NONNEG, "env.terminate_tilt_rad": _NONNEG,
    "env.base_contact_force": _POS, "env.max_init_terrain_level": _NONNEG, "env.num_rows": _AT_LEAST_1,
    "env.num_cols": _AT_LEAST_1, "env.tile_size": _POS, "env.ground_friction": _POS, "env.foot_friction": _POS,
    "env.push_interval_s": _POS, "env.max_push_vel_xy": _NONNEG, "env.noise_level": _NONNEG,
    "ppo.init_std": _POS, "ppo.gamma": _UNIT, "ppo.lam": (lambda v: 0 <= v <= 1, "in [0, 1]"),
    "ppo.clip_param": _POS, "ppo.value_loss_coef": _NONNEG, "ppo.entropy_coef": _NONNEG,
    "ppo.num_learning_epochs": _AT_LEAST_1, "ppo.num_mini_batches": _AT_LEAST_1, "ppo.learning_rate": _POS,
    "ppo.desired_kl": _POS, "ppo.max_grad_norm": _POS,
    "ecim.beta_max": _NONNEG, "ecim.beta_min": _NONNEG, "ecim.tau": _AT_LEAST_1, "ecim.R_max": _NONNEG,
    "ecim.lambda_T": _NONNEG, "ecim.lambda_S": _NONNEG, "ecim.sigma": _NONNEG, "ecim.mcrf_subsample": _UNIT,
    "ecim.eta_icm": _NONNEG, "ecim.eta_rnd": _NONNEG, "ecim.eta_cnt": _NONNEG, "ecim.intrinsic_lr": _POS,
    "ecim.intrinsic_epochs": _AT_LEAST_1,
}
"""Range of each numeric field that has one (validate); floats must also be finite."""


def validate(cfg: TrainConfig) -> TrainConfig:
    """Check every value of cfg; ValueError with a one-line message naming the
    field at the first bad one. Returns cfg (for chaining)."""
    if not isinstance(cfg, TrainConfig):
        raise ValueError(f"expected a TrainConfig, got {type(cfg).__name__}")
    _check_types(cfg, "")
    groups = {"": cfg, "env.": cfg.env, "env.rewards.": cfg.env.rewards, "ppo.": cfg.ppo, "ecim.": cfg.ecim}

    def value(name):
        prefix, _, leaf = name.rpartition(".")
        return getattr(groups[prefix + "." if prefix else ""], leaf)

    for name, valid in CHOICES.items():
        if name.startswith("ecim.") and cfg.ecim is None:
            continue
        if value(name) not in valid:
            raise ValueError(f"unknown {name} {value(name)!r}; valid: {', '.join(valid)}")
    for name, (ok, what) in RANGES.items():
        if name.startswith("ecim.") and cfg.ecim is None:
            continue
        if not ok(value(name)):
            raise ValueError(f"{name} must be {what}, got {value(name)!r}")
    if not re.fullmatch(r"cpu|cuda(:\d+)?|mps", cfg.device):
        raise ValueError(f"device must be cpu, cuda, cuda:N or mps, got {cfg.device!r}")
    if cfg.engine not in ENGINES:
        raise ValueError(f"unknown engine {cfg.engine!r}; valid: {', '.join(ENGINES)}")
    if cfg.engine == "warp" and cfg.device == "mps":
        raise ValueError("engine warp runs on cpu (Warp's CPU device) or cuda, not on device mps")
    for name in ("ppo.actor_hidden", "ppo.critic_hidden"):
        sizes = value(name)
        if not sizes or min(sizes) < 1:
            raise ValueError(f"{name} must be one or more sizes >= 1, got {format_value(sizes)!r}")
    if len(cfg.env.command_ranges) != 4:
        raise ValueError(f"env.command_ranges must be 4 ranges (vx, vy, yaw rate, heading), "
                         f"got {len(cfg.env.command_ranges)}")
    for name in ("env.command_ranges", "env.friction_range", "env.added_mass_range"):
        ranges = value(name) if name == "env.command_ranges" else (value(name),)
        for lo, hi in ranges:
            if lo > hi:
                raise ValueError(f"{name}: a range's low end exceeds its high end ({format_value(value(name))})")
    if cfg.env.friction_range[0] <= 0:
        raise ValueError(f"env.friction_range must be > 0, got {format_value(cfg.env.friction_range)}")
    if cfg.variant == "ppo" and cfg.ecim is not None:
        raise ValueError("variant 'ppo' takes no ECIM configuration (ecim must be None)")
    if cfg.ecim is not None:
        want = variant_config(cfg.variant)
        for flag in ("use_aecpom", "use_mcrf", "use_imdeem"):
            if getattr(cfg.ecim, flag) != getattr(want, flag):
                fix = "ecim" if getattr(cfg.ecim, flag) else f"ecim_minus_{flag[4:]}"
                raise ValueError(f"ecim.{flag}={format_value(getattr(cfg.ecim, flag))} contradicts variant "
                                 f"{cfg.variant!r} (use variant {fix} instead)")
        if cfg.ecim.beta_min > cfg.ecim.beta_max:
            raise ValueError(f"ecim.beta_min ({cfg.ecim.beta_min!r}) must not exceed ecim.beta_max "
                             f"({cfg.ecim.beta_max!r})")
    b = cfg.resolved_budget()
    if cfg.ppo.num_mini_batches > b.num_envs * b.num_steps:
        raise ValueError(f"ppo.num_mini_batches ({cfg.ppo.num_mini_batches}) exceeds the batch of "
                         f"{b.num_envs} x {b.num_steps} samples")
    return cfg


def field_docs(cls) -> dict:
    """{field: docstring} of a config dataclass: the string literal under each field."""
    tree = ast.parse(inspect.getsource(cls))
    body, docs = tree.body[0].body, {}
    for node, nxt in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
            docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def help_config(base: TrainConfig | None = None) -> str:
    """Every settable field with its type, default (of `base`) and docstring: --help-config."""
    base = base or TrainConfig()
    ecim = base.ecim or variant_config("ecim" if base.variant == "ppo" else base.variant)
    lines = ["Every configuration field; set any with --set NAME=VALUE (repeatable), e.g.",
             "  --set env.push_robots=false --set ppo.actor_hidden=128,64,32 --set ecim.beta_max=0.02",
             "Values: true/false, numbers, text; tuples comma-separated (512,256,128), tuples of pairs",
             "lo,hi;lo,hi. ecim.* applies to the ECIM variants (their defaults shown); it is an error for ppo.", ""]

    def walk(cls, obj, prefix):
        docs = field_docs(cls)
        for f in dataclasses.fields(cls):
            tp = _hints(cls)[f.name]
            group = _group_of(tp)
            if group is not None:
                lines.append(f"[{prefix}{f.name}] {docs.get(f.name, '')}")
                walk(group, ecim if group is ECIMConfig else getattr(obj, f.name), f"{prefix}{f.name}.")
                continue
            choices = CHOICES.get(prefix + f.name)
            kind = " | ".join(choices) if choices else _describe_type(tp)
            lines.append(f"  {prefix}{f.name} = {format_value(getattr(obj, f.name))}  ({kind})")
            lines.append(f"      {docs.get(f.name, '')}")

    walk(TrainConfig, base, "")
    return "\n".join(lines)


def add_cli_arguments(parser, shorthands=(), defaults: TrainConfig | None = None) -> None:
    """The configuration options of a command: --set NAME=VALUE (repeatable),
    --help-config, and `--NAME VALUE` shorthands for the top-level fields named
    (their defaults and help come from `defaults`, else TrainConfig())."""
    import argparse
    defaults = defaults or TrainConfig()
    docs = field_docs(TrainConfig)
    hints = _hints(TrainConfig)
    for name in shorthands:
        what = f"one of {', '.join(CHOICES[name])}" if name in CHOICES else docs[name].rstrip(".")
        parser.add_argument(f"--{name.replace('_', '-')}", dest=name, default=None, type=hints[name],
                            metavar=name.upper(), help=f"{what}; default {getattr(defaults, name)}")
    parser.add_argument("--set", dest="set", action="append", default=[], metavar="NAME=VALUE",
                        help="set any configuration field, e.g. env.push_robots=false, ppo.learning_rate=3e-4 "
                             "(repeatable; see --help-config)")

    class HelpConfig(argparse.Action):
        def __init__(self, option_strings, dest, **kw):
            super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

        def __call__(self, parser, namespace, values, option_string=None):
            print(help_config(defaults))
            parser.exit()

    parser.add_argument("--help-config", action=HelpConfig,
                        help="list every configuration field with its default and meaning, and exit")


def config_from_args(args, shorthands=(), defaults: TrainConfig | None = None,
                     ppo_skips_ecim: bool = False) -> TrainConfig:
    """The validated TrainConfig of a command line: `defaults`, then the shorthands
    given, then the --set overrides in order (a later one wins)."""
    sets = [f"{n}={getattr(args, n)}" for n in shorthands if getattr(args, n, None) is not None]
    cfg = apply_overrides(defaults or TrainConfig(), sets + list(getattr(args, "set", [])), ppo_skips_ecim)
    return validate(cfg)
