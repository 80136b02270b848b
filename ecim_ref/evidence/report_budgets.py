"""Each budget as its own set, side by side: every claim's verdict per budget, and ECIM - PPO over samples.

Paper section: Sec. 4.1 (2048 robots x 2000 iterations, evaluated every 50), Secs. 4.3-4.4 (the claims).

What this module does, and why
------------------------------
* A budget's runs are a set of their own, analysed and reported alone (`report.build_report` on that set's
  folder): no cell, interval or R* pools runs of two budgets. This module only sets the sets' results
  beside each other.
* `verdict_rows`: the claims' rows of each set (their tables/claims.csv), aligned claim by claim: our
  interval and the verdict at each budget. The claims are the same list at every budget (`report.claims`),
  so a claim a set cannot test is "not testable" there.
* `over_samples`: ECIM - PPO in evaluation reward on one terrain at every evaluation, paired by seed (the
  seeds both have at that evaluation; partial runs count up to their last one), with the report's 95 %
  intervals (`stats.bootstrap` of `analysis.stat_diff`, and of `analysis.stat_pct`, the one %-change
  estimator), against env steps: both budgets on one axis, which shows whether the gap opens
  with samples. Each set's ECIM runs are named by their weights (`report_shares.weights_label`).
* `section`: the Markdown that publish puts in evidence/REPORT.md.

References
----------
Gong et al., ECIM paper, Secs. 4.1, 4.3-4.4 (arXiv 2512.06486).
"""
from __future__ import annotations

import math

import numpy as np

from . import analysis as A
from . import paper_tables as PT
from . import stats as S
from .report_shares import weights_label

NONE = "—"


def verdict_rows(claims: dict) -> list[dict]:
    """claims: set name -> that set's claims.csv rows (the same claims in the same order at every budget).
    One row a claim: its text and, per set, `ours (set)` and `verdict (set)`."""
    names = list(claims)
    texts = [c["claim"] for c in claims[names[0]]]
    for n in names[1:]:
        if [c["claim"] for c in claims[n]] != texts:
            raise ValueError(f"the claims of set {n!r} are not those of set {names[0]!r}")
    rows = []
    for i, text in enumerate(texts):
        row = {"claim": text, "paper": claims[names[0]][i]["paper"]}
        for n in names:
            row[f"ours ({n})"] = claims[n][i]["ours"]
            row[f"verdict ({n})"] = claims[n][i]["verdict"]
        rows.append(row)
    return rows


def over_samples(sets: dict, terrain: str = "flat", n_boot: int = S.N_BOOT) -> list[dict]:
    """sets: set name -> its runs (report_runs.Run). One row per set and evaluation iteration at which ECIM
    and PPO share at least one seed: env steps, the pairs, ECIM - PPO [95 % interval] in evaluation reward
    and as a % of PPO's mean there, and ECIM's weights."""
    rows = []
    for name, runs in sets.items():
        by = {(r.variant, r.seed): r for r in runs if r.terrain == terrain and r.variant in ("ppo", "ecim")}
        seeds = sorted(s for v, s in by if v == "ecim" and ("ppo", s) in by)
        if not seeds:
            continue
        weights = sorted({weights_label(by["ecim", s].config) for s in seeds})
        at = {}  # iteration -> [(seed, env steps, ecim reward, ppo reward)]
        for s in seeds:
            e, p = by["ecim", s], by["ppo", s]
            pr = dict(zip(p.ev("iteration"), zip(p.ev("env_steps"), p.ev("reward"))))
            for it, steps, rew in zip(e.ev("iteration"), e.ev("env_steps"), e.ev("reward")):
                if it in pr and np.isfinite(rew) and np.isfinite(pr[it][1]):
                    if steps != pr[it][0]:
                        raise ValueError(f"{name}: ECIM and PPO seed {s} differ in env steps at iteration {it:g}")
                    at.setdefault(it, []).append((s, steps, rew, pr[it][1]))
        for it in sorted(at):
            pairs = at[it]
            X = np.array([[q[2] for q in pairs], [q[3] for q in pairs]])  # [ECIM, PPO] x seeds
            key = f"over_samples/{name}/{terrain}/{it:g}"
            d = S.bootstrap([X], A.stat_diff, key, n_boot)
            p = S.bootstrap([X], A.stat_pct, key, n_boot)  # the report's one %-change estimator
            rows.append(dict(set=name, terrain=terrain, iteration=int(it), env_steps=int(pairs[0][1]),
                             seeds=" ".join(str(q[0]) for q in pairs), pairs=len(pairs),
                             ecim=float(X[0].mean()), ppo=float(X[1].mean()), difference=d["estimate"],
                             ci_lo=d["lo"], ci_hi=d["hi"], pct=p["estimate"], pct_lo=p["lo"], pct_hi=p["hi"],
                             ecim_weights="; ".join(weights)))
    return rows


def figure(rows: list[dict]) -> bytes | None:
    """ECIM - PPO (% of PPO) against env steps, one line and interval band per set; None without rows."""
    if not rows:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .report_figures import _png
    fig, ax = plt.subplots(figsize=(7, 4))
    for name in dict.fromkeys(r["set"] for r in rows):
        mine = [r for r in rows if r["set"] == name]
        x = np.array([r["env_steps"] for r in mine], float)
        y, lo, hi = (np.array([r[k] for r in mine], float) for k in ("pct", "pct_lo", "pct_hi"))
        line, = ax.plot(x, y, marker=".", label=f"{name} (ECIM: {mine[0]['ecim_weights']})")
        ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.axhline(0.0, color="black", linewidth=0.8)
    if rows[0]["terrain"] == "flat":  # Table 2's simple group is flat ground alone
        ax.axhline(float(PT.TABLE2["reward"]["simple"]), color="grey", linestyle=":", linewidth=0.8,
                   label=f"the paper's final change on flat ground ({PT.TABLE2['reward']['simple']} %)")
    paper = math.prod(A.PAPER_RUN)
    ax.axvline(paper, color="grey", linestyle="--", linewidth=0.8, label="the paper's samples a run")
    ax.set(title=f"ECIM - PPO on {A.TERRAIN_LABEL[rows[0]['terrain']]}, paired by seed (95 % interval)",
           xlabel="environment steps", ylabel="evaluation reward, % of PPO")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    out = _png(fig)
    plt.close(fig)
    return out


def _fmt(x: float, f: str = "{:+.1f}") -> str:
    return f.format(x) if np.isfinite(x) else NONE


def section(status: dict, vrows: list[dict], orows: list[dict], figure_name: str | None) -> list[str]:
    """The report's "Each budget beside the other" section. status: set name -> a line on its runs
    (finished and partial); vrows, orows: `verdict_rows` (empty when only one set has finished runs) and
    `over_samples`."""
    L = ["## Each budget beside the other", "",
         "Each budget's runs are a set of their own, analysed alone; nothing below pools two budgets. "
         "ECIM's runs of each set are named by their weights.", ""]
    L += [f"* **{n}**: {text}" for n, text in status.items()] + [""]
    if "paper" in status:
        L += ["The paper set follows the text's 2048 robots x 24 steps an iteration (Sec. 4.1), 2000 iterations: "
              "98.3M samples a run. Table 1's batch size of 98304 would be 4096 robots x 24 steps "
              "(PAPER_NOTES.md, the section on Table 1's batch of 98304). So its Steps-to-R* in iterations are the paper's "
              "own units, number for number; an iteration of the standard set is 1024 robots, half the paper's.", ""]
    names = list(status)
    if vrows:
        L += ["Each claim at each budget (ours [95 % interval]: verdict), the rules of \"Paper claim vs "
              "measured\":", ""]
        head = ["Claim", "Paper"] + [n for n in names if f"verdict ({n})" in vrows[0]]
        L += ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
        for r in vrows:
            L.append(f"| {r['claim']} | {r['paper']} | " + " | ".join(
                f"{r[f'ours ({n})']}: {r[f'verdict ({n})']}" for n in head[2:]) + " |")
        L.append("")
    else:
        L += ["The claims at the paper's budget: not yet, no set but one has finished runs.", ""]
    if orows:
        terrain = A.TERRAIN_LABEL[orows[0]["terrain"]]
        L += [f"ECIM - PPO in evaluation reward on {terrain} at every evaluation, paired by seed, over env "
              "steps (tables/over_samples.csv); the last evaluation of each set:", "",
              "| Set | ECIM's weights | Iteration | Env steps | Pairs | ECIM - PPO [95 % interval] | % of PPO |",
              "|---|---|---|---|---|---|---|"]
        for n in dict.fromkeys(r["set"] for r in orows):
            r = [x for x in orows if x["set"] == n][-1]
            iv = f"{_fmt(r['difference'], '{:+.3f}')}" + (
                f" [{_fmt(r['ci_lo'], '{:+.3f}')}, {_fmt(r['ci_hi'], '{:+.3f}')}]" if r["pairs"] >= 2
                else f" ({S.ANECDOTE})")
            pct = _fmt(r["pct"]) + (f" [{_fmt(r['pct_lo'])}, {_fmt(r['pct_hi'])}]" if r["pairs"] >= 2 else "")
            L.append(f"| {n} | {r['ecim_weights']} | {r['iteration']} | {r['env_steps']:,} | {r['pairs']} | "
                     f"{iv} | {pct} |")
        L.append("")
        if figure_name:
            L += [f"![{figure_name}](figures/{figure_name})", ""]
    else:
        L += ["ECIM - PPO over samples: no set has an ECIM and a PPO run of one seed yet.", ""]
    return L
