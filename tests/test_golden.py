"""A fresh smoke run of every variant matches the committed golden run (tests/golden.py)."""

import pytest

import golden
from ecim_ref.config import VARIANTS

pytestmark = [pytest.mark.mujoco, pytest.mark.slow]

GOLDEN_CPU_CAPABILITY = "AVX2"
"""torch's CPU kernel level (torch.backends.cpu.get_cpu_capability) of the machine type the golden run repeats
on: bits repeat on one CPU type only. On an AVX-512 AMD EPYC (family 25, model 17; 2026-12-19) the landed code's
smoke runs part from the golden in iteration 1's learning statistics (relative 3e-3), and neither
ATEN_CPU_CAPABILITY=avx2 nor MKL_CBWR=AVX2 brings them back. AVX2 is inferred, not read off: the golden passed on
every earlier machine of this project, all reported as "AMD EPYC", and EPYCs before family 25 model 17 have no
AVX-512."""


def _skip_on_another_cpu_type():
    import torch
    level = torch.backends.cpu.get_cpu_capability()
    if level != GOLDEN_CPU_CAPABILITY:
        pytest.skip(f"the golden run repeats bit for bit on {GOLDEN_CPU_CAPABILITY} machines only; this one is {level}")


@pytest.mark.parametrize("variant", VARIANTS)
def test_fresh_smoke_run_matches_the_golden_run(variant, tmp_path):
    _skip_on_another_cpu_type()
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
