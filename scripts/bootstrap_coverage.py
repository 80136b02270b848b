"""How often the report's percentile bootstrap (stats.bootstrap) calls a zero effect resolved.

    python scripts/bootstrap_coverage.py [TRIALS]

Draws n paired differences from N(0, 1) (no true effect), asks stats.bootstrap for the 95 %
interval of their mean, and counts the intervals that exclude zero: a calibrated interval
would do so 5 % of the time. Small seed counts are where the percentile bootstrap fails.
"""
import sys

import numpy as np

from ecim_ref import stats as S

trials = int(sys.argv[1]) if len(sys.argv) > 1 else 400
rng = np.random.default_rng(0)
for n in (2, 3, 5, 10):
    hits = 0
    for t in range(trials):
        d = rng.normal(size=n)
        _, lo, hi, _ = S.bootstrap([np.stack([d, np.zeros(n)])], lambda ms: ms[0][..., 0] - ms[0][..., 1],
                                   f"coverage{n}_{t}", 1000)
        hits += bool(lo > 0 or hi < 0)
    print(f"{n} seeds: a zero effect is called resolved in {100 * hits / trials:.1f} % of {trials} trials "
          "(nominal 5 %)")
