"""Command-line values shared by the entry points (`python -m ecim_ref ...`, reproduce.sh, the scripts):
argparse types with one-line errors, the one-line parser, and the engine options.

The configuration's own fields are set by name through `settings.py` (`--set`); this module holds
only the values a command takes beside them (a velocity command, a number of seconds, robots).
"""

from __future__ import annotations

import argparse
import math

from .config import ENGINES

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
