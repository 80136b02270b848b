"""The command line of the entry points (`python -m ecim_ref ...`, reproduce.sh, the scripts): a
command's configuration options derived from the dataclasses (`--set NAME=VALUE`, `--help-config`,
`--NAME` shorthands; `add_cli_arguments`, `config_from_args`), the values a command takes beside them
(a velocity command, seconds, robots: argparse types with one-line errors), the one-line parser and
the engine options. Setting, loading and checking a field by name is `settings.py`'s.
"""

from __future__ import annotations

import argparse
import math
import typing

from .config import ENGINES, TrainConfig
from .settings import CHOICES, apply_overrides, field_docs, help_config, validate

class OneLineParser(argparse.ArgumentParser):
    """argparse whose errors (an unknown option, a bad value) are one line `error: ...`, exit 2."""

    def error(self, message):
        self.exit(2, f"error: {message}\n")


def command_arg(text: str) -> tuple[float, float, float]:
    """An argparse type: a velocity command `vx,vy,yaw_rate` of three finite numbers (m/s, m/s, rad/s)."""
    try:
        c = tuple(float(x) for x in text.split(","))
    except ValueError:
        c = ()
    if len(c) != 3 or not all(math.isfinite(x) for x in c):
        raise argparse.ArgumentTypeError(f"a command is vx,vy,yaw_rate (three finite numbers), got {text!r}")
    return c


def _finite(text: str, lowest: float, strict: bool, what: str) -> float:
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not (math.isfinite(x) and (x > lowest if strict else x >= lowest)):
        raise argparse.ArgumentTypeError(f"must be a {what} number, got {text!r}")
    return x


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    return _finite(text, 0.0, True, "positive")


def non_negative_float(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    return _finite(text, 0.0, False, "non-negative")


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return n


def engine_arguments(p) -> None:
    """--device and --engine of the commands that build an environment without a TrainConfig."""
    p.add_argument("--device", default="cpu", help="torch device of the task and policy (default cpu)")
    p.add_argument("--engine", default="auto", choices=ENGINES,
                   help="physics engine: batch (mujoco.batch, CPU), warp (MuJoCo Warp on --device; "
                        "pip install -e '.[gpu]'), auto (default: warp on a CUDA device, else batch)")


def add_cli_arguments(parser, shorthands=(), defaults: TrainConfig | None = None) -> None:
    """The configuration options of a command: --set NAME=VALUE (repeatable),
    --help-config, and `--NAME VALUE` shorthands for the top-level fields named
    (their defaults and help come from `defaults`, else TrainConfig())."""
    defaults = defaults or TrainConfig()
    docs = field_docs(TrainConfig)
    hints = typing.get_type_hints(TrainConfig)
    for name in shorthands:
        what = f"one of {', '.join(CHOICES[name])}" if name in CHOICES else docs[name].rstrip(".")
        tp = str if typing.get_origin(hints[name]) is typing.Literal else hints[name]  # a name is checked by validate, with its list
        parser.add_argument(f"--{name.replace('_', '-')}", dest=name, default=None, type=tp,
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
