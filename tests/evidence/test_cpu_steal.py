"""scripts/cpu_steal.py: steal time as a share of all CPU time between two /proc/stat samples."""
import math
from pathlib import Path

import pytest
from conftest import ROOT, load_module


def _load():
    return load_module(ROOT / "scripts" / "cpu_steal.py")


def test_shares_are_the_field_differences_over_the_total_difference():
    cs = _load()
    # user nice system idle iowait irq softirq steal guest guest_nice
    a = cs.cpu_times("cpu  1000 0 100 500 0 0 0 400 0 0")
    b = cs.cpu_times("cpu  1400 0 150 600 0 0 0 850 0 0")
    s = cs.shares(a, b)  # differences 400, 50, 100 and 450 of a total 1000
    assert s["steal"] == pytest.approx(45.0) and s["user"] == pytest.approx(40.0) and s["idle"] == pytest.approx(10.0)
    assert math.isnan(cs.shares(a, a)["steal"])  # no time passed: no share


def test_only_the_aggregate_line_is_read():
    cs = _load()
    with pytest.raises(ValueError, match="aggregate"):
        cs.cpu_times("cpu0 1 2 3 4 5 6 7 8")


def test_a_sample_row_on_this_machine(tmp_path, capsys):
    if not Path("/proc/stat").exists():
        pytest.skip("no /proc/stat here")
    cs = _load()
    out = tmp_path / "steal.csv"
    assert cs.main(["--interval", "0.05", "--samples", "2", "--out", str(out)]) == 0
    rows = out.read_text().splitlines()
    assert rows[0] == "utc,steal_pct,user_pct,idle_pct" and len(rows) == 3
    assert all(0.0 <= float(x) <= 100.0 or x == "nan" for r in rows[1:] for x in r.split(",")[1:])
    cs.main(["--interval", "0.05", "--samples", "1", "--out", str(out)])  # appends, no second header
    assert out.read_text().count("utc,") == 1 and len(out.read_text().splitlines()) == 4
