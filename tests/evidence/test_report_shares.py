"""The report labels ECIM runs by their weights, shows how much of each component acts, and never pools runs
of two configurations in one cell."""

import json
import shutil
from pathlib import Path

import pytest

from ecim_ref.evidence.report_runs import load_runs
from ecim_ref.evidence.report_shares import run_shares, shares_section, weights_label

EVIDENCE = Path(__file__).resolve().parents[2] / "evidence"


def _copy_cell(tmp_path: Path, variant="ecim", terrain="flat", seeds=(1, 2)) -> Path:
    for s in seeds:
        src = EVIDENCE / "runs" / variant / terrain / f"seed{s}"
        dst = tmp_path / "runs" / variant / terrain / f"seed{s}"
        dst.mkdir(parents=True)
        for f in ("config.json", "metrics.csv", "eval.csv"):
            shutil.copy(src / f, dst / f)
    return tmp_path


def test_a_cell_of_two_weights_is_refused_and_one_weight_is_reported(tmp_path):
    root = _copy_cell(tmp_path)
    assert len(load_runs(root)) == 2  # the committed seeds share one configuration
    cfg_path = root / "runs" / "ecim" / "flat" / "seed2" / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["ecim"]["beta_max"] = 0.01
    cfg_path.write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match=r"ecim runs on flat .* differ in ecim\.beta_max"):
        load_runs(root)


def test_the_evidence_sets_ecim_runs_carry_the_first_searchs_weights_and_their_shares():
    runs = [r for r in load_runs(EVIDENCE) if r.variant == "ecim" and r.terrain == "flat"]
    assert {weights_label(r.config) for r in runs} == {"first search"}
    sh = run_shares(runs[0])
    # logged before the share columns: int/ext from per-step means (0.5-0.7 % on flat), no gradient share
    assert sh["derived"] and 0.004 < sh["int_ext_ratio"] < 0.008 and sh["mcrf_grad_ratio"] != sh["mcrf_grad_ratio"]
    assert sh["beta_first"] == pytest.approx(1.0, abs=0.02) and sh["beta_last"] < 0.6  # beta_t only decays
    text = "\n".join(shares_section(runs))
    assert "| ecim | flat | first search | 3 | ~0.6 % |" in text


def test_weights_label_names_what_differs_from_the_first_search():
    cfg = {"ecim": dict(beta_max=0.01, eta_icm=0.016, eta_rnd=0.016, eta_cnt=0.004, lambda_T=0.003,
                        lambda_S=0.015, reward_outlier_sigma=5.0)}
    assert weights_label(cfg) == "beta_max=0.01, eta_icm=0.016, eta_rnd=0.016, eta_cnt=0.004, outlier clip 5 std"
    assert weights_label({"ecim": None}) == "—"
    capped = {"ecim": dict(cfg["ecim"], intrinsic_cap=1.0)}
    assert weights_label(capped).endswith("outlier clip 5 std, bonus cap 1 x task")
