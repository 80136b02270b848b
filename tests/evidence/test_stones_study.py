"""scripts/stones_study.py: legged_gym's height lookup and the scan-line counts against a hole."""
import numpy as np
import pytest
from conftest import ROOT, load_module


def _load():
    return load_module(ROOT / "scripts" / "stones_study.py")


def test_legged_gyms_lookup_reads_a_one_sample_hole_over_the_two_cells_beside_it():
    """The lowest of a point's sample and its +x and +y neighbours: a hole at sample i reads at its full depth
    from every point whose cell is i - 1 or i, so over the 0.2 m of its V, and not beyond."""
    ss = _load()
    h = np.zeros((20, 20), np.float32)
    h[10, :] = -10.0                                   # a hole along y at x index 10 (border 0, h = 0.1)
    x = np.array([0.85, 0.91, 1.0, 1.09, 1.15])
    got = ss.legged_gym_lookup(h, 0.0, 0.1, x, np.full_like(x, 0.5))
    assert got.tolist() == [0.0, -10.0, -10.0, -10.0, 0.0]


@pytest.mark.mujoco
def test_a_scan_line_across_a_hole_is_counted_and_seen():
    ss = _load()
    from ecim_ref.terrain import make_terrain
    t = make_terrain("stepping_stones", num_rows=2, num_cols=1, border=1.0, difficulties=[0.0, 0.5], seed=1)
    depth = -float(t.heights.min())
    on_platform = ss.scan_lines(t, np.array([[12.0, 4.0, 0.5]]), np.zeros(1), depth)
    assert on_platform["lines"] == 0                    # the 4 m platform has no hole under the scan
    over = ss.scan_lines(t, np.array([[15.0, 4.0, 0.5]]), np.zeros(1), depth)  # facing the stones of row 1
    assert over["lines"] > 0 and over["missed"] == 0
