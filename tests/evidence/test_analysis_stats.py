"""ecim_ref/evidence/stats.py and the censoring rules of ecim_ref/evidence/analysis.py, by hand.

The interval is estimate +- t * se with a bootstrap se; for a mean or a paired
difference it is, up to the Monte Carlo error of se, the paired t interval
mean +- t_(n-1) s / sqrt(n), which the cases below compute by hand.
"""

import math

import numpy as np
import pytest

from ecim_ref.evidence import analysis as A
from ecim_ref.evidence import stats as S
from ecim_ref.evidence.report_runs import Run


def test_t_quantile_by_hand():
    # df 1 is Cauchy: P(|T| <= t) = 2 atan(t) / pi, so t = tan(0.475 pi) = 12.706
    assert S.t_quantile(1) == pytest.approx(math.tan(0.475 * math.pi), rel=1e-9)
    # df 2: P(|T| <= t) = t / sqrt(2 + t^2), so t = sqrt(2 L^2 / (1 - L^2)) = 4.303
    assert S.t_quantile(2) == pytest.approx(math.sqrt(2 * 0.95**2 / (1 - 0.95**2)), rel=1e-9)
    # printed tables: 3.182 (df 3), 2.571 (df 5), 2.228 (df 10); the normal's 1.960 in the limit
    assert [round(S.t_quantile(d), 3) for d in (3, 5, 10)] == [3.182, 2.571, 2.228]
    assert S.t_quantile(2000) == pytest.approx(1.960, abs=2e-3)
    with pytest.raises(ValueError):
        S.t_cdf_two_sided(1.0, 0)


def test_mean_interval_by_hand():
    # [0, 10]: mean 5, s / sqrt(n) = 5, t_1 = 12.706: 5 +- 63.5
    est, lo, hi = S.mean_ci([0.0, 10.0], "k")
    assert est == 5.0 and hi - est == pytest.approx(est - lo) and hi - est == pytest.approx(63.53, rel=0.03)
    est, lo, hi = S.mean_ci([2.0, 2.0, 2.0], "k")
    assert est == lo == hi == pytest.approx(2.0)  # no spread, no interval width


def test_paired_difference_interval_excludes_zero():
    # a - b = 2, 3, 4: mean 3, s / sqrt(3) = 0.577, t_2 = 4.303: 3 +- 2.48, above zero
    est, lo, hi, n = S.paired_difference([3.0, 4.0, 5.0], [1.0, 1.0, 1.0], "d")
    assert (est, n) == (3.0, 3) and hi - est == pytest.approx(2.484, rel=0.05) and lo > 0
    assert S.verdict(est, lo, hi, "=", +1, n) == (S.SUPPORTED, "interval excludes zero")
    assert S.verdict(est, lo, hi, "=", -1, n)[0] == S.CONTRADICTED


def test_paired_difference_interval_spans_zero():
    # a - b = -1, +1: mean 0, spans zero; and 1, 2 (same sign in both seeds): 1.5 +- 12.706 * 0.5 still spans
    # it, where the percentile interval [1, 2] would have called it resolved
    est, lo, hi, n = S.paired_difference([1.0, 3.0], [2.0, 2.0], "d")
    assert (est, n) == (0.0, 2) and lo < 0 < hi
    assert S.verdict(est, lo, hi, "=", +1, n) == (S.NOT_RESOLVED, "interval spans zero")
    est, lo, hi, n = S.paired_difference([1.0, 2.0], [0.0, 0.0], "d")
    assert lo == pytest.approx(1.5 - 6.35, rel=0.03) and S.verdict(est, lo, hi, "=", +1, n)[0] == S.NOT_RESOLVED


@pytest.mark.parametrize("n", [2, 3, 5])
def test_a_zero_effect_is_rarely_called_resolved(n):
    # 300 samples of n paired differences from N(0, 1): a 95 % interval excludes zero in about 5 % of them
    # (the percentile interval did so in 48 %, 29 % and 16 %: scripts/bootstrap_coverage.py)
    rng = np.random.default_rng(n)
    hits = 0
    for t in range(300):
        _, lo, hi, _ = S.paired_difference(rng.normal(size=n), np.zeros(n), f"null{t}", n_boot=500)
        hits += lo > 0 or hi < 0
    assert hits / 300 < 0.10


def test_pairing_is_by_seed_not_by_sample():
    # unpaired, 1..5 against 1.1..5.1 overlap entirely; paired, every difference is +0.1
    a = np.arange(1.0, 6.0)
    est, lo, hi, _ = S.paired_difference(a + 0.1, a, "p")
    assert est == pytest.approx(0.1) and lo == pytest.approx(0.1) and hi == pytest.approx(0.1)


def test_one_seed_is_an_anecdote_and_the_bootstrap_is_seeded():
    est, lo, hi, n = S.paired_difference([1.0], [0.0], "d")
    assert (est, n) == (1.0, 1) and math.isnan(lo) and math.isnan(hi)
    assert S.verdict(est, lo, hi, "=", +1, n) == (S.NOT_RESOLVED, S.ANECDOTE)
    x = np.array([0.3, 1.7, 2.2, 5.0, 0.1, 0.9, 3.3])  # 7 ** 7 resamples: too many to enumerate, drawn
    assert S.mean_ci(x, "cell") == S.mean_ci(x, "cell")  # deterministic
    assert S.mean_ci(x, "cell") != S.mean_ci(x, "other cell")  # seeded by the name


def test_bounds_from_censored_values():
    assert S.bound([False, False], (1, -1)) == "="
    assert S.bound([True, False], (1, -1)) == ">"  # the first variant's true values are larger
    assert S.bound([False, True], (1, -1)) == "<"
    assert S.bound([True, True], (1, -1)) == "?"
    assert S.bound([True], (0,)) == "?"
    # a censored seed moves the point estimate and widens the spread by unknown amounts: an interval
    # built on one resolves nothing, whichever way the bound points
    for bnd in ("<", ">", "?"):
        assert S.verdict(-15, -18, -12, bnd, -1, 2) == (S.NOT_RESOLVED, "censored seeds: only a bound is known")
        assert S.verdict(+5, +2, +8, bnd, -1, 2)[0] == S.NOT_RESOLVED
    assert S.verdict(-15, -18, -12, "=", -1, 2)[0] == S.SUPPORTED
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
    assert A.final_return(run, 1) == 1.0  # the last evaluation
    assert A.final_return(run) == pytest.approx((0.95 + 0.83 + 1.0) / 3)  # the default: the last 3


def test_three_seeds_are_enumerated_and_give_the_paired_t_interval_exactly():
    """Differences 1, 2, 4: mean 7/3, s = sqrt(7/3), se = s / sqrt(3); t_2 = 4.302653 (27 resamples, no draws)."""
    a, b = np.array([3.0, 5.0, 9.0]), np.array([2.0, 3.0, 5.0])
    est, lo, hi, n = S.paired_difference(a, b, "any key")
    half = 4.302652729911275 * math.sqrt(7 / 3) / math.sqrt(3)
    assert n == 3 and est == pytest.approx(7 / 3, rel=1e-12)
    assert hi - est == pytest.approx(half, rel=1e-9) and est - lo == pytest.approx(half, rel=1e-9)
    # the key seeds only the random draws: an enumerated interval does not depend on it
    assert S.paired_difference(a, b, "another key")[1:3] == (lo, hi)


def test_holm_sign_test_and_p_values_by_hand():
    # Holm over 0.01, 0.04, 0.03 (m = 3): sorted 0.01 -> 0.03, 0.03 -> 0.06, 0.04 -> max(0.06, 0.04) = 0.06
    assert S.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    adj = S.holm([0.5, float("nan"), 0.02])  # NaN is outside the family: m = 2
    assert adj[0] == pytest.approx(0.5) and math.isnan(adj[1]) and adj[2] == pytest.approx(0.04)
    # 6 of 6 pairs one way: 2 / 64 = 0.03125; 5 of 6: 2 * 7 / 64
    assert S.sign_test(6, 6) == pytest.approx(0.03125) and S.sign_test(0, 6) == pytest.approx(0.03125)
    assert S.sign_test(5, 6) == pytest.approx(14 / 64) and S.sign_test(3, 6) == 1.0
    # an interval of half-width t_2 x se with est = 2 se: P(|T_2| >= 2) = 1 - 2 / sqrt(6) = 0.18350
    t2 = S.t_quantile(2)
    assert S.p_value(2.0, 2.0 - t2, 2.0 + t2, 3) == pytest.approx(1 - 2 / math.sqrt(6), rel=1e-9)
    assert math.isnan(S.p_value(1.0, float("nan"), float("nan"), 3)) and math.isnan(S.p_value(1.0, 0, 2, 1))
