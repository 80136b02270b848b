"""reproduce.sh end to end on the smoke plan (2 variants x 2 terrains x 1 seed),
interrupted-and-resumed plans, and one-line errors for bad names."""

import json
import subprocess
from pathlib import Path

import pytest

from ecim_ref import config as C
from ecim_ref.reproduce import make_plan, reproduce

ROOT = Path(__file__).resolve().parents[1]
FIGS = ["fig5_reward_curves.png", "fig6_reward_heatmaps.png", "fig7_pitch_rms.png", "fig8_joint_acc_rms.png",
        "fig9_torque_rms.png"]


def _sh(*args):
    return subprocess.run(["bash", str(ROOT / "reproduce.sh"), *map(str, args)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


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
    assert "status: 4 finished" in said[0] and not any("calibrating" in s for s in said)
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

    from ecim_ref import reproduce as RP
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
