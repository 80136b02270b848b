"""`reproduce.sh --plan` (one resumable train command per run) and `report DIR1 DIR2` (merged results)."""

import shlex
import subprocess
import sys

import pytest

from conftest import ROOT
from ecim_ref import config as C
from ecim_ref.__main__ import main as cli
from ecim_ref.evidence.reproduce import main as reproduce_main
from ecim_ref.evidence.plan import make_plan


def _plan(capsys, *args) -> list[str]:
    assert reproduce_main(["--plan", *args]) == 0
    out = capsys.readouterr().out
    return [line for line in out.splitlines() if line.strip()]


def test_the_plan_is_one_command_per_run_with_its_settings(capsys, tmp_path):
    lines = _plan(capsys, "--paper", "--terrains", "flat,rough", "--seeds", "2", "--device", "cuda",
                  "--set", "ecim.beta_max=0.02", "--set", "env.command_ranges=-1,1;-1,1;-1,1;-3,3",
                  "--out", str(tmp_path / "r"))
    assert len(lines) == 2 * 2 * 2  # terrains x seeds x the paper plan's PPO and ECIM
    argv = [shlex.split(line) for line in lines]
    outs = [a[a.index("--out") + 1] for a in argv]
    assert len(set(outs)) == len(outs) and all(a[-1] == "--resume" and a[:4] == ["python", "-m", "ecim_ref", "train"]
                                               for a in argv)
    assert str(tmp_path / "r" / "runs" / "ecim" / "rough" / "seed2") in outs
    for a in argv:
        assert a[a.index("--device") + 1] == "cuda" and a[a.index("--engine") + 1] == "auto"
        assert "env.command_ranges=-1,1;-1,1;-1,1;-3,3" in a  # quoted for the shell, one argument
        assert ("ecim.beta_max=0.02" in a) == (a[a.index("--variant") + 1] != "ppo")  # ecim.* for ECIM only
    assert not (tmp_path / "r").exists()  # planning writes nothing


def test_the_evidence_plan_commands_carry_each_terrains_settings(capsys, tmp_path):
    lines = _plan(capsys, "--standard", "--terrains", "flat,rough,stairs_up", "--seeds", "1",
                  "--out", str(tmp_path / "e"))
    argv = {(a[a.index("--variant") + 1], a[a.index("--terrain") + 1]): a for a in map(shlex.split, lines)}
    assert len(argv) == 5 + 2 + 5
    for (v, t), a in argv.items():
        assert ("iterations=500" in a) == (t == "flat") and "ppo.actor_hidden=128,64,32" in a
        # slope and rough failed the plateau rule, so no terrain keeps a policy at 500 any more
        assert "--keep-policy-at" not in a, (v, t)


@pytest.mark.mujoco
@pytest.mark.slow
def test_two_planned_runs_in_two_directories_merge_into_one_report(capsys, tmp_path):
    dirs = {"ppo": tmp_path / "machine1", "ecim": tmp_path / "machine2"}
    for variant, out in dirs.items():
        (line,) = _plan(capsys, "--smoke", "--variants", variant, "--terrains", "flat", "--out", str(out))
        argv = shlex.split(line)
        argv[0] = sys.executable
        r = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
        (run,) = make_plan("smoke", [variant], ["flat"], out=out)  # the plan's own configuration check
        assert run.status == "finished" and run.out == out / "runs" / variant / "flat" / "seed1"
        r = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=600)  # again: resumes, no-op
        assert r.returncode == 0 and "done: 3 iterations" in r.stdout, r.stderr[-2000:]
    report = tmp_path / "merged"
    assert cli(["report", str(dirs["ppo"]), str(dirs["ecim"]), "--out", str(report)]) == 0
    md = (report / "report.md").read_text()
    per_run = (report / "tables" / "per_run.csv").read_text()
    assert "ppo" in per_run and "ecim" in per_run and "2 runs" in md
    capsys.readouterr()
    assert cli(["report", str(dirs["ppo"]), str(dirs["ppo"]), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "ppo/flat/seed1 is in both" in err and len(err.strip().splitlines()) == 1
    assert cli(["report", str(dirs["ppo"]), str(dirs["ecim"])]) == 2
    assert "needs --out" in capsys.readouterr().err and not (tmp_path / "x").exists()


def test_the_wall_time_estimate_uses_each_terrains_calibration(tmp_path):
    from ecim_ref.evidence.reproduce import _evals_left, estimate
    plan = make_plan("standard", variants=["ppo", "ecim"], terrains=["flat", "rough"], seeds=1, out=tmp_path)
    flat_ppo = next(r for r in plan if r.name == "ppo/flat/seed1")
    flat_ppo.status, rough_ecim = "finished", next(r for r in plan if r.name == "ecim/rough/seed1")
    rough_ecim.done, rough_ecim.status = 600, "partial"
    cal = {"flat": dict(ppo=1.0, ecim=2.0, eval=10.0, setup=5.0), "rough": dict(ppo=3.0, ecim=4.0, eval=20.0, setup=5.0)}
    # left: ecim/flat 500 its (10 evaluations), ppo/rough 1000 (20), ecim/rough 400 (8: 650, 700, ..., 1000)
    assert _evals_left(600, rough_ecim.cfg.resolved_budget()) == 8
    secs, its, evs = estimate(plan, cal)
    assert (its, evs) == (500 + 1000 + 400, 10 + 20 + 8)
    assert secs == pytest.approx(3 * 5.0 + 500 * 2.0 + 10 * 10.0 + 1000 * 3.0 + 20 * 20.0 + 400 * 4.0 + 8 * 20.0)


def test_the_standard_budgets_help_is_built_from_the_evidence_plan_and_states_its_hours():
    import argparse
    from ecim_ref.evidence import plan as P
    from ecim_ref.evidence import reproduce
    p = argparse.ArgumentParser()
    reproduce.add_arguments(p)
    text = next(a.help for a in p._actions if "--standard" in a.option_strings)
    assert all(t in text for t in P.EVIDENCE.runs), text  # every terrain of the plan, none hard-coded
    assert "flat x 5 variants (500 iterations)" in text and "seeds 1-3" in text and "optional: stairs_up" in text
    assert f"about {P.EVIDENCE.hours[0]:g} h" in text and f"{P.EVIDENCE.hours[1]:g} h more" in text
    grown = P.Plan(waves=(*P.EVIDENCE.waves, P.Wave({"slope_down": P.PAIR})), seeds=2, hours=(60,))
    old = P.PLANS["standard"]
    try:
        P.PLANS["standard"] = grown
        assert "slope_down x ppo, ecim" in P.summary("standard") and "about 60 h" in P.summary("standard")
    finally:
        P.PLANS["standard"] = old


def test_the_paper_plan_trains_ppo_and_ecim_on_flat_at_the_papers_budget_keeping_policies_at_500_and_1000(
        capsys, tmp_path):
    lines = _plan(capsys, "--paper", "--terrains", "flat", "--out", str(tmp_path / "p"))
    argv = [shlex.split(line) for line in lines]
    assert sorted((a[a.index("--variant") + 1], a[a.index("--seed") + 1]) for a in argv) == \
        sorted((v, str(s)) for v in ("ppo", "ecim") for s in (1, 2, 3))
    for a in argv:
        assert a[a.index("--budget") + 1] == "paper" and "iterations=500" not in a
        assert [a[i + 1] for i, x in enumerate(a) if x == "--keep-policy-at"] == ["500", "1000"]
    b = C.BUDGETS["paper"]
    assert (b.num_envs, b.num_steps, b.iterations, b.eval_every) == (2048, 24, 2000, 50)
    assert b.eval_episodes == C.BUDGETS["standard"].eval_episodes  # one evaluation for both budgets
