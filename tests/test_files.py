"""files.py: the CSV format every result file is written and read in."""
import math

import pytest

from ecim_ref import files


def test_floats_read_back_bit_identical_and_bad_cells_read_nan(tmp_path):
    x = 0.1 + 0.2  # not representable in short decimal form
    files.write_csv(tmp_path / "m.csv", [{"iteration": 1, "r": x}, {"iteration": 2, "r": "", "note": "text"}])
    rows = files.read_numbers(tmp_path / "m.csv")
    assert rows[0]["r"] == x and rows[0]["iteration"] == 1.0
    assert math.isnan(rows[1]["r"]) and math.isnan(rows[1]["note"]) and math.isnan(rows[0]["note"])


def test_an_unreadable_or_empty_csv_is_a_value_error_naming_it(tmp_path):
    with pytest.raises(ValueError, match="cannot read .*none.csv"):
        files.read_numbers(tmp_path / "none.csv")
    (tmp_path / "e.csv").write_text("iteration,r\n")
    with pytest.raises(ValueError, match="e.csv has no rows"):
        files.read_numbers(tmp_path / "e.csv")
