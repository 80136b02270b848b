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
    iv = _iv(est, lo, hi, n)
    assert S.verdict(iv, "=", +1)[:2] == (S.SUPPORTED, "interval excludes zero on the paper's side")
    assert S.verdict(iv, "=", -1)[0] == S.CONTRADICTED


def test_paired_difference_interval_spans_zero():
    # a - b = -1, +1: mean 0, spans zero; and 1, 2 (same sign in both seeds): 1.5 +- 12.706 * 0.5 still spans
    # it, where the percentile interval [1, 2] would have called it resolved
    est, lo, hi, n = S.paired_difference([1.0, 3.0], [2.0, 2.0], "d")
    assert (est, n) == (0.0, 2) and lo < 0 < hi
    assert S.verdict(_iv(est, lo, hi, n), "=", +1)[:2] == (S.OPEN, "interval holds zero")
    est, lo, hi, n = S.paired_difference([1.0, 2.0], [0.0, 0.0], "d")
    assert lo == pytest.approx(1.5 - 6.35, rel=0.03) and S.verdict(_iv(est, lo, hi, n), "=", +1)[0] == S.OPEN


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
    assert S.verdict(dict(estimate=est, lo=lo, hi=hi, n_min=n), "=", +1)[:2] == (S.NOT_TESTABLE, S.ANECDOTE)
    x = np.array([0.3, 1.7, 2.2, 5.0, 0.1, 0.9, 3.3])  # 7 ** 7 resamples: too many to enumerate, drawn
    assert S.mean_ci(x, "cell") == S.mean_ci(x, "cell")  # deterministic
    assert S.mean_ci(x, "cell") != S.mean_ci(x, "other cell")  # seeded by the name


def test_bounds_from_censored_values():
    assert S.bound([False, False], (1, -1)) == "="
    assert S.bound([True, False], (1, -1)) == ">"  # the first variant's true values are larger
    assert S.bound([False, True], (1, -1)) == "<"
    assert S.bound([True, True], (1, -1)) == "?"
    assert S.bound([True], (0,)) == "?"
    assert S.verdict(_iv(-15, -18, -12, 2), "=", -1)[0] == S.SUPPORTED


def test_censoring_rule_a_harmless_bound_resolves_nothing_either():
    """The censoring rule, both cases: ECIM - PPO of Steps-to-R* is -10, -12, -11 (claim: < 0), its interval
    wholly below zero. PPO's seed 3 censored makes the difference an upper bound '<' (its true value is more
    negative: the harmless way), ECIM's a lower bound '>' (the harmful way): both leave the claim open. The
    reason: a true PPO value 60 iterations later moves the mean to -31 but widens the spread, and the
    interval reaches above zero."""
    est, lo, hi, n = S.paired_difference([10.0, 10.0, 10.0], [20.0, 22.0, 21.0], "c")
    assert hi < 0
    for bnd in ("<", ">", "?"):  # harmless, harmful, unbounded
        assert S.verdict(_iv(est, lo, hi, n), bnd, -1)[:2] == (S.OPEN, "censored seeds: only a bound is known")
    est2, lo2, hi2, _ = S.paired_difference([10.0, 10.0, 10.0], [20.0, 22.0, 81.0], "c")
    assert est2 < est and lo2 < 0 < hi2  # further the harmless way, and no longer excludes zero


def test_verdicts_on_size_by_hand():
    """Claim: > 0, paper's size 2. Interval [1, 3] holds it: supported; [4, 6] excludes it: direction only;
    [-1, 1]: size excluded; [-1, 3]: open; [-3, -1]: contradicted; a claim of an order (no size) on
    [4, 6]: supported; a size on no common scale: direction only."""
    def v(lo, hi, paper=(2.0, 2.0)):
        return S.verdict(_iv((lo + hi) / 2, lo, hi, 3), "=", +1, paper)[0]
    assert v(1, 3) == S.SUPPORTED and v(4, 6) == S.DIRECTION_ONLY and v(-1, 1) == S.SIZE_EXCLUDED
    assert v(-1, 3) == S.OPEN and v(-3, -1) == S.CONTRADICTED
    assert v(4, 6, None) == S.SUPPORTED and v(4, 6, S.NO_SCALE) == S.DIRECTION_ONLY
    assert v(-1, 1, (1.5, 3.0)) == S.SIZE_EXCLUDED and v(-1, 1, (0.5, 3.0)) == S.OPEN  # a range: any of it
    # p: of zero for supported; of the size for size excluded; the larger of both for direction only.
    # [-1, 1] around 0 with df 2: se = 1 / t_2; at the size 2, z = 2 t_2, P(|T_2| >= z) = 1 - z / sqrt(2 + z^2)
    z = 2 * S.t_quantile(2)
    assert S.verdict(_iv(0.0, -1, 1, 3), "=", +1, (2.0, 2.0))[2] == pytest.approx(1 - z / math.sqrt(2 + z * z))
    iv = _iv(5.0, 4, 6, 3)
    assert S.verdict(iv, "=", +1, (2.0, 2.0))[2] == pytest.approx(max(S.p_value(iv), S.p_value(iv, 2.0)))
    assert S.verdict(iv, "=", +1, (2.0, 2.0))[2] == pytest.approx(S.p_value(iv, 2.0))  # the size is nearer


def test_combined_claim_p_rule():
    """Supported needs every part (p: the largest, an intersection-union test); one contradicting part
    contradicts the claim (p: the smallest contradicting p times the number of parts, Bonferroni); a part
    without a value makes the claim not testable, unless another part contradicts it."""
    sup, opn = (S.SUPPORTED, "a", 0.01), (S.OPEN, "b", 0.30)
    assert S.combine([sup, (S.SUPPORTED, "a", 0.04)]) == (S.SUPPORTED, "every comparison excludes zero on the "
                                                          "paper's side", 0.04)
    assert S.combine([sup, (S.CONTRADICTED, "c", 0.02), opn]) == (S.CONTRADICTED, "c", pytest.approx(0.06))
    assert S.combine([(S.CONTRADICTED, "c", 0.4), opn, opn]) == (S.CONTRADICTED, "c", 1.0)  # capped at 1
    assert S.combine([sup, opn]) == (S.OPEN, "b", 0.30)
    nt = (S.NOT_TESTABLE, "no Std of x", math.nan)
    assert S.combine([sup, nt])[0] == S.NOT_TESTABLE and S.combine([nt, (S.CONTRADICTED, "c", 0.01)])[0] == \
        S.CONTRADICTED


def test_satterthwaite_df_over_terrains_by_hand():
    """The mean over two terrains of the paired difference: terrain 1's differences 1, 2, 3 (s^2 = 1),
    terrain 2's 0, 2, 4 (s^2 = 4): components v = (1/2)^2 s^2 / 3 = 1/12 and 1/3, se^2 = 5/12,
    df = (5/12)^2 / ((1/12)^2 / 2 + (1/3)^2 / 2) = 50/17 = 2.94 (not the fewest seeds' 3 - 1 = 2)."""
    groups = [np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]]), np.array([[0.0, 2.0, 4.0], [0.0, 0.0, 0.0]])]
    iv = S.bootstrap(groups, A.stat_diff, "k")
    assert iv["estimate"] == pytest.approx(2.0) and iv["se"] == pytest.approx(math.sqrt(5 / 12), rel=1e-12)
    assert iv["df"] == pytest.approx(50 / 17, rel=1e-12)
    assert iv["hi"] - 2.0 == pytest.approx(S.t_quantile(50 / 17) * math.sqrt(5 / 12), rel=1e-12)
    # six terrains of equal spread: df = (6 v)^2 / (6 v^2 / 2) = 12 = sum (n_t - 1)
    six = [np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])] * 6
    assert S.bootstrap(six, A.stat_diff, "k")["df"] == pytest.approx(12.0)
    assert S.satterthwaite([1.0, 0.0], [2, 2]) == pytest.approx(2.0)  # one component alone: its df


def test_t_for_a_non_integer_df_by_the_incomplete_beta():
    for df in (1, 2, 3, 5, 10):  # the incomplete beta agrees with the closed forms
        for t in (0.5, 2.0, 7.0):
            assert 1 - S._betai(df / 2, 0.5, df / (df + t * t)) == pytest.approx(S.t_cdf_two_sided(t, df), abs=1e-12)
    assert S.t_quantile(2) > S.t_quantile(2.5) > S.t_quantile(3)
    # df 1/2 is not allowed; a df between integers is
    with pytest.raises(ValueError):
        S.t_cdf_two_sided(1.0, 0.5)


def test_quantisation_rule_no_zero_width_and_no_p_zero():
    """Steps-to-R* of 200, 200, 200 at an evaluation every 50 iterations: the true values lie in (150, 200];
    the interval is widened by 50 below, and the rounding variance 50^2 / 12 per seed gives se = 50 /
    sqrt(36) = 8.33: [200 - 50 - t_2 8.33, 200 + t_2 8.33]. A constant difference of 100 between three
    pairs: widened 50 each side, se^2 = 2 x 50^2 / 12 / 3, z = (100 - 50) / se = sqrt(18), p = 1 -
    sqrt(18 / 20) = 0.051 (df 2), not 0, and the interval holds zero."""
    est, lo, hi = S.mean_ci([200.0, 200.0, 200.0], "c", quantum=50.0)
    se = 50 / 6
    assert (est, lo, hi) == (200.0, pytest.approx(150 - S.t_quantile(2) * se), pytest.approx(200 + S.t_quantile(2) * se))
    iv = S.bootstrap([np.array([[300.0, 350.0, 400.0], [200.0, 250.0, 300.0]])], A.stat_diff, "d", quanta=[50.0])
    assert (iv["widen_lo"], iv["widen_hi"]) == (50.0, 50.0) and iv["se"] == pytest.approx(math.sqrt(5000 / 36))
    assert S.p_value(iv) == pytest.approx(1 - math.sqrt(18 / 20)) and iv["lo"] < 0 < iv["hi"]
    assert S.verdict(iv, "=", +1)[0] == S.OPEN
    # without a resolution, equal values have a zero-width interval, which is no certainty either
    flat = S.bootstrap([np.array([[3.0, 3.0, 3.0], [1.0, 1.0, 1.0]])], A.stat_diff, "d")
    assert flat["lo"] == flat["hi"] and math.isnan(S.p_value(flat))
    assert S.verdict(flat, "=", +1)[0] == S.NOT_TESTABLE


def test_the_unpaired_interval_resamples_each_variant_alone():
    """a = 1, 2, 3 and b = a + 1: paired, every difference is -1 (no spread); unpaired, each variant's mean has
    variance 1/3, se = sqrt(2/3), Welch df = (2/3)^2 / (2 (1/3)^2 / 2) = 4."""
    a = np.array([1.0, 2.0, 3.0])
    iv = S.bootstrap([np.stack([a, a + 1])], A.stat_diff, "u", paired=False)
    assert iv["se"] == pytest.approx(math.sqrt(2 / 3)) and iv["df"] == pytest.approx(4.0)
    assert iv["hi"] - iv["estimate"] == pytest.approx(S.t_quantile(4) * math.sqrt(2 / 3))
    assert S.bootstrap([np.stack([a, a + 1])], A.stat_diff, "u")["se"] == pytest.approx(0.0, abs=1e-12)


def _iv(est, lo, hi, n, df=None):
    """An interval dict as `stats.bootstrap` gives it, from a symmetric est +- t_df se (df n - 1)."""
    df = n - 1 if df is None else df
    return dict(estimate=est, lo=lo, hi=hi, n_min=n, df=df, se=(hi - lo) / 2 / S.t_quantile(df), widen_lo=0.0,
                widen_hi=0.0)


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
    assert S.p_value(_iv(2.0, 2.0 - t2, 2.0 + t2, 3)) == pytest.approx(1 - 2 / math.sqrt(6), rel=1e-9)
    assert math.isnan(S.p_value(dict(estimate=1.0, se=math.nan, n_min=3))) and math.isnan(S.p_value(_iv(1.0, 0, 2, 1, 1)))
