"""ECIM's tuning protocol (docs/tuning_protocol.md): its points, the commands that train them, and the table
with the rule that picks the winner.

    python scripts/tuning.py plan --stage 1 [--root evidence/tuning]   # train commands, one per line
    python scripts/tuning.py table [--root evidence/tuning] [--out DIR] # Markdown table; DIR/tuning.{csv,json}

A point is a folder ROOT/<name>/runs/ecim/flat/seed<k> of the evidence set's flat-ground ECIM run with its
weights changed by --set; the PPO reference is ROOT/ppo_entropy<c>/runs/ppo/flat/seed<k>. Stage 2's and 3's
points depend on the winners of the stages before them, so their plans need those stages finished.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT_DIR = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT_DIR))

from ecim_ref import config as C  # noqa: E402
from ecim_ref.evidence import plan as P  # noqa: E402
from ecim_ref.evidence.analysis import final_return, final_value  # noqa: E402
from ecim_ref.evidence.report_runs import load_run  # noqa: E402

SEEDS = (1, 2, 3)
BASE_ETA = (0.002, 0.002, 0.0005)
"""eta_icm, eta_rnd, eta_cnt of the first search (m = 1)."""
BASE_LAMBDA = (0.003, 0.015)
"""lambda_T, lambda_S of the first search (x 1)."""
STAGE1_M = (1.6, 8.0, 32.0, 80.0)
"""Stage 1: eta multipliers, meant for intrinsic returns of about 1, 5, 20, 50 % of the extrinsic ones."""
STAGE2_BETA = (1.0, 1.5, 2.0, 4.0)
"""Stage 2: beta_max as multiples of PPO's coefficient (1.5: stage 1's, not trained again)."""
STAGE3_LAMBDA = (0.3, 1.0, 3.0, 10.0)
"""Stage 3: multipliers of both lambdas (10: the protocol's second amendment, the first that can reach the
MCRF floor)."""
STAGE1_BETA, STAGE1_LAMBDA = 1.5, 1.0
"""Stage 1's beta_max (x c_PPO) and lambdas (x 1): 1.5 x by the protocol's amendment of 2026-12-25 (2 x, the
coefficient at which PPO's seed 1 collapsed, collapsed ECIM's seed 1 too; docs/tuning_protocol.md)."""
CAP = 1.0
"""Every stage's ecim.intrinsic_cap: a rollout's bonuses never sum to more than its task reward (the protocol's
third amendment: without a cap, m = 8 gave 129 and 159 times the task's reward, the medians over iterations 1-50
of seeds 1 and 2, and both learned to fall)."""
FLOORS = dict(int_ext_ratio=0.05, mcrf_grad_ratio=0.10)
"""The shares an active point reaches (means over the last 100 iterations and the seeds); and beta_max > c_PPO."""
LAST = 100
T_975_2DF = 4.302652729911275
"""The 97.5 % quantile of Student's t with 2 degrees of freedom (three seeds)."""


def c_ppo() -> float:
    """PPO's entropy coefficient, as the protocol's step 0 settled it: the config's default."""
    return C.PPOConfig().entropy_coef


@dataclass(frozen=True)
class Point:
    m: float
    beta: float
    lam: float
    cap: float = 0.0
    """ecim.intrinsic_cap (0: none, the points run before the protocol's third amendment)."""

    @property
    def name(self) -> str:
        return f"ecim_m{self.m:g}_beta{self.beta:g}x_lambda{self.lam:g}x" + (f"_cap{self.cap:g}" if self.cap else "")

    def settings(self) -> list[str]:
        c = c_ppo()
        eta = [f"ecim.eta_icm={BASE_ETA[0] * self.m:.6g}", f"ecim.eta_rnd={BASE_ETA[1] * self.m:.6g}",
               f"ecim.eta_cnt={BASE_ETA[2] * self.m:.6g}"]
        lam = [f"ecim.lambda_T={BASE_LAMBDA[0] * self.lam:.6g}", f"ecim.lambda_S={BASE_LAMBDA[1] * self.lam:.6g}"]
        cap = [f"ecim.intrinsic_cap={self.cap:g}"] if self.cap else []
        return [f"ppo.entropy_coef={c:g}", f"ecim.beta_max={c * self.beta:.6g}", *eta, *lam,
                "ecim.reward_outlier_sigma=5", *cap]


def _mean_defined(values) -> float:
    """The mean of the finite values (NaN if none). Over the seeds: a run whose task reward is 0 over its last
    100 iterations (a collapse: every step's reward clipped at 0) has no int_ext_ratio, and it is left out of
    the point's share, not made the point's (its final reward stays in the point's score)."""
    v = np.array(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def mean_last(run, key: str, first: bool = False) -> float:
    """The mean of a metrics.csv column over the run's last LAST iterations (its first LAST with `first`)."""
    v = run.col(key)
    return _mean_defined(v[:LAST] if first else v[-LAST:])


def point_row(root: Path, name: str, variant: str = "ecim") -> dict | None:
    """The table row of one point: final reward over its finished seeds with a t interval, smoothness, shares."""
    runs = []
    for s in SEEDS:
        d = root / name / "runs" / variant / "flat" / f"seed{s}"
        if (d / "metrics.csv").is_file():
            r = load_run(d)
            if r.finished:
                runs.append(r)
    if not runs:
        return None
    score = np.array([final_return(r) for r in runs])
    n = len(runs)
    half = T_975_2DF * score.std(ddof=1) / math.sqrt(n) if n == 3 else math.nan
    row = dict(point=name, seeds=n, reward=float(score.mean()), lo=float(score.mean() - half),
               hi=float(score.mean() + half), rewards=[float(x) for x in score])
    for k in ("pitch_rms", "joint_acc_rms_si", "torque_rms_si"):
        row[k] = float(np.mean([final_value(r, k) for r in runs]))
    for k in ("int_ext_ratio", "int_adv_var_share", "mcrf_grad_ratio", "beta_ratio"):
        row[k] = _mean_defined([mean_last(r, k) for r in runs])
    row["beta_ratio_first"] = _mean_defined([mean_last(r, "beta_ratio", first=True) for r in runs])
    row["capped_iterations"] = _mean_defined([capped_iterations(r) for r in runs])
    row["no_task_reward"] = sum(no_task_reward(r) for r in runs)
    return row


def capped_iterations(run) -> float:
    """How many of a run's iterations had the bonus scaled down by the cap (int_scale < 1); NaN for a run
    without the cap (no int_scale column)."""
    k = run.col("int_scale")  # all NaN where the column is missing
    k = k[np.isfinite(k)]
    return float(np.sum(k < 1.0)) if k.size else math.nan


NO_TASK_RETURN = 1e-3
"""A run "has no task reward" when its mean training return (the task's, clipped at 0 per step as
legged_gym does) is under this over its last 100 iterations; a walking run's is 12-15 on flat ground."""


def no_task_reward(run) -> bool:
    """True for a collapsed run: every step's task reward clipped at 0 over its last 100 iterations. Read
    from the task return itself, so that a PPO run (which has no int_ext_ratio) is judged the same way."""
    return not mean_last(run, "mean_return") >= NO_TASK_RETURN


STAGE_FLOORS = {1: ("beta", "int_ext_ratio"), 2: ("beta", "int_ext_ratio"),
                3: ("beta", "int_ext_ratio", "mcrf_grad_ratio")}
"""The floors a stage's active points reach: those of the components tuned by then (the protocol's second
amendment: MCRF's lambdas are stage 3's, so its floor is stage 3's)."""


def active(row: dict, p: Point, floors=("beta", "int_ext_ratio", "mcrf_grad_ratio")) -> bool:
    """Whether the point's components named in `floors` act: beta_max > c_PPO, the shares at their FLOORS."""
    return all(p.beta > 1.0 if k == "beta" else row[k] >= FLOORS[k] for k in floors)


def pick(rows: dict, points: list[Point], floor_key: str, stage: int = 3) -> tuple[Point | None, str]:
    """The stage's winner (docs/tuning_protocol.md): the highest score among its active points (STAGE_FLOORS),
    a tie at 0.01 to the smaller weight; with no active point, the one closest to the stage's floor."""
    done = [p for p in points if p.name in rows and rows[p.name]["seeds"] == len(SEEDS)]
    if len(done) < len(points):
        return None, f"{len(done)} of {len(points)} points finished"
    act = [p for p in done if active(rows[p.name], p, STAGE_FLOORS[stage])]
    if act:
        best = max(act, key=lambda p: (round(rows[p.name]["reward"], 2), -p.m - p.beta - p.lam))
        return best, "highest final reward among the active points"
    if floor_key == "beta":
        best = max(done, key=lambda p: p.beta)
    else:
        best = max(done, key=lambda p: rows[p.name][floor_key] / FLOORS[floor_key])
    return best, f"no active point: closest to the {floor_key} floor"


def stages(rows: dict) -> list[tuple[list[Point], Point | None, str]]:
    """Each stage's points, winner and reason, as far as the finished runs allow."""
    s1 = [Point(m, STAGE1_BETA, STAGE1_LAMBDA, CAP) for m in STAGE1_M]
    w1, why1 = pick(rows, s1, "int_ext_ratio", 1)
    out = [(s1, w1, why1)]
    if w1 is None:
        return out
    s2 = [Point(w1.m, b, STAGE1_LAMBDA, CAP) for b in STAGE2_BETA]
    w2, why2 = pick(rows, s2, "beta", 2)
    out.append((s2, w2, why2))
    if w2 is None:
        return out
    s3 = [Point(w1.m, w2.beta, lam, CAP) for lam in STAGE3_LAMBDA]
    w3, why3 = pick(rows, s3, "mcrf_grad_ratio", 3)
    out.append((s3, w3, why3))
    return out


def all_rows(root: Path) -> dict:
    rows = {}
    for d in sorted(root.glob("ecim_m*")):
        r = point_row(root, d.name)
        if r:
            rows[d.name] = r
    return rows


def cmd_plan(args) -> int:
    root = Path(args.root)
    st = stages(all_rows(root))
    if args.stage > len(st):
        print(f"error: stage {args.stage} needs stage {len(st)} finished ({st[-1][2]})", file=sys.stderr)
        return 2
    for p in st[args.stage - 1][0]:
        runs = P.make_plan("standard", variants=["ecim"], terrains=["flat"], out=root / p.name,
                           overrides=p.settings())
        for line in P.plan_commands(runs):
            print(line)
    return 0


def _fmt(x, f="{:.3f}") -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f.format(x)


def cmd_table(args) -> int:
    root = Path(args.root)
    rows = all_rows(root)
    ref = point_row(root, f"ppo_entropy{c_ppo():g}", variant="ppo")
    if ref is None and (ROOT_DIR / "evidence" / "runs" / "ppo" / "flat").is_dir():  # the evidence set's PPO
        ref = point_row(ROOT_DIR / "evidence", "", variant="ppo")
        if ref:
            ref["point"] = f"ppo (evidence set, entropy {c_ppo():g})"
    other = point_row(root, "ppo_entropy0.01", variant="ppo") if c_ppo() != 0.01 else None
    if other:
        other["point"] = "ppo_entropy0.01 (step 0, not kept)"
    lines = ["| point | seeds | final reward [95 % t] | pitch RMS | joint acc. RMS | torque RMS | int/ext | "
             "int. adv. var. | MCRF grad. ratio | beta/c_PPO first, last 100 | its. capped |", "|" + "---|" * 11]
    for r in [x for x in (ref, other) if x] + list(rows.values()):
        seeds = f"{r['seeds']}" + (f" ({r['no_task_reward']} with no task reward)" if r.get("no_task_reward") else "")
        lines.append(f"| {r['point']} | {seeds} | {r['reward']:.2f} [{_fmt(r['lo'], '{:.2f}')}, "
                     f"{_fmt(r['hi'], '{:.2f}')}] | {r['pitch_rms']:.4f} | {r['joint_acc_rms_si']:.1f} | "
                     f"{r['torque_rms_si']:.2f} | {_fmt(r['int_ext_ratio'])} | {_fmt(r['int_adv_var_share'])} | "
                     f"{_fmt(r['mcrf_grad_ratio'])} | {_fmt(r['beta_ratio_first'], '{:.2f}')}, "
                     f"{_fmt(r['beta_ratio'], '{:.2f}')} | {_fmt(r.get('capped_iterations'), '{:.0f}')} |")
    lines += ["", "Final reward by seed: " + "; ".join(
        f"{r['point']} " + ", ".join(f"{x:.2f}" for x in r["rewards"]) for r in list(rows.values())), ""]
    if any(not n.endswith(f"_cap{CAP:g}") for n in rows):
        lines += ["Points without `_cap1` ran with no cap on the bonus, before the protocol's third amendment; "
                  "they belong to no stage.", ""]
    for i, (pts, w, why) in enumerate(stages(rows), 1):
        lines.append(f"* stage {i}: {'winner ' + w.name if w else 'open'} ({why})")
    full = [r for r in rows.values() if r["seeds"] == len(SEEDS)]
    if full:
        lines.append(f"* unconstrained best: {max(full, key=lambda r: r['reward'])['point']}")
    print("\n".join(lines))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "tuning.md").write_text(
            "# ECIM's tuning: every point run so far\n\nWritten by `python scripts/tuning.py table --out "
            f"{args.out}` from the runs under `{args.root}`; the protocol and its amendments: "
            "docs/tuning_protocol.md. Final reward: the report's final return (the mean of the last 3 "
            "evaluations), mean over the finished seeds, its 95 % t interval with three; shares: means over "
            "the last 100 iterations.\n\n" + "\n".join(lines) + "\n")
        allr = ([ref] if ref else []) + list(rows.values())
        (out / "tuning.json").write_text(json.dumps(allr, indent=1) + "\n")
        with open(out / "tuning.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=[k for k in allr[0] if k != "rewards"], extrasaction="ignore")
            w.writeheader()
            w.writerows(allr)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("plan", help="the train commands of a stage")
    p.add_argument("--stage", type=int, choices=(1, 2, 3), required=True)
    p.add_argument("--root", default=str(ROOT_DIR / "evidence" / "tuning"))
    t = sub.add_parser("table", help="the table of the finished points and the choice")
    t.add_argument("--root", default=str(ROOT_DIR / "evidence" / "tuning"))
    t.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    return cmd_plan(args) if args.cmd == "plan" else cmd_table(args)


if __name__ == "__main__":
    sys.exit(main())
