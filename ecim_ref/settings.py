"""Configurations from text, with one mechanism: `--set`, config.json and one validation.

Every field of the dataclasses in `config.py` can be set by its dotted name,
typed by its annotation (`apply_overrides(cfg, ["ppo.learning_rate=3e-4",
"env.push_robots=false"])`, the command line's `--set`); a saved config.json
loads back into the dataclasses (`from_dict`, `load_config`); `validate`
checks every value with one-line errors; `help_config` lists every field with
its default and docstring (`--help-config`). A command's options are derived
from the dataclasses by `arguments.add_cli_arguments` / `config_from_args`,
so the command line never restates a default. Standard library only.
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
from pathlib import Path

from .config import ENGINES, PRE_GRID, PRE_PLANT, Bounds, ECIMConfig, RewardScales, TrainConfig, variant_config


# ---------------------------------------------------------------------------
# One source: every field above can be set by name (`--set ppo.learning_rate=3e-4`),
# saved and loaded back (config.json), checked (validate) and listed with its
# docstring (--help-config). The types come from the field annotations.

def _is_choice(tp) -> bool:
    return typing.get_origin(tp) is typing.Literal


def _choices(cls=TrainConfig, prefix: str = "") -> dict:
    """{field: its names} of every field annotated `Literal[...]` in the config dataclasses."""
    out = {}
    for name, tp in typing.get_type_hints(cls).items():
        if _is_choice(tp):
            out[prefix + name] = typing.get_args(tp)
        else:
            group = next((a for a in (tp, *typing.get_args(tp)) if dataclasses.is_dataclass(a)), None)
            if group is not None:
                out.update(_choices(group, f"{prefix}{name}."))
    return out


CHOICES = _choices()
"""The string fields that take one of a few names, read from their `Literal` annotations in config.py
(checked by validate, listed by --help-config)."""

LEGACY_KEYS = {"env.randomize": "env.randomize_reset"}
"""config.json keys of older versions that from_dict still reads: old name -> today's field."""

DERIVED_KEYS = ("resolved_budget", "code", "resumed", "evaluation", "cut")
"""config.json keys that train.py writes beside the fields (the budget they resolve to, the code
version that ran, how it is evaluated, what a cut run was cut from); from_dict skips them."""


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
    if _is_choice(tp):
        return "one of " + ", ".join(typing.get_args(tp))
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
    if tp is str or _is_choice(tp):  # a choice's name is checked by validate (CHOICES)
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
    if tp is str or _is_choice(tp):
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
    error; the values an older file ran with but does not record are filled in
    (`with_legacy_values`), any other missing field takes today's default."""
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
    return validate(_build(TrainConfig, with_legacy_values(d), ""))


def with_legacy_values(d: dict) -> dict:
    """A copy of a config dict with the values an older config.json ran with but does not record: PRE_PLANT
    where it has no `env.actuator` (written before the plant settings), PRE_GRID where it has no `env.border`
    (written before legged_gym's grid), Burda's normaliser where its `ecim` has no `reward_outlier_sigma`
    (written before the winsorising one), no cap on the bonus where it has no `intrinsic_cap`; the keys it records are kept."""
    d = copy.deepcopy(d)
    env = d.get("env")
    for marker, values in (("actuator", PRE_PLANT), ("border", PRE_GRID)):
        if isinstance(env, dict) and marker not in env:
            for k, v in values.items():
                env.setdefault(k, v)
    ecim = d.get("ecim")
    if isinstance(ecim, dict):  # written before the intrinsic normalisers winsorised / the bonus was capped
        ecim.setdefault("reward_outlier_sigma", 0.0)
        ecim.setdefault("intrinsic_cap", 0.0)
    return d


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


EXEC_KEYS = ("device", "engine", "nthread", "torch_threads", "code", "resumed", "evaluation", "cut")
"""config.json keys that do not make a run another run: where and how it executes (a run may resume on
other threads, a device or an engine), the records training adds (the code version, the resumes, how the
periodic evaluations are made, which runs written before it lack) and "cut" (the run is the first
iterations of a longer one, `cut`). Every other key changes results."""


def expected_config(cfg: TrainConfig) -> dict:
    """The config.json that training writes for cfg (its configuration and resolved budget), as JSON
    would read it back."""
    d = dataclasses.asdict(cfg)
    d["resolved_budget"] = dataclasses.asdict(cfg.resolved_budget())
    return json.loads(json.dumps(d, sort_keys=True))


def _diff(a: dict, b: dict, prefix: str = "") -> dict:
    out = {}
    for k in sorted(set(a) | set(b)):
        if not prefix and k in EXEC_KEYS:
            continue
        if isinstance(a.get(k), dict) and isinstance(b.get(k), dict):
            out.update(_diff(a[k], b[k], f"{prefix}{k}."))
        elif a.get(k) != b.get(k):
            out[prefix + k] = (a.get(k), b.get(k))
    return out


def config_differences(found: dict, cfg: TrainConfig) -> dict:
    """The one comparison of a saved configuration with a run's (the plan's status, `train --resume`,
    the sweep): {dotted field: (found's value, cfg's)} for every field that changes results (EXEC_KEYS
    aside) in which `found`, a config.json (or a checkpoint's config) as JSON reads it, differs from
    `expected_config(cfg)`. `found` is read by from_dict first, so a field an older (or hand-written)
    file lacks counts as today's default; its recorded `resolved_budget`, where it has one, is compared
    as written (a budget whose definition changed since is another run), after the fields themselves.
    ValueError (from_dict's) for a file that is no configuration."""
    def filled(c):  # training fills an ECIM variant's unset configuration in (Trainer)
        return dataclasses.replace(c, ecim=variant_config(c.variant)) if c.ecim is None else c
    full, ours = expected_config(filled(from_dict(found))), expected_config(filled(cfg))
    if isinstance(found.get("resolved_budget"), dict):
        full["resolved_budget"] = json.loads(json.dumps(found["resolved_budget"]))
    else:  # a file without it: its budget follows from the fields compared
        del full["resolved_budget"], ours["resolved_budget"]
    diff = _diff(full, ours)
    return dict(sorted(diff.items(), key=lambda kv: kv[0].startswith("resolved_budget.")))  # the fields set first


def describe_differences(diff: dict, most: int = 4) -> str:
    """`field (A there, B here), ...` of config_differences' result, the first `most` of them."""
    def plain(v):  # JSON's lists as the tuples format_value writes
        return tuple(plain(x) for x in v) if isinstance(v, list) else v

    def text(v):
        t = "null" if v is None else "{...}" if isinstance(v, dict) else format_value(plain(v))
        return t if len(t) <= 40 else t[:37] + "..."
    shown = [f"{k} ({text(a)} there, {text(b)} here)" for k, (a, b) in list(diff.items())[:most]]
    return ", ".join(shown) + (f" and {len(diff) - most} more" if len(diff) > most else "")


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


def _ranges(cls=TrainConfig, prefix: str = "") -> dict:
    """{field: its Bounds} of every field annotated `Annotated[..., Bounds(...)]` in the config dataclasses."""
    out = {}
    for name, tp in typing.get_type_hints(cls, include_extras=True).items():
        bounds = [m for m in getattr(tp, "__metadata__", ()) if isinstance(m, Bounds)]
        group = _group_of(tp)
        if bounds:
            out[prefix + name] = bounds[0]
        elif group is not None:
            out.update(_ranges(group, f"{prefix}{name}."))
    return out


RANGES = _ranges()
"""The Bounds of each numeric field that has one, read from its annotation in config.py (validate)."""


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
    for name, bounds in RANGES.items():
        if name.startswith("ecim.") and cfg.ecim is None:
            continue
        if not bounds.holds(value(name)):
            raise ValueError(f"{name} must be {bounds}, got {value(name)!r}")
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
    if cfg.env.friction_range[0] < 0:
        raise ValueError(f"env.friction_range must be >= 0, got {format_value(cfg.env.friction_range)}")
    for name, n in (("env.foot_solref", 2), ("env.foot_solimp", 5)):
        if len(value(name)) != n or not all(math.isfinite(x) for x in value(name)):
            raise ValueError(f"env.{name[4:]} must be {n} finite numbers, got {format_value(value(name))!r}")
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


def _function_docs(path: Path) -> dict:
    """{name: docstring on one line} of the top-level functions of a Python file, read without importing it."""
    tree = ast.parse(path.read_text())
    return {n.name: " ".join((ast.get_docstring(n) or "").split()) for n in tree.body if isinstance(n, ast.FunctionDef)}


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
        if cls is RewardScales:  # what each term computes is written once, in task.py
            terms = _function_docs(Path(__file__).with_name("task.py"))  # read, not imported: no torch for help
            docs = {k: f"{d} {terms[k]}" if k in terms else d for k, d in docs.items()}
        for f in dataclasses.fields(cls):
            tp = _hints(cls)[f.name]
            group = _group_of(tp)
            if group is not None:
                lines.append(f"[{prefix}{f.name}] {docs.get(f.name, '')}")
                walk(group, ecim if group is ECIMConfig else getattr(obj, f.name), f"{prefix}{f.name}.")
                continue
            choices = CHOICES.get(prefix + f.name)
            kind = " | ".join(choices) if choices else _describe_type(tp)
            if prefix + f.name in RANGES:
                kind += f", {RANGES[prefix + f.name]}"
            lines.append(f"  {prefix}{f.name} = {format_value(getattr(obj, f.name))}  ({kind})")
            lines.append(f"      {docs.get(f.name, '')}")

    walk(TrainConfig, base, "")
    return "\n".join(lines)
