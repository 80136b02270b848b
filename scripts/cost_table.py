"""What a training iteration costs, from the committed runs' own timing.csv, and what the plan left costs.

    python scripts/cost_table.py evidence [--also ROOT ...] [--json FILE] [--terrain-factor T=F ...]

Per (terrain, variant): the runs, the median over all their iterations of the collection, learning
and whole-iteration (collection + learning) seconds, and each variant's ratio to PPO on the same
terrain (a ratio of medians; evaluations every 50 iterations are counted apart). Then the plan's
remaining runs (`reproduce --standard`, the evidence plan): each one's estimated hours =
iterations x the median iteration of its (terrain, variant), plus its evaluations. A (terrain,
variant) with no run takes PPO's collection and learning on that terrain, each times the variant's
median ratio to PPO over the terrains where both ran (an ablation with no run: ECIM's); a terrain
with no run at all takes rough's learning and rough's collection times its `--terrain-factor` (the
terrain's cost of a policy step relative to rough, as `python -m ecim_ref bench env` measures it).
`--also ROOT` adds the timing.csv of ROOT/runs/... (a run set apart from the plan, e.g. one made
with another MuJoCo build) to the measurements; only `evidence`'s runs count as done, and a
`--terrain-factor` given for a terrain with no run in `evidence` takes precedence over an `--also`
measurement of it (the factor then scales that rough run to the build in use). Last, the
finished runs of `evidence` (those with policy.pt): their hours of training (collection, learning
and evaluation seconds of timing.csv), in all and per torch CPU level.

Absolute seconds depend on the machine (config.json records the CPU) and on other work beside a
run; ratios within one machine type are the figures to quote. `--machine LEVEL` leaves out the
iterations made on a machine whose torch CPU level (config.json `code.machine.torch_cpu`, e.g.
AVX2, AVX512) is another; a run recorded before config.json had the level is kept. A resumed run's
iterations after each resume belong to the machine that resume recorded (`resumed`), so one run
made on two machine types splits between them. The table after the measurements gives each
(terrain, variant) with iterations on more than one recorded level, per level.
"""
from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from ecim_ref.files import read_csv as _rows  # noqa: E402
from ecim_ref.run_folder import POLICY  # noqa: E402



def machine_of(run: Path):
    """iteration -> the torch CPU level of the process that made it, from RUN/config.json: its
    `code.machine` up to the first resume, then each `resumed` entry's from the iteration after the
    one it resumed at; None where config.json or the level is missing."""
    try:
        cfg = json.loads((run / "config.json").read_text())
    except (OSError, ValueError):
        return lambda i: None
    level = lambda code: ((code or {}).get("machine") or {}).get("torch_cpu")  # noqa: E731
    starts = [(0, level(cfg.get("code")))] + [(int(r["iteration"]), level(r)) for r in cfg.get("resumed", [])]

    def of(i: int):
        return [lv for s, lv in starts if s < i][-1]
    return of


def measured(evidence: Path, *also: Path, machine: str | None = None, by_machine: bool = False) -> dict:
    """(terrain, variant) -> dict(runs, iterations, collect_s, learn_s, iteration_s, eval_s) medians,
    over the runs of `evidence` and of each `also` root; `machine`: only the iterations made on that
    torch CPU level or an unrecorded one (machine_of); `by_machine`: keys (terrain, variant, level)."""
    pooled: dict = {}
    for t in sorted(t for root in (evidence, *also) for t in (root / "runs").glob("*/*/seed*/timing.csv")):
        variant, terrain = t.parts[-4], t.parts[-3]
        of, counted = machine_of(t.parent), set()
        for r in _rows(t):
            lv = of(int(r["iteration"]))
            if machine is not None and lv is not None and lv != machine:  # unrecorded: kept
                continue
            key = (terrain, variant, lv) if by_machine else (terrain, variant)
            p = pooled.setdefault(key, dict(runs=0, c=[], lr=[], e=[]))
            if key not in counted:
                counted.add(key)
                p["runs"] += 1
            p["c"].append(float(r["collect_s"]))
            p["lr"].append(float(r["learn_s"]))
            if r.get("eval_s"):
                p["e"].append(float(r["eval_s"]))
    out = {}
    for key, p in pooled.items():
        it = [c + lr for c, lr in zip(p["c"], p["lr"])]
        out[key] = dict(runs=p["runs"], iterations=len(it), collect_s=statistics.median(p["c"]),
                        learn_s=statistics.median(p["lr"]), iteration_s=statistics.median(it),
                        eval_s=statistics.median(p["e"]) if p["e"] else 0.0)
    return out


def finished_hours(evidence: Path) -> dict:
    """The finished runs of `evidence` (those with policy.pt): how many, and their hours of training
    (collection + learning + evaluation, timing.csv), in all and per torch CPU level (machine_of;
    None: unrecorded)."""
    runs, by_level = 0, {}
    for t in sorted((evidence / "runs").glob("*/*/seed*/timing.csv")):
        if not (t.parent / POLICY).is_file():
            continue
        runs += 1
        of = machine_of(t.parent)
        for r in _rows(t):
            s = float(r["collect_s"]) + float(r["learn_s"]) + float(r.get("eval_s") or 0.0)
            lv = of(int(r["iteration"]))
            by_level[lv] = by_level.get(lv, 0.0) + s / 3600
    return dict(runs=runs, hours=sum(by_level.values()), by_level=by_level)


def ratios(m: dict) -> list[dict]:
    rows = []
    for (terrain, variant), f in sorted(m.items()):
        base = m.get((terrain, "ppo"))
        rows.append(dict(terrain=terrain, variant=variant, **f,
                         iteration_ratio=f["iteration_s"] / base["iteration_s"] if base else None,
                         learn_ratio=f["learn_s"] / base["learn_s"] if base else None))
    return rows


def _part_ratio(m: dict, variant: str, part: str) -> float:
    """The variant's median ratio to PPO of one part (collect_s, learn_s) over the terrains where both ran."""
    xs = [f[part] / m[(t, "ppo")][part] for (t, v), f in m.items() if v == variant and (t, "ppo") in m]
    if not xs:  # an ablation with no run yet: ECIM's (the same modules, at most)
        xs = [f[part] / m[(t, "ppo")][part] for (t, v), f in m.items() if v == "ecim" and (t, "ppo") in m]
    return statistics.median(xs) if xs else 1.0


def estimate(m: dict, factors: dict, own: set | None = None, evidence: Path | None = None) -> list[dict]:
    """The evidence plan's runs not yet finished in `evidence` (default: the committed evidence/), with
    their estimated hours. `own`: the (terrain, variant) keys of `m` measured in the evidence folder
    itself (default: all of them); a terrain with none of its own and a factor takes rough's figures
    times the factor."""
    own = set(m) if own is None else own
    from ecim_ref.evidence.plan import EVIDENCE, make_plan
    plan = make_plan("standard", out=ROOT / "evidence" if evidence is None else evidence)
    out = []
    for r in plan:
        if r.status == "finished":
            continue
        t, v = r.cfg.terrain, r.cfg.variant
        b = r.cfg.resolved_budget()
        scaled = t in factors and not any(k[0] == t for k in own)
        if (t, v) in m and not scaled:
            it, how = m[(t, v)]["iteration_s"], "measured"
        else:
            if (t, "ppo") in m and not scaled:
                c, lr, how = m[(t, "ppo")]["collect_s"], m[(t, "ppo")]["learn_s"], f"PPO on {t}"
            elif t in factors and ("rough", "ppo") in m:
                c, lr = m[("rough", "ppo")]["collect_s"] * factors[t], m[("rough", "ppo")]["learn_s"]
                how = f"PPO on rough, collection x {factors[t]:.2f}"
            else:
                raise ValueError(f"no timing for terrain {t}: give --terrain-factor {t}=F")
            rc, rl = (1.0, 1.0) if v == "ppo" else (_part_ratio(m, v, "collect_s"), _part_ratio(m, v, "learn_s"))
            it = c * rc + lr * rl
            how += "" if v == "ppo" else f"; {v if _has(m, v) else 'ecim'}'s ratios x {rc:.2f}, x {rl:.2f}"
        evals = b.iterations // b.eval_every
        ev = (m.get((t, v)) or m.get(("rough", "ppo")) or {}).get("eval_s", 0.0)
        left = b.iterations - r.done
        out.append(dict(run=r.name, optional=(v, t) in EVIDENCE.optional, iterations_left=left,
                        iteration_s=it, basis=how, hours=(left * it + evals * ev * left / b.iterations) / 3600))
    return out


def _has(m: dict, variant: str) -> bool:
    return any(v == variant and (t, "ppo") in m for t, v in m)


def _f(x, f="{:.2f}"):
    return "—" if x is None else f.format(x)


def main(argv=None) -> int:
    from ecim_ref.arguments import OneLineParser
    p = OneLineParser(prog="cost_table.py", description=__doc__.split("\n")[0])
    p.add_argument("evidence", type=Path)
    p.add_argument("--also", type=Path, action="append", default=[], metavar="ROOT",
                   help="another results folder whose runs' timing.csv count as measurements")
    p.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    p.add_argument("--terrain-factor", action="append", default=[], metavar="T=F",
                   help="a terrain's iteration cost relative to rough (bench train), for terrains with no run")
    p.add_argument("--machine", default=None, metavar="LEVEL",
                   help="leave out the iterations recorded on another torch CPU level (config.json), e.g. AVX2")
    a = p.parse_args(argv)
    try:
        factors = {k: float(v) for k, _, v in (s.partition("=") for s in a.terrain_factor)}
    except ValueError:
        p.error(f"--terrain-factor takes TERRAIN=NUMBER, got {a.terrain_factor}")
    if not (a.evidence / "runs").is_dir():
        p.error(f"evidence: no runs/ folder under {a.evidence}")
    for root in a.also:
        if not (root / "runs").is_dir():
            p.error(f"--also: no runs/ folder under {root}")
    m = measured(a.evidence, *a.also, machine=a.machine)
    split = measured(a.evidence, *a.also, machine=a.machine, by_machine=True)
    if a.machine is not None and not any(k[2] == a.machine for k in split):
        p.error(f"--machine: no iteration recorded on {a.machine}")
    own = set(measured(a.evidence, machine=a.machine))
    rows = ratios(m)
    print("| terrain | variant | runs | iterations | collection s | learning s | iteration s | x PPO | learner x PPO |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['terrain']} | {r['variant']} | {r['runs']} | {r['iterations']} | {r['collect_s']:.2f} | "
              f"{r['learn_s']:.2f} | {r['iteration_s']:.2f} | {_f(r['iteration_ratio'])} | {_f(r['learn_ratio'])} |")
    known = [k for k in split if k[2] is not None]  # a run recorded before torch_cpu was: no level
    mixed = sorted(k for k in known if sum(j[:2] == k[:2] for j in known) > 1)
    if mixed:
        print("\n| terrain | variant | torch CPU level | runs | iterations | collection s | learning s | iteration s |")
        print("|---|---|---|---|---|---|---|---|")
        for k in mixed:
            f = split[k]
            print(f"| {k[0]} | {k[1]} | {k[2]} | {f['runs']} | {f['iterations']} | {f['collect_s']:.2f} | "
                  f"{f['learn_s']:.2f} | {f['iteration_s']:.2f} |")
    try:
        left = estimate(m, factors, own, a.evidence)
    except ValueError as e:
        p.error(str(e))
    main_h = sum(r["hours"] for r in left if not r["optional"])
    opt_h = sum(r["hours"] for r in left if r["optional"])
    print(f"\nthe plan left: {sum(not r['optional'] for r in left)} runs, {main_h:.1f} h; "
          f"optional: {sum(r['optional'] for r in left)} runs, {opt_h:.1f} h")
    done = finished_hours(a.evidence)
    levels = ", ".join(f"{lv or 'unrecorded'} {h:.1f} h" for lv, h in sorted(done["by_level"].items(),
                                                                         key=lambda kv: str(kv[0])))
    print(f"finished: {done['runs']} runs, {done['hours']:.1f} h of training ({levels})")
    by = {}
    for r in left:
        by.setdefault((r["run"].split("/")[1], r["run"].split("/")[0], r["basis"]), []).append(r)
    print("\n| terrain | variant | runs left | iterations left | iteration s | basis | hours |")
    print("|---|---|---|---|---|---|---|")
    for (t, v, how), rs in by.items():
        print(f"| {t} | {v} | {len(rs)} | {sum(r['iterations_left'] for r in rs)} | {rs[0]['iteration_s']:.2f} | "
              f"{how} | {sum(r['hours'] for r in rs):.1f} |")
    if a.json:
        a.json.write_text(json.dumps(dict(measured=rows, left=left, factors=factors), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
