"""Shared by the tests: the repository root, a load-a-module-by-file-path helper,
and the `mujoco` marker (registered in pyproject.toml) for the tests that step
MuJoCo: `pytest -m "not mujoco"` runs the rest in seconds.

This file imports only the standard library, so a test's subprocess can import
it too (`sys.path.insert(0, TESTS); from conftest import load_module`).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
"""The repository root (pyproject.toml, ecim_ref/, reproduce.sh)."""
PACKAGE = ROOT / "ecim_ref"


def load_module(path, name: str | None = None):
    """Import one Python file as a module, by its path, outside its package
    (how a reader would copy it into a notebook); registered in sys.modules."""
    path = Path(path)
    name = name or f"_loaded_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[name]
        raise
    return mod
