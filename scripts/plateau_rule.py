"""The evidence plan's plateau rule for one terrain: may its runs stop at N iterations instead of the end?

    python scripts/plateau_rule.py RESULTS --terrain slope [--seed 1] [--at 500] [--reward-tol 0.02] [--row-tol 0.25]

The rule (evidence/README.md, fixed before the medium terrains' first run): after seed 1 of PPO and of
ECIM on a terrain, its budget becomes N if, for both methods alike,

- final reward: the mean of the last three evaluations up to N (eval.csv's `reward`, at N-100, N-50
  and N with the evaluation every 50) is within `--reward-tol` (a fraction) of the same mean at the
  run's last iteration, |F_N - F_end| <= tol |F_end|; and
- curriculum row: the mean of metrics.csv's `terrain_level` over the 50 iterations up to N is within
  `--row-tol` rows of its mean over the run's last 50.

Both runs must be finished (metrics.csv reaches config.json's budget). It prints one line per run and
the verdict, and exits 0 either way (a failed rule is a finding, not an
error). Not part of the paper.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PAIR = ("ppo", "ecim")


def _column(path: Path, name: str) -> dict[int, float]:
    from ecim_ref.files import read_csv
    return {int(float(r["iteration"])): float(r[name]) for r in read_csv(path) if r.get(name, "") != ""}


def final_value(evals: dict[int, float], upto: int) -> float:
    """The report's final value (`analysis.final_window`: the mean of the last FINAL_EVALS evaluations)
    of the evaluations at iterations <= upto."""
    import numpy as np
    from ecim_ref.evidence.analysis import FINAL_EVALS, final_window
    its = np.array(sorted(i for i in evals if i <= upto))
    if its.size < FINAL_EVALS:
        raise ValueError(f"fewer than {FINAL_EVALS} evaluations up to iteration {upto}")
    return float(np.mean([evals[i] for i in its[final_window(its)]]))


def mean_row(levels: dict[int, float], upto: int, window: int = 50) -> float:
    """The mean curriculum row over iterations upto-window+1 .. upto (each must be logged)."""
    its = range(upto - window + 1, upto + 1)
    missing = [i for i in its if i not in levels]
    if missing:
        raise ValueError(f"terrain_level not logged at iteration {missing[0]}")
    return sum(levels[i] for i in its) / window


def check_run(run: Path, at: int, reward_tol: float, row_tol: float) -> dict:
    """One run's figures at `at` and at its end, and whether it meets both halves of the rule."""
    evals, levels = _column(run / "eval.csv", "reward"), _column(run / "metrics.csv", "terrain_level")
    end = max(levels)
    budget = json.loads((run / "config.json").read_text())["resolved_budget"]["iterations"]
    if end != budget:
        raise ValueError(f"{run} is not finished: {end} of its {budget} iterations logged")
    if end <= at:
        raise ValueError(f"{run} has {end} iterations, not more than --at {at}")
    f_at, f_end = final_value(evals, at), final_value(evals, end)
    r_at, r_end = mean_row(levels, at), mean_row(levels, end)
    rel = abs(f_at - f_end) / abs(f_end)
    return dict(run=str(run), end=end, f_at=f_at, f_end=f_end, rel=rel, r_at=r_at, r_end=r_end,
                rows=abs(r_at - r_end), passes=rel <= reward_tol and abs(r_at - r_end) <= row_tol)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("results", type=Path, help="a results folder holding runs/<variant>/<terrain>/seed<k>/")
    p.add_argument("--terrain", required=True)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--at", type=int, default=500, help="the shorter budget N")
    p.add_argument("--reward-tol", type=float, default=0.02, help="allowed |F_N - F_end| / |F_end|")
    p.add_argument("--row-tol", type=float, default=0.25, help="allowed difference of the mean rows")
    a = p.parse_args(argv)
    runs = [a.results / "runs" / v / a.terrain / f"seed{a.seed}" for v in PAIR]
    for r in runs:
        if not all((r / f).is_file() for f in ("config.json", "eval.csv", "metrics.csv")):
            p.error(f"RESULTS: no config.json, eval.csv and metrics.csv in {r}")
    try:
        out = [check_run(r, a.at, a.reward_tol, a.row_tol) for r in runs]
    except ValueError as e:
        p.error(str(e))
    for o in out:
        print(f"{o['run']}: final reward {o['f_at']:.2f} at {a.at}, {o['f_end']:.2f} at {o['end']} "
              f"({100 * o['rel']:.1f} % apart); row {o['r_at']:.2f} over {a.at - 49}-{a.at}, "
              f"{o['r_end']:.2f} over {o['end'] - 49}-{o['end']} ({o['rows']:.2f} apart): "
              f"{'meets' if o['passes'] else 'fails'} the rule")
    ok = all(o["passes"] for o in out)
    print(f"{a.terrain}: {'budget becomes ' + str(a.at) if ok else 'keeps its budget'} "
          f"(reward within {100 * a.reward_tol:g} %, row within {a.row_tol:g})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
