"""scripts/row_table.py: each terrain row walked by the evaluation's commands, per run."""
import json

import numpy as np
import pytest
from conftest import ROOT, load_module

POLICY = ROOT / "evidence" / "runs" / "ppo" / "flat" / "seed1" / "policy.pt"


def _mod():
    return load_module(ROOT / "scripts" / "row_table.py")


def test_walked_is_distance_over_the_commanded_distance_of_the_commands_without_a_yaw_rate():
    commands = [(1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.3, 0.4, 0.0), (1.0, 0.0, 0.0)]
    # row 0: robots 0-1; row 4: robots 2-3. The turning robot's 7 m count for nothing but its fall does.
    got = _mod().per_row(distance=[5.0, 7.0, 1.0, 20.0], falls=[0, 2, 1, 0], commands=commands,
                         levels=[0, 0, 4, 4], seconds=10.0)
    assert got[0] == {"walked": 0.5, "falls": 2}  # 5 m of 10 asked
    assert got[4]["falls"] == 1 and got[4]["walked"] == pytest.approx(21.0 / 15.0)  # (1 + 20) / (5 + 10)
    assert sorted(got) == [0, 4]


def test_rows_are_ranges_or_lists_inside_the_terrain():
    rows_arg = _mod().rows_arg
    assert rows_arg("0-9") == list(range(10))
    assert rows_arg("5,1-2,2") == [1, 2, 5]
    for bad in ("3-11", "x", "4-2", "-1"):
        with pytest.raises(ValueError):
            rows_arg(bad)


@pytest.mark.mujoco
def test_a_row_per_terrain_row_and_a_column_pair_per_run(capsys, tmp_path):
    if not POLICY.is_file():
        pytest.skip(f"no committed policy at {POLICY}")
    out = tmp_path / "rows.json"
    assert _mod().main([str(ROOT / "evidence"), "--terrain", "flat", "--rows", "0,3", "--seconds", "0.1",
                        "--json", str(out)]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("|")]
    runs = sorted((ROOT / "evidence" / "runs").glob("*/flat/seed*/policy.pt"))
    assert len(lines) == 2 + 2 + 1 and lines[0].count(" walked |") == len(runs)
    assert [x.split("|")[1].strip() for x in lines[2:]] == ["0", "3", "mean / sum"]
    figures = json.loads(out.read_text())
    assert len(figures) == len(runs) and all(sorted(v) == ["0", "3"] for v in figures.values())
    for v in figures.values():  # a fresh robot walks a little and does not fall in 0.1 s
        assert all(0.0 <= r["walked"] < 0.5 and r["falls"] == 0 for r in v.values())
        assert np.isfinite([r["walked"] for r in v.values()]).all()


def test_bad_input_is_one_line_and_names_the_argument(capsys, tmp_path):
    main = _mod().main
    for argv, msg in (([str(tmp_path), "--terrain", "flat"], "error: RESULTS: no runs/"),
                      ([str(ROOT / "evidence"), "--terrain", "lava"], "error: argument --terrain: invalid choice"),
                      ([str(ROOT / "evidence"), "--terrain", "flat", "--rows", "0-10"], "error: --rows: rows must"),
                      ([str(ROOT / "evidence"), "--terrain", "flat", "--json", str(tmp_path / "no" / "x.json")],
                       "error: --json: no folder")):
        with pytest.raises(SystemExit) as e:
            main(argv)
        err = capsys.readouterr().err
        assert e.value.code == 2 and err.startswith(msg) and err.count("\n") == 1, (argv, err)
