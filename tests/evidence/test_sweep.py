"""The grid search of Sec. 3.4."""

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from ecim_ref.evidence import sweep as S
from ecim_ref.config import ECIMConfig, TrainConfig


def test_grid_names_are_fields_or_short_names_and_values_take_the_field_type():
    g = S.parse_grid(["beta_max=0.01,0.04", "tau=50", "lambda=0.02", "ecim.lambda_T=0,0.01",
                      "ppo.actor_hidden=128,64|64", "env.push_robots=true,false", "ppo.learning_rate=3e-4"])
    assert g == {"beta_max": [0.01, 0.04], "tau": [50], "lambda": [0.02], "ecim.lambda_T": [0.0, 0.01],
                 "ppo.actor_hidden": [(128, 64), (64,)], "env.push_robots": [True, False],
                 "ppo.learning_rate": [3e-4]}
    assert isinstance(g["tau"][0], int) and S.parse_grid([]) == S.DEFAULT_GRID
    with pytest.raises(ValueError, match="configuration field.*beta_max, tau, sigma, eta, lambda"):
        S.parse_grid(["gamma=0.9"])
    with pytest.raises(ValueError, match="ecim.tau must be an integer"):
        S.parse_grid(["ecim.tau=1.5"])
    with pytest.raises(ValueError, match="NAME=V1,V2"):
        S.parse_grid(["beta_max"])


def test_points_scale_the_grouped_weights_and_leave_the_base_alone():
    base = TrainConfig(variant="ecim", ecim=ECIMConfig())
    d = ECIMConfig()
    c = S.point_config(base, {"eta": 2 * d.eta_icm, "lambda": 3 * d.lambda_T, "sigma": 0.1, "tau": 7,
                              "ppo.learning_rate": 3e-4})
    assert c.ecim.eta_rnd == pytest.approx(2 * d.eta_rnd) and c.ecim.eta_cnt == pytest.approx(2 * d.eta_cnt)
    assert c.ecim.lambda_S == pytest.approx(3 * d.lambda_S) and c.ecim.sigma == 0.1 and c.ecim.tau == 7
    assert c.ppo.learning_rate == 3e-4
    assert base.ecim.tau == d.tau and base.ppo.learning_rate == TrainConfig().ppo.learning_rate
    assert S.point_config(S.BASE, {"beta_max": 0.02}).ecim == ECIMConfig(beta_max=0.02)  # filled in
    with pytest.raises(ValueError, match="ecim.beta_min"):  # each point is validated
        S.point_config(base, {"beta_max": 1e-4})


def test_point_keys_keep_the_old_form_and_stay_unique():
    assert S.point_key({"beta_max": 0.01, "tau": 50}) == "beta_max0.01_tau50"
    assert S.point_key({"ppo.actor_hidden": (128, 64)}) == "actor_hidden128-64"
    assert S.point_key({"ecim.sigma": 0.1, "env.sigma": 1}) == "ecim.sigma0.1_env.sigma1"


def test_ranking_is_by_evaluation_reward_not_training_return():
    rows = [dict(point="a", reward=0.1, train_return=9.0), dict(point="b", reward=float("nan"), train_return=1.0),
            dict(point="c", reward=0.3, train_return=0.0), dict(point="d", reward=0.1, train_return=5.0)]
    assert [r["point"] for r in S.rank(rows)] == ["c", "a", "d", "b"]
    assert [r["rank"] for r in S.rank(rows)] == [1, 2, 3, 4]


def _sweep(out, *args):
    return subprocess.run([sys.executable, "-m", "ecim_ref", "sweep", "--terrain", "flat", "--budget", "smoke",
                           "--out", str(out), "--nthread", "1", "--torch-threads", "1", "--no-progress", *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


@pytest.mark.mujoco
@pytest.mark.slow
def test_sweep_runs_every_point_and_ranks_by_the_final_evaluation(tmp_path):
    r = _sweep(tmp_path, "--grid", "ecim.beta_max=0.01,0.04", "--grid", "lambda=0,0.02",
               "--set", "env.push_robots=false")
    assert r.returncode == 0, r.stderr
    ranked = json.loads((tmp_path / "sweep.json").read_text())
    assert len(ranked) == 4 and [p["rank"] for p in ranked] == [1, 2, 3, 4]
    assert sorted((p["ecim.beta_max"], p["lambda"]) for p in ranked) == [(0.01, 0), (0.01, 0.02), (0.04, 0),
                                                                          (0.04, 0.02)]
    for p in ranked:
        run = tmp_path / "runs" / p["point"]
        cfg = json.loads((run / "config.json").read_text())
        assert cfg["ecim"]["beta_max"] == p["ecim.beta_max"] and cfg["env"]["push_robots"] is False
        assert cfg["ecim"]["lambda_T"] == pytest.approx(p["lambda"])
        with open(run / "eval.csv") as f:
            evals = list(csv.DictReader(f))
        assert int(evals[-1]["iteration"]) == 3  # the final value: the mean of the last (up to 3) evaluations
        assert p["reward"] == pytest.approx(np.mean([float(e["reward"]) for e in evals[-3:]]))
        assert all(math.isfinite(p[k]) for k in S.EVAL_COLUMNS)
    assert [p["reward"] for p in ranked] == sorted((p["reward"] for p in ranked), reverse=True)
    md = (tmp_path / "sweep.md").read_text()
    assert "| rank | ecim.beta_max | lambda | eval reward | pitch RMS" in md and "torque RMS" in md
    # the same command again resumes (nothing to train); another configuration in the folders is an error
    assert _sweep(tmp_path, "--grid", "ecim.beta_max=0.01,0.04", "--grid", "lambda=0,0.02",
                  "--set", "env.push_robots=false").returncode == 0
    assert json.loads((tmp_path / "sweep.json").read_text()) == ranked
    # a committed point keeps no checkpoint: it is finished, not trained again
    for p in ranked:
        (tmp_path / "runs" / p["point"] / "checkpoint.pt").unlink()
    before = (tmp_path / "runs" / ranked[0]["point"] / "metrics.csv").read_text()
    r = _sweep(tmp_path, "--grid", "ecim.beta_max=0.01,0.04", "--grid", "lambda=0,0.02",
               "--set", "env.push_robots=false")
    assert r.returncode == 0 and r.stdout.count(": finished") == 4
    assert (tmp_path / "runs" / ranked[0]["point"] / "metrics.csv").read_text() == before
    r = _sweep(tmp_path, "--grid", "ecim.beta_max=0.01,0.04", "--grid", "lambda=0,0.02")
    assert r.returncode == 2 and "another configuration" in r.stderr and len(r.stderr.strip().splitlines()) == 1
