"""The report on synthetic results directories with hand-computed numbers.

Layout of `results`: ppo and ecim on flat and rough, ecim_minus_mcrf on flat
only, 2 seeds, 40 iterations, an evaluation every 2 iterations, so the final
window (last 10 % of 40 iterations) holds the evaluations at 38 and 40.
Evaluation rewards (eval.csv), by iteration `it`:

    ppo  seed s (both terrains):  (it + 8 (s - 1)) / 40     -> finals 0.975, 1.175
    ecim flat   seed s:           min(1.2, it / (20 + 2 (s - 1)))      -> 1.2, 1.2
    ecim rough  seed 1, 2:        min(0.9, it / 20), min(1.3, it / 22) -> 0.9, 1.3
    ecim_minus_mcrf flat:         min(0.5, it / 40)                    -> 0.5, 0.5

The training returns of metrics.csv run the other way (they must not be
used); the other evaluation metrics are constant (`LAST`) in the final
window and doubled before it.
"""

import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ecim_ref.evidence import analysis as A
from ecim_ref.evidence import report as R
from ecim_ref.evidence import stats as S
from ecim_ref.evidence.report_runs import load_runs

ROOT = Path(__file__).resolve().parents[2]
IT, EVERY = 40, 2
FINAL = 2  # the synthetic runs are built around a final window of the last 2 evaluations (38, 40)
ENVS, STEPS = 4, 5


def _reward(variant, terrain, seed, it):
    if variant == "ppo":
        return (it + 8 * (seed - 1)) / 40
    if variant == "ecim" and terrain == "flat":
        return min(1.2, it / (20 + 2 * (seed - 1)))
    if variant == "ecim":
        return min(0.9, it / 20) if seed == 1 else min(1.3, it / 22)
    return min(0.5, it / 40)


# final-window evaluation values: (variant, terrain) -> per seed (pitch_rms, torque_rms_norm)
LAST = {("ppo", "flat"): [(0.10, 0.20), (0.12, 0.22)],
        ("ppo", "rough"): [(0.12, 0.30), (0.14, 0.30)],
        ("ecim", "flat"): [(0.05, 0.15), (0.07, 0.17)],
        ("ecim", "rough"): [(0.04, 0.25), (0.05, 0.27)],
        ("ecim_minus_mcrf", "flat"): [(0.08, 0.16), (0.08, 0.16)]}
EVAL_KEYS = ["iteration", "env_steps", "reward", "pitch_rms", "acc_rms_norm", "acc_rms_si", "torque_rms_norm",
             "torque_rms_si", "joint_acc_rms_si", "distance", "vel_error"]


def write_run(root, variant, terrain, seed, iterations=IT, evals=True, pitch=0.1, torque=0.2, planned=IT, envs=ENVS):
    d = root / "runs" / variant / terrain / f"seed{seed}"
    d.mkdir(parents=True)
    cfg = dict(variant=variant, terrain=terrain, seed=seed, budget="synthetic",
               resolved_budget=dict(num_envs=envs, num_steps=STEPS, iterations=planned, eval_every=EVERY))
    (d / "config.json").write_text(json.dumps(cfg))
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["iteration", "env_steps", "mean_return", "terrain_level"])
        for it in range(1, iterations + 1):  # training returns: falling, and empty at first
            w.writerow([it, it * ENVS * STEPS, "" if it <= 3 else repr(5.0 - it / 10), 1.0 + it / 40])
    if not evals:
        return d
    with open(d / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(EVAL_KEYS)
        for it in range(EVERY, iterations + 1, EVERY):
            k = 1.0 if it > IT - FINAL * EVERY else 2.0  # the final window (the last FINAL evaluations): 38, 40
            jitter = 0.0 if k == 2.0 else (-0.01 if it == 38 else 0.01)  # the window's mean is the LAST value
            w.writerow([it, it * ENVS * STEPS, repr(_reward(variant, terrain, seed, it)), pitch * k + jitter,
                        0.05 * k, 0.05 * 9.81 * k, torque * k, torque * 80 * k, 100 * k, 10.0 / k, 0.1 * k])
    return d


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    for (v, t), vals in LAST.items():
        for s, (p, q) in enumerate(vals, 1):
            write_run(root, v, t, s, pitch=p, torque=q)
    md = R.build_report(root, final_evals=FINAL)
    return root, md


def _cell(text, prefix, suffix):
    """(lo, hi) of the report cell `prefix lo, hi]suffix`."""
    line = next(x for x in text.splitlines() if x.startswith(prefix))
    lo, hi = line[len(prefix):].split("]")[0].split(", ")
    assert line[len(prefix):].split("]", 1)[1].startswith(suffix)
    return float(lo), float(hi)


def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_final_return_r_star_and_censored_steps_by_hand(results):
    root, _ = results
    rows = {(r["variant"], r["terrain"], r["seed"]): r for r in _csv(root / "report/tables/per_run.csv")}
    # final return = mean of the evaluations at 38 and 40, never the training returns (4.6 .. 1.0)
    assert float(rows["ppo", "flat", "1"]["reward"]) == pytest.approx(39 / 40)
    assert float(rows["ppo", "flat", "2"]["reward"]) == pytest.approx(47 / 40)
    assert float(rows["ecim", "flat", "1"]["reward"]) == pytest.approx(1.2)
    # R* = 0.9 x the best seed mean: flat ecim 1.2 -> 1.08; rough ecim (0.9 + 1.3) / 2 = 1.1 -> 0.99
    assert float(rows["ecim", "flat", "1"]["r_star"]) == pytest.approx(1.08)
    assert float(rows["ppo", "rough", "1"]["r_star"]) == pytest.approx(0.99)
    # ecim flat: it / 20 >= 1.08 -> 22; it / 22 >= 1.08 -> 24 (evaluations every 2 iterations); K = 1
    r = rows["ecim", "flat", "1"]
    assert (float(r["steps_to_r_star"]), r["steps_censored"], r["K"]) == (22, "False", "1")
    assert float(r["steps_to_r_star_env"]) == 22 * ENVS * STEPS
    assert float(rows["ecim", "flat", "2"]["steps_to_r_star"]) == 24
    # ppo flat seed 1 peaks at 1.0 < 1.08: censored at its last evaluation (40), not dropped; seed 2 reaches at 36
    assert (float(rows["ppo", "flat", "1"]["steps_to_r_star"]), rows["ppo", "flat", "1"]["steps_censored"]) == \
        (40, "True")
    assert (float(rows["ppo", "flat", "2"]["steps_to_r_star"]), rows["ppo", "flat", "2"]["steps_censored"]) == \
        (36, "False")
    summ = {(r["variant"], r["terrain"], r["metric"]): r for r in _csv(root / "report/tables/summary.csv")}
    s = summ["ppo", "flat", "steps_to_r_star"]
    assert (float(s["mean"]), s["n"], s["n_censored"], s["bound"]) == (38, "2", "1", ">")
    # 36, 40: 38 +- t_1 (12.706) x s / sqrt(2) (2) = 38 +- 25.4, and below that the evaluation spacing 2 (the
    # quantisation rule: a true value lies in (x - 2, x])
    assert float(s["ci_hi"]) - 38 == pytest.approx(25.41, rel=1e-3) and s["paper"] == "1241.42"
    assert 38 - float(s["ci_lo"]) == pytest.approx(25.41 + 2, rel=1e-3)
    # the window's mean of the other metrics: pitch (0.10 - 0.01 + 0.10 + 0.01) / 2
    assert float(rows["ppo", "flat", "1"]["pitch_rms"]) == pytest.approx(0.10)


def test_tables_hold_hand_computed_values(results):
    root, md = results
    text = md.read_text()
    # Table 3 (PPO), Flat: Pitch RMS 0.10, 0.12: 0.11 +- t_1 (12.706) x 0.01 = [-0.0171, 0.2371], paper 0.0862;
    # Steps 40 (censored), 36: "> 38.0", 38 +- 12.706 x 2, less the spacing 2 below = [10.6, 63.4]
    lo, hi = _cell(text, "| Pitch RMS [rad] | 0.1100 [", " (0.0862) |")
    assert lo == pytest.approx(-0.0171, abs=2e-3) and hi == pytest.approx(0.2371, abs=2e-3)
    lo, hi = _cell(text, "| Steps-to-R* [iterations] | > 38.0 [", " (1/2 censored) (1241.42) |")
    assert lo == pytest.approx(10.6, abs=0.05) and hi == pytest.approx(63.4, abs=0.05)
    # Table 8: AG(MCRF, Pitch) = ecim - minus_mcrf on flat = 0.06 - 0.08; paired by seed: -0.03, -0.01
    t8 = {(r["module"], r["metric"]): r for r in _csv(root / "report/tables/table8.csv")}
    # -0.02 +- 12.706 x 0.01
    assert float(t8["MCRF", "pitch_rms"]["ag"]) == pytest.approx(-0.02) and t8["MCRF", "pitch_rms"]["n_terrains"] == "1"
    assert float(t8["MCRF", "pitch_rms"]["ci_lo"]) == pytest.approx(-0.02 - 0.1271, rel=0.01)
    assert float(t8["MCRF", "pitch_rms"]["ci_hi"]) == pytest.approx(-0.02 + 0.1271, rel=0.01)
    assert t8["MCRF", "pitch_rms"]["paper"] == "-0.0077"
    # AG(MCRF, Steps) = ecim - minus_mcrf = (22 - 40, 24 - 40): -17, an upper bound (minus_mcrf is censored)
    assert float(t8["MCRF", "steps_to_r_star"]["ag"]) == -17 and t8["MCRF", "steps_to_r_star"]["bound"] == "<"
    # Table 9: Std(PPO, Pitch) over flat 0.11, rough 0.13 (ddof 0) = 0.01
    t9 = {(r["variant"], r["metric"]): r for r in _csv(root / "report/tables/table9.csv")}
    assert float(t9["ppo", "pitch_rms"]["std"]) == pytest.approx(0.01)
    # Table 2, pitch: flat (0.06 - 0.11) / 0.11 = -45.45 %, rough (0.045 - 0.13) / 0.13 = -65.38 %, overall their mean
    t2 = {(r["metric"], r["group"]): r for r in _csv(root / "report/tables/table2.csv")}
    assert float(t2["Pitch Angle RMS (%)", "simple"]["ours"]) == pytest.approx(-100 * 0.05 / 0.11, rel=1e-5)
    assert float(t2["Pitch Angle RMS (%)", "overall"]["ours"]) == pytest.approx(
        (-100 * 0.05 / 0.11 - 100 * 0.085 / 0.13) / 2, rel=1e-5)
    assert t2["Pitch Angle RMS (%)", "overall"]["paper"] == "-26.3"
    # every seed pair has ECIM below PPO, yet with 2 seeds the interval reaches above zero: the replicates of
    # the flat % change are -50, -45.45, -41.67 with probabilities 1/4, 1/2, 1/4 (sd 2.952), so the
    # half-width is 12.706 x 2.952 x sqrt(2) = 53.05
    simple = t2["Pitch Angle RMS (%)", "simple"]
    assert float(simple["ci_hi"]) - float(simple["ours"]) == pytest.approx(53.05, rel=0.01) and float(simple["ci_hi"]) > 0


def test_paired_differences_by_hand(results):
    root, md = results
    d = {(r["terrain"], r["metric"], r["comparison"]): r for r in _csv(root / "report/tables/differences.csv")}
    # reward on flat: ECIM - PPO per seed = 1.2 - 0.975, 1.2 - 1.175 -> 0.125 +- t_1 (12.706) x 0.1: spans zero
    r = d["flat", "reward", "ecim - ppo"]
    assert float(r["diff"]) == pytest.approx(0.125) and r["n_pairs"] == "2" and r["sign"] == "open"
    assert float(r["ci_hi"]) - 0.125 == pytest.approx(1.2706, rel=0.01) == 0.125 - float(r["ci_lo"])
    # reward on rough: 0.9 - 0.975, 1.3 - 1.175 -> 0.025 +- 12.706 x 0.1: spans zero
    r = d["rough", "reward", "ecim - ppo"]
    assert float(r["ci_hi"]) - 0.025 == pytest.approx(1.2706, rel=0.01)
    assert r["sign"] == "open" and r["why"] == "interval holds zero"
    # steps on flat: 22 - 40 (ppo censored), 24 - 36: -15 +- 12.706 x 3, an upper bound that spans zero
    r = d["flat", "steps_to_r_star", "ecim - ppo"]
    assert (float(r["diff"]), r["bound"], r["sign"]) == (-15, "<", "open")
    # the ablation minus ECIM: Steps 40 - 22, 40 - 24 = +17 +- 12.706 x 1, widened by the spacing 2 on each side
    # (both variants' values are quantised): [2.3, 31.7], a lower bound (the ablation is censored): it
    # excludes zero, but a censored seed leaves it open
    r = d["flat", "steps_to_r_star", "ecim_minus_mcrf - ecim"]
    assert (float(r["diff"]), r["bound"], r["sign"]) == (17, ">", "open")
    assert r["why"] == "censored seeds: only a bound is known"
    assert float(r["ci_lo"]) == pytest.approx(17 - 12.706 - 2, rel=1e-3)
    assert ("rough", "reward", "ecim_minus_mcrf - ecim") not in d  # no minus-MCRF runs on rough
    assert "### Rough" in md.read_text() and "| Metric | ecim - ppo | ecim_minus_mcrf - ecim |" in md.read_text()


def test_missing_cells_show_a_dash_and_only_present_terrains_are_columns(results):
    _, md = results
    text = md.read_text()
    assert "| Metric | Flat | Rough |" in text and "Stairs Up |" not in text
    t6 = text.split("## Table 6: ECIM_minus_MCRF")[1].split("## ")[0]
    assert "| Pitch RMS [rad] | 0.0800 [0.0800, 0.0800] (0.0618) | — (0.0621) |" in t6
    # never reached: censored, not dropped; 40, 40 leave no zero-width interval (the quantisation rule): below by
    # the spacing 2, and each seed's rounding variance 2^2 / 12 gives se = sqrt(4 / 12 / 2): 40 - 2 - 12.706 se
    assert "> 40.0 [32.8, 45.2] (2/2 censored) (942.38)" in t6
    assert "Table 5" not in text and "Table 7" not in text


def test_claims_have_verdicts_from_intervals(results):
    _, md = results
    lines = md.read_text().splitlines()
    assert lines[0].startswith("# ") and lines[2].startswith("**Budget.**")
    assert f"{ENVS} robots × {STEPS} steps × {IT} iterations = {ENVS * STEPS * IT:,} env steps" in lines[2]
    assert "98,304,000" in lines[2] and "**This is not a reproduction of the paper's numbers" in lines[2]
    claims = {r["claim"]: r for r in _csv(md.parent / "tables/claims.csv")}
    flat = claims["ECIM's reward is higher than PPO's on Flat"]  # higher in both seeds, but 2 seeds resolve little
    assert (flat["verdict"], flat["seeds"], flat["paper"]) == ("open", "2", "ECIM > PPO (simple: +10.5 %)")
    assert flat["ours"].startswith("+11.6 [") and flat["paper_in_interval"] == "yes"  # 100 x 0.125 / 1.075 %
    rough = claims["ECIM's reward is higher than PPO's on Rough"]
    assert (rough["verdict"], rough["why"]) == ("open", "interval holds zero and the paper's size")
    # pitch is lower for ECIM in every seed pair on both terrains: -55.4 %; the flat % replicates have sd
    # 2.952 (Table 2 below), rough's -66.67, -65.38, -64.29 with 1/4, 1/2, 1/4 sd 0.841, so the components
    # are v = (1/2)^2 x 2 sd^2 = 4.357 and 0.354 and Satterthwaite's df = 4.711^2 / (4.357^2 + 0.354^2) = 1.16,
    # not the fewest seeds' 1: [-75.4, -35.5], which excludes zero and the paper's -26.3 %: direction only
    pitch = claims["Table 2 overall Pitch Angle RMS: ECIM vs PPO -26.3 %"]
    assert (pitch["verdict"], pitch["paper_in_interval"]) == ("direction only", "no")
    assert float(pitch["df"]) == pytest.approx(1.162, abs=1e-3) and pitch["ours"] == "-55.4 [-75.4, -35.5] %"
    torque = claims["Table 2 overall Torque RMS: ECIM vs PPO -15.8 %"]  # -18.6 [-33.1, -4.0] holds -15.8
    assert (torque["verdict"], torque["paper_in_interval"]) == ("supported", "yes")
    # average Steps-to-R*: both sides have censored seeds, so only a bound is known in neither direction
    steps = claims["ECIM's average Steps-to-R* is 35.2 % below PPO's"]
    assert steps["verdict"] == "open" and steps["ours"].startswith("-")
    # +0.03, +0.01 over ECIM's 0.06: +33.3 % of ECIM's, the paper's +13.1 % of its ECIM's (0.0620 vs 0.0548)
    mp = claims["ECIM_minus_MCRF's average Pitch RMS is above ECIM's"]
    assert mp["verdict"] == "open" and mp["ours"].startswith("+33.3 [") and "= +13.1 % of ECIM's" in mp["paper"]
    mcrf = claims["MCRF has the strongest AG on Pitch RMS (most negative)"]
    assert (mcrf["verdict"], mcrf["why"]) == ("not testable", "no data")  # needs the AECPOM and IMDEEM ablations
    assert {c["verdict"] for c in claims.values()} <= set(S.VERDICTS)
    assert "not evidence" in md.read_text()


def test_report_is_deterministic(results, tmp_path):
    root, md = results
    again = R.build_report(root, tmp_path / "again", final_evals=FINAL)
    assert again.read_bytes() == md.read_bytes()
    for name in ("summary.csv", "per_run.csv", "table2.csv", "differences.csv", "claims.csv"):
        assert (tmp_path / "again/tables" / name).read_bytes() == (md.parent / "tables" / name).read_bytes()
    for f in (md.parent / "figures").iterdir():
        assert (tmp_path / "again/figures" / f.name).read_bytes() == f.read_bytes()


def test_figures_are_valid_pngs_and_learning_curves_come_from_evaluations(results):
    import matplotlib.image as mpimg
    root, md = results
    figs = sorted((md.parent / "figures").glob("*.png"))
    assert [f.name for f in figs] == ["fig5_reward_curves.png", "fig6_reward_heatmaps.png", "fig7_pitch_rms.png",
                                      "fig8_joint_acc_rms.png", "fig9_torque_rms.png", "terrain_level.png"]
    for f in figs:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(f)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 400
        assert f"figures/{f.name}" in md.read_text()
    lc = [r for r in _csv(root / "report/tables/learning_curves.csv") if (r["variant"], r["terrain"]) == ("ppo", "flat")]
    assert [int(r["iteration"]) for r in lc] == list(range(EVERY, IT + 1, EVERY))
    r10 = next(r for r in lc if r["iteration"] == "10")  # seeds: 10 / 40 and 18 / 40
    assert (float(r10["mean"]), float(r10["min"]), float(r10["max"]), r10["n_seeds"]) == (0.35, 0.25, 0.45, "2")


def test_one_seed_is_an_anecdote(tmp_path):
    for (v, t), vals in LAST.items():
        write_run(tmp_path, v, t, 1, pitch=vals[0][0], torque=vals[0][1])
    md = R.build_report(tmp_path, final_evals=FINAL).read_text()
    assert "1 seed per variant and terrain: every number below is an anecdote" in md
    assert "| Pitch RMS [rad] | 0.1000 (1 seed) (0.0862) |" in md and "1 seed: anecdote" in md
    claims = _csv(tmp_path / "report/tables/claims.csv")
    assert {c["verdict"] for c in claims} == {"not testable"}
    assert all(c["why"] in ("1 seed: anecdote", "no data") or c["why"].startswith("no Std of ") for c in claims)


def test_missing_variants_and_terrains(tmp_path):
    """flat with all five variants, rough with ppo and ecim only; one unfinished run, one without evaluations."""
    from ecim_ref.config import VARIANTS
    for s in (1, 2):
        for v in VARIANTS:
            write_run(tmp_path, v, "flat", s, pitch=0.05 + 0.01 * s + 0.001 * VARIANTS.index(v))
        write_run(tmp_path, "ppo", "rough", s)
        write_run(tmp_path, "ecim", "rough", s, iterations=30 if s == 2 else IT, evals=s == 1)
    md = R.build_report(tmp_path, final_evals=FINAL).read_text()
    assert "## Table 7: ECIM_minus_IMDEEM" in md and "| Metric | Flat | Rough |" in md
    assert ("Unfinished runs (their logged rows are used; paired only with a run of the same length): "
            "ecim/rough/seed2 (30/40)") in md
    assert "Runs without evaluations (metrics missing, Steps-to-R* censored at 0): ecim/rough/seed2." in md
    rough = md.split("### Rough")[1].split("## ")[0]
    assert "| Metric | ecim - ppo |" in rough
    summ = {(r["variant"], r["terrain"], r["metric"]): r for r in _csv(tmp_path / "report/tables/summary.csv")}
    assert summ["ecim", "rough", "pitch_rms"]["n"] == "1" and summ["ecim", "rough", "pitch_rms"]["n_runs"] == "2"
    # seed 1 peaks at 0.9 < R* = 0.9 x 1.075; seed 2 has no evaluation: censored at 0, still counted
    steps = summ["ecim", "rough", "steps_to_r_star"]
    assert (steps["n"], steps["n_censored"], float(steps["mean"])) == ("2", "2", 20.0)
    claims = {r["claim"]: r for r in _csv(tmp_path / "report/tables/claims.csv")}
    assert claims["MCRF has the strongest AG on Pitch RMS (most negative)"]["terrains"] == "flat"
    # rough has one ECIM/PPO pair with evaluations: it stays out of a figure over terrains, and a Std
    # over flat alone is none (`analysis.across`)
    assert claims["ECIM has the lowest cross-terrain Std of Pitch RMS"]["terrains"] == "—"


def test_terrains_may_differ_in_iterations_but_not_within_one(tmp_path):
    """A plan may stop flat ground earlier (the evidence set: 500 against 1000 iterations); the
    statement gives each terrain's size, and every terrain's final window is its last FINAL evaluations."""
    for s in (1, 2):
        for v in ("ppo", "ecim"):
            write_run(tmp_path, v, "flat", s, iterations=20, planned=20)
            write_run(tmp_path, v, "rough", s)
    md = R.build_report(tmp_path, final_evals=FINAL).read_text()
    line = md.splitlines()[2]
    assert (f"each run is {ENVS} robots × {STEPS} steps × 20 iterations = {ENVS * STEPS * 20:,} env steps on flat, "
            f"{IT} iterations = {ENVS * STEPS * IT:,} env steps on rough;") in line
    assert "Unfinished runs" not in md
    per_run = {(r["variant"], r["terrain"], r["seed"]): r for r in _csv(tmp_path / "report/tables/per_run.csv")}
    assert float(per_run["ppo", "flat", "2"]["reward"]) == pytest.approx((19 + 8) / 40)  # evaluations 18 and 20
    write_run(tmp_path, "ecim_minus_mcrf", "flat", 1)  # 40 iterations where the others have 20
    with pytest.raises(ValueError, match="runs on flat under .* use different iterations \\[20, 40\\]"):
        R.build_report(tmp_path)
    other = tmp_path / "other"
    write_run(other, "ppo", "flat", 1)
    write_run(other, "ppo", "rough", 1, envs=ENVS + 1)
    with pytest.raises(ValueError, match="different robots x steps"):
        R.build_report(other)


def test_runs_of_one_terrain_on_two_grids_are_never_pooled(tmp_path):
    """A cell pools seeds; a run on the 5 m-border grid (a config.json without the border field) and one on
    legged_gym's 25 m one are different experiments, so the report names each terrain's grid and refuses the mix."""
    import json
    for s in (1, 2):
        for v in ("ppo", "ecim"):
            write_run(tmp_path, v, "flat", s)
            d = write_run(tmp_path, v, "rough", s)
            cfg = json.loads((d / "config.json").read_text())
            cfg["env"] = dict(num_rows=10, num_cols=4, tile_size=8.0)  # written before the border field: 5 m
            (d / "config.json").write_text(json.dumps(cfg))
    md = R.build_report(tmp_path, final_evals=FINAL).read_text()
    assert ("* Ground (each run's config.json; one grid per terrain): flat: a plane; rough: 10 x 4 tiles of 8 m "
            "inside a 5 m border (90 m x 42 m).") in md
    d = tmp_path / "runs" / "ppo" / "rough" / "seed2"
    cfg = json.loads((d / "config.json").read_text())
    cfg["env"].update(num_cols=20, border=25.0)
    (d / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match="runs on rough under .* were trained on different grounds .*report one grid"):
        R.build_report(tmp_path)


def test_table2_estimate_is_the_paired_one_when_seed_sets_differ(tmp_path):
    """PPO with seeds 1-3 and ECIM with 1-2 (a set still being trained): Table 2's % change is
    the paired estimate over seeds 1-2, the one its interval is about, not the means of all seeds."""
    from ecim_ref.evidence.report_runs import load_runs
    for s in (1, 2, 3):
        write_run(tmp_path, "ppo", "flat", s)
    for s in (1, 2):
        write_run(tmp_path, "ecim", "flat", s)
    a = A.analyse(load_runs(tmp_path), final_evals=FINAL)
    row = next(r for r in A.table2(a) if r["key"] == "reward" and r["group"] == "overall")
    ppo12 = np.mean([(39 + 8 * (s - 1)) / 40 for s in (1, 2)])  # finals 0.975, 1.175 (evaluations 38, 40)
    assert row["ours"] == pytest.approx(100 * (1.2 - ppo12) / ppo12)  # ECIM's finals are 1.2, 1.2
    assert row["ci_lo"] <= row["ours"] <= row["ci_hi"]
    assert row["ours"] != pytest.approx(A.pct(a.mean("ecim", "flat", "reward"), a.mean("ppo", "flat", "reward")))
    simple = next(r for r in A.table2(a) if r["key"] == "reward" and r["group"] == "simple")
    assert simple["ours_min"] == simple["ours_max"] == pytest.approx(row["ours"])  # the range pairs by seed too


def test_bad_results_dirs_give_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="no results directory"):
        R.build_report(tmp_path / "nope")
    with pytest.raises(ValueError, match="no runs/ folder"):
        R.build_report(tmp_path)
    (tmp_path / "runs").mkdir()
    with pytest.raises(ValueError, match="no runs with a metrics.csv"):
        R.build_report(tmp_path)
    (tmp_path / "runs" / "dqn").mkdir(parents=True)
    with pytest.raises(ValueError, match="unknown variant folder .*dqn.*valid: ppo, ecim"):
        R.build_report(tmp_path)
    (tmp_path / "runs" / "dqn").rmdir()
    d = write_run(tmp_path, "ppo", "flat", 1, evals=False)
    with pytest.raises(ValueError, match="no run .* has an eval.csv"):
        R.build_report(tmp_path)
    (d / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match="config.json: missing or malformed"):
        R.build_report(tmp_path)
    assert not (tmp_path / "report").exists()  # nothing half-written
    r = subprocess.run([sys.executable, "-m", "ecim_ref", "report", str(tmp_path / "nope")], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0
    assert r.stderr.startswith("error: no results directory")


def test_final_return_is_one_rule_over_the_evaluations(tmp_path):
    d = write_run(tmp_path, "ppo", "flat", 2)
    assert A.run_final_return(d, 2) == pytest.approx(47 / 40)  # mean of the evaluations at 38 and 40
    assert A.run_final_return(d) == pytest.approx((44 + 46 + 48) / 3 / 40)  # the default: the last 3 (36, 38, 40)
    # the same number of evaluations whatever the budget
    assert A.final_window([10, 20, 30, 40]).tolist() == [False, True, True, True]
    assert A.final_window([900, 950, 1000], 1).tolist() == [False, False, True]
    assert A.final_window([50, 100], 3).tolist() == [True, True]  # fewer than k: all of them


def test_finished_only_leaves_out_unfinished_runs_and_names_them(tmp_path):
    for s in (1, 2):
        for v in ("ppo", "ecim"):
            write_run(tmp_path, v, "flat", s)
    write_run(tmp_path, "ppo", "rough", 1, iterations=30)
    md = R.build_report(tmp_path, tmp_path / "all").read_text()
    assert ("Unfinished runs (their logged rows are used; paired only with a run of the same length): "
            "ppo/rough/seed1 (30/40).") in md and "Terrains: flat, rough." in md
    md = R.build_report(tmp_path, tmp_path / "fin", finished_only=True).read_text()
    assert "Left out as unfinished (only finished runs are analysed): ppo/rough/seed1 (30/40)." in md
    assert "Terrains: flat." in md and "Unfinished runs" not in md
    per_run = _csv(tmp_path / "fin" / "tables" / "per_run.csv")
    assert {r["terrain"] for r in per_run} == {"flat"} and len(per_run) == 4
    write_run(tmp_path / "partial", "ppo", "rough", 1, iterations=30)
    with pytest.raises(ValueError, match="no finished run in"):
        R.build_report(tmp_path / "partial", finished_only=True)


def test_the_cross_terrain_std_claim_compares_over_the_terrains_both_variants_have(tmp_path):
    # PPO has a third terrain that ECIM lacks: its Std in the claim must be over flat and rough only,
    # 0.01 (pitch 0.11, 0.13), against ECIM's 0.0075 (0.06, 0.045), not over 0.11, 0.13, 0.30
    for (v, t), vals in LAST.items():
        for s, (p, q) in enumerate(vals, 1):
            write_run(tmp_path, v, t, s, pitch=p, torque=q)
    for s in (1, 2):
        write_run(tmp_path, "ppo", "stairs_up", s, pitch=0.30, torque=0.3)
    R.build_report(tmp_path, final_evals=FINAL)
    row = next(r for r in _csv(tmp_path / "report/tables/claims.csv")
               if r["claim"] == "ECIM has the lowest cross-terrain Std of Pitch RMS")
    assert row["ours"].startswith("ppo 0.0100, ecim 0.0075; ") and row["terrains"] == "flat, rough"
    # the claim names every variant of the paper: with no Std of the ablations it is not testable, never
    # silently ECIM against PPO alone (ECIM's 0.0075 below PPO's 0.0100 would otherwise be judged)
    assert (row["verdict"], row["why"]) == ("not testable", "no Std of ecim_minus_aecpom over two terrains")


def test_a_terrain_with_one_seed_pair_stays_out_of_the_figures_over_terrains(tmp_path):
    """ECIM_minus_MCRF has seeds 1-2 on flat and seed 1 on rough (a wave being trained): its AG, the
    Table 9 Std and Table 2's overall group use flat alone, with an interval, and rough's one pair
    is an anecdote in its own comparison only."""
    for (v, t), vals in LAST.items():
        for s, (p, q) in enumerate(vals, 1):
            write_run(tmp_path, v, t, s, pitch=p, torque=q)
    write_run(tmp_path, "ecim_minus_mcrf", "rough", 1, pitch=0.30, torque=0.3)
    for v in ("ppo", "ecim"):
        write_run(tmp_path, v, "stairs_up", 1, pitch=0.30, torque=0.3)
    a = A.analyse(load_runs(tmp_path), final_evals=FINAL)
    ag = A.attribution(a, "MCRF", "reward")
    assert ag["terrains"] == ["flat"] and ag["n_min"] == 2
    assert ag["estimate"] == pytest.approx(1.2 - 0.5)  # ECIM's flat finals 1.2, 1.2; MCRF's 0.5, 0.5
    assert np.isfinite(ag["lo"]) and ag["lo"] <= ag["estimate"] <= ag["hi"]  # an interval, not an anecdote
    alone = A.compare(a, ("ecim", "ecim_minus_mcrf"), ("rough",), "reward")
    assert alone["terrains"] == ["rough"] and alone["n_min"] == 1 and math.isnan(alone["lo"])
    assert A.cross_std(a, "ecim_minus_mcrf", "pitch_rms") == (pytest.approx(math.nan, nan_ok=True), 1)
    overall = next(r for r in A.table2(a) if r["key"] == "reward" and r["group"] == "overall")
    assert overall["terrains"] == "flat rough" and overall["n_min"] == 2
    complex_ = next(r for r in A.table2(a) if r["key"] == "reward" and r["group"] == "complex")
    assert complex_["terrains"] == "stairs_up" and complex_["n_min"] == 1  # alone, it is the anecdote


def test_the_papers_size_is_a_range_on_our_scale():
    from ecim_ref.evidence.report_claims import paper_range, size_text
    assert paper_range("-26.6") == (-26.6, -26.6) and paper_range(("+11.1", "+11.8")) == (11.1, 11.8)
    c = dict(lo=10.0, hi=11.5)
    assert size_text(c, (11.1, 11.8)) == "yes" and size_text(c, (12.0, 13.0)) == "no"  # a range: any of it
    assert size_text(c, None) == "—" and size_text(c, S.NO_SCALE) == "no common scale"
    assert size_text(dict(lo=float("nan"), hi=1.0), (0.5, 0.5)) == "—"


def test_every_claim_has_its_p_and_holms_adjustment(results):
    root, md = results
    rows = _csv(root / "report/tables/claims.csv")
    ps = [float(r["p"]) for r in rows]
    holm = [float(r["holm_p"]) for r in rows]
    finite = [(p, h) for p, h in zip(ps, holm) if math.isfinite(p)]
    assert finite and all(h >= p for p, h in finite)  # the adjustment never lowers a p
    m = len(finite)
    assert min(h for _, h in finite) == pytest.approx(min(1.0, m * min(p for p, _ in finite)))
    for r in rows:  # a verdict survives Holm only below 0.05
        if r["holm_verdict"] not in ("open", "not testable"):
            assert r["holm_verdict"] == r["verdict"] and float(r["holm_p"]) < 0.05
    assert "after Holm's adjustment" in md.read_text()


def test_the_sign_test_counts_seed_pairs_across_terrains(results):
    root, md = results
    rows = {r["key"]: r for r in _csv(root / "report/tables/sign_tests.csv")}
    r = rows["reward"]  # flat: 1.2 vs 0.975 and 1.175 (ECIM above twice); rough: 0.9 < 0.975, 1.3 > 1.175
    assert (int(r["below"]), int(r["pairs"])) == (1, 4) and float(r["p"]) == pytest.approx(10 / 16)
    assert "Sign test over every seed pair" in md.read_text()
    assert "| Cumulative Reward | 1 of 4 | flat rough | 0.625 |" in md.read_text()  # a count: no "(%)" unit


def test_a_partial_run_is_paired_only_with_a_run_of_its_length(tmp_path):
    """ECIM's seed 2 stopped at 30 of 40 iterations: its pair with PPO's finished seed 2 leaves the sign
    test and the paired seeds; once PPO's seed 2 also stops at 30, the pair is back."""
    for s in (1, 2):
        write_run(tmp_path, "ppo", "flat", s, pitch=0.3)
        write_run(tmp_path, "ecim", "flat", s, pitch=0.05, iterations=30 if s == 2 else IT)

    def pairs():
        R.build_report(tmp_path, final_evals=FINAL)
        a = A.analyse(load_runs(tmp_path), final_evals=FINAL)
        rows = {r["key"]: r for r in _csv(tmp_path / "report/tables/sign_tests.csv")}
        return int(rows["pitch_rms"]["pairs"]), A.paired(a, ("ecim", "ppo"), "flat", "pitch_rms")[2]

    assert pairs() == (1, [1])
    shutil.rmtree(tmp_path / "runs/ppo/flat/seed2")
    write_run(tmp_path, "ppo", "flat", 2, pitch=0.3, iterations=30)
    assert pairs() == (2, [1, 2])


def test_a_verdict_is_printed_with_its_reason():
    assert R._verdict_text(dict(verdict="direction only", why="interval excludes zero and the paper's size")) == (
        "**direction only** (interval excludes zero and the paper's size)")


def test_resolved_claims_are_shown_under_the_last_1_2_and_3_evaluations(tmp_path):
    """Two seeds where ECIM's pitch is far below PPO's in every evaluation: a resolved claim, listed under
    each final window; without a resolved claim there is no section."""
    for s in (1, 2):
        write_run(tmp_path, "ppo", "flat", s, pitch=0.2 + 0.001 * s)
        write_run(tmp_path, "ecim", "flat", s, pitch=0.05 + 0.002 * s)
    md = R.build_report(tmp_path, final_evals=FINAL).read_text()
    rows = _csv(tmp_path / "report/tables/window_sensitivity.csv")
    assert rows and all(r["verdict_last1"] and r["verdict_last3"] for r in rows)
    assert "## Sensitivity to the final window" in md and "| Claim | last 1 | last 2 | last 3 |" in md
    assert any("Pitch" in r["claim"] for r in rows)


def test_no_resolved_claim_means_no_sensitivity_section(tmp_path):
    for v in ("ppo", "ecim"):
        write_run(tmp_path, v, "flat", 1)  # one seed each: anecdotes, nothing resolved
    md = R.build_report(tmp_path, final_evals=FINAL).read_text()
    assert all(r["verdict"] in ("open", "not testable") for r in _csv(tmp_path / "report/tables/claims.csv"))
    assert "Sensitivity to the final window" not in md


def test_the_curriculum_terrains_get_their_terrain_level_table(tmp_path, results):
    root = tmp_path / "r"
    for v, level in (("ppo", 1.0), ("ecim", 3.0)):
        for s in (1, 2):
            d = write_run(root, v, "stairs_up", s)
            rows = _csv(d / "metrics.csv")
            for r in rows:  # the ECIM robots climb two rows higher than PPO's, seed 2 a quarter row more
                r["terrain_level"] = repr(level + 0.25 * (s - 1))
            with open(d / "metrics.csv", "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)
    md = Path(R.build_report(root, final_evals=FINAL)).read_text()
    section = md.split("## The curriculum terrains")[1].split("\n## ")[0]
    row = next(x for x in section.splitlines() if x.startswith("| Stairs Up | complex |"))
    assert "| 1.12 [" in row and "| 3.12 [" in row  # mean of 1 and 1.25, of 3 and 3.25
    # every seed pair differs by 2: no spread, and a zero-width interval is no certainty (not bold)
    assert row.split("|")[-2].strip() == "+2.00 [+2.00, +2.00]"
    assert "![terrain_level.png](figures/terrain_level.png)" in section
    rows = [x for x in Path(results[1]).read_text().split("## The curriculum terrains")[1].split("\n## ")[0]
            .splitlines() if x.startswith("| ") and "Terrain" not in x and "---" not in x]
    assert [x.split("|")[1].strip() for x in rows] == ["Rough"]  # flat ground has no curriculum row here
    per_run = _csv(results[0] / "report/tables/per_run.csv")  # both log a level; flat's rows are one plane
    assert {r["terrain"] for r in per_run if r["terrain_level"] not in ("", "nan")} == {"rough"}
    assert {r["terrain"] for r in per_run} == {"flat", "rough"}
    flat = Path(results[1]).read_text().split("## Paired differences")[1].split("### Flat")[1].split("\n### ")[0]
    assert "| Reward [" in flat and "| Terrain level [" not in flat  # no row of empty cells


def test_r_star_takes_only_variants_with_two_seeds(tmp_path):
    """The two-pairs rule for R*: ECIM_minus_MCRF's one seed on rough (a wave being trained) returns 1.6, above
    every other variant's seed mean; R* stays 0.9 x ECIM's (0.9 + 1.3) / 2 = 0.99 and so does every
    Steps-to-R* measured against it. With a second seed, ECIM_minus_MCRF takes part."""
    for (v, t), vals in LAST.items():
        for s, (p, q) in enumerate(vals, 1):
            write_run(tmp_path, v, t, s, pitch=p, torque=q)
    d = write_run(tmp_path, "ecim_minus_mcrf", "rough", 1)
    rows = _csv(d / "eval.csv")
    for r in rows:
        r["reward"] = repr(1.6)
    with open(d / "eval.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    a = A.analyse(load_runs(tmp_path), final_evals=FINAL)
    assert a.r_star["rough"] == pytest.approx(0.99) and a.r_star["flat"] == pytest.approx(1.08)
    shutil.copytree(d, d.parent / "seed2")
    a = A.analyse(load_runs(tmp_path), final_evals=FINAL)
    assert a.r_star["rough"] == pytest.approx(0.9 * 1.6)


def test_one_estimator_for_a_percent_change(results):
    """A terrain's % change is the same estimate and interval in Table 2 and in the claims (the ratio of the
    paired means, its interval from the bootstrap of that ratio): flat's reward, simple group and claim."""
    root, md = results
    t2 = {(r["metric"], r["group"]): r for r in _csv(root / "report/tables/table2.csv")}
    simple = t2["Cumulative Reward (%)", "simple"]
    claim = next(r for r in _csv(root / "report/tables/claims.csv")
                 if r["claim"] == "ECIM's reward is higher than PPO's on Flat")
    text = f"{float(simple['ours']):+.1f} [{float(simple['ci_lo']):+.1f}, {float(simple['ci_hi']):+.1f}] %"
    assert claim["ours"].startswith(text + ";")
    assert float(simple["ours"]) == pytest.approx(100 * 0.125 / 1.075)  # (1.2 - 1.075) / 1.075


def test_table2_gives_the_unpaired_interval_beside_the_paired_one(results):
    """Pitch's pairs move together (flat: ECIM 0.05, 0.07 against PPO 0.10, 0.12; rough 0.04, 0.05 against
    0.12, 0.14), so the unpaired interval is the wider. Their correlation with the terrain means removed:
    deviations (-1, 1, -0.5, 0.5) and (-1, 1, -1, 1) x 0.01: 3 / sqrt(2.5 x 4) = 0.949."""
    root, md = results
    t2 = {(r["metric"], r["group"]): r for r in _csv(root / "report/tables/table2.csv")}
    r = t2["Pitch Angle RMS (%)", "overall"]
    paired = float(r["ci_hi"]) - float(r["ci_lo"])
    unpaired = float(r["ci_hi_unpaired"]) - float(r["ci_lo_unpaired"])
    assert unpaired > paired > 0 and float(r["pair_correlation"]) == pytest.approx(3 / math.sqrt(10))
    text = md.read_text()
    assert "| Metric | Overall | Paired interval (df) | Unpaired interval (df) | Pair correlation |" in text
    assert "Seed pairs share the seed but nothing else that makes them alike" in text
