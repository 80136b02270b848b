"""reproduce.sh end to end on the smoke plan (2 variants x 2 terrains x 1 seed),
interrupted-and-resumed plans, one-line errors for bad input, the evidence plan
of --standard, --quick serving a fake evidence folder (report, fresh
evaluation, provenance check) and --tiny."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ecim_ref import config as C
from ecim_ref.evidence.plan import make_plan
from ecim_ref.evidence.reproduce import reproduce

pytestmark = pytest.mark.slow  # end-to-end runs of reproduce.sh

ROOT = Path(__file__).resolve().parents[2]
FIGS = ["fig5_reward_curves.png", "fig6_reward_heatmaps.png", "fig7_pitch_rms.png", "fig8_joint_acc_rms.png",
        "fig9_torque_rms.png"]


def _sh(*args):
    """reproduce.sh with the interpreter that runs the tests (ECIM_PY): it installs nothing."""
    env = {**os.environ, "ECIM_PY": sys.executable}
    return subprocess.run(["bash", str(ROOT / "reproduce.sh"), *map(str, args)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT, env=env)


def _quiet(*_):
    pass


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke") / "a"
    r = _sh("--smoke", "--out", out, "--no-calibrate", "--no-progress")
    assert r.returncode == 0, r.stderr[-2000:]
    return out, r.stdout


@pytest.mark.mujoco
def test_smoke_end_to_end_writes_report_tables_and_figures(uninterrupted):
    out, stdout = uninterrupted
    md = out / "report" / "report.md"
    assert md.is_file() and f"report: {md}" in stdout
    assert "plan: budget smoke" in stdout and "4 runs" in stdout and "status: 0 finished, 0 partial" in stdout
    b = C.BUDGETS["smoke"]
    lines = md.read_text().splitlines()
    assert lines[2].startswith(f"**Budget.** Budget `smoke`: each run is {b.num_envs} robots × {b.num_steps} steps × "
                               f"{b.iterations} iterations = {b.num_envs * b.num_steps * b.iterations:,} env steps")
    assert "**This is not a reproduction of the paper's numbers" in lines[2]
    text = md.read_text()
    for heading in ("## Table 3: PPO", "## Table 4: ECIM", "## Table 2:", "## Table 8:", "## Table 9:",
                    "## Paper claim vs measured"):
        assert heading in text
    assert "| Metric | Flat | Rough |" in text
    tables = sorted(p.name for p in (out / "report" / "tables").iterdir())
    assert {"per_run.csv", "summary.csv", "table2.csv", "table3_ppo.csv", "table4_ecim.csv", "table8.csv",
            "table9.csv", "claims.csv"} <= set(tables)
    assert len((out / "report" / "tables" / "per_run.csv").read_text().splitlines()) == 1 + 4
    for f in FIGS:
        assert (out / "report" / "figures" / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for v in ("ppo", "ecim"):
        for t in ("flat", "rough"):
            run = out / "runs" / v / t / "seed1"
            assert {"config.json", "metrics.csv", "eval.csv", "checkpoint.pt"} <= {p.name for p in run.iterdir()}


@pytest.mark.mujoco
def test_interrupted_plan_resumes_to_a_byte_identical_report(uninterrupted, tmp_path):
    ref, _ = uninterrupted
    out = tmp_path / "b"
    kw = dict(out=out, calibration=False, progress=False, echo=_quiet)
    assert reproduce("smoke", stop_after_runs=1, **kw) is None  # stopped between runs
    assert [r.status for r in make_plan("smoke", out=out)] == ["finished", "new", "new", "new"]
    assert reproduce("smoke", stop_after_iterations=1, **kw) is None  # stopped inside the second run
    assert [r.status for r in make_plan("smoke", out=out)] == ["finished", "partial", "new", "new"]
    assert not (out / "report").exists()
    md = reproduce("smoke", **kw)
    assert md.read_bytes() == (ref / "report" / "report.md").read_bytes()
    for rel in ("tables/per_run.csv", "tables/summary.csv", *(f"figures/{f}" for f in FIGS)):
        assert (out / "report" / rel).read_bytes() == (ref / "report" / rel).read_bytes(), rel
    for r in make_plan("smoke", out=out):
        twin = ref / r.out.relative_to(out)
        assert (r.out / "metrics.csv").read_bytes() == (twin / "metrics.csv").read_bytes()
        assert (r.out / "eval.csv").read_bytes() == (twin / "eval.csv").read_bytes()


@pytest.mark.mujoco
def test_a_finished_plan_is_not_retrained_nor_calibrated(uninterrupted):
    ref, _ = uninterrupted
    said = []
    before = (ref / "runs/ppo/flat/seed1/checkpoint.pt").stat().st_mtime_ns
    md = reproduce("smoke", out=ref, calibration=True, progress=False, echo=said.append)
    assert any("status: 4 finished" in s for s in said) and not any("calibrating" in s for s in said)
    assert said[-1] == f"report: {md}"
    assert (ref / "runs/ppo/flat/seed1/checkpoint.pt").stat().st_mtime_ns == before


def test_bad_names_and_foreign_runs_give_one_line_errors(tmp_path):
    for args, msg in ((["--variants", "ppo,dqn"], "error: unknown variant 'dqn'; valid: ppo, ecim, "),
                      (["--terrains", "moon"], "error: unknown terrain 'moon'; valid: flat, slope, "),
                      (["--seeds", "0"], "error: --seeds must be at least 1")):
        r = _sh("--smoke", "--out", tmp_path / "x", "--no-calibrate", *args)
        assert r.returncode == 2 and r.stderr.startswith(msg) and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "x").exists()
    run = tmp_path / "y" / "runs" / "ppo" / "flat" / "seed1"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"variant": "ppo", "budget": "tiny"}))
    with pytest.raises(ValueError, match="holds a run with another configuration"):
        make_plan("smoke", out=tmp_path / "y")


def test_the_overall_bar_moves_every_iteration(tmp_path, monkeypatch):
    """run_plan advances its bar through train()'s on_iteration hook, once per iteration."""
    import tqdm

    from ecim_ref.evidence import reproduce as RP
    from ecim_ref import train as T
    seen = []

    class Bar:
        def __init__(self, *args, initial=0, **kw):
            seen.append(("initial", initial))

        def update(self, n):
            seen.append(n)

        def set_postfix_str(self, s):
            pass

        def close(self):
            pass

    class Tr:
        iteration = 0

    def fake_train(cfg, out, on_iteration=None, **kw):
        tr = Tr()
        for _ in range(3):
            tr.iteration += 1
            seen.append(f"it{tr.iteration}")
            on_iteration(tr, {"iteration": tr.iteration})
        return tr
    monkeypatch.setattr(tqdm, "tqdm", Bar)
    monkeypatch.setattr(T, "train", fake_train)
    assert RP.run_plan(make_plan("smoke", out=tmp_path)[:1], progress=False) is False  # nothing was written
    assert seen == [("initial", 0), "it1", 1, "it2", 1, "it3", 1]


@pytest.mark.mujoco
def test_train_calls_on_iteration_after_evaluation_and_checkpoint(tmp_path):
    from ecim_ref.train import train
    cfg = C.TrainConfig(variant="ppo", terrain="flat", seed=1, budget="smoke", nthread=1, torch_threads=1)
    b, calls = cfg.resolved_budget(), []

    def hook(tr, row):
        logged = len((tmp_path / "metrics.csv").read_text().splitlines()) - 1 if tr.iteration % b.checkpoint_every == 0 \
            else None
        calls.append((tr.iteration, row["iteration"], len(tr.evals), logged))
    tr = train(cfg, tmp_path, progress=False, evaluator=lambda tr: {"iteration": tr.iteration}, on_iteration=hook)
    evals = [sum(1 for j in range(1, i + 1) if j % b.eval_every == 0 or j == b.iterations)
             for i in range(1, b.iterations + 1)]
    assert calls == [(i, i, evals[i - 1], i if i % b.checkpoint_every == 0 else None)
                     for i in range(1, b.iterations + 1)]
    assert tr.iteration == b.iterations


# ---------------------------------------------------------------- the evidence plan, --quick, --tiny
def test_the_standard_plan_is_exactly_the_evidence_set(tmp_path):
    from ecim_ref.evidence.plan import EVIDENCE, PLANS
    plan = make_plan("standard", out=tmp_path)
    runs = [(r.cfg.variant, r.cfg.terrain, r.cfg.seed) for r in plan]
    pair, ablations = ("ppo", "ecim"), C.VARIANTS[2:]
    waves = [[(v, "flat", s) for v in C.VARIANTS] for s in (1, 2, 3)]  # one seed across a wave, then the next
    waves += [[(v, t, s) for t in ("stairs_up", "stairs_down", "stepping_stones") for v in pair] for s in (1, 2, 3)]
    waves += [[(v, t, s) for t in ("slope", "rough") for v in pair] for s in (1, 2, 3)]
    waves += [[(v, "stairs_up", s) for v in ablations] for s in (1, 2, 3)]
    assert runs == [run for w in waves for run in w]
    assert PLANS["standard"] is EVIDENCE and EVIDENCE.optional == {(v, "stairs_up") for v in ablations}
    assert sum((v, t) not in EVIDENCE.optional for v, t, _ in runs) == 15 + 18 + 12
    assert set(EVIDENCE.runs) == set(C.PAPER_TERRAINS) and EVIDENCE.runs["stairs_up"] == C.VARIANTS
    for r in plan:  # flat ground stops at 500 iterations (EVIDENCE's reason), the rest at the budget's
        its = 500 if r.cfg.terrain == "flat" else C.BUDGETS["standard"].iterations
        assert r.cfg.budget == "standard" and r.cfg.resolved_budget() == dataclasses.replace(
            C.BUDGETS["standard"], iterations=its)
        assert r.cfg.ppo.actor_hidden == r.cfg.ppo.critic_hidden == (128, 64, 32)
        assert (r.cfg.nthread, r.cfg.torch_threads) == (2, 2) and r.status == "new"
        assert r.out == tmp_path / "runs" / r.cfg.variant / r.cfg.terrain / f"seed{r.cfg.seed}"
    assert len(make_plan("standard", out=tmp_path, terrains="rough", seeds=1)) == 2
    assert [r.name for r in make_plan("standard", out=tmp_path, terrains="stairs_up", variants="ppo,ecim_minus_mcrf",
                                      seeds=2)] == [f"{v}/stairs_up/seed{s}" for v in ("ppo", "ecim_minus_mcrf")
                                                    for s in (1, 2)]
    with pytest.raises(ValueError, match="has no run of variant ecim_minus_mcrf on terrain rough"):
        make_plan("standard", out=tmp_path, terrains="rough", variants="ecim_minus_mcrf")


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def fake_evidence(tmp_path_factory):
    """Two smoke runs (ppo, ecim on flat, with policy.pt): a fake evidence folder of the smoke plan."""
    ev = tmp_path_factory.mktemp("evidence")
    r = _sh("--smoke", "--terrains", "flat", "--out", ev, "--no-calibrate", "--no-progress")
    assert r.returncode == 0, r.stderr[-2000:]
    for v in ("ppo", "ecim"):
        assert (ev / "runs" / v / "flat" / "seed1" / "policy.pt").is_file()
    return ev


@pytest.mark.mujoco
def test_quick_serves_the_evidence_report_fresh_evaluation_and_provenance(fake_evidence, tmp_path):
    from ecim_ref.evaluate import EVAL_SEED
    from ecim_ref.evidence.serve import FRESH_EVAL_SEED
    before = _snapshot(fake_evidence)
    out = tmp_path / "q"
    r = _sh("--quick", "--smoke", "--evidence", fake_evidence, "--out", out)
    assert r.returncode == 0, r.stderr[-2000:]
    assert _snapshot(fake_evidence) == before  # nothing written into the evidence
    md = out / "report" / "report.md"
    assert f"report: {md}" in r.stdout and "4 runs planned: 2 finished, 0 partial, 2 not yet run" in r.stdout
    for v in ("ppo", "ecim"):
        assert f"provenance {v}/flat/seed1, first 3 iterations re-run: identical" in r.stdout
    text = md.read_text()
    assert "## Served evidence" in text and "Not yet run: ppo/rough/seed1, ecim/rough/seed1." in text
    assert "## Table 3: PPO" in text  # the report from the committed logs
    assert f"evaluation seed {FRESH_EVAL_SEED}" in text and FRESH_EVAL_SEED != EVAL_SEED
    assert "[fresh_evaluation.md](fresh_evaluation.md)" in text and (out / "report" / "fresh_evaluation.md").is_file()
    rows = (out / "report" / "tables" / "fresh_evaluation.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[1].startswith("ppo/flat/seed1,ppo,flat,1,3,31415926,20261214,2,0.4,")
    assert "| ppo/flat/seed1 | 3 | 2 x 0.4 s |" in text
    assert "fresh evaluations: 2 of 2 final policies (seeds 1..1)" in r.stdout and "of seeds 1..1, 2 of 2" in text
    assert "* ppo/flat/seed1, first 3 iterations re-run: identical" in text
    assert "* ecim/flat/seed1, first 3 iterations re-run: identical" in text
    assert (out / "report" / "tables" / "provenance.csv").read_text().count(",True,0.0,") == 2
    assert "### Gait of the committed final policies" in text  # every served policy's gait, or why it has none
    gait = (out / "report" / "tables" / "gait.csv").read_text().splitlines()
    assert len(gait) == 3 and all(line.startswith(("run,", "ppo/flat/seed1,", "ecim/flat/seed1,")) for line in gait)


def test_quick_with_no_fresh_seeds_evaluates_and_measures_no_policy(fake_evidence, tmp_path):
    from ecim_ref.evidence.serve import serve
    plan = make_plan("smoke", terrains="flat", out=fake_evidence)
    lines = []
    md = serve(plan, tmp_path / "q", check_iterations=0, fresh_seeds=0, echo=lines.append)
    text = md.read_text()
    assert lines[1].startswith("fresh evaluations: 0 of 2 final policies (seeds 1..0), ")
    assert lines[2].startswith("gaits: 0 final policies, ")
    assert "No final policy evaluated anew (--fresh-seeds 0)." in text and "### Gait of the committed" not in text
    assert "No run to check (--check-iterations 0)." in text


@pytest.mark.mujoco
def test_a_tampered_committed_metrics_csv_makes_the_provenance_check_report_a_difference(fake_evidence, tmp_path):
    import shutil

    from ecim_ref.files import read_csv, write_csv
    from ecim_ref.evidence.report import provenance_line
    from ecim_ref.evidence.serve import provenance
    run = tmp_path / "run"
    shutil.copytree(fake_evidence / "runs" / "ppo" / "flat" / "seed1", run)
    rows = read_csv(run / "metrics.csv")
    rows[1]["value_loss"] = repr(float(rows[1]["value_loss"]) * (1 + 1e-3))  # iteration 2, one cell
    write_csv(run / "metrics.csv", rows)
    c, _ = provenance(run, 10)
    assert not c["identical"] and (c["column"], c["iteration"], c["iterations"]) == ("value_loss", "2", 3)
    assert c["rel_diff"] == pytest.approx(1e-3 / (1 + 1e-3), rel=1e-6)
    assert provenance_line(c).startswith("ppo/flat/seed1, first 3 iterations re-run: largest relative difference "
                                         "0.000999 in column value_loss at iteration 2 (fresh ")


def test_quick_evaluates_anew_the_policies_of_the_first_seeds_only(tmp_path):
    from ecim_ref.evidence.serve import FRESH_SEEDS, fresh_runs
    plan = make_plan("standard", terrains="flat", variants="ppo,ecim", seeds=3, out=tmp_path)
    for r in plan:
        if r.name != "ecim/flat/seed1":  # a run without its policy yet
            r.out.mkdir(parents=True)
            (r.out / "policy.pt").write_bytes(b"")
    assert FRESH_SEEDS == 1 and [r.name for r in fresh_runs(plan)] == ["ppo/flat/seed1"]
    assert [r.name for r in fresh_runs(plan, 2)] == ["ppo/flat/seed1", "ppo/flat/seed2", "ecim/flat/seed2"]
    assert len(fresh_runs(plan, 3)) == 5 and fresh_runs(plan, 0) == []
    with pytest.raises(ValueError, match="--fresh-seeds must be >= 0, got -1"):
        fresh_runs(plan, -1)


def test_compare_rows_finds_the_largest_relative_difference():
    from ecim_ref.evidence.serve import compare_rows
    a = [{"iteration": "1", "x": "1.0", "y": ""}, {"iteration": "2", "x": "2.0", "y": "5"}]
    assert compare_rows(a, [dict(r) for r in a])["identical"]
    b = [{"iteration": "1", "x": "1.0", "y": ""}, {"iteration": "2", "x": "2.2", "y": "5.0"}]
    c = compare_rows(a, b)
    assert not c["identical"] and (c["column"], c["iteration"]) == ("x", "2")
    assert c["rel_diff"] == pytest.approx(0.2 / 2.2)
    c = compare_rows(a, [a[0], {**a[1], "y": ""}])  # a number against an empty cell
    assert (c["column"], c["rel_diff"]) == ("y", 1.0)
    assert compare_rows(a, a[:1])["column"] == "(rows)"


def test_a_column_logged_since_the_run_was_made_is_listed_and_a_dropped_one_differs():
    """A run committed before a metrics.csv column existed (ECIM's shares) re-runs identically in every
    column it logged; the new column is named, not compared. A column the code no longer logs differs."""
    from ecim_ref.evidence.report import provenance_line
    from ecim_ref.evidence.serve import compare_rows
    committed = [{"iteration": "1", "x": "1.0"}, {"iteration": "2", "x": "2.0"}]
    fresh = [{**r, "share": "0.5"} for r in committed]
    c = compare_rows(fresh, committed)
    assert c["identical"] and c["new_columns"] == "share"
    assert provenance_line(dict(run="ecim/flat/seed2", iterations=2, **c)) == (
        "ecim/flat/seed2, first 2 iterations re-run: identical (columns logged since the run was made, "
        "not compared: share)")
    c = compare_rows([{"iteration": "1"}, {"iteration": "2"}], committed)
    assert not c["identical"] and (c["column"], c["rel_diff"]) == ("x", 1.0)


def test_compare_rows_names_the_first_row_that_differs_and_its_largest_difference():
    from ecim_ref.evidence.report import provenance_line
    from ecim_ref.evidence.serve import compare_rows
    a = [{"iteration": str(i), "x": "1.0", "y": "2.0"} for i in (1, 2, 3)]
    b = [a[0], {"iteration": "2", "x": "1.0", "y": "2.000002"}, {"iteration": "3", "x": "1.5", "y": "4.0"}]
    c = compare_rows(b, a)
    assert (c["iteration"], c["column"], c["rel_diff"]) == ("3", "y", 0.5)
    assert (c["first_iteration"], c["first_column"]) == ("2", "y")
    assert c["first_rel_diff"] == pytest.approx(1e-6, rel=1e-5)
    line = provenance_line(dict(run="ppo/flat/seed1", iterations=3, **c))
    assert line.endswith("; the first row that differs, iteration 2, differs by at most 1e-06 (y)")
    one = compare_rows(a[:2] + [b[2]], a)  # the first row that differs is the worst: no second clause
    assert one["first_iteration"] == "3" and "first row" not in provenance_line(dict(run="r", iterations=3, **one))


@pytest.mark.mujoco
def test_tiny_still_trains(tmp_path):
    out = tmp_path / "tiny"
    r = _sh("--tiny", "--variants", "ppo", "--terrains", "flat", "--set", "num_envs=64", "--set", "iterations=2",
            "--nthread", "1", "--torch-threads", "1", "--out", out, "--no-calibrate", "--no-progress")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "plan: budget tiny: 64 robots x 24 steps per iteration" in r.stdout
    assert f"flat (1 variant, 2 iterations = {64 * 24 * 2:,} env steps per run): ppo" in r.stdout
    run = out / "runs" / "ppo" / "flat" / "seed1"
    assert json.loads((run / "config.json").read_text())["budget"] == "tiny"
    assert len((run / "metrics.csv").read_text().splitlines()) == 3 and (run / "policy.pt").is_file()
    assert (out / "report" / "report.md").is_file()
    assert C.BUDGETS["tiny"] == C.Budget(128, 24, 12, 6, 4, 4.0, 6) and "quick" not in C.BUDGETS


def test_bad_input_to_quick_and_standard_is_one_line_and_writes_nothing(tmp_path, fake_evidence):
    foreign = tmp_path / "foreign"
    run = foreign / "runs" / "ppo" / "flat" / "seed1"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"variant": "ppo", "budget": "tiny"}))
    before = _snapshot(foreign)
    for args, msg in ((["--quick", "--frobnicate"], "error: unrecognized arguments: --frobnicate"),
                      (["--tiny", "--smoke"], "error: argument --smoke: not allowed with argument --tiny"),
                      (["--quick", "--seeds", "x"], "error: argument --seeds: invalid int value: 'x'"),
                      (["--smoke", "--eval-seed", "3"], "error: --eval-seed: only with --quick"),
                      (["--smoke", "--fresh-seeds", "2"], "error: --fresh-seeds: only with --quick"),
                      (["--quick", "--smoke", "--evidence", fake_evidence, "--fresh-seeds", "-1"],
                       "error: --fresh-seeds must be >= 0, got -1"),
                      (["--quick", "--smoke", "--evidence", fake_evidence, "--eval-seed", "20261214"],
                       "error: --eval-seed 20261214 is the periodic evaluations' seed"),
                      (["--quick", "--smoke", "--evidence", foreign], "error: " + str(run)
                       + " holds a run with another configuration"),
                      (["--smoke", "--out", foreign, "--no-calibrate"], "error: " + str(run)
                       + " holds a run with another configuration"),
                      (["--quick", "--smoke", "--evidence", tmp_path / "none"], "error: no evidence folder at "),
                      (["--quick", "--smoke", "--evidence", fake_evidence, "--out", fake_evidence / "r"],
                       "error: --out " + str(fake_evidence / "r") + " lies inside the evidence folder")):
        r = _sh(*args, "--out", tmp_path / "out") if "--out" not in args else _sh(*args)
        assert r.returncode == 2 and r.stderr.startswith(msg) and r.stderr.count("\n") == 1, (args, r.stderr)
        assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists() and not (fake_evidence / "r").exists()
    assert _snapshot(foreign) == before


def test_the_committed_evidence_belongs_to_the_standard_plan():
    """Every run committed under evidence/ is a run of plan.EVIDENCE with its configuration
    (make_plan raises on a folder of another configuration), so --quick can serve it."""
    from ecim_ref.evidence.plan import EVIDENCE_DIR
    if not (EVIDENCE_DIR / "runs").is_dir():
        pytest.skip("no evidence committed yet")
    plan = make_plan("standard", out=EVIDENCE_DIR)
    found = {p.parent for p in (EVIDENCE_DIR / "runs").glob("*/*/seed*/config.json")}
    assert found and found <= {r.out for r in plan}


def test_provenance_names_the_commit_and_the_cpu_a_run_was_made_on():
    from ecim_ref.evidence.serve import _commit_text
    assert _commit_text({}) == "unknown"
    assert _commit_text({"commit": "0123456789abcdef", "dirty": True}) == "0123456789 (uncommitted changes)"
    code = {"commit": "0123456789abcdef", "dirty": False, "machine": {"cpu": "AMD EPYC"}}
    assert _commit_text(code) == "0123456789 on AMD EPYC"


def test_the_provenance_check_prefers_a_run_made_on_this_machine(tmp_path):
    """Bits repeat only on the same CPU type and library builds, so the check re-runs a run
    recorded on this machine where the plan has one, else the variant's first logged run."""
    from types import SimpleNamespace

    from ecim_ref.evidence.serve import check_runs
    here = {"cpu": "AMD EPYC", "torch": "2.13.0+cpu"}

    def run(variant, seed, done, machine=None, terrain="flat"):
        out = tmp_path / variant / terrain / f"seed{seed}"
        out.mkdir(parents=True)
        code = {"commit": "0" * 40, "dirty": False} | ({"machine": machine} if machine else {})
        (out / "config.json").write_text(json.dumps({"code": code}))
        return SimpleNamespace(cfg=SimpleNamespace(variant=variant, terrain=terrain), done=done, out=out)

    plan = [run("ppo", 1, 500), run("ppo", 2, 50, here), run("ppo", 3, 500, here),
            run("ecim", 1, 0, here), run("ecim", 2, 500, {**here, "torch": "2.2.0"}), run("ecim", 3, 500),
            run("ecim_minus_mcrf", 1, 0)]
    name = lambda r: (r.cfg.variant, r.cfg.terrain, r.out.name)  # noqa: E731
    assert [name(r) for r in check_runs(plan, here)] == [("ppo", "flat", "seed2"), ("ecim", "flat", "seed2")]
    # the plan's first runs are all on flat ground: one run off it is checked too, this machine's first
    plan += [run("ppo", 1, 0, here, "stairs_up"), run("ecim", 1, 1000, None, "stairs_up"),
             run("ppo", 2, 30, here, "stairs_up")]
    assert [name(r) for r in check_runs(plan, here)][2:] == [("ppo", "stairs_up", "seed2")]
    assert [name(r) for r in check_runs(plan[:-1], here)][2:] == [("ecim", "stairs_up", "seed1")]
    off = [run("ppo", 1, 20, here, "rough")]  # a variant's own first run already off flat: nothing added
    assert [name(r) for r in check_runs(off, here)] == [("ppo", "rough", "seed1")]


def test_a_machine_matches_on_the_fields_both_records_hold():
    """torch's CPU level parts an AVX-512 EPYC from an AVX2 one that the model name does not; a run
    recorded before that field was added is matched on the rest."""
    from ecim_ref.evidence.serve import same_machine
    here = {"cpu": "AMD EPYC", "torch_cpu": "AVX512", "mujoco": "4.1.0"}
    assert same_machine({"cpu": "AMD EPYC", "mujoco": "4.1.0"}, here)
    assert not same_machine({**here, "torch_cpu": "AVX2"}, here)
    assert not same_machine({"cpu": "AMD EPYC", "mujoco": "4.2.0"}, here)
    assert not same_machine(None, here) and not same_machine({"gpu": "x"}, here)


def test_the_served_folder_is_named_relative_to_the_working_directory(tmp_path, monkeypatch):
    from ecim_ref.evidence.serve import _shown
    (tmp_path / "x" / "evidence").mkdir(parents=True)
    monkeypatch.chdir(tmp_path / "x")
    assert _shown(tmp_path / "x" / "evidence") == "evidence"
    assert _shown(tmp_path) == str(tmp_path)  # outside the working directory: as given


@pytest.mark.mujoco
def test_a_set_with_no_finished_run_is_served_its_state_and_provenance(fake_evidence, tmp_path):
    """The paper budget's set while it trains: no report of results, but its partial runs' logged
    iterations are re-run and compared (serve.served_only)."""
    import shutil
    from ecim_ref.evidence.serve import serve
    ev = tmp_path / "ev"
    src, dst = fake_evidence / "runs" / "ppo" / "flat" / "seed1", ev / "runs" / "ppo" / "flat" / "seed1"
    dst.mkdir(parents=True)
    shutil.copy(src / "config.json", dst / "config.json")
    rows = (src / "metrics.csv").read_text().splitlines()
    (dst / "metrics.csv").write_text("\n".join(rows[:3]) + "\n")  # 2 of its 3 iterations
    evals = (src / "eval.csv").read_text().splitlines()
    (dst / "eval.csv").write_text("\n".join(evals[:2]) + "\n")  # its evaluation at iteration 2
    lines = []
    md = serve(make_plan("smoke", variants="ppo", terrains="flat", out=ev), tmp_path / "q", check_iterations=2,
               echo=lines.append)
    text = md.read_text()
    assert text.startswith("# Served evidence of ") and "No run of this set has finished" in text
    assert "Partial: ppo/flat/seed1 (2/3)." in text
    assert "* ppo/flat/seed1, first 2 iterations re-run: identical" in text
    assert (md.parent / "tables" / "provenance.csv").is_file()
