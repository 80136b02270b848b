"""Every final policy's gait on one terrain, in one table (`ecim_ref.gait`'s figures, summarised).

    python scripts/gait_table.py evidence [--terrain flat] [--command 1,0,0]

For each run folder RESULTS/runs/<variant>/<terrain>/seed<k> with a policy.pt: the deterministic
policy walks one robot at the command in clean conditions (1 s settling, 6 s measured, seed 0),
and a row gives what `python -m ecim_ref gait` measures, reduced to one number per property:
base height; mean |HAA| over the four hips (the sprawl); stance width (mean |y| of the feet in
contact, left minus right, front and hind averaged); lateral asymmetry (|y_LF + y_RF| +
|y_LH + y_RH|: 0 for a stance symmetric about the base); mean slip of the feet in contact; the
most touch-downs per second of any foot (a shuffling foot); and the trot's diagonal contact
correlations (LF-RH, RF-LH: +1 a clean trot; "—" where a foot never changed contact, so the
correlation is undefined; the means are over the runs where it is defined).
"""
import argparse
import sys
from pathlib import Path

import numpy as np

from ecim_ref import gait as G
from ecim_ref.config import VARIANTS


def summary(row: dict) -> dict:
    L, c = row["legs"], row["contact_correlation"]
    return dict(height=row["base_height"], haa=np.mean([abs(L[k]["haa"]) for k in L]),
                width=(L["LF"]["y"] - L["RF"]["y"] + L["LH"]["y"] - L["RH"]["y"]) / 2,
                asym=abs(L["LF"]["y"] + L["RF"]["y"]) + abs(L["LH"]["y"] + L["RH"]["y"]),
                slip=np.mean([L[k]["slip"] for k in L]), td=max(L[k]["touchdowns_per_s"] for k in L),
                diag1=c["LF-RH"], diag2=c["RF-LH"])


COLS = (("height", "base height [m]", "{:.3f}"), ("haa", "mean abs HAA [rad]", "{:.2f}"),
        ("width", "stance width [m]", "{:.2f}"), ("asym", "lateral asymmetry [m]", "{:.2f}"),
        ("slip", "mean slip [m/s]", "{:.2f}"), ("td", "most touch-downs/s", "{:.1f}"),
        ("diag1", "LF-RH", "{:+.2f}"), ("diag2", "RF-LH", "{:+.2f}"))


def _cell(fmt: str, x: float) -> str:
    return "—" if np.isnan(x) else fmt.format(x)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path)
    p.add_argument("--terrain", default="flat")
    p.add_argument("--command", default="1,0,0")
    a = p.parse_args(argv)
    from ecim_ref.env import AnymalEnv
    from ecim_ref.evaluate import load_policy
    from ecim_ref.video import env_config_of
    command = G._command(a.command)
    rows = []
    for v in VARIANTS:
        for run in sorted((a.results / "runs" / v / a.terrain).glob("seed*/policy.pt")):
            ac, cfg = load_policy(run)
            env = AnymalEnv(a.terrain, 1, seed=0, nthread=1, cfg=env_config_of(cfg))
            rows.append((v, run.parent.name, summary(G.measure(ac, env, [command], 6.0, 1.0)[0])))
    if not rows:
        print(f"error: no runs/<variant>/{a.terrain}/seed*/policy.pt under {a.results}", file=sys.stderr)
        return 2
    print(f"Gaits at the command {command} on {a.terrain} (`python scripts/gait_table.py {a.results} "
          f"--terrain {a.terrain} --command {a.command}`)\n")
    print("| run | " + " | ".join(c[1] for c in COLS) + " |")
    print("|---|" + "---|" * len(COLS))
    for v, seed, s in rows:
        print(f"| {v} {seed} | " + " | ".join(_cell(f, s[k]) for k, _, f in COLS) + " |")
    for v in dict.fromkeys(r[0] for r in rows):
        m = {k: np.nanmean([s[k] for w, _, s in rows if w == v]) for k, _, _ in COLS}
        n = sum(r[0] == v for r in rows)
        print(f"| **{v}, mean of {n}** | " + " | ".join(_cell(f, m[k]) for k, _, f in COLS) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
