"""ecim_ref/stats.py and the censoring rules of ecim_ref/analysis.py, by hand.

Bootstrap cases whose percentile interval is known exactly: a sample of two
values resamples to the means {a, (a+b)/2, b} with probabilities 1/4, 1/2,
1/4, so its 95 % interval is [a, b]; [0, 0, 3] resamples to {0, 1, 2, 3} with
probabilities 8, 12, 6, 1 in 27, so the 2.5th percentile is 0 and the 97.5th
is 3 (P(mean <= 2) = 26/27 < 0.975).
"""

import math

import numpy as np
import pytest

from ecim_ref import analysis as A
from ecim_ref import stats as S
from ecim_ref.report_runs import Run


def test_mean_interval_by_hand():
    assert S.mean_ci([0.0, 10.0], "k") == (5.0, 0.0, 10.0)
    assert S.mean_ci([0.0, 0.0, 3.0], "k") == (1.0, 0.0, 3.0)
    est, lo, hi = S.mean_ci([2.0, 2.0, 2.0], "k")
    assert est == lo == hi == pytest.approx(2.0)  # no spread, no interval width


def test_paired_difference_interval_excludes_zero():
    # a - b = 2, 3, 4 in every seed: every resampled mean lies in [2, 4]
    est, lo, hi, n = S.paired_difference([3.0, 4.0, 5.0], [1.0, 1.0, 1.0], "d")
    assert (est, n) == (3.0, 3) and 2.0 <= lo < hi <= 4.0
    assert S.verdict(est, lo, hi, "=", +1, n) == (S.SUPPORTED, "interval excludes zero")
    assert S.verdict(est, lo, hi, "=", -1, n)[0] == S.CONTRADICTED


def test_paired_difference_interval_spans_zero():
    # a - b = -1, +1: the resampled means are -1, 0, +1, so the interval is [-1, 1]
    est, lo, hi, n = S.paired_difference([1.0, 3.0], [2.0, 2.0], "d")
    assert (est, lo, hi, n) == (0.0, -1.0, 1.0, 2)
    assert S.verdict(est, lo, hi, "=", +1, n) == (S.NOT_RESOLVED, "interval spans zero")


def test_pairing_is_by_seed_not_by_sample():
    # unpaired, 1..5 against 1.1..5.1 overlap entirely; paired, every difference is +0.1
    a = np.arange(1.0, 6.0)
    est, lo, hi, _ = S.paired_difference(a + 0.1, a, "p")
    assert est == pytest.approx(0.1) and lo == pytest.approx(0.1) and hi == pytest.approx(0.1)


def test_one_seed_is_an_anecdote_and_the_bootstrap_is_seeded():
    est, lo, hi, n = S.paired_difference([1.0], [0.0], "d")
    assert (est, n) == (1.0, 1) and math.isnan(lo) and math.isnan(hi)
    assert S.verdict(est, lo, hi, "=", +1, n) == (S.NOT_RESOLVED, S.ANECDOTE)
    x = np.array([0.3, 1.7, 2.2, 5.0, 0.1])
    assert S.mean_ci(x, "cell") == S.mean_ci(x, "cell")  # deterministic
    assert S.mean_ci(x, "cell") != S.mean_ci(x, "other cell")  # seeded by the name


def test_bounds_from_censored_values():
    assert S.bound([False, False], (1, -1)) == "="
    assert S.bound([True, False], (1, -1)) == ">"  # the first variant's true values are larger
    assert S.bound([False, True], (1, -1)) == "<"
    assert S.bound([True, True], (1, -1)) == "?"
    assert S.bound([True], (0,)) == "?"
    # ECIM - PPO < 0 is supported by an upper bound below zero, not by a lower bound below zero
    assert S.verdict(-15, -18, -12, "<", -1, 2)[0] == S.SUPPORTED
    assert S.verdict(-15, -18, -12, ">", -1, 2) == (S.NOT_RESOLVED, "censored: only a bound is known")
    assert S.verdict(+5, +2, +8, ">", -1, 2)[0] == S.CONTRADICTED
    assert S.verdict(+5, +2, +8, "?", -1, 2)[0] == S.NOT_RESOLVED
    assert S.combine([(S.SUPPORTED, "a"), (S.NOT_RESOLVED, "b")]) == (S.NOT_RESOLVED, "b")
    assert S.combine([(S.SUPPORTED, "a"), (S.CONTRADICTED, "c")]) == (S.CONTRADICTED, "c")


def _run(rewards, every=10, iterations=50):
    its = np.arange(every, every * len(rewards) + 1, every, dtype=float)
    return Run("ppo", "flat", 1, dict(num_envs=2, num_steps=5, iterations=iterations, name="t"),
               rows={"iteration": its}, evals=[dict(iteration=i, env_steps=i * 10, reward=r)
                                               for i, r in zip(its, rewards)])


def test_steps_to_r_star_from_evaluations_and_censoring():
    run = _run([0.1, 0.5, 0.95, 0.83, 1.0])
    assert A.steps_to_r_star(run, 0.9) == (30.0, 300.0, False)  # first evaluation >= R*
    assert A.steps_to_r_star(run, 0.9, K=2) == (50.0, 500.0, False)  # (0.95 + 0.83) / 2 < 0.9 <= (0.83 + 1.0) / 2
    assert A.steps_to_r_star(run, 1.5) == (50.0, 500.0, True)  # never: censored at the last evaluation
    assert A.steps_to_r_star(_run([]), 1.5) == (0.0, 0.0, True)  # no evaluation: censored at 0
    assert A.final_return(run) == 1.0  # the last 10 % of 50 iterations: the evaluation at 50 only
    assert A.final_return(run, 0.5) == pytest.approx((0.95 + 0.83 + 1.0) / 3)  # evaluations after iteration 25
