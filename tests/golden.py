"""The golden run: a smoke run of every variant on rough ground, committed.

`tests/test_golden.py` trains the same runs afresh and compares them with the
files here, to a tolerance tight enough to catch a changed formula and loose
enough for another x86 CPU. The physics depends on MuJoCo's build (a height
field's contacts differ between 4.1.0 and 4.2.0; docs/determinism.md), so
`build.json` here names the MuJoCo version the files were made with. A
deliberate change of the numbers regenerates them with one command (and the
commit says why):

    .venv/bin/python tests/golden.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
GOLDEN = HERE / "golden"
TERRAIN = "rough"
FILES = ("metrics.csv", "eval.csv")
BUILD = GOLDEN / "build.json"
"""{"mujoco": version} of the MuJoCo build the golden files were made with (`regenerate` writes it)."""
RTOL, ATOL = 1e-3, 1e-5
"""Relative and absolute tolerance per value (measured CPU-to-CPU noise is far below)."""


def run(variant: str, out: Path) -> Path:
    """Train the golden smoke run of `variant` into `out`; returns `out`."""
    from ecim_ref import config as C
    from ecim_ref.evaluate import make_evaluator
    from ecim_ref.train import train

    cfg = C.TrainConfig(variant=variant, terrain=TERRAIN, budget="smoke", seed=1, nthread=1, torch_threads=1)
    train(cfg, out, progress=False, evaluator=make_evaluator(out))
    return out


def differences(fresh: Path, golden: Path) -> list[str]:
    """Human-readable differences between two runs' CSVs (empty when they agree)."""
    from ecim_ref.files import read_csv

    out = []
    for name in FILES:
        a, b = read_csv(fresh / name), read_csv(golden / name)
        missing = [k for k in (b[0] if b else {}) if not a or k not in a[0]]
        if len(a) != len(b) or missing:
            out.append(f"{name}: rows/columns differ ({len(a)} vs {len(b)} rows; missing {missing[:3]})")
            continue
        for i, (ra, rb) in enumerate(zip(a, b)):
            for k in rb:  # the golden file's columns; a column logged since it was made has no reference yet
                x, y = ra[k], rb[k]
                if x == y:
                    continue
                try:
                    fx, fy = float(x), float(y)
                except ValueError:
                    out.append(f"{name} row {i} {k}: {x!r} != {y!r}")
                    continue
                both_nan = math.isnan(fx) and math.isnan(fy)
                if not both_nan and not math.isclose(fx, fy, rel_tol=RTOL, abs_tol=ATOL):
                    out.append(f"{name} row {i} {k}: {fx!r} != {fy!r}")
    return out


def built_with() -> dict:
    """The build the golden files were made with (BUILD)."""
    import json
    return json.loads(BUILD.read_text())


def regenerate() -> None:
    import json
    import shutil
    import tempfile

    import mujoco

    from ecim_ref.config import VARIANTS

    for v in VARIANTS:
        with tempfile.TemporaryDirectory() as d:
            run(v, Path(d))
            dest = GOLDEN / v
            dest.mkdir(parents=True, exist_ok=True)
            for name in FILES:
                shutil.copyfile(Path(d) / name, dest / name)
        print(f"wrote {GOLDEN / v}")
    BUILD.write_text(json.dumps({"mujoco": mujoco.__version__}) + "\n")
    print(f"wrote {BUILD}")


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent))
    regenerate()
