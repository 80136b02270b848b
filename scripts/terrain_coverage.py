"""Coverage and power of the report's interval over several terrains (Table 2's overall % change),
by simulation from the committed runs' own levels and spreads.

    python scripts/terrain_coverage.py [EVIDENCE_DIR] [TRIALS]

For each Table 2 metric, each of the paper's terrains t gets PPO's mean m_t and the two variants' seed
standard deviations s_E,t and s_P,t of EVIDENCE_DIR's finished runs; a trial draws, per terrain, as
many seed pairs as the runs have (independent normals: the pairs share the seed and nothing else),
ECIM's mean being m_t (no effect) or m_t (1 + paper / 100) (the paper's overall % change). Each trial's
interval is the report's (`stats.bootstrap` of `analysis.stat_pct`: se from each terrain's resamples)
with four choices of degrees of freedom: n_min - 1 (the rule before), Satterthwaite (the report's),
sum(n_t - 1) (a fixed-effect model's residual df, which assumes one variance for all terrains) and
Satterthwaite's formula with unbiased estimates of the components' squares (each v_t^2 has expectation
v_t^2 (1 + 2 / k_t) at k_t degrees of freedom, which biases Satterthwaite's df low);
and, for the report's df, with PPO's mean held fixed in the resamples (the paired difference over
PPO's mean, the other % estimator); and Satterthwaite's df with jackknife variance components in place
of the bootstrap's, and with the delta method's (Cochran's ratio-estimator variance, no resampling); and Satterthwaite's components with a parametric-bootstrap quantile in place of
t_df (the quantile of |Z| / sqrt(sum_t v_t chi^2_k / k / sum_t v_t) when the estimated components are
taken as the truth: Krishnamoorthy, Lu and Mathew's parametric bootstrap for unequal variances,
Comput. Stat. Data Anal. 2007). Printed: the % of trials whose 95 % interval covers the true value (nominal 95 %)
and, under the paper's effect, the % that exclude zero (the power). Then the same df rules in the ideal
case: a linear statistic whose terrain components are exact normal-theory variance estimates
(v_t chi^2_k / k, k = n_t - 1), with the runs' relative components v_t, so that what is left of a
rule's error is its own.
"""
import sys

import numpy as np

from ecim_ref.config import PAPER_TERRAINS
from ecim_ref.evidence import analysis as A
from ecim_ref.evidence import stats as S
from ecim_ref.evidence.paper_tables import TABLE2
from ecim_ref.evidence.report_runs import load_runs

root = sys.argv[1] if len(sys.argv) > 1 else "evidence"
trials = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
a = A.analyse([r for r in load_runs(root) if r.finished])
rng = np.random.default_rng(0)
rng_ideal = np.random.default_rng(1)  # its own stream: the simulation's rows draw what they drew without it
rng_pb = np.random.default_rng(2)  # the parametric bootstrap's, likewise
PB_DRAWS = 4000


def pb_quantile(v, k, level=0.95):
    """The level quantile of |Z| sqrt(sum v / sum v chi^2_k / k), the components v taken as the truth."""
    vs = v * rng_pb.chisquare(k, (PB_DRAWS, len(v))) / k
    return float(np.quantile(np.abs(rng_pb.standard_normal(PB_DRAWS)) * np.sqrt(v.sum() / vs.sum(axis=1)), level))


def fixed_denominator(ref):
    """stat_pct with PPO's mean on each terrain held at `ref` (the paired difference over PPO's mean)."""
    def stat(ms):
        d = np.stack([m[..., 0] - m[..., 1] for m in ms], axis=-1)
        return np.mean(100.0 * d / np.abs(ref), axis=-1)
    return stat


def jackknife(groups, stat):
    """(estimate, se, Satterthwaite df) with each terrain's variance component from the jackknife over
    its seeds, (n - 1) / n sum (theta_(i) - mean)^2, instead of the bootstrap's."""
    means = [g.mean(axis=1) for g in groups]
    v = []
    for j, g in enumerate(groups):
        n = g.shape[1]
        th = np.array([float(stat([np.delete(g, i, axis=1).mean(axis=1) if jj == j else m
                                   for jj, m in enumerate(means)])) for i in range(n)])
        v.append((n - 1) / n * np.sum((th - th.mean()) ** 2))
    return float(stat(means)), float(np.sqrt(np.sum(v))), S.satterthwaite(v, [g.shape[1] - 1 for g in groups])


def linearised(groups):
    """(estimate, se, Satterthwaite df) with each terrain's component the delta method's (Cochran's
    ratio-estimator variance): var(100 (E_s - R P_s) / |P-bar|) / n over its seeds, R = E-bar / P-bar,
    divided by the number of terrains squared; no resampling, so no resample's extreme ratio in it."""
    v, k = [], []
    for g in groups:
        e, p = g[0], g[1]
        z = 100.0 * (e - e.mean() / p.mean() * p) / abs(p.mean())
        v.append(np.var(z, ddof=1) / len(z) / len(groups) ** 2)
        k.append(len(z) - 1)
    return float(A.stat_pct([g.mean(axis=1) for g in groups])), float(np.sqrt(np.sum(v))), S.satterthwaite(v, k)


def ideal(levels, trials):
    """Coverage (%) of each df rule when terrain t's variance component is v_t chi^2_k / k exactly and
    the statistic is linear (no bootstrap, no ratio): the rule's own error at these components."""
    v = np.array([(se_ ** 2 + sp ** 2) / (n * m * m) for m, se_, sp, n in levels])
    k = np.array([n - 1 for *_, n in levels], dtype=float)
    vh = v * rng_ideal.chisquare(k, (trials, len(v))) / k
    t = np.abs(rng_ideal.standard_normal(trials)) * np.sqrt(v.sum() / vh.sum(axis=1))
    rules = {"Satterthwaite": vh.sum(1) ** 2 / (vh ** 2 / k).sum(1),
             "sum(n_t - 1)": np.full(trials, k.sum()),
             "Satterthwaite from unbiased squares": np.clip(vh.sum(1) ** 2 / (vh ** 2 / (k + 2)).sum(1) - 2,
                                                            k.min(), k.sum()),
             "Satterthwaite, true components": np.full(trials, v.sum() ** 2 / np.sum(v ** 2 / k))}
    out = {name: 100 * np.mean([S.t_cdf_two_sided(x, d) <= 0.95 for x, d in zip(t, df)])
           for name, df in rules.items()}
    out["parametric bootstrap"] = 100 * np.mean([x <= pb_quantile(w, k) for x, w in zip(t, vh)])
    return out


def one(levels, effect):
    """Whether each interval covers the truth and excludes zero, for one trial."""
    groups = [np.stack([rng.normal(m * (1 + effect / 100), se_, n), rng.normal(m, sp, n)])
              for m, se_, sp, n in levels]
    iv = S.bootstrap(groups, A.stat_pct, "sim", 2000)
    fixed = S.bootstrap(groups, fixed_denominator(np.array([g[1].mean() for g in groups])), "sim", 2000)
    n = [g.shape[1] for g in groups]
    # the df from unbiased estimates of the components' squares (v_t^2 k / (k + 2), k = n_t - 1):
    # (sum v)^2 / sum(v_t^2 / (k_t + 2)) - 2, within [min k, sum k]
    v = np.array([S.bootstrap([g], A.stat_pct, "sim1", 2000)["se"] ** 2 for g in groups]) / len(groups) ** 2
    k = np.array(n, dtype=float) - 1
    unbiased = float(np.clip(v.sum() ** 2 / np.sum(v ** 2 / (k + 2)) - 2, k.min(), k.sum()))
    pb_half = pb_quantile(v, k) * np.sqrt(v.sum())
    est, se, df_j = jackknife(groups, A.stat_pct)
    jack = dict(estimate=est, se=se, df=df_j)
    est, se, df_l = linearised(groups)
    lin = dict(estimate=est, se=se, df=df_l)
    out = {}
    for name, df, r in (("n_min - 1", min(n) - 1, iv), ("Satterthwaite", iv["df"], iv),
                        ("Satterthwaite, jackknife components", df_j, jack),
                        ("Satterthwaite, delta-method components", df_l, lin),
                        ("sum(n_t - 1)", sum(n) - len(n), iv),
                        ("Satterthwaite from unbiased squares", unbiased, iv), ("Satterthwaite, PPO's mean fixed",
                                                                 fixed["df"], fixed)):
        half = S.t_quantile(df) * r["se"]
        lo, hi = r["estimate"] - half, r["estimate"] + half
        out[name] = (lo <= effect <= hi, lo > 0 or hi < 0)
    lo, hi = iv["estimate"] - pb_half, iv["estimate"] + pb_half
    out["Satterthwaite's components, parametric-bootstrap quantile"] = (lo <= effect <= hi, lo > 0 or hi < 0)
    return out


print(f"{trials} trials per row; terrains and seed pairs as in {root}'s finished runs\n")
print("| metric | effect | df rule | covers the truth | excludes zero |\n|---|---|---|---|---|")
ideals = []
for key, label, pkey in A.TABLE2_ROWS[:4]:
    levels = []
    for t in PAPER_TERRAINS:
        X, _, seeds = A.paired(a, ("ecim", "ppo"), t, key)
        if len(seeds) > 1:
            levels.append((X[1].mean(), X[0].std(ddof=1), X[1].std(ddof=1), len(seeds)))
    for effect in (0.0, float(TABLE2[pkey]["overall"])):
        hits = [one(levels, effect) for _ in range(trials)]
        for name in hits[0]:
            cover = 100 * np.mean([h[name][0] for h in hits])
            excl = 100 * np.mean([h[name][1] for h in hits])
            print(f"| {label[:-4]} | {effect:+.1f} % | {name} | {cover:.1f} % | {excl:.1f} % |")
    ideals.append((label[:-4], ideal(levels, 5 * trials)))
print(f"\n{len(levels)} terrains; 95 % intervals; a coverage's Monte Carlo se is about "
      f"{100 * np.sqrt(0.95 * 0.05 / trials):.1f} points")
print(f"\nThe ideal case ({5 * trials} trials a metric):\n\n| metric | df rule | covers the truth |\n|---|---|---|")
for label, cov in ideals:
    for name, c in cov.items():
        print(f"| {label} | {name} | {c:.1f} % |")
