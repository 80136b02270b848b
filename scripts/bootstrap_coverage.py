"""How often a 95 % interval over seeds calls a zero effect resolved: the report's (stats.bootstrap)
against the plain percentile bootstrap it replaced.

    python scripts/bootstrap_coverage.py [TRIALS]

Draws n paired differences from N(0, 1) (no true effect) and counts the intervals of their mean
that exclude zero; a calibrated 95 % interval does so in 5 % of trials. The percentile interval
(the 2.5th and 97.5th percentiles of the resampled means) is computed here from its own
resamples; at 2-3 seeds its replicates cannot leave the sample's [min, max], hence its failure.
"""
import sys

import numpy as np

from ecim_ref.evidence import stats as S

trials = int(sys.argv[1]) if len(sys.argv) > 1 else 400
rng = np.random.default_rng(0)
print("| seeds | report's t interval (bootstrap se) | percentile bootstrap |\n|---|---|---|")
for n in (2, 3, 5, 10):
    ours = pct = 0
    for t in range(trials):
        d = rng.normal(size=n)
        _, lo, hi, _ = S.paired_difference(d, np.zeros(n), f"coverage{n}_{t}", 2000)
        ours += bool(lo > 0 or hi < 0)
        means = d[S.rng_for(f"percentile{n}_{t}").integers(0, n, size=(2000, n))].mean(axis=1)
        plo, phi = np.percentile(means, [2.5, 97.5])
        pct += bool(plo > 0 or phi < 0)
    print(f"| {n} | {100 * ours / trials:.1f} % | {100 * pct / trials:.1f} % |")
print(f"\n% of {trials} zero-effect trials whose 95 % interval excludes zero (nominal 5 %)")
