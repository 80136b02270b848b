"""Every final policy's walk on each row of its terrain: the share of the commanded distance, and falls.

    python scripts/row_table.py RESULTS --terrain stepping_stones [--rows 0-9] [--seconds 20] [--json PATH]

The periodic evaluation (`ecim_ref.evaluate`) puts its 8 robots on 8 rows with 8 different commands,
so its means mix the terrain's difficulty with the command, and a robot that stands still and one that
walks off a stone can score alike. Here every row gets the same 8 fixed evaluation commands
(`evaluate.DEFAULT_COMMANDS`, one robot each) in the evaluation's clean conditions and on its terrain
(`evaluate.rollout`: `config.EVAL_OFF`, the terrain of `evaluate.EVAL_SEED`; two of a row's robots on each
of its 4 tiles on the grid before legged_gym's, each on a tile of its own on its 20 columns), for each
RESULTS/runs/<variant>/<terrain>/seed<k>/policy.pt on its own plant. A cell gives, for one run and row:

- walked: the distance the five commands without a yaw rate travelled over the distance they asked for,
  sum |xy displacement| / sum |v_cmd| T (a fall's reset banks the distance walked before it);
- falls: episodes of the row's 8 robots ended by a fall in the `--seconds`.

A robot that stands scores 0 walked and 0 falls, one that walks at its command about 1. Rows run along
x and every robot starts facing +x, so in 20 s the forward commands walk from the row onto the harder
ones, the backward one onto easier ones (row 0's onto the flat border) and the sideways ones along it:
a row's cell is the walk that starts there. The terrain and the policy are deterministic, so a rerun
gives the same table; one seed's policy per run folder.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def rows_arg(text: str, num_rows: int = 10) -> list[int]:
    """'0-9', '1,3,5' or '2' -> the sorted rows, each in 0..num_rows-1 (ValueError otherwise)."""
    out = set()
    for part in text.split(","):
        a, _, b = part.strip().partition("-")
        try:
            lo, hi = int(a), int(b or a)
        except ValueError:
            raise ValueError(f"rows are like 0-9 or 1,3,5, got {text!r}") from None
        if not 0 <= lo <= hi < num_rows:
            raise ValueError(f"rows must be in 0..{num_rows - 1}, got {text!r}")
        out.update(range(lo, hi + 1))
    return sorted(out)


def per_row(distance, falls, commands, levels, seconds: float) -> dict[int, dict]:
    """{row: {walked, falls}} from one rollout's per-robot distance [m], falls and commands
    (vx, vy, yaw rate): walked = sum distance / sum |v_cmd| seconds over the robots without a yaw rate."""
    distance, falls = np.asarray(distance, float), np.asarray(falls)
    commands, levels = np.asarray(commands, float).reshape(-1, 3), np.asarray(levels)
    straight = commands[:, 2] == 0.0
    asked = np.linalg.norm(commands[:, :2], axis=1) * seconds
    out = {}
    for r in np.unique(levels):
        on = levels == r
        s = on & straight
        total = asked[s].sum()
        out[int(r)] = dict(walked=float(distance[s].sum() / total) if total > 0 else float("nan"),
                           falls=int(falls[on].sum()))
    return out


def measure(policy_path, terrain: str, rows, seconds: float, nthread: int = 2) -> dict[int, dict]:
    """One rollout of the policy with the 8 evaluation commands on each of `rows` -> per_row's figures."""
    from ecim_ref import settings as S
    from ecim_ref.evaluate import DEFAULT_COMMANDS, EVAL_SEED, load_policy, rollout
    ac, cfg = load_policy(policy_path)
    # command-major: env.AnymalEnv gives robot i the column i * num_cols // N, so each row's 8 robots stand on
    # the terrain's columns (two on each of 4 on the grid before legged_gym's; on its 20, each on its own), not on one tile
    commands = [c for c in DEFAULT_COMMANDS for _ in rows]
    levels = np.tile(np.asarray(rows), len(DEFAULT_COMMANDS))
    r = rollout(ac.act_inference, terrain, commands, seconds, EVAL_SEED, nthread, "cpu", S.from_dict(cfg).env,
                levels=levels)
    return per_row(r["distance"], r["falls"], commands, levels, seconds)


def table(results: dict[str, dict[int, dict]], rows) -> list[str]:
    """Markdown: a line per row, walked and falls per run, and the mean walked and total falls."""
    names = list(results)
    lines = ["| row | " + " | ".join(f"{n} walked | {n} falls" for n in names) + " |",
             "|---" * (1 + 2 * len(names)) + "|"]
    for r in list(rows) + ["all"]:
        cells = []
        for n in names:
            if r == "all":
                w = np.mean([results[n][k]["walked"] for k in rows])
                f = sum(results[n][k]["falls"] for k in rows)
            else:
                w, f = results[n][r]["walked"], results[n][r]["falls"]
            cells += [f"{w:.2f}", str(f)]
        lines.append(f"| {'mean / sum' if r == 'all' else r} | " + " | ".join(cells) + " |")
    return lines


def main(argv=None) -> int:
    from ecim_ref.arguments import OneLineParser, positive_float
    from ecim_ref.config import TERRAINS, VARIANTS
    from ecim_ref.files import atomic_write_text
    p = OneLineParser(prog="row_table.py", description=__doc__.split("\n")[0])
    p.add_argument("results", type=Path)
    p.add_argument("--terrain", required=True, choices=TERRAINS)
    p.add_argument("--rows", default="0-9")
    p.add_argument("--seconds", type=positive_float, default=20.0)
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    a = p.parse_args(argv)
    try:
        rows = rows_arg(a.rows)
    except ValueError as e:
        p.error(f"--rows: {e}")
    runs = [q for v in VARIANTS for q in sorted((a.results / "runs" / v / a.terrain).glob("seed*/policy.pt"))]
    if not runs:
        p.error(f"RESULTS: no runs/<variant>/{a.terrain}/seed*/policy.pt under {a.results}")
    if a.json is not None and not a.json.parent.is_dir():
        p.error(f"--json: no folder {a.json.parent}")
    from tqdm import tqdm
    results = {}
    for q in tqdm(runs, desc="policies", disable=None):
        results[f"{q.parent.parent.parent.name} {q.parent.name}"] = measure(q, a.terrain, rows, a.seconds)
    print(f"Each row of {a.terrain} walked by the 8 evaluation commands, one robot each, {a.seconds:g} s in the "
          f"evaluation's clean conditions (`python scripts/row_table.py {a.results} --terrain {a.terrain} "
          f"--rows {a.rows} --seconds {a.seconds:g}`): walked = distance / commanded distance of the five "
          "commands without a yaw rate; falls of the 8 robots\n")
    print("\n".join(table(results, rows)))
    if a.json is not None:
        atomic_write_text(a.json, json.dumps({n: {str(k): v for k, v in r.items()} for n, r in results.items()},
                                             indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
