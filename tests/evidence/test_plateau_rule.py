"""scripts/plateau_rule.py: the evidence plan's plateau rule against hand-computed figures."""
import json
from pathlib import Path

import pytest
from conftest import ROOT, load_module


def _load():
    return load_module(ROOT / "scripts" / "plateau_rule.py")


def _run(folder: Path, rewards: dict, level_at, iterations=200, logged=None):
    """A run folder: eval.csv with `rewards` (iteration -> reward), metrics.csv with level_at(i)."""
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"resolved_budget": {"iterations": iterations}}))
    (folder / "eval.csv").write_text("iteration,reward\n" + "".join(f"{i},{r}\n" for i, r in rewards.items()))
    rows = "".join(f"{i},{level_at(i)}\n" for i in range(1, (logged or iterations) + 1))
    (folder / "metrics.csv").write_text("iteration,terrain_level\n" + rows)


def test_final_value_and_row_are_the_means_the_rule_names(tmp_path):
    pr = _load()
    # evaluations every 20; at 100 the last three are 60, 80, 100: (8 + 9 + 10) / 3 = 9
    ev = {20: 1.0, 40: 2.0, 60: 8.0, 80: 9.0, 100: 10.0, 160: 9.5, 180: 9.6, 200: 9.7}
    _run(tmp_path / "runs/ppo/t/seed1", ev, lambda i: 1.0 if i <= 75 else 2.0)
    o = pr.check_run(tmp_path / "runs/ppo/t/seed1", 100, 0.08, 0.5)
    assert o["f_at"] == pytest.approx(9.0) and o["f_end"] == pytest.approx(9.6)
    assert o["rel"] == pytest.approx(0.6 / 9.6)  # 6.25 %: inside 8 %
    # rows 51-100: 25 at 1.0 (51-75) and 25 at 2.0 -> 1.5; rows 151-200 all 2.0
    assert o["r_at"] == pytest.approx(1.5) and o["r_end"] == pytest.approx(2.0)
    assert o["passes"]  # 0.5 rows apart: on the limit
    assert not pr.check_run(tmp_path / "runs/ppo/t/seed1", 100, 0.06, 0.5)["passes"]  # reward half fails
    assert not pr.check_run(tmp_path / "runs/ppo/t/seed1", 100, 0.08, 0.49)["passes"]  # row half fails


def test_the_terrain_passes_only_if_both_methods_do(tmp_path, capsys):
    pr = _load()
    flat = {i: 10.0 for i in range(20, 201, 20)}
    _run(tmp_path / "runs/ppo/t/seed1", flat, lambda i: 3.0)
    _run(tmp_path / "runs/ecim/t/seed1", {**flat, 180: 12.0, 200: 12.0}, lambda i: 3.0)
    assert pr.main([str(tmp_path), "--terrain", "t", "--at", "100"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("meets the rule") and out[1].endswith("fails the rule")
    assert out[-1].startswith("t: keeps its budget")
    assert pr.main([str(tmp_path), "--terrain", "t", "--at", "100", "--reward-tol", "0.2"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith("t: budget becomes 100")


def test_bad_input_is_a_one_line_error(tmp_path, capsys):
    pr = _load()
    _run(tmp_path / "runs/ppo/t/seed1", {i: 1.0 for i in range(20, 201, 20)}, lambda i: 1.0)
    _run(tmp_path / "runs/ecim/t/seed1", {i: 1.0 for i in range(20, 201, 20)}, lambda i: 1.0, logged=150)
    for argv, msg in [(["--terrain", "moon"], "RESULTS: no config.json"),
                      (["--terrain", "t", "--at", "100"], "is not finished: 150 of its 200"),
                      (["--terrain", "t", "--at", "40"], "fewer than 3 evaluations up to iteration 40")]:
        with pytest.raises(SystemExit) as e:
            pr.main([str(tmp_path), *argv])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert msg in err[-1] and not any("Traceback" in line for line in err), err
