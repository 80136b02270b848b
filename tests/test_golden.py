"""A fresh smoke run of every variant matches the committed golden run (tests/golden.py)."""

import pytest

import golden
from ecim_ref.config import VARIANTS

pytestmark = [pytest.mark.mujoco, pytest.mark.slow]

def _skip_on_another_mujoco_build():
    """The golden files hold one MuJoCo build's physics (tests/golden/build.json): under another the rough
    ground's contacts differ and the runs part in iteration 1, so the comparison would say nothing about the
    code. Across CPU types it has held: the files made under 4.1.0 on earlier AMD EPYC machines repeat byte
    for byte on an AVX512 one under 4.1.0 (2026-12-19)."""
    import mujoco
    want = golden.built_with()["mujoco"]
    if mujoco.__version__ != want:
        pytest.skip(f"the golden run was made with MuJoCo {want}; this is {mujoco.__version__} "
                    "(scripts/setup_venv.sh installs the pinned build)")


@pytest.mark.parametrize("variant", VARIANTS)
def test_fresh_smoke_run_matches_the_golden_run(variant, tmp_path):
    _skip_on_another_mujoco_build()
    diff = golden.differences(golden.run(variant, tmp_path), golden.GOLDEN / variant)
    assert not diff, (f"{len(diff)} values differ from tests/golden/{variant} (regenerate deliberately with "
                      f"`.venv/bin/python tests/golden.py`): " + "; ".join(diff[:5]))


def test_the_comparison_catches_a_changed_value(tmp_path):
    src = golden.GOLDEN / "ppo"
    for name in golden.FILES:
        (tmp_path / name).write_text((src / name).read_text())
    assert golden.differences(tmp_path, src) == []
    rows = (tmp_path / "metrics.csv").read_text().splitlines()
    header = rows[0].split(",")
    col = header.index("value_loss")
    cells = rows[1].split(",")
    cells[col] = repr(float(cells[col]) * 1.01)  # a 1 % change, as a changed formula would make
    rows[1] = ",".join(cells)
    (tmp_path / "metrics.csv").write_text("\n".join(rows) + "\n")
    assert any("value_loss" in d for d in golden.differences(tmp_path, src))
