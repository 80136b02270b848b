"""The report's statement of its statistical rules, and the table that sets Table 2's paired
intervals beside the unpaired ones.

Paper section
-------------
None: the paper gives no uncertainty (Secs. 4.3-4.4). These are the rules by which `stats.py`,
`analysis.py` and `report_claims.py` turn our seeds into intervals and verdicts, in the words the
report prints under "Runs and definitions", each under its name.

What we chose
-------------
* One bullet per rule, named as the code's docstrings name it: the interval over seeds,
  Satterthwaite df, the single %-change estimator, one scale per size ("no common scale"), the
  verdict categories, the quantisation rule, the censoring rule, the combined-claim p rule, p and
  Holm's adjustment, R* and the two-pairs rule, and what a seed pair shares.
* Figures that depend on the runs (the evaluation spacing, the pairs' correlation) are computed
  here from the analysis, never written in by hand.

References
----------
B. L. Welch, "The generalization of Student's problem when several different population variances
are involved", Biometrika 34, 1947; F. E. Satterthwaite, "An approximate distribution of estimates
of variance components", Biometrics Bulletin 2, 1946; S. Holm, "A simple sequentially rejective
multiple test procedure", Scand. J. Statist. 6, 1979; R. L. Berger, "Multiparameter hypothesis
testing and acceptance sampling", Technometrics 24, 1982 (the intersection-union test).
"""
from __future__ import annotations

import numpy as np

from . import analysis as A
from . import stats as S


def spacing_text(a: A.Analysis) -> str:
    """The evaluation spacing of Steps-to-R* on the report's terrains, e.g. '50 iterations'."""
    q = sorted({v for (t, k), v in a.quantum.items() if k == "steps_to_r_star" and v > 0})
    return " or ".join(f"{v:g}" for v in q) + " iterations" if q else "one evaluation interval"


def definitions(a: A.Analysis) -> list[str]:
    """The bullets of the report's definitions that state its statistical rules, each by its name."""
    return [
        "* **Interval over seeds.** `mean [95 % interval]`: estimate +- t_df x se. se: each terrain's seeds are "
        f"resampled on their own (every resample where there are at most {S.EXACT_MAX:,}, n^n for n seeds, 27 for "
        f"three; else {a.n_boot} seeded random ones), the variant pairs of a seed together, and the variances "
        "of the statistic so found (times n / (n - 1)) are summed over the terrains. On one terrain df = n - 1, "
        f"the paired t interval. `(1 seed)`: an anecdote, no interval; `{A.NA}` = no data.",
        "* **Satterthwaite df.** Over several terrains df = (sum_t v_t)^2 / sum_t (v_t^2 / (n_t - 1)), v_t a "
        "terrain's variance component (Welch-Satterthwaite; between the fewest seeds' n - 1 and sum_t (n_t - 1)), "
        "not the fewest seeds' n - 1, which gave six terrains of three pairs 2 df and rejected a zero effect in "
        "well under 1 % of simulated trials instead of 5 % (`python scripts/terrain_coverage.py`). The claims "
        "table gives each claim's df.",
        "* **One %-change estimator.** Every % change (Table 2, the claims, Sec. 4.4.1's and the ablations' "
        "averages) is 100 (mean of the variant - mean of its reference) / |mean of the reference| over the "
        "seeds both have, its interval from the bootstrap of that ratio (each resample recomputes the "
        "reference's mean too). Table 2's groups average it over their terrains; Sec. 4.4's averages take it "
        "of the means over the terrains, as the paper's text does.",
        "* **One scale per size (\"no common scale\").** A size is set against the paper's only on a common "
        "scale: % of the reference variant (PPO; ECIM for an ablation). Our pitch, acceleration and torque "
        "levels are not the paper's, nor is our iteration (1024 robots against 2048) or our R*, so no absolute "
        "difference is compared; Steps-to-R* is also shown in samples (the paper's iterations x 2048 x 24). A "
        "claim of an order alone (\"strongest AG\", \"lowest Std\") has no size; where there is no common scale "
        "the table says \"no common scale\". A per-terrain reward claim takes its group's Table 2 figure (a "
        "range: any of it).",
        "* **Verdicts.** **supported**: the interval excludes zero on the paper's side and holds the paper's "
        "size (for a claim of an order, excludes zero on its side); **direction only**: it excludes zero on "
        "the paper's side but also the paper's size (or no common scale); **size excluded**: it holds zero but "
        "excludes the paper's size; **contradicted**: it excludes zero on the other side; **open**: it holds "
        "zero and the paper's size, or censoring leaves only a bound; **not testable**: one seed, no data, no "
        "interval, or a variant the claim names has no value.",
        f"* **Quantisation rule.** Steps-to-R* is known only at the evaluations, every {spacing_text(a)}: a "
        "seed's true value lies in (x - spacing, x]. Its intervals are widened by the most that shifting a "
        "variant's mean by one spacing moves the statistic, and no seed is taken as more certain than a "
        "uniform error over one spacing (variance spacing^2 / 12), so equal values give no zero-width "
        "interval and a constant difference no p = 0.",
        "* **Censoring rule.** A seed that never reaches R* enters at its censoring point, a lower bound; any "
        "censored value leaves a verdict open, even a bound that points the harmless way: a larger true value "
        "moves the estimate the harmless way but widens the spread, so the interval's far edge can cross zero.",
        "* **Combined-claim p rule.** A claim over several comparisons (\"strongest AG\", \"lowest Std\") is "
        "supported only if every comparison is, with p the largest of theirs (an intersection-union test); it "
        "is contradicted if any one is, with p the smallest of the contradicting ones times the number of "
        "comparisons (Bonferroni); not testable while a variant it names has no value.",
        "* **p and Holm.** p is that of the hypothesis the verdict rejects (zero; the paper's size for size "
        "excluded; the larger of both for direction only), from the interval's t; Holm's step-down adjusts "
        "the p over all claims, and a verdict whose adjusted p is not below 0.05 becomes open after it.",
        "* **R\\* and the two-pairs rule.** R* takes only the variants with at least "
        f"{A.MIN_SEEDS_ACROSS} seeds on the terrain (when some has so many), as every figure over several "
        "terrains takes only terrains with that many seed pairs: a one-seed anecdote moves neither.",
        "* **Seed pairs share the seed but nothing else that makes them alike**: a pair is two separate runs "
        "whose only common input is the seed number, so pairing gains nothing when their values are not "
        "alike (the correlation below, after each terrain's means are removed); Table 2's overall row is also "
        "given unpaired.",
    ]


def pairing_table(t2: list[dict]) -> list[str]:
    """Markdown lines: Table 2's overall row, the paired interval beside the unpaired one and the pairs'
    correlation once the terrain means are removed."""
    rows = [r for r in t2 if r["group"] == "overall"]
    if not rows or not any(np.isfinite(r["ci_lo"]) for r in rows):
        return []
    f = "{:+.1f}"
    L = ["Table 2's overall row, paired by seed (as above) and unpaired (each variant's seeds resampled on "
         "their own), with the correlation of ECIM's and PPO's values over the seed pairs after each terrain's "
         "means are removed:", "",
         "| Metric | Overall | Paired interval (df) | Unpaired interval (df) | Pair correlation |", "|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['metric'].removesuffix(' (%)')} | {A.fmt(r['ours'], f)} % | "
                 f"[{A.fmt(r['ci_lo'], f)}, {A.fmt(r['ci_hi'], f)}] ({A.fmt(r['df'], '{:.1f}')}) | "
                 f"[{A.fmt(r['ci_lo_unpaired'], f)}, {A.fmt(r['ci_hi_unpaired'], f)}] "
                 f"({A.fmt(r['df_unpaired'], '{:.1f}')}) | {A.fmt(r['pair_correlation'], '{:+.2f}')} |")
    return L + [""]
