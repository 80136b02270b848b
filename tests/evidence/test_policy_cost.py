"""scripts/policy_cost.py: several policies timed on one terrain row, in alternating rounds."""
import pytest
from conftest import ROOT, load_module

POLICY = ROOT / "evidence" / "runs" / "ppo" / "flat" / "seed1" / "policy.pt"


def _main():
    return load_module(ROOT / "scripts" / "policy_cost.py").main


@pytest.mark.mujoco
def test_each_policy_gets_a_row_with_every_round_and_its_ratio_to_the_first(capsys):
    if not POLICY.is_file():
        pytest.skip(f"no committed policy at {POLICY}")
    assert _main()([str(POLICY), str(POLICY), "--terrain", "flat", "--row", "1", "--robots", "2",
                    "--steps", "2", "--rounds", "2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("flat, row 1, 2 robots, 2 steps a round\n")
    rows = [line for line in out.splitlines() if line.startswith(f"| {POLICY} |")]
    assert len(rows) == 2
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        rounds = [float(x) for x in cells[2].split()]
        assert len(rounds) == 2 and float(cells[1]) == min(rounds) > 0
    assert [c.strip() for c in rows[0].strip("|").split("|")][3] == "1.000"


def test_bad_input_is_one_line_and_names_the_argument(capsys, tmp_path):
    for argv, msg in (([str(tmp_path / "none.pt"), "--terrain", "flat"], "error: POLICY: no file "),
                      ([str(POLICY), "--terrain", "lava"], "error: argument --terrain: invalid choice: 'lava'"),
                      ([str(POLICY), "--terrain", "flat", "--row", "10"], "error: --row must be in 0..9, got 10")):
        with pytest.raises(SystemExit) as e:
            _main()(argv)
        err = capsys.readouterr().err
        assert e.value.code == 2 and err.startswith(msg) and err.count("\n") == 1, (argv, err)
