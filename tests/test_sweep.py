"""The grid search of Sec. 3.4."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ecim_ref.config import ECIMConfig
from ecim_ref.sweep import apply_point, parse_grid

ROOT = Path(__file__).resolve().parents[1]


def test_grid_parsing_and_points():
    g = parse_grid(["beta_max=0.01,0.04", "tau=50", "lambda=0.02"])
    assert g == {"beta_max": [0.01, 0.04], "tau": [50], "lambda": [0.02]}
    with pytest.raises(ValueError, match="beta_max, tau, eta, lambda, sigma"):
        parse_grid(["gamma=0.9"])
    base = ECIMConfig()
    c = apply_point(base, {"eta": 2 * base.eta_icm, "lambda": 3 * base.lambda_T, "sigma": 0.1, "tau": 7})
    assert c.eta_rnd == pytest.approx(2 * base.eta_rnd) and c.eta_cnt == pytest.approx(2 * base.eta_cnt)
    assert c.lambda_S == pytest.approx(3 * base.lambda_S) and c.sigma == 0.1 and c.tau == 7
    assert base.tau != 7  # the base is not modified


def test_sweep_runs_every_point_and_writes_a_ranked_table(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ecim_ref", "sweep", "--terrain", "flat", "--budget", "smoke",
                        "--grid", "beta_max=0.01,0.04", "--out", str(tmp_path), "--nthread", "1",
                        "--torch-threads", "1"],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    ranked = json.loads((tmp_path / "sweep.json").read_text())
    assert sorted(p["beta_max"] for p in ranked) == [0.01, 0.04] and [p["rank"] for p in ranked] == [1, 2]
    for p in ranked:
        cfg = json.loads((tmp_path / "runs" / p["point"] / "config.json").read_text())
        assert cfg["ecim"]["beta_max"] == p["beta_max"]
    assert "| rank |" in (tmp_path / "sweep.md").read_text()
