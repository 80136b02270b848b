"""The report's statistics, numpy only: bootstrap intervals over seeds with
Student's t quantile and Satterthwaite degrees of freedom, paired by seed,
the bounds that censored values give, and verdicts.

Paper section
-------------
None: the paper reports one number per cell with no uncertainty and no seed
count (Sec. 4.3-4.4). These are the tools with which `analysis.py` puts an
interval on every mean, difference and claim of the report.

What we chose
-------------
* Resampling unit: the seed. A statistic is computed from groups (one per
  terrain), each a [V, n] matrix: V variants by n seeds, a column being one
  seed, so the variants of a group are *paired by seed* (seed k of ECIM is
  compared with seed k of PPO). The seeds of a pair share the seed number and
  nothing else (two separate runs), so the pairing gains only what their
  values happen to share; `bootstrap(paired=False)` resamples each variant's
  seeds on their own for the unpaired interval beside it.
* Interval: estimate +- t_df * se, the standard interval of Efron & Tibshirani
  (1993, ch. 12-13) with Student's t in place of the normal quantile. se:
  each resampling unit (a group; unpaired, a variant of a group) is resampled
  alone, the others held at their means, over all its n^n resamples where
  there are at most `EXACT_MAX` (3 seeds: 27), else 10000 drawn; the
  variance of the statistic over them, times n / (n - 1) (the bootstrap's
  plug-in variance of a mean is (n - 1) / n of the unbiased one), is that
  unit's component v_u, and se^2 = sum_u v_u (terrains are separate runs, so
  the components add; for a statistic linear in the terrains' means this is
  the joint bootstrap's variance, for the others its first-order part).
  Point estimate: the statistic of the full means.
* Satterthwaite df (rule): df = (sum v_u)^2 / sum (v_u^2 / (n_u - 1))
  (`satterthwaite`), the Welch-Satterthwaite degrees of freedom of a sum of
  independent variance estimates, between min n_u - 1 and sum (n_u - 1).
  On one terrain it is n - 1 and the interval is exactly the paired t
  interval. The rule before took the fewest seeds' n - 1 for any number of
  terrains: six terrains of three pairs got 2 df, and its overall interval
  excluded a zero effect in 0.1-0.4 % of simulated trials instead of 5 %
  (`scripts/terrain_coverage.py`). A fixed-effect model's sum (n_u - 1) df
  assumes one variance for all terrains; our terrains' spreads of the %
  change differ by 4 to 25 x (reward: 0.3 to 8.2 points), and
  there it excluded zero in 7.0 % of the reward trials. A non-integer df
  takes Student's t through the incomplete beta (`t_cdf_two_sided`).
* Why not the percentile interval: at our seed counts it is far too narrow.
  Under a zero effect it excluded zero in 48 % of trials at 2 seeds, 29 % at
  3 and 16 % at 5 (`scripts/bootstrap_coverage.py`; nominal 5 %): with 3
  seeds its replicates cannot leave [min, max] of the sample.
* The generator is numpy's default, seeded by CRC32 of a key that names the
  quantity (and the group), so an interval does not depend on which other
  cells exist and the report is byte-identical from identical runs.
* One seed: no interval (NaN); the report says "1 seed: anecdote" and the
  claim is not testable. Every group needs at least 2 seeds.
* Quantisation rule (`quantised`): Steps-to-R* is measured only at the
  evaluations, so a seed's true value lies in (x - Delta, x], Delta the
  evaluation spacing. The interval is widened by the most that shifting a
  variant's mean by -Delta moves the statistic (each side apart), and every
  value carries at least the variance Delta^2 / 12 of a uniform error over
  one spacing: equal values give no zero-width interval, and a constant
  difference between seeds no p = 0.
* Censored values (a seed that never reaches R*): the value used is the
  censoring point, a lower bound of the true value. A statistic that is
  nondecreasing (sign +1) in a censored variant is then itself a lower bound
  (">"), one that is nonincreasing (sign -1) an upper bound ("<"), one that is
  neither, or lower- and upper-bounded at once, is unbounded ("?").
  Censoring rule: any censored value leaves the verdict open, whichever way
  the bound points, since a "harmless" bound bounds the estimate but not the
  spread (`verdict`).
* Verdicts (`verdict`) on the direction and, where the paper states one on our
  scale, the size: supported, direction only, size excluded, contradicted,
  open, not testable; a claim of several comparisons by the combined-claim p
  rule (`combine`). p (`p_value`) inverts the interval: p < 0.05 exactly when
  the interval excludes the value tested.

References
----------
B. Efron and R. J. Tibshirani, "An Introduction to the Bootstrap", Chapman &
Hall 1993 (ch. 6, the bootstrap standard error; ch. 12-13, the standard and
percentile intervals). F. E. Satterthwaite, "An approximate distribution of
estimates of variance components", Biometrics Bulletin 2, 1946; B. L. Welch,
Biometrika 34, 1947. M. Abramowitz and I. A. Stegun, "Handbook of
Mathematical Functions", 1964, eqs. 26.5.8 (the incomplete beta's continued
fraction) and 26.7.1, 26.7.3-26.7.4 (Student's t). R. L. Berger,
Technometrics 24, 1982 (the intersection-union test).
"""
from __future__ import annotations

import itertools
import math
import zlib

import numpy as np

N_BOOT = 10000
EXACT_MAX = 100_000
"""Up to this many distinct resamples of one unit (n ** n: 27 for 3 seeds, 46656 for 6), `bootstrap`
enumerates them all instead of drawing N_BOOT at random."""
LEVEL = 0.95
SUPPORTED, DIRECTION_ONLY, SIZE_EXCLUDED = "supported", "direction only", "size excluded"
CONTRADICTED, OPEN, NOT_TESTABLE = "contradicted", "open", "not testable"
VERDICTS = (SUPPORTED, DIRECTION_ONLY, SIZE_EXCLUDED, CONTRADICTED, OPEN, NOT_TESTABLE)
NO_SCALE = "no common scale"
"""`verdict`'s paper size where ours and the paper's are on no common scale."""
ANECDOTE = "1 seed: anecdote"


def t_cdf_two_sided(t: float, df: float) -> float:
    """P(|T| <= t) for Student's T with df >= 1 degrees of freedom: in closed form for an integer df
    (Abramowitz & Stegun eqs. 26.7.3 (odd df) and 26.7.4 (even df)), else (a Satterthwaite df) as
    1 - I_x(df / 2, 1 / 2), x = df / (df + t^2), the regularised incomplete beta (`_betai`, eq. 26.7.1)."""
    if not df >= 1:
        raise ValueError(f"degrees of freedom must be at least 1, got {df}")
    if int(df) != df:
        return 1.0 - _betai(df / 2, 0.5, df / (df + t * t))
    df = int(df)
    theta = math.atan(abs(t) / math.sqrt(df))
    c2, s = math.cos(theta) ** 2, math.sin(theta)
    if df % 2 == 0:  # sin(theta) (1 + 1/2 cos^2 + 1*3/(2*4) cos^4 + ... up to cos^(df-2))
        term, total = 1.0, 1.0
        for k in range(1, df // 2):
            term *= c2 * (2 * k - 1) / (2 * k)
            total += term
        return s * total
    if df == 1:
        return 2 * theta / math.pi
    # 2/pi (theta + sin cos (1 + 2/3 cos^2 + 2*4/(3*5) cos^4 + ... up to cos^(df-3)))
    term, total = 1.0, 1.0
    for k in range(1, (df - 1) // 2):
        term *= c2 * (2 * k) / (2 * k + 1)
        total += term
    return 2 / math.pi * (theta + s * math.cos(theta) * total)


def _betai(a: float, b: float, x: float) -> float:
    """The regularised incomplete beta I_x(a, b), by its continued fraction (A & S eq. 26.5.8) evaluated
    with the modified Lentz method, on the side of x where it converges fast."""
    if x <= 0.0 or x >= 1.0:
        return 0.0 if x <= 0.0 else 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x))
    if x > (a + 1) / (a + b + 2):
        return 1.0 - _betai(b, a, 1.0 - x)
    tiny, f, c, d = 1e-300, 1.0, 1.0, 0.0
    for i in range(400):
        m = i // 2
        if i == 0:
            num = 1.0
        elif i % 2 == 0:
            num = m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m))
        else:
            num = -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))
        d = 1.0 + num * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + num / c
        c = c if abs(c) > tiny else tiny
        f *= c * d
        if abs(1.0 - c * d) < 1e-15:
            break
    return front * (f - 1.0) / a


def t_quantile(df: float, level: float = LEVEL) -> float:
    """The t with P(|T| <= t) = level for Student's T with df degrees of
    freedom (level 0.95: the 97.5 % quantile), by bisection on the closed form."""
    lo, hi = 0.0, 1.0
    while t_cdf_two_sided(hi, df) < level:
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if t_cdf_two_sided(mid, df) < level else (lo, mid)
        if hi - lo < 1e-12 * hi:
            break
    return 0.5 * (lo + hi)


def rng_for(key: str) -> np.random.Generator:
    """numpy's default generator seeded by CRC32 of `key`."""
    return np.random.default_rng(zlib.crc32(key.encode()))


def _resamples(n: int, key: str, n_boot: int) -> tuple[np.ndarray, bool]:
    """([R, n] column indices, exact): all n^n resamples of n seeds where there are at most EXACT_MAX,
    else n_boot drawn with the generator of `key`."""
    if n ** n <= EXACT_MAX:
        return np.array(list(itertools.product(range(n), repeat=n))), True
    return rng_for(key).integers(0, n, size=(n_boot, n)), False


def _with(means, j: int, rows, values) -> list:
    """Column means of every group broadcast to values' R replicates, rows `rows` of group j set to values [R, r]."""
    R = values.shape[0]
    ms = [np.broadcast_to(m, (R, m.size)) for m in means]
    ms[j] = ms[j].copy()
    ms[j][:, rows] = values
    return ms


def satterthwaite(variances, dfs) -> float:
    """Welch-Satterthwaite degrees of freedom of a sum of independent variance components v_u, each
    estimated with df_u degrees of freedom: (sum v_u)^2 / sum (v_u^2 / df_u); min df_u when all are 0.
    Rule: the degrees of freedom of an interval over several terrains (not n_min - 1)."""
    v, d = np.asarray(variances, dtype=np.float64), np.asarray(dfs, dtype=np.float64)
    if v.sum() <= 0:
        return float(d.min())
    return float(v.sum() ** 2 / np.sum(v ** 2 / d))


def bootstrap(groups, stat, key: str, n_boot: int = N_BOOT, level: float = LEVEL, paired: bool = True,
              quanta=None) -> dict:
    """Bootstrap t interval of stat over seeds, with Satterthwaite degrees of freedom.

    groups: a list of [V, n_g] arrays (the same V variants in every group, a column one seed).
    stat: maps a list of [..., V] arrays of column means (one per group) to an array of shape [...].
    Each resampling unit (a group, whose V rows are resampled together: paired by seed; or, with
    paired=False, each row of each group on its own) gives a variance component v_u: the variance of
    stat when only that unit is resampled (every resample where they are few, else n_boot drawn), times
    n / (n - 1). se^2 = sum v_u; df = `satterthwaite`(v_u, n_u - 1) (rule: Satterthwaite df); the
    interval is estimate +- t_df se. quanta: per group the resolution of its values (0: none; rule:
    quantisation, `quantised`). Returns dict(estimate, lo, hi, n_min, se, df, widen_lo, widen_hi);
    lo = hi = NaN when some group has fewer than 2 seeds.
    """
    groups = [np.atleast_2d(np.asarray(g, dtype=np.float64)) for g in groups]
    nan = dict(estimate=math.nan, lo=math.nan, hi=math.nan, n_min=0, se=math.nan, df=math.nan,
               widen_lo=0.0, widen_hi=0.0)
    if not groups or min(g.shape[1] for g in groups) == 0:
        return nan
    means = [g.mean(axis=1) for g in groups]
    est = float(stat(means))
    n_min = min(g.shape[1] for g in groups)
    if n_min < 2:
        return {**nan, "estimate": est, "n_min": n_min}
    var, dfs = [], []
    for j, g in enumerate(groups):
        n = g.shape[1]
        idx, exact = _resamples(n, f"{key}/{j}", n_boot)
        for rows in ([list(range(g.shape[0]))] if paired else [[v] for v in range(g.shape[0])]):
            with np.errstate(all="ignore"):
                b = np.asarray(stat(_with(means, j, rows, g[rows][:, idx].mean(axis=2).T)), dtype=np.float64)
            b = b[np.isfinite(b)]
            if b.size < 2:
                return {**nan, "estimate": est, "n_min": n_min}
            var.append(float(np.var(b, ddof=0 if exact else 1)) * n / (n - 1))
            dfs.append(n - 1)
    widen_lo = widen_hi = 0.0
    if quanta is not None and any(quanta):
        var, widen_lo, widen_hi = quantised(means, stat, est, quanta, var, paired, [g.shape[1] for g in groups])
    se, df = math.sqrt(sum(var)), satterthwaite(var, dfs)
    half = t_quantile(df, level) * se
    return dict(estimate=est, lo=est - half - widen_lo, hi=est + half + widen_hi, n_min=n_min, se=se, df=df,
                widen_lo=widen_lo, widen_hi=widen_hi)


def quantised(means, stat, est: float, quanta, var: list, paired: bool, ns) -> tuple[list, float, float]:
    """Rule (quantisation): a value measured only at the evaluations (Steps-to-R*, every Delta
    iterations) is known to within its evaluation interval: the true value lies in (x - Delta, x].
    (a) The interval is widened by the most that shifting a variant's mean on a group by -Delta moves
    the statistic (summed over variants and groups, each side apart; exact for a linear statistic).
    (b) A spread of zero is not believed: each value carries at least the variance Delta^2 / 12 of a
    uniform error over one interval, so a unit's variance component is at least the one that alone
    gives. Returns (components, widen_lo, widen_hi)."""
    eff = []  # [group][variant]: stat(mean - Delta on that one) - est
    for j, (m, q) in enumerate(zip(means, quanta)):
        shifted = np.broadcast_to(m, (m.size, m.size)) - q * np.eye(m.size)
        with np.errstate(all="ignore"):
            e = np.asarray(stat(_with(means, j, list(range(m.size)), shifted)), dtype=np.float64) - est
        eff.append(np.where(np.isfinite(e), e, 0.0))
    floors = [float(np.sum(e ** 2)) / 12 / n for e, n in zip(eff, ns)] if paired else \
        [float(x) ** 2 / 12 / n for e, n in zip(eff, ns) for x in e]
    allv = np.concatenate(eff)
    return ([max(v, f) for v, f in zip(var, floors)], float(-allv[allv < 0].sum()), float(allv[allv > 0].sum()))


def p_value(iv: dict, at: float = 0.0) -> float:
    """Two-sided p of "the statistic is `at`" from a `bootstrap` interval: P(|T_df| >= z), z = (|est - at|
    less the quantisation widening on that side, at least 0) / se, so p < 1 - LEVEL exactly when the
    interval excludes `at`. NaN without an interval or with se = 0 (rule: a zero-width interval is no
    certainty)."""
    est, se = iv.get("estimate", math.nan), iv.get("se", math.nan)
    if iv.get("n_min", 0) < 2 or not (np.isfinite(est) and np.isfinite(se)) or se <= 0:
        return math.nan
    toward = iv.get("widen_lo", 0.0) if at < est else iv.get("widen_hi", 0.0)
    z = max(0.0, abs(est - at) - toward) / se
    return 1.0 - t_cdf_two_sided(z, iv["df"])


def p_range(iv: dict, paper) -> float:
    """p of "the statistic lies in the paper's range (lo, hi)": 1 inside it, else `p_value` at its nearer end."""
    a, b = paper
    est = iv.get("estimate", math.nan)
    if np.isfinite(est) and a <= est <= b:
        return 1.0 if np.isfinite(p_value(iv, a)) else math.nan
    return p_value(iv, a if abs(est - a) < abs(est - b) else b)


def holm(p_values) -> list[float]:
    """Holm's step-down adjustment of a family of p values (NaN ones are not in the family and stay NaN):
    the i-th smallest of m becomes max over j <= i of min(1, (m - j + 1) p_(j))."""
    p = [float(x) for x in p_values]
    finite = sorted((x, i) for i, x in enumerate(p) if np.isfinite(x))
    m, out, running = len(finite), [math.nan] * len(p), 0.0
    for j, (x, i) in enumerate(finite):
        running = max(running, min(1.0, (m - j) * x))
        out[i] = running
    return out


def sign_test(k: int, n: int) -> float:
    """Two-sided exact sign test: P of a split at least as uneven as k of n under p = 1/2."""
    if n == 0:
        return math.nan
    low = min(k, n - k)
    return min(1.0, 2.0 * sum(math.comb(n, i) for i in range(low + 1)) / 2 ** n)


def mean_ci(values, key: str, n_boot: int = N_BOOT, level: float = LEVEL, quantum: float = 0.0):
    """(mean, lo, hi) of one sample; lo = hi = NaN for fewer than 2 values; quantum: its resolution."""
    v = np.asarray(values, dtype=np.float64).reshape(1, -1)
    iv = bootstrap([v], lambda ms: ms[0][..., 0], key, n_boot, level, quanta=[quantum])
    return iv["estimate"], iv["lo"], iv["hi"]


def paired_difference(a, b, key: str, n_boot: int = N_BOOT, level: float = LEVEL, paired: bool = True):
    """(mean of a - b, lo, hi, n) for two samples paired by position (by seed), or unpaired."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError("paired samples need the same 1-D shape")
    iv = bootstrap([np.stack([a, b])], lambda ms: ms[0][..., 0] - ms[0][..., 1], key, n_boot, level, paired)
    return iv["estimate"], iv["lo"], iv["hi"], iv["n_min"]


def bound(censored, signs) -> str:
    """'=' exact, '>' a lower bound, '<' an upper bound, '?' unbounded: the
    statistic's bound when variant i has censored values (censored[i]) and the
    statistic is nondecreasing (signs[i] = +1), nonincreasing (-1) or neither
    (0) in that variant's values."""
    dirs = {{1: ">", -1: "<"}.get(s, "?") for c, s in zip(censored, signs) if c}
    return "=" if not dirs else dirs.pop() if len(dirs) == 1 else "?"


def verdict(iv: dict, bnd: str, expect: int, paper=None) -> tuple[str, str, float]:
    """(verdict, why, p) of the claim sign(statistic) == expect (+1 or -1) and, where `paper` is the
    paper's size on our scale as a range (lo, hi), of that size. Rule (verdicts on size): supported (the
    direction, and the paper's size inside the interval), direction only (the direction, but the size
    excluded, or `NO_SCALE`: not comparable), size excluded (the interval holds zero but excludes the
    size), contradicted (the interval excludes zero on the other side), open; paper None: a claim of an
    order only (supported, contradicted or open). Not testable: no data, one seed, no interval or a
    zero-width one (rule: quantisation). Rule (censoring): any censored value (bnd != '=') leaves the
    claim open, whichever way its bound points: a larger true value of a censored seed moves the
    estimate the harmless way but widens the spread, so the interval's far edge can cross zero (a
    "harmless" bound is no bound on the interval). p: that of the hypothesis the verdict rejects
    (zero; the paper's size for size excluded; both, the larger p, for direction only)."""
    est, lo, hi = iv.get("estimate", math.nan), iv.get("lo", math.nan), iv.get("hi", math.nan)
    if not np.isfinite(est):
        return NOT_TESTABLE, "no data", math.nan
    if iv.get("n_min", 0) < 2:
        return NOT_TESTABLE, ANECDOTE, math.nan
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return NOT_TESTABLE, "no interval", math.nan
    if not hi > lo or not iv.get("se", 1.0) > 0:
        return NOT_TESTABLE, "zero-width interval: the seeds do not differ", math.nan
    p0 = p_value(iv)
    if bnd != "=":
        return OPEN, "censored seeds: only a bound is known", p0
    side = 1 if lo > 0 else -1 if hi < 0 else 0
    sized = isinstance(paper, tuple)
    out = sized and (paper[1] < lo or paper[0] > hi)
    if side == -expect:
        return CONTRADICTED, "interval excludes zero on the other side", p0
    if side == expect:
        if paper is None:
            return SUPPORTED, "interval excludes zero on the paper's side", p0
        if not sized:
            return DIRECTION_ONLY, "the paper's size has no common scale with ours", p0
        if out:
            return DIRECTION_ONLY, "interval excludes zero and the paper's size", max(p0, p_range(iv, paper))
        return SUPPORTED, "interval excludes zero and holds the paper's size", p0
    if out:
        return SIZE_EXCLUDED, "interval holds zero and excludes the paper's size", p_range(iv, paper)
    return OPEN, "interval holds zero" + (" and the paper's size" if sized else ""), p0


def combine(parts) -> tuple[str, str, float]:
    """(verdict, why, p) of a claim made of several order comparisons ("best of all"), from their
    `verdict`s. Rule (combined claims): contradicted if any part is (one suffices), with p the smallest
    p of the contradicted parts times the number of parts (Bonferroni); else not testable if any part
    is (every variant it names needs a value); supported if every part is, with p the largest of
    theirs (an intersection-union test); else open (the first reason)."""
    parts = list(parts)
    if not parts:
        return NOT_TESTABLE, "no data", math.nan
    bad = [(w, p) for v, w, p in parts if v == CONTRADICTED]
    if bad:
        return CONTRADICTED, bad[0][0], min(1.0, len(parts) * min(p for _, p in bad))
    missing = [w for v, w, _ in parts if v == NOT_TESTABLE]
    if missing:
        return NOT_TESTABLE, missing[0], math.nan
    ps = [p for _, _, p in parts]
    p = max(ps) if all(np.isfinite(ps)) else math.nan
    if all(v == SUPPORTED for v, _, _ in parts):
        return SUPPORTED, "every comparison excludes zero on the paper's side", p
    return OPEN, next(w for v, w, _ in parts if v != SUPPORTED), p
