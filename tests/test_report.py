"""The report on a synthetic results directory with hand-computed numbers.

Layout: 3 variants (ppo, ecim, ecim_minus_mcrf) x 2 terrains (flat, rough) x 2
seeds, 40 iterations (so K = 40 // 20 = 2, final return = last 4 iterations),
except ecim_minus_mcrf, which has flat only (its rough cells must read "—").
"""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ecim_ref import report as R

ROOT = Path(__file__).resolve().parents[1]
IT = 40
ENVS, STEPS = 4, 5


def _ret(variant, seed, it):
    """mean_return of one iteration; None = no episode ended (iterations 1-3, and 30 of ppo seed 1)."""
    if it <= 3 or (variant, seed, it) == ("ppo", 1, 30):
        return None
    if variant == "ppo":
        return (it + 2 * (seed - 1)) / 40  # seed 1: it/40, seed 2: (it+2)/40
    if variant == "ecim":
        return min(1.0, it / 20)
    return min(0.5, it / 40)  # ecim_minus_mcrf never reaches R*


# last-evaluation values: (variant, terrain) -> per seed (pitch_rms, torque_rms_norm, reward)
LAST = {("ppo", "flat"): [(0.10, 0.20, 1.0), (0.12, 0.22, 1.2)],
        ("ppo", "rough"): [(0.12, 0.30, 0.8), (0.14, 0.30, 1.0)],
        ("ecim", "flat"): [(0.05, 0.15, 1.1), (0.07, 0.17, 1.3)],
        ("ecim", "rough"): [(0.04, 0.25, 0.9), (0.05, 0.27, 1.1)],
        ("ecim_minus_mcrf", "flat"): [(0.08, 0.16, 1.0), (0.08, 0.16, 1.0)]}


def _write_run(root, variant, terrain, seed):
    d = root / "runs" / variant / terrain / f"seed{seed}"
    d.mkdir(parents=True)
    cfg = dict(variant=variant, terrain=terrain, seed=seed, budget="synthetic",
               resolved_budget=dict(num_envs=ENVS, num_steps=STEPS, iterations=IT, eval_every=20))
    (d / "config.json").write_text(json.dumps(cfg))
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["iteration", "env_steps", "mean_return", "terrain_level"])
        for it in range(1, IT + 1):
            r = _ret(variant, seed, it)
            w.writerow([it, it * ENVS * STEPS, "" if r is None else repr(r), 1.0])
    pitch, torque, reward = LAST[variant, terrain][seed - 1]
    with open(d / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        keys = ["iteration", "env_steps", "reward", "pitch_rms", "acc_rms_norm", "acc_rms_si", "torque_rms_norm",
                "torque_rms_si", "joint_acc_rms_si"]
        w.writerow(keys)
        for it, k in ((20, 2.0), (40, 1.0)):  # the first evaluation is worse; the report uses the last
            w.writerow([it, it * ENVS * STEPS, reward / k, pitch * k, 0.05 * k, 0.05 * 9.81 * k, torque * k,
                        torque * 80 * k, 100 * k])


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    for (v, t) in LAST:
        for s in (1, 2):
            _write_run(root, v, t, s)
    md = R.build_report(root)
    return root, md


def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_steps_to_r_star_final_return_and_r_star_by_hand(results):
    root, _ = results
    rows = {(r["variant"], r["terrain"], r["seed"]): r for r in _csv(root / "report/tables/per_run.csv")}
    # ecim is best on flat: final = mean(ret[37..40]) = 1.0, so R* = 0.9.  K = 2.
    r = rows["ecim", "flat", "1"]
    assert float(r["final_return"]) == 1.0 and float(r["r_star"]) == pytest.approx(0.9) and r["K"] == "2"
    # ecim: (it-1 + it)/40 / 2 >= 0.9  ->  first at it = 19 (19 * 20 env steps)
    assert float(r["steps_to_r_star"]) == 19 and float(r["steps_to_r_star_env"]) == 19 * ENVS * STEPS
    # ppo seed 1: (2N-1)/80 >= 0.9 -> N = 37; seed 2: (2N+3)/80 >= 0.9 -> N = 35
    assert float(rows["ppo", "flat", "1"]["steps_to_r_star"]) == 37
    assert float(rows["ppo", "flat", "2"]["steps_to_r_star"]) == 35
    assert float(rows["ppo", "flat", "1"]["final_return"]) == pytest.approx(38.5 / 40)
    assert rows["ecim_minus_mcrf", "flat", "1"]["steps_to_r_star"] == "nan"
    summ = {(r["variant"], r["terrain"], r["metric"]): r for r in _csv(root / "report/tables/summary.csv")}
    s = summ["ppo", "flat", "steps_to_r_star"]
    assert float(s["mean"]) == 36 and float(s["std"]) == pytest.approx(np.sqrt(2), rel=1e-5)
    assert 35 <= float(s["ci_lo"]) <= float(s["ci_hi"]) <= 37
    assert s["paper"] == "1241.42"


def test_tables_hold_hand_computed_values(results):
    root, md = results
    text = md.read_text()
    # Table 3 (PPO), Pitch RMS on Flat: mean 0.11, std 0.0141, paper 0.0862
    assert "| Pitch RMS [rad] | 0.1100 ±0.0141 [" in text and "(0.0862) |" in text
    # Table 8: AG(MCRF, Pitch) = ecim - minus_mcrf on flat only = 0.06 - 0.08 = -0.02 (paper -0.0077)
    t8 = {(r["module"], r["metric"]): r for r in _csv(root / "report/tables/table8.csv")}
    assert float(t8["MCRF", "pitch_rms"]["ag"]) == pytest.approx(-0.02) and t8["MCRF", "pitch_rms"]["n_terrains"] == "1"
    assert t8["MCRF", "pitch_rms"]["paper"] == "-0.0077"
    # AG(MCRF, Reward) = 1.2 - 1.0 = +0.2; Steps-to-R* not measurable (minus-MCRF never reaches R*)
    assert "| MCRF | +0.200 (+0.7048) | — (-75.7850) | -0.0200 (-0.0077) |" in text
    # Table 9: Std(PPO, Pitch) over flat 0.11, rough 0.13 (ddof 0) = 0.01
    t9 = {(r["variant"], r["metric"]): r for r in _csv(root / "report/tables/table9.csv")}
    assert float(t9["ppo", "pitch_rms"]["std"]) == pytest.approx(0.01)
    # Table 2, pitch: flat (0.06 - 0.11) / 0.11 = -45.45 %, rough (0.045 - 0.13) / 0.13 = -65.38 %, overall their mean
    t2 = {(r["metric"], r["group"]): r for r in _csv(root / "report/tables/table2.csv")}
    assert float(t2["Pitch Angle RMS (%)", "simple"]["ours"]) == pytest.approx(-100 * 0.05 / 0.11, rel=1e-5)
    assert float(t2["Pitch Angle RMS (%)", "overall"]["ours"]) == pytest.approx(
        (-100 * 0.05 / 0.11 - 100 * 0.085 / 0.13) / 2, rel=1e-5)
    assert t2["Pitch Angle RMS (%)", "overall"]["paper"] == "-26.3"


def test_missing_cells_show_a_dash_and_only_present_terrains_are_columns(results):
    _, md = results
    text = md.read_text()
    assert "| Metric | Flat | Rough |" in text and "Stairs Up |" not in text
    t6 = text.split("## Table 6: ECIM_minus_MCRF")[1].split("## ")[0]
    assert "| Pitch RMS [rad] | 0.0800 ±0.0000 [0.0800, 0.0800] (0.0618) | — (0.0621) |" in t6
    assert "— (942.38)" in t6 and "Table 5" not in text and "Table 7" not in text
    assert "(0/2 reached)" not in t6  # none reached: the cell is just the dash


def test_report_opens_with_the_budget_and_claims_have_verdicts(results):
    _, md = results
    lines = md.read_text().splitlines()
    assert lines[0].startswith("# ") and lines[2].startswith("**Budget.**")
    assert f"{ENVS} robots × {STEPS} steps × {IT} iterations = {ENVS * STEPS * IT:,} env steps" in lines[2]
    assert "98,304,000" in lines[2] and "**This is not a reproduction of the paper's numbers" in lines[2]
    claims = {r["claim"]: r for r in _csv(md.parent / "tables/claims.csv")}
    assert claims["ECIM's reward is higher than PPO's on Flat"]["verdict"] == "holds"  # 1.2 > 1.1
    assert claims["ECIM's average Steps-to-R* is 35.2 % below PPO's"]["verdict"] == "holds"
    assert claims["MCRF has the strongest AG on Pitch RMS (most negative)"]["verdict"] == "not measurable"
    assert claims["ECIM has the lowest cross-terrain Std of Pitch RMS"]["verdict"] == "holds"  # 0.0075 < 0.01
    assert "not evidence" in md.read_text()


def test_report_is_deterministic_and_ci_reproducible(results, tmp_path):
    root, md = results
    again = R.build_report(root, tmp_path / "again")
    assert again.read_bytes() == md.read_bytes()
    for name in ("summary.csv", "per_run.csv", "table2.csv"):
        assert (tmp_path / "again/tables" / name).read_bytes() == (md.parent / "tables" / name).read_bytes()
    assert R.bootstrap_ci([1.0, 2.0, 4.0], "k") == R.bootstrap_ci([1.0, 2.0, 4.0], "k")
    assert all(np.isnan(R.bootstrap_ci([1.0], "k")))  # no CI from one seed


def test_figures_are_valid_pngs(results):
    import matplotlib.image as mpimg
    _, md = results
    figs = sorted((md.parent / "figures").glob("*.png"))
    assert [f.name for f in figs] == ["fig5_reward_curves.png", "fig6_reward_heatmaps.png", "fig7_pitch_rms.png",
                                      "fig8_joint_acc_rms.png", "fig9_torque_rms.png"]
    for f in figs:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(f)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 400
        assert f"figures/{f.name}" in md.read_text()


def test_bad_results_dirs_give_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no results directory"):
        R.build_report(tmp_path / "nope")
    with pytest.raises(FileNotFoundError, match="no runs/ folder"):
        R.build_report(tmp_path)
    (tmp_path / "runs" / "dqn").mkdir(parents=True)
    with pytest.raises(ValueError, match="unknown variant folder .*dqn.*valid: ppo, ecim"):
        R.build_report(tmp_path)
    (tmp_path / "runs" / "dqn").rmdir()
    d = tmp_path / "runs" / "ppo" / "flat" / "seed1"
    d.mkdir(parents=True)
    (d / "metrics.csv").write_text("iteration,mean_return\n1,abc\n")
    (d / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match="config.json: missing or malformed"):
        R.build_report(tmp_path)
    assert not (tmp_path / "report").exists()  # nothing half-written
    r = subprocess.run([sys.executable, "-m", "ecim_ref", "report", str(tmp_path / "nope")], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert r.stderr.startswith("error: no results directory")
