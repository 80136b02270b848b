"""The report's statistics, numpy only: bootstrap intervals over seeds with
Student's t quantile, paired by seed, the bounds that censored values give,
and verdicts.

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
  compared with seed k of PPO). A bootstrap replicate draws n columns with
  replacement in every group independently (terrains are separate runs), and
  the statistic is evaluated on the replicate's column means.
* Interval: estimate +- t * se, the standard interval of Efron & Tibshirani
  (1993, ch. 12-13) with Student's t in place of the normal quantile: se is
  the standard deviation of the statistic over all n^n resamples of each
  group where there are at most `EXACT_MAX` in all (3 seeds on one or two
  terrains: 27 or 729), else over 10000 random replicates, times
  sqrt(n / (n - 1)) (the bootstrap's plug-in variance of a mean is
  (n - 1) / n of the unbiased one), and t is the 97.5 % quantile of Student's
  t with n - 1 degrees of freedom (`t_quantile`), n the fewest seeds of any
  group. For one paired difference this is exactly the textbook paired t
  interval (enumerated; up to the Monte Carlo error of se, under 1 %, where
  drawn); the bootstrap carries it
  to every other statistic of the report (ratios, means over terrains, stds
  over terrains) without a formula for each.
  Why not the percentile interval: at our seed counts it is far too narrow.
  Under a zero effect it excluded zero in 48 % of trials at 2 seeds, 29 % at
  3 and 16 % at 5 (`scripts/bootstrap_coverage.py`; nominal 5 %): with 3
  seeds its replicates cannot leave [min, max] of the sample.
  Point estimate: the statistic of the full means.
  The generator is numpy's default, seeded by CRC32 of a key that names the
  quantity, so an interval does not depend on which other cells exist and the
  report is byte-identical from identical runs.
* One seed: no interval (NaN); the report says "1 seed: anecdote" and no
  verdict is resolved. Every group needs at least 2 seeds.
* Censored values (a seed that never reaches R*): the value used is the
  censoring point, a lower bound of the true value. A statistic that is
  nondecreasing (sign +1) in a censored variant is then itself a lower bound
  (">"), one that is nonincreasing (sign -1) an upper bound ("<"), one that is
  neither, or lower- and upper-bounded at once, is unbounded ("?").
* Verdict on "the statistic is > 0" (or "< 0"): supported when the interval
  lies wholly on that side and the bound cannot move it back (a ">" bound
  only makes a positive statistic more positive); contradicted when it lies
  wholly on the other side under the same condition; otherwise not resolved.

References
----------
B. Efron and R. J. Tibshirani, "An Introduction to the Bootstrap", Chapman &
Hall 1993 (ch. 6, the bootstrap standard error; ch. 12-13, the standard and
percentile intervals). M. Abramowitz and I. A. Stegun, "Handbook of
Mathematical Functions", 1964, eq. 26.7.3-26.7.4 (Student's t for integer
degrees of freedom).
"""
from __future__ import annotations

import itertools
import math
import zlib

import numpy as np

N_BOOT = 10000
EXACT_MAX = 100_000
"""Up to this many distinct resamples (prod over groups of n_g ** n_g: 27 for one group of 3 seeds, 729
for two, 19683 for three), `bootstrap` enumerates them all instead of drawing N_BOOT at random."""
LEVEL = 0.95
SUPPORTED, CONTRADICTED, NOT_RESOLVED = "supported", "contradicted", "not resolved"
ANECDOTE = "1 seed: anecdote"


def t_cdf_two_sided(t: float, df: int) -> float:
    """P(|T| <= t) for Student's T with integer df >= 1, in closed form
    (Abramowitz & Stegun eqs. 26.7.3 (odd df) and 26.7.4 (even df))."""
    if df < 1 or int(df) != df:
        raise ValueError(f"degrees of freedom must be a positive integer, got {df}")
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


def t_quantile(df: int, level: float = LEVEL) -> float:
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


def bootstrap(groups, stat, key: str, n_boot: int = N_BOOT, level: float = LEVEL):
    """Bootstrap t interval of stat over seeds, paired within each group.

    groups: a list of [V, n_g] arrays (the same V variants in every group).
    stat: maps a list of [..., V] arrays of column means (one per group) to an
    array of shape [...]; it is called once on the full means and once on all
    replicates at once. Returns (estimate, lo, hi, n_min), lo = hi = NaN when
    some group has fewer than 2 seeds.
    """
    groups = [np.atleast_2d(np.asarray(g, dtype=np.float64)) for g in groups]
    if not groups or min(g.shape[1] for g in groups) == 0:
        return math.nan, math.nan, math.nan, 0
    est = float(stat([g.mean(axis=1) for g in groups]))
    n_min = min(g.shape[1] for g in groups)
    if n_min < 2:
        return est, math.nan, math.nan, n_min
    sizes = [g.shape[1] ** g.shape[1] for g in groups]
    exact = math.prod(sizes) <= EXACT_MAX
    if exact:  # every resample once: the bootstrap distribution itself, no Monte Carlo error
        which = np.unravel_index(np.arange(math.prod(sizes)), sizes)  # per group, its resample of each row
        draws = [np.array(list(itertools.product(range(g.shape[1]), repeat=g.shape[1])))[w]
                 for g, w in zip(groups, which)]
    else:
        rng = rng_for(key)
        draws = [rng.integers(0, g.shape[1], size=(n_boot, g.shape[1])) for g in groups]
    reps = [g[:, idx].mean(axis=2).T for g, idx in zip(groups, draws)]  # [R, V]: means of the resampled columns
    with np.errstate(all="ignore"):
        b = np.asarray(stat(reps), dtype=np.float64)
    b = b[np.isfinite(b)]
    if b.size < 2:
        return est, math.nan, math.nan, n_min
    se = float(np.std(b, ddof=0 if exact else 1)) * math.sqrt(n_min / (n_min - 1))
    half = t_quantile(n_min - 1, level) * se
    return est, est - half, est + half, n_min


def p_value(est: float, lo: float, hi: float, n_min: int, level: float = LEVEL) -> float:
    """Two-sided p of "the statistic is 0" from its t interval est +- t_q(n-1) se: P(|T| >= |est| / se),
    T Student's with n_min - 1 degrees of freedom; NaN without an interval."""
    if n_min < 2 or not all(np.isfinite(x) for x in (est, lo, hi)):
        return math.nan
    se = (hi - lo) / 2 / t_quantile(n_min - 1, level)
    if se <= 0:
        return 0.0 if est != 0 else 1.0
    return 1.0 - t_cdf_two_sided(abs(est) / se, n_min - 1)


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


def mean_ci(values, key: str, n_boot: int = N_BOOT, level: float = LEVEL):
    """(mean, lo, hi) of one sample; lo = hi = NaN for fewer than 2 values."""
    v = np.asarray(values, dtype=np.float64).reshape(1, -1)
    est, lo, hi, _ = bootstrap([v], lambda ms: ms[0][..., 0], key, n_boot, level)
    return est, lo, hi


def paired_difference(a, b, key: str, n_boot: int = N_BOOT, level: float = LEVEL):
    """(mean of a - b, lo, hi, n) for two samples paired by position (by seed)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError("paired samples need the same 1-D shape")
    return bootstrap([np.stack([a, b])], lambda ms: ms[0][..., 0] - ms[0][..., 1], key, n_boot, level)


def bound(censored, signs) -> str:
    """'=' exact, '>' a lower bound, '<' an upper bound, '?' unbounded: the
    statistic's bound when variant i has censored values (censored[i]) and the
    statistic is nondecreasing (signs[i] = +1), nonincreasing (-1) or neither
    (0) in that variant's values."""
    dirs = {{1: ">", -1: "<"}.get(s, "?") for c, s in zip(censored, signs) if c}
    return "=" if not dirs else dirs.pop() if len(dirs) == 1 else "?"


def verdict(est: float, lo: float, hi: float, bnd: str, expect: int, n_min: int) -> tuple[str, str]:
    """(verdict, why) for the claim sign(statistic) == expect (+1 or -1)."""
    if not np.isfinite(est):
        return NOT_RESOLVED, "no data"
    if n_min < 2:
        return NOT_RESOLVED, ANECDOTE
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return NOT_RESOLVED, "no interval"
    if bnd != "=":  # a censored seed moves the estimate and widens the spread by unknown amounts
        return NOT_RESOLVED, "censored seeds: only a bound is known"
    if lo > 0 or hi < 0:
        return (SUPPORTED, "interval excludes zero") if (lo > 0) == (expect > 0) else \
            (CONTRADICTED, "interval excludes zero, opposite sign")
    return NOT_RESOLVED, "interval spans zero"


def combine(verdicts) -> tuple[str, str]:
    """A claim made of several comparisons ("best of all"): supported if every
    part is, contradicted if any part is, else not resolved (the first reason)."""
    verdicts = list(verdicts)
    if not verdicts:
        return NOT_RESOLVED, "no data"
    if all(v == SUPPORTED for v, _ in verdicts):
        return SUPPORTED, "every comparison excludes zero"
    bad = [w for v, w in verdicts if v == CONTRADICTED]
    if bad:
        return CONTRADICTED, bad[0]
    return NOT_RESOLVED, next(w for v, w in verdicts if v != SUPPORTED)
