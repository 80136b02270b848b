"""`bash reproduce.sh --quick`: serve the committed evidence in minutes, with no
training beyond a provenance check.

Paper section
-------------
Sec. 4.1 (the protocol, the periodic clean evaluations) and Sec. 4.2 (the
metrics). The plan of runs is `plan.PLANS` (the evidence set is
`plan.EVIDENCE`); the report is `report.py`'s.

What it does, and the choices
-----------------------------
1. The report from the committed logs: `report.build_report` of
   EVIDENCE/runs (default: the repository's evidence/), written to OUT/report
   (default OUT: results/quick), never into the evidence folder.
2. A fresh evaluation and the gait (`gait_rows`) of the committed final
   policies (policy.pt) of seeds 1..FRESH_SEEDS (default 1: the first seed of
   every variant and terrain, a sample that keeps --quick within 15 minutes
   on the whole set on the slower machine type; --fresh-seeds N takes more,
   0 none), with a new
   evaluation seed (FRESH_EVAL_SEED; the periodic evaluations use
   `evaluate.EVAL_SEED`) in the same clean conditions (`evaluate.evaluate_policy`:
   deterministic mean action, the fixed commands, no curriculum, noise,
   pushes or randomisation) and the run's own episodes and seconds (8 x 20 s
   at the standard budget), beside the committed final evaluation (the
   eval.csv row of the policy's iteration). The seed draws the random tiles
   (rough, stepping stones); where the tiles do not depend on it (flat) the
   clean evaluation has nothing random left, so there the fresh numbers repeat
   the committed ones exactly unless the code or the policy file changed.
3. A provenance check: the first K iterations (K = 5) of one committed run
   per variant, and of one run off flat ground where none of those is
   (`check_runs`: the plan's first run of that variant, or off flat, with a
   logged row that was made on this machine, i.e. whose config.json records
   this CPU model and these library versions, run_folder.machine(), since only
   there can the bits repeat; else the first with a logged row) are
   re-run from its config.json (`settings.load_config`: the same seed, thread
   counts and settings; `train.train(..., stop_after=K)` with the periodic
   evaluator) into a temporary folder, and the fresh metrics.csv rows 1..K
   are compared with the committed ones cell by cell as written (files.py's
   format): "identical", or the largest relative difference
   |a - b| / max(|a|, |b|) with its column and iteration (an empty cell
   against a number counts as 1), and the first row that differs with its
   largest relative difference (on another CPU type the logs part by a
   rounding at one iteration, which later ones amplify). The commit that
   made the run and the one that re-runs it are named beside.
* The paper budget's set (evidence/paper, plan.PAPER) is served beside the
  evidence set by `reproduce.sh --quick` (reproduce.run) into OUT/paper, the
  same three parts; while none of its runs has finished, its report.md is
  its state and the provenance check of its partial runs' logged iterations
  (`served_only`).
* The plan says which runs to expect: one not there yet is listed "not yet
  run" (the set is produced over several sittings), a partial one with its
  iterations; a folder of another configuration is an error
  (`plan.refresh_status`). Every number is computed before anything is
  written; report.md is written last.

References
----------
Gong et al., ECIM paper, Sec. 4.1-4.2 (arXiv 2512.06486).
"""
from __future__ import annotations

import json
import math
import tempfile
import time
from pathlib import Path

from .. import settings as S
from ..files import read_csv, write_csv

FRESH_EVAL_SEED = 31415926
"""Seed of the fresh evaluations (the environment's, i.e. the terrain's); not evaluate.EVAL_SEED."""
FRESH_KEYS = ("reward", "distance", "vel_error", "falls", "pitch_rms", "acc_rms_si", "torque_rms_si")
"""eval.csv columns of the fresh-evaluation table (the labels and units are report.py's)."""
CHECK_ITERATIONS = 5
"""Iterations re-run by the provenance check: every module of every variant runs from the first
iteration, and each costs a training iteration (ECIM's first 5 on flat ground: 36 s on the slower,
AVX2, machine type; evidence/README.md)."""
FRESH_SEEDS = 1
"""Seeds 1..FRESH_SEEDS of every variant and terrain get a fresh evaluation and their gait measured (a
sample: an evaluation costs about a training iteration's collection, and the set holds dozens of runs)."""


def _rel(a: str, b: str) -> float:
    """Relative difference of two CSV cells as written (1 for a number against an empty or unreadable cell)."""
    try:
        x, y = float(a), float(b)
    except ValueError:
        return 1.0
    if math.isnan(x) and math.isnan(y):
        return 0.0
    if not (math.isfinite(x) and math.isfinite(y)):
        return 1.0 if x != y else 0.0
    return abs(x - y) / max(abs(x), abs(y)) if x != y else 0.0


def compare_rows(fresh: list[dict], committed: list[dict]) -> dict:
    """Cell-by-cell comparison of two lists of CSV rows (dicts of strings, as files.read_csv gives):
    over the committed rows' columns (a column the code has logged only since, `new_columns`, is listed, not
    compared): identical, or the largest relative difference with its column, iteration and both cells, and the
    first row that differs with the largest relative difference in it (first_iteration, first_rel_diff,
    first_column): on another CPU type the logs part by rounding at one iteration and the adaptive
    learning rate's discrete steps then amplify it, so the first row tells where, and by how much, they part."""
    worst = dict(identical=True, rel_diff=0.0, column="", iteration="", fresh="", committed="",
                 first_iteration="", first_rel_diff=0.0, first_column="", new_columns="")
    logged = list(dict.fromkeys(k for c in committed for k in c))  # the columns the committed log has
    worst["new_columns"] = " ".join(k for k in dict.fromkeys(k for f in fresh for k in f) if k not in logged)
    if len(fresh) != len(committed):
        worst.update(identical=False, rel_diff=1.0, column="(rows)", fresh=str(len(fresh)),
                     committed=str(len(committed)))
    for i, (f, c) in enumerate(zip(fresh, committed)):
        row = dict(rel=-1.0, column="")
        for k in logged:  # a column logged only since the run was made is new, not a difference
            a, b = f.get(k) or "", c.get(k) or ""
            if a == b:
                continue
            rel = _rel(a, b) if a and b else 1.0
            if rel > row["rel"]:
                row.update(rel=rel, column=k)
            if worst["identical"] or rel > worst["rel_diff"]:
                worst.update(identical=False, rel_diff=rel, column=k, iteration=c.get("iteration", str(i + 1)),
                             fresh=a, committed=b)
        if row["column"] and not worst["first_iteration"]:
            worst.update(first_iteration=c.get("iteration", str(i + 1)), first_rel_diff=row["rel"],
                         first_column=row["column"])
    return worst


def provenance(run_dir: Path, k: int = CHECK_ITERATIONS) -> tuple[dict, float]:
    """(row, seconds): re-run the first k iterations of the run in run_dir (from its config.json) in a
    temporary folder and compare its metrics.csv rows with the committed ones (`compare_rows`)."""
    from ..evaluate import make_evaluator
    from ..run_folder import code_version
    from ..train import train
    run_dir = Path(run_dir)
    committed = read_csv(run_dir / "metrics.csv")
    k = min(int(k), len(committed))
    cfg = S.load_config(run_dir)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ecim_provenance_") as tmp:
        tr = train(cfg, Path(tmp) / "run", progress=False, evaluator=make_evaluator(), stop_after=k)
        write_csv(Path(tmp) / "fresh_metrics.csv", tr.rows[:k])
        fresh = read_csv(Path(tmp) / "fresh_metrics.csv")
    made = _load_json(run_dir / "config.json").get("code") or {}
    now = code_version()
    return dict(run=f"{cfg.variant}/{cfg.terrain}/seed{cfg.seed}", variant=cfg.variant, iterations=k,
                **compare_rows(fresh, committed[:k]), made_at=_commit_text(made),
                checked_at=_commit_text(now)), time.perf_counter() - t0


def _shown(folder: Path) -> str:
    """`folder` as the report names it: relative to the working directory where it lies inside it (the
    report then names no machine's path), else as given."""
    folder = Path(folder)
    try:
        return str(folder.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(folder)


def _load_json(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}


def _commit_text(code: dict) -> str:
    c, cpu = code.get("commit"), (code.get("machine") or {}).get("cpu")
    text = "unknown" if not c else c[:10] + (" (uncommitted changes)" if code.get("dirty") else "")
    return text + (f" on {cpu}" if cpu else "")


def check_runs(plan, here: dict) -> list:
    """The runs the provenance check re-runs: for each variant (plan order) the first with a logged
    row whose config.json `code.machine` is `here` (run_folder.machine(); `same_machine`), else the
    first with a logged row (variants without one are left out); and, where none of those is on a
    height field (the plan's first runs are on flat ground), one more: the first run off flat
    ground, chosen the same way, so that the terrain's code is checked too."""
    def pick(runs):
        same = [r for r in runs if same_machine((_load_json(r.out / "config.json").get("code") or {}).get("machine"), here)]
        return (same or runs)[:1]
    done = [r for r in plan if r.done]
    out = []
    for v in dict.fromkeys(r.cfg.variant for r in plan):
        out += pick([r for r in done if r.cfg.variant == v])
    if all(r.cfg.terrain == "flat" for r in out):
        out += pick([r for r in done if r.cfg.terrain != "flat"])
    return out


def same_machine(made: dict | None, here: dict) -> bool:
    """Whether a run's recorded machine() is `here`: every field both records hold is equal (a run
    recorded before a field was added, e.g. `torch_cpu`, is matched on the others); no record, no."""
    shared = set(made or {}) & set(here)
    return bool(shared) and all(made[k] == here[k] for k in shared)


def fresh_evaluation(run_dir: Path, eval_seed: int = FRESH_EVAL_SEED) -> tuple[dict, float]:
    """(row, seconds): the final policy of run_dir (policy.pt) evaluated with eval_seed, beside the
    committed final evaluation (FRESH_KEYS fresh and as `<key>_committed`), and the wall time."""
    import torch

    from ..evaluate import EVAL_SEED, evaluate_policy, load_policy
    from ..run_folder import POLICY, load_checkpoint
    if eval_seed == EVAL_SEED:
        raise ValueError(f"--eval-seed {eval_seed} is the periodic evaluations' seed; give another")
    run_dir = Path(run_dir)
    ac, d = load_policy(run_dir / POLICY)
    it = int(load_checkpoint(run_dir / POLICY).get("iteration", 0))
    cfg = S.from_dict(d)
    b = cfg.resolved_budget()
    torch.set_num_threads(cfg.torch_threads)
    t0 = time.perf_counter()
    fresh = evaluate_policy(ac.act_inference, cfg.terrain, b.eval_episodes, b.eval_seconds, eval_seed,
                            cfg.nthread, "cpu", cfg.env)
    secs = time.perf_counter() - t0
    rows = read_csv(run_dir / "eval.csv") if (run_dir / "eval.csv").is_file() else []
    old = next((r for r in rows if r.get("iteration") == str(it)), {})
    row = dict(run=f"{cfg.variant}/{cfg.terrain}/seed{cfg.seed}", variant=cfg.variant, terrain=cfg.terrain,
               seed=cfg.seed, iteration=it, eval_seed=eval_seed, committed_eval_seed=EVAL_SEED,
               episodes=b.eval_episodes, seconds=b.eval_seconds)
    for key in FRESH_KEYS:
        row[key] = float(fresh[key])
        try:
            row[f"{key}_committed"] = float(old[key])
        except (KeyError, ValueError):
            row[f"{key}_committed"] = math.nan
    row["repeats_exactly"] = all(row[k] == row[f"{k}_committed"] for k in FRESH_KEYS)
    return row, secs


def fresh_runs(plan, seeds: int = FRESH_SEEDS) -> list:
    """The runs of `plan` (plan order) whose final policy gets a fresh evaluation: those with a
    committed policy.pt and a seed of at most `seeds` (0: none)."""
    from ..run_folder import POLICY
    if seeds < 0:
        raise ValueError(f"--fresh-seeds must be >= 0, got {seeds}")
    return [r for r in plan if r.cfg.seed <= seeds and (r.out / POLICY).is_file()]


def gait_rows(plan, echo=print) -> tuple[list[dict], dict]:
    """The gait of the final policy of every run of `plan` that has one (gait.measure_policy: one robot
    at 1 m/s, 6 s at every physics step on its terrain's easiest row) as gait.summary rows, and the
    contact diagram (2 s) of each variant's first seed per terrain: {file name: PNG bytes}."""
    from ..media import gait
    from ..run_folder import POLICY
    rows, diagrams = [], {}
    for r in plan:
        if not (r.out / POLICY).is_file():
            continue
        c = r.cfg
        row = dict(run=r.name, variant=c.variant, terrain=c.terrain, seed=c.seed)
        try:
            g, C = gait.measure_policy(r.out / POLICY)
        except ValueError as e:  # the robot fell
            rows.append(dict(row, note=str(e)))
            echo(f"gait {r.name}: {e}")
            continue
        summary = gait.summary(g)
        rows.append(dict(row, **summary, note=""))
        name = f"contacts_{c.variant}_{c.terrain}.png"
        if name not in diagrams:
            diagrams[name] = gait.contact_diagram(C, g["physics_dt"], f"{r.name}, 1 m/s, 2 s")
        echo(f"gait {r.name}: " + ", ".join(f"{k} {v:.3g}" for k, v in summary.items()))
    return rows, diagrams


def _status_rows(plan, optional=()) -> list[dict]:
    return [dict(run=r.name, variant=r.cfg.variant, terrain=r.cfg.terrain, seed=r.cfg.seed,
                 status={"new": "not yet run"}.get(r.status, r.status), iterations=r.done,
                 of=r.cfg.resolved_budget().iterations, optional=(r.cfg.variant, r.cfg.terrain) in optional)
            for r in plan]


def served_only(served: dict, out: Path) -> Path:
    """OUT/report.md of a set without a finished run: the served sections (its status, the provenance
    check of its partial runs) under a title that says so, with their tables; returns its path."""
    from ..files import atomic_write_text
    from ..run_folder import refuse_run_folder
    from .report import served_sections
    refuse_run_folder(out)
    lines, csvs, fresh_md = served_sections(served)
    md = "\n".join([f"# Served evidence of {served['evidence']}", "",
                     "No run of this set has finished: there is no report of its results yet, only its state "
                     "and the provenance check of the iterations it has logged.", "", *lines])
    (out / "tables").mkdir(parents=True, exist_ok=True)
    for name, rows in csvs.items():
        write_csv(out / "tables" / name, rows)
    atomic_write_text(out / "fresh_evaluation.md", fresh_md)
    atomic_write_text(out / "report.md", md)
    return out / "report.md"


def serve(plan, out=None, check_iterations: int = CHECK_ITERATIONS, eval_seed: int = FRESH_EVAL_SEED,
          echo=print, optional=(), fresh_seeds: int = FRESH_SEEDS) -> Path:
    """`reproduce.sh --quick`: report, fresh evaluations (of seeds 1..fresh_seeds, `fresh_runs`) and
    provenance check of the runs of `plan` (plan.make_plan, reading the evidence folder); returns
    report.md's path. `optional`: the plan's optional (variant, terrain) pairs (plan.Plan.optional),
    marked so in the status table. Each part's wall time is echoed."""
    from ..evaluate import EVAL_SEED
    from .report import build_report, provenance_line
    from .report_runs import load_runs
    from ..run_folder import POLICY, machine
    t_start = time.perf_counter()
    evidence = plan[0].out.parents[3]
    out = Path(out) if out is not None else Path("results") / "quick"
    if out.resolve() == evidence.resolve() or evidence.resolve() in out.resolve().parents:
        raise ValueError(f"--out {out} lies inside the evidence folder {evidence}; the report goes elsewhere")
    if check_iterations < 0:
        raise ValueError(f"--check-iterations must be >= 0, got {check_iterations}")
    if eval_seed == EVAL_SEED:
        raise ValueError(f"--eval-seed {eval_seed} is the periodic evaluations' seed; give another")
    sample = fresh_runs(plan, fresh_seeds)
    status = _status_rows(plan, optional)
    load_runs(evidence)  # a folder the report cannot read fails here, before any evaluation
    n = {s: sum(r["status"] == s for r in status) for s in ("finished", "partial", "not yet run")}
    echo(f"serving {evidence}: {len(plan)} runs planned: {n['finished']} finished, {n['partial']} partial, "
         f"{n['not yet run']} not yet run")
    policies = sum((r.out / POLICY).is_file() for r in plan)
    fresh, t = [], time.perf_counter()
    for r in sample:
        row, secs = fresh_evaluation(r.out, eval_seed)
        fresh.append(row)
        echo(f"fresh evaluation (seed {eval_seed}) {row['run']}: reward {row['reward']:.3f} (committed "
             f"{row['reward_committed']:.3f}), distance {row['distance']:.2f} m ({row['distance_committed']:.2f}), "
             f"falls {row['falls']:g} ({row['falls_committed']:g}), {secs:.1f} s")
    echo(f"fresh evaluations: {len(fresh)} of {policies} final policies (seeds 1..{fresh_seeds}), "
         f"{time.perf_counter() - t:.0f} s")
    t = time.perf_counter()
    gaits, diagrams = gait_rows(sample, echo)
    echo(f"gaits: {len(gaits)} final policies, {time.perf_counter() - t:.0f} s")
    checks, t = [], time.perf_counter()
    if check_iterations:
        for r in check_runs(plan, machine()):
            c, secs = provenance(r.out, check_iterations)
            checks.append(c)
            echo(f"provenance {provenance_line(c)} ({secs:.0f} s)")
    echo(f"provenance check: {len(checks)} runs, {time.perf_counter() - t:.0f} s")
    served = dict(status=status, fresh=fresh, provenance=checks, eval_seed=eval_seed, evidence=_shown(evidence),
                  check_iterations=check_iterations, gait=gaits, diagrams=diagrams, fresh_seeds=fresh_seeds,
                  policies=policies)
    t = time.perf_counter()
    if n["finished"]:
        md = build_report(evidence, out / "report", served=served, finished_only=True)
    else:  # a set still training: its status and provenance check alone
        md = served_only(served, out / "report")
    echo(f"report: {md} ({time.perf_counter() - t:.0f} s)")
    echo(f"served in {time.perf_counter() - t_start:.0f} s")
    return md

