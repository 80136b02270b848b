"""Reading the run directories that `reproduce` writes, for `analysis.py`.

Paper section
-------------
Sec. 4.1 (the protocol: variants x terrains x seeds, each run logging every
iteration and every evaluation) and Sec. 4.4 (the five variants).
Layout: RESULTS_DIR/runs/<variant>/<terrain>/seed<k>/{config.json,
metrics.csv, eval.csv}, as `train.py` writes them.

What the paper leaves open and what we chose
--------------------------------------------
* A run folder without metrics.csv (started, nothing logged) is skipped; an
  unfinished run is kept with the rows it has (`Run.finished` says which).
* Unknown variant or terrain folders, a folder not named seed<k>, a missing
  or malformed config.json, one that names another variant or terrain, and
  runs of different budgets in one directory are errors with the path in the
  message, never silently mixed in: the paper compares one budget.
* eval.csv (the periodic fixed-row evaluations) is what the report's
  reward, R*, Steps-to-R* and RMS metrics come from; a run without one is
  kept (its evaluation metrics are missing, its Steps-to-R* censored at 0),
  but a directory where no run has one is an error.
* CSV cells that are empty or not numbers read NaN (an iteration where no
  episode ended has an empty `mean_return`), except in the `iteration`
  column, which must be complete.
* timing.csv and checkpoints are never read, so what is loaded (and thus the
  report) is a pure function of config.json, metrics.csv and eval.csv.
* Runs are ordered by variant (config.VARIANTS), terrain (the paper's six,
  config.PAPER_TERRAINS, first, then the others of config.TERRAINS) and seed,
  so tables do not depend on the file system's order.
* Every error is a ValueError with the path in its one-line message.
* Several results directories (runs of one grid spread over machines,
  `reproduce.sh --plan`) are read as one: every run of every directory, the
  checks above over all of them; the same variant, terrain and seed in two
  directories is an error naming both, never a silent choice.
* The ground of a run is read from its config.json (`grid_text`: the rows,
  columns, tile size and border of its height field, the stepping stones'
  holes; a file without the border field ran on the ground before
  legged_gym's grid, config.PRE_GRID); runs of one terrain on
  different grids are an error, so no cell pools them. Flat ground is a
  plane whatever the grid.

References
----------
Gong et al., ECIM paper, Sec. 4.1 (arXiv 2512.06486);
Python `csv` module documentation (DictReader).
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import PAPER_TERRAINS, TERRAINS, VARIANTS, EnvConfig
from ..settings import with_legacy_values
from ..files import read_numbers

ORDER = PAPER_TERRAINS + tuple(t for t in TERRAINS if t not in PAPER_TERRAINS)
"""Terrain order of the report's columns: the paper's six, then the others."""


@dataclass
class Run:
    variant: str
    terrain: str
    seed: int
    budget: dict
    rows: dict = field(default_factory=dict)  # column -> np.ndarray over iterations
    evals: list = field(default_factory=list)  # dicts of floats
    config: dict = field(default_factory=dict)  # the run's config.json
    grid: str = ""  # the ground it was trained on (grid_text)

    @property
    def finished(self) -> bool:
        return len(self.rows["iteration"]) == self.budget["iterations"]

    def col(self, key: str) -> np.ndarray:
        """A metrics.csv column over iterations (NaN where missing)."""
        return self.rows.get(key, np.full(len(self.rows["iteration"]), np.nan))

    def ev(self, key: str) -> np.ndarray:
        """An eval.csv column over the run's evaluations (NaN where missing)."""
        return np.array([e.get(key, math.nan) for e in self.evals], dtype=np.float64)


def grid_text(terrain: str, env) -> str:
    """The ground of a run on `terrain` with config.json's `env` (legacy values filled in, today's defaults for
    what it lacks, as settings.from_dict reads it): "a plane" on flat ground, else its height field's grid,
    e.g. "10 x 20 tiles of 8 m inside a 25 m border (130 m x 210 m)", and on stepping stones the depth of the
    holes."""
    if terrain == "flat":
        return "a plane"
    if env is None:
        env = {}
    if not isinstance(env, dict):
        raise TypeError(f"env must be a mapping, got {env!r}")
    env = {**dataclasses.asdict(EnvConfig()), **with_legacy_values({"env": env})["env"]}
    rows, cols, tile, border = int(env["num_rows"]), int(env["num_cols"]), float(env["tile_size"]), float(env["border"])
    holes = f", holes {float(env['stone_depth']):g} m deep" if terrain == "stepping_stones" else ""
    return (f"{rows} x {cols} tiles of {tile:g} m inside a {border:g} m border "
            f"({rows * tile + 2 * border:g} m x {cols * tile + 2 * border:g} m){holes}")


def _read_csv(path: Path) -> tuple[dict, list]:
    """(column -> array, row dicts of floats) of a run's CSV, via files.read_numbers."""
    dicts = read_numbers(path)  # a cell that is empty or not a number (a column we do not use) reads NaN
    if "iteration" not in dicts[0]:
        raise ValueError(f"{path} has no 'iteration' column")
    cols = {k: np.array([d.get(k, math.nan) for d in dicts]) for k in dicts[0]}
    if not np.isfinite(cols["iteration"]).all():
        raise ValueError(f"{path}: the 'iteration' column has empty or non-numeric cells")
    return cols, dicts


def load_run(run_dir, variant: str | None = None, terrain: str | None = None, seed: int | None = None) -> Run:
    """One run directory (config.json, metrics.csv, eval.csv when present);
    variant, terrain and seed default to config.json's."""
    sdir = Path(run_dir)
    try:
        cfg = json.loads((sdir / "config.json").read_text())
        budget = {k: int(cfg["resolved_budget"][k]) for k in ("num_envs", "num_steps", "iterations")}
        budget["name"] = str(cfg.get("budget", "?"))
        grid = grid_text(str(terrain or cfg.get("terrain", "?")), cfg.get("env"))
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{sdir / 'config.json'}: missing or malformed ({type(e).__name__}: {e})")
    if (variant is not None and cfg.get("variant", variant) != variant) or \
            (terrain is not None and cfg.get("terrain", terrain) != terrain):
        raise ValueError(f"{sdir / 'config.json'} belongs to another variant or terrain")
    if not (sdir / "metrics.csv").is_file():
        raise ValueError(f"no metrics.csv in {sdir}")
    run = Run(str(variant or cfg.get("variant", "?")), str(terrain or cfg.get("terrain", "?")),
              int(seed if seed is not None else cfg.get("seed", 0)), budget, _read_csv(sdir / "metrics.csv")[0],
              config=cfg, grid=grid)
    if (sdir / "eval.csv").is_file():
        run.evals = _read_csv(sdir / "eval.csv")[1]
    return run


def load_runs(results_dir) -> list[Run]:
    """Every run under RESULTS_DIR/runs that has logged at least one iteration; `results_dir`
    may also be a list of directories, whose runs are merged (a run in two of them is an error)."""
    if isinstance(results_dir, (list, tuple)):
        if not results_dir:
            raise ValueError("no results directory given")
        if len(results_dir) > 1:
            return _merge([(Path(d), load_runs(d)) for d in results_dir])
        results_dir = results_dir[0]
    root = Path(results_dir)
    if not root.is_dir():
        raise ValueError(f"no results directory at {root}")
    base = root / "runs"
    if not base.is_dir():
        raise ValueError(f"no runs/ folder in {root} (expected runs/<variant>/<terrain>/seed<k>/)")
    runs = []
    for vdir in sorted(p for p in base.iterdir() if p.is_dir()):
        if vdir.name not in VARIANTS:
            raise ValueError(f"unknown variant folder {vdir}; valid: {', '.join(VARIANTS)}")
        for tdir in sorted(p for p in vdir.iterdir() if p.is_dir()):
            if tdir.name not in TERRAINS:
                raise ValueError(f"unknown terrain folder {tdir}; valid: {', '.join(TERRAINS)}")
            for sdir in sorted(p for p in tdir.iterdir() if p.is_dir()):
                m = re.fullmatch(r"seed(\d+)", sdir.name)
                if not m:
                    raise ValueError(f"unexpected folder {sdir} (expected seed<k>)")
                if not (sdir / "metrics.csv").is_file():
                    continue  # started, no iteration logged yet
                runs.append(load_run(sdir, vdir.name, tdir.name, int(m.group(1))))
    if not runs:
        raise ValueError(f"no runs with a metrics.csv under {base}")
    if not any(r.evals for r in runs):
        raise ValueError(f"no run under {base} has an eval.csv; the report needs the periodic evaluations "
                         "(train without --no-eval)")
    return _checked(runs, str(base))


def _checked(runs: list[Run], where: str) -> list[Run]:
    """The runs in report order, if they share robots and steps per iteration and the runs of
    each terrain share their iterations (a plan may stop flat ground earlier than rough) and their grid."""
    sizes = {(r.budget["num_envs"], r.budget["num_steps"]) for r in runs}
    if len(sizes) > 1:
        raise ValueError(f"runs under {where} use different robots x steps {sorted(sizes)}; report one size at a time")
    for t in dict.fromkeys(r.terrain for r in runs):
        its = {r.budget["iterations"] for r in runs if r.terrain == t}
        if len(its) > 1:
            raise ValueError(f"runs on {t} under {where} use different iterations {sorted(its)}; the runs of one "
                             "terrain must share their budget")
        grids = {r.grid for r in runs if r.terrain == t}
        if len(grids) > 1:
            raise ValueError(f"runs on {t} under {where} were trained on different grounds ({'; '.join(sorted(grids))}); "
                             "report one grid at a time")
    for v, t in dict.fromkeys((r.variant, r.terrain) for r in runs):
        cell = [r for r in runs if (r.variant, r.terrain) == (v, t)]
        diff = cell_differences(cell)
        if diff:
            raise ValueError(f"the {v} runs on {t} under {where} differ in {', '.join(diff[:4])}"
                             f"{', ...' if len(diff) > 4 else ''}; one cell pools runs of one configuration: "
                             "report the others from their own results directory")
    return sorted(runs, key=lambda r: (VARIANTS.index(r.variant), ORDER.index(r.terrain), r.seed))


def cell_differences(cell: list[Run]) -> list[str]:
    """The fields (dotted) in which the configurations of a cell's runs differ, the seed and the execution-only
    keys aside (`settings.config_differences`: an older config.json's missing keys take their legacy values)."""
    import dataclasses

    from .. import settings as S
    cfgs = [r.config for r in cell if r.config]
    try:
        base = dataclasses.replace(S.from_dict(cfgs[0]), seed=0) if cfgs else None
        return sorted({k for c in cfgs[1:] for k in S.config_differences({**c, "seed": 0}, base)})
    except ValueError:
        return []  # a config.json that no longer loads is reported by the provenance check, not here


def _merge(loaded: list[tuple[Path, list[Run]]]) -> list[Run]:
    """The runs of several results directories as one list; a run found twice is an error."""
    seen, runs = {}, []
    for root, rs in loaded:
        for r in rs:
            key = (r.variant, r.terrain, r.seed)
            if key in seen:
                raise ValueError(f"run {r.variant}/{r.terrain}/seed{r.seed} is in both {seen[key]} and {root}; "
                                 "keep it in one results directory")
            seen[key] = root
            runs.append(r)
    return _checked(runs, " and ".join(str(root) for root, _ in loaded))
