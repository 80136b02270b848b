"""Each budget beside the other (report_budgets): claims aligned per budget, ECIM - PPO over samples."""

import math

import pytest

from ecim_ref.evidence import report_budgets as RB
from ecim_ref.evidence.report_runs import load_runs
from test_report import write_run


def _set(root, seeds, ecim_iterations=40):
    for s in seeds:
        write_run(root, "ppo", "flat", s)
        write_run(root, "ecim", "flat", s, iterations=ecim_iterations)
    return load_runs(root)


def test_over_samples_pairs_ecim_and_ppo_by_seed_at_every_evaluation(tmp_path):
    sets = {"long": _set(tmp_path / "a", (1, 2)), "short": _set(tmp_path / "b", (1,), ecim_iterations=20)}
    rows = RB.over_samples(sets, n_boot=200)
    long, short = [r for r in rows if r["set"] == "long"], [r for r in rows if r["set"] == "short"]
    assert [r["iteration"] for r in long] == list(range(2, 41, 2))
    assert [r["iteration"] for r in short] == list(range(2, 21, 2))  # a partial run, up to its last evaluation
    last = long[-1]  # ECIM 1.2, 1.2 against PPO 40/40, 48/40 (test_report's rewards)
    assert last["pairs"] == 2 and last["env_steps"] == 40 * 4 * 5
    assert last["difference"] == pytest.approx(0.1)
    assert last["pct"] == pytest.approx(100 * (1.2 - 1.1) / 1.1)  # the one %-change estimator: of the means
    assert last["ci_lo"] < 0.1 < last["ci_hi"] and last["pct_lo"] < last["pct"] < last["pct_hi"]
    assert short[-1]["pairs"] == 1 and math.isnan(short[-1]["ci_lo"])  # one pair: no interval
    assert short[-1]["difference"] == pytest.approx(min(1.2, 20 / 20) - 20 / 40)
    assert RB.figure(rows)[:4] == b"\x89PNG" and RB.figure([]) is None


def test_a_set_without_a_pair_of_one_seed_gives_no_rows(tmp_path):
    write_run(tmp_path / "a", "ppo", "flat", 1)
    write_run(tmp_path / "a", "ecim", "flat", 2)
    assert RB.over_samples({"a": load_runs(tmp_path / "a")}) == []


def test_verdict_rows_align_the_claims_and_refuse_two_lists():
    a = [dict(claim="c1", paper="+10 %", ours="+1 [0, 2] %", verdict="direction only"),
         dict(claim="c2", paper="-5 %", ours="-", verdict="not testable")]
    b = [dict(a[0], ours="+9 [5, 13] %", verdict="supported"), dict(a[1])]
    rows = RB.verdict_rows({"standard": a, "paper": b})
    assert rows[0] == {"claim": "c1", "paper": "+10 %", "ours (standard)": "+1 [0, 2] %",
                       "verdict (standard)": "direction only", "ours (paper)": "+9 [5, 13] %",
                       "verdict (paper)": "supported"}
    text = "\n".join(RB.section({"standard": "2 runs", "paper": "2 runs"}, rows, [], None))
    assert "| c1 | +10 % | +1 [0, 2] %: direction only | +9 [5, 13] %: supported |" in text
    with pytest.raises(ValueError, match="claims of set 'paper'"):
        RB.verdict_rows({"standard": a, "paper": b[:1]})
