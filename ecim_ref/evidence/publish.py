"""`python -m ecim_ref publish`: the committed report of the evidence set and README's results block,
regenerated from the committed runs in one command.

Paper section
-------------
Secs. 4.3-4.4 (Tables 2-9, Figs. 5-9, the claims): the report of `report.py`, made from the finished
runs of evidence/runs, committed as evidence/REPORT.md with its tables and figures under
evidence/report/; and its summary, the results block, which README.md shows word for word.

What this module does, and why
------------------------------
* One source for every published number. The report is written by `report.build_report` from the
  finished runs (`--finished-only`: a partial run's last evaluation is not its final value), without
  the served sections of `reproduce.sh --quick` (a fresh evaluation and a provenance re-run depend on
  the machine; the committed report is a function of the committed logs alone). The results block is
  made from the report's own tables (tables/table2.csv, tables/claims.csv) and the runs' budgets, so
  README cannot state a figure the report does not hold.
* The block sits between the markers BEGIN and END, in REPORT.md under its title and in README.md;
  everything between them is rewritten, nothing outside them. At most MAX_BLOCK_LINES lines, so the
  front page stays a front page as runs land. It states the budgets and seeds first and says that a
  budget below the paper's is not a reproduction.
* Each budget a set of its own: the paper budget's runs (evidence/paper, plan.PAPER) get their own
  evidence/paper/REPORT.md and report/ once one has finished, and evidence/REPORT.md sets the two
  side by side (report_budgets: each claim per budget, ECIM - PPO over samples on flat ground); the
  block's last line gives the paper set's state.
* Layout: REPORT.md beside README.md in evidence/, its tables and figures in evidence/report/ (the
  report's links point there); files of an earlier report that this one no longer makes are removed.
* `--check` writes nothing and exits 1, naming each text file (REPORT.md, a table, README.md) that
  differs from what the runs and the code give now: the test that keeps the committed report current.
  Figures are not compared (their bytes depend on the matplotlib build).

References
----------
Gong et al., ECIM paper, Secs. 4.3-4.4 (arXiv 2512.06486).
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

from . import analysis as A
from ..files import atomic_write_bytes, atomic_write_text, read_csv, write_csv
from .plan import EVIDENCE_DIR
from .report_runs import ORDER, load_runs

ROOT = EVIDENCE_DIR.parent
README = ROOT / "README.md"
REPORT_NAME = "REPORT.md"
ASSETS = "report"
"""evidence/report/: the report's tables/ and figures/."""
PAPER_SET = "paper"
"""evidence/paper/: the paper budget's runs (plan.PAPER), its REPORT.md and report/."""
BEGIN = "<!-- results: written by `python -m ecim_ref publish` from evidence/runs; edit the code, not these lines -->"
END = "<!-- end of results -->"
MAX_BLOCK_LINES = 20


def _human(n: float) -> str:
    return f"{n / 1e6:.1f}M"


def _and(words: list[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def _label(t: str) -> str:
    return A.TERRAIN_LABEL[t].lower()


def budget_line(runs) -> str:
    """The runs' budgets and seeds, and what a budget below the paper's does not show."""
    b = runs[0].budget
    step, paper = b["num_envs"] * b["num_steps"], math.prod(A.PAPER_RUN)
    terrains = [t for t in ORDER if any(r.terrain == t for r in runs)]
    its = {t: next(r.budget["iterations"] for r in runs if r.terrain == t) for t in terrains}
    parts = []
    for n in dict.fromkeys(its[t] for t in terrains):
        where = [_label(t) for t in terrains if its[t] == n]
        share = f"{100 * step * n / paper:.3g} %"
        parts.append(f"{n} iterations on {_and(where)} ({_human(step * n)} env steps, {share}"
                     + (f" of the paper's {_human(paper)} a run)" if not parts else ")"))
    seeds = {}  # variant -> description of its seeds per terrain
    for v in dict.fromkeys(r.variant for r in runs):
        by = {t: tuple(sorted(r.seed for r in runs if (r.variant, r.terrain) == (v, t))) for t in terrains}
        groups = {}
        for t, s in by.items():
            if s:
                groups.setdefault(s, []).append(t)
        seeds[v] = " and ".join(f"{', '.join(map(str, s))} on "
                                + ("every terrain" if len(ts) == len(terrains) else _and([_label(t) for t in ts]))
                                for s, ts in groups.items())
    who = {}
    for v, text in seeds.items():
        who.setdefault(text, []).append(A.PAPER_NAME[v])
    seed_text = "; ".join(f"{_and(vs)} {text}" for text, vs in who.items())
    text = (f"**Budget `{b.get('name', '?')}`, {len(runs)} finished runs:** {b['num_envs']} robots × "
            f"{b['num_steps']} steps an iteration, {' and '.join(parts)}. Seeds: {seed_text}.")
    if max(step * n for n in its.values()) < paper:
        text += (" **This is not a reproduction of the paper's numbers:** below its budget they show what this "
                 "code does with these samples and seeds, not what ECIM does at the paper's.")
    return text


def _num(s: str) -> float:
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def results_block(runs, tables: Path) -> list[str]:
    """The block's lines (without the markers): the budgets and seeds, Table 2 (ECIM against PPO by
    the paper's terrain groups, ours with its interval and the paper's figure) and the claims' count,
    from the report's tables in `tables`."""
    t2 = read_csv(tables / "table2.csv")
    groups = list(dict.fromkeys(r["group"] for r in t2))
    names = {g: next(r["terrains"] for r in t2 if r["group"] == g).split() for g in groups}
    head = [f"{g.capitalize()} ({_and([_label(t) for t in names[g]])})" if g != "overall" and names[g]
            else g.capitalize() for g in groups]
    rows = []
    for metric in dict.fromkeys(r["metric"] for r in t2):
        cells = {r["group"]: r for r in t2 if r["metric"] == metric}
        if not any(r["paper"] for r in cells.values()):
            continue  # a row the paper's Table 2 does not have
        texts = []
        for g in groups:
            r = cells[g]
            ours = A.interval_text(dict(estimate=_num(r["ours"]), lo=_num(r["ci_lo"]), hi=_num(r["ci_hi"]),
                                        bound=r["bound"] or "=", n_min=int(_num(r["n_min"]) or 0)), "{:+.1f}")
            texts.append(f"{ours} ({r['paper'] or A.NA})")
        rows.append(f"| {metric.removesuffix(' (%)')} | " + " | ".join(texts) + " |")
    claims = read_csv(tables / "claims.csv")
    from .stats import VERDICTS

    def counted(key: str) -> str:
        n = {v: sum(c[key] == v for c in claims) for v in VERDICTS}
        return ", ".join(f"{n[v]} {v}" for v in VERDICTS if n[v])
    return [budget_line(runs), "",
            "ECIM − PPO as a % of PPO's seed mean, with its 95 % interval over the seed pairs, by the paper's "
            "terrain groups (the paper's Table 2 in brackets):", "",
            "| metric | " + " | ".join(head) + " |", "|---|" + "---|" * len(head), *rows, "",
            f"Of the paper's {len(claims)} claims that the report tests, at 95 %: {counted('verdict')}; after "
            f"Holm's adjustment over the claims: {counted('holm_verdict')}. Each claim, every table and figure, "
            f"and how each number is made: `evidence/{REPORT_NAME}`."]


def block_of(text: str, where: str = "the text") -> list[str]:
    """The lines between BEGIN and END; ValueError unless each marker stands once, in that order."""
    lines = text.split("\n")
    if lines.count(BEGIN) != 1 or lines.count(END) != 1 or lines.index(BEGIN) > lines.index(END):
        raise ValueError(f"{where} must hold the results block's markers once each: {BEGIN} ... {END}")
    return lines[lines.index(BEGIN) + 1:lines.index(END)]


def with_block(text: str, block: list[str], where: str = "the text") -> str:
    """`text` with the lines between its markers replaced by `block`."""
    block_of(text, where)
    lines = text.split("\n")
    return "\n".join(lines[:lines.index(BEGIN) + 1] + block + lines[lines.index(END):])


def report_text(report_md: str, block: list[str], section=()) -> str:
    """REPORT.md: the report with the block under its title, then `section` (lines), and its links into
    ASSETS/."""
    title, _, rest = report_md.partition("\n")
    head = [title, "", "## Summary (README's results block)", "", BEGIN, *block, END]
    if section:
        head += ["", *section]
    return "\n".join(head).replace("](figures/", f"]({ASSETS}/figures/") + "\n" + rest.replace(
        "](figures/", f"]({ASSETS}/figures/")


def set_status(runs) -> str:
    """A set's runs in one line: how many finished, on what, and each partial one's progress."""
    from .report import run_progress
    done, partial = [r for r in runs if r.finished], [run_progress(r) for r in runs if not r.finished]
    text = f"{len(done)} finished run{'s' if len(done) != 1 else ''}"
    if done:
        vs = [A.PAPER_NAME[v] for v in dict.fromkeys(r.variant for r in done)]
        ts = [_label(t) for t in ORDER if any(r.terrain == t for r in done)]
        text += f" ({_and(vs)}; {_and(ts)})"
    return text + (f"; partial (iterations done/planned): {', '.join(partial)}" if partial else "")


def budgets(sets: dict, tables: dict, report_dir: Path) -> list[str]:
    """The section "Each budget beside the other" (report_budgets); its table and figure are written into
    `report_dir` (tables/over_samples.csv, figures/over_samples.png). sets: set name -> its runs (partial
    ones too); tables: set name -> the folder of its report's tables (only the sets with finished runs)."""
    from . import report_budgets as RB
    claims = {n: read_csv(Path(t) / "claims.csv") for n, t in tables.items()}
    vrows = RB.verdict_rows(claims) if len(claims) > 1 else []
    orows = RB.over_samples(sets)
    if orows:
        write_csv(report_dir / "tables" / "over_samples.csv", orows)
        atomic_write_bytes(report_dir / "figures" / "over_samples.png", RB.figure(orows))
    status = {n: set_status(runs) for n, runs in sets.items()}
    return RB.section(status, vrows, orows, "over_samples.png" if orows else None)


def publish(evidence=EVIDENCE_DIR, readme=README, check: bool = False, paper=None) -> list[Path]:
    """Write evidence/REPORT.md, evidence/report/ and README's block from the finished runs of
    `evidence`, and the paper budget's set (`paper`, default evidence/paper) beside it: its own
    paper/REPORT.md and paper/report/ once it has finished runs, and in evidence/REPORT.md the section
    "Each budget beside the other" (`budgets`); with `check`, write nothing. Returns the text files
    that changed (or would)."""
    evidence, readme = Path(evidence), Path(readme)
    paper = Path(paper) if paper is not None else evidence / PAPER_SET
    every = load_runs(evidence)
    runs = [r for r in every if r.finished]
    if not runs:
        raise ValueError(f"no finished run in {evidence}")
    paper_runs = load_runs(paper) if (paper / "runs").is_dir() else []
    readme_text = readme.read_text()
    block_of(readme_text, str(readme))
    from .report import build_report
    with tempfile.TemporaryDirectory(prefix="ecim_publish_") as tmp:
        md = build_report(evidence, Path(tmp) / ASSETS, finished_only=True)
        tables = {"standard": md.parent / "tables"}
        outputs = [(evidence, md)]
        if any(r.finished for r in paper_runs):
            pmd = build_report(paper, Path(tmp) / PAPER_SET / ASSETS, finished_only=True)
            tables["paper"] = pmd.parent / "tables"
            outputs.append((paper, pmd))
        section = budgets({"standard": every, "paper": paper_runs}, tables, md.parent)
        block = results_block(runs, md.parent / "tables")
        block.append(f"The paper's own budget (2048 robots × 24 steps × 2000 iterations), a set of its own: "
                     f"{set_status(paper_runs)}.")
        if len(block) > MAX_BLOCK_LINES:
            raise ValueError(f"the results block has {len(block)} lines, more than {MAX_BLOCK_LINES}")
        texts = {evidence / REPORT_NAME: report_text(md.read_text(), block, section),
                 readme: with_block(readme_text, block, str(readme))}
        if len(outputs) > 1:
            pblock = [f"The paper's own budget: {set_status(paper_runs)}. Each budget beside the other: "
                      f"`evidence/{REPORT_NAME}`."]
            texts[paper / REPORT_NAME] = report_text(outputs[1][1].read_text(), pblock)
        changed = [p for p, text in texts.items() if not p.is_file() or p.read_text() != text]
        writes = []
        for where, m in outputs:
            made = {p.relative_to(m.parent): p for p in m.parent.rglob("*") if p.is_file() and p != m}
            assets = where / ASSETS
            changed += sorted(assets / rel for rel, p in made.items() if rel.parts[0] == "tables" and (
                not (assets / rel).is_file() or (assets / rel).read_bytes() != p.read_bytes()))
            writes.append((assets, made))
        if check:
            return changed
        for assets, made in writes:
            for sub in ("tables", "figures"):
                (assets / sub).mkdir(parents=True, exist_ok=True)
            for old in (p for p in assets.rglob("*") if p.is_file() and p.relative_to(assets) not in made):
                old.unlink()  # a table or figure this report no longer makes
            for rel, p in made.items():
                atomic_write_bytes(assets / rel, p.read_bytes())
        for p, text in texts.items():
            atomic_write_text(p, text)
    return changed


def add_arguments(p) -> None:
    p.add_argument("--evidence", type=Path, default=EVIDENCE_DIR,
                   help="the folder holding runs/ (default: the committed evidence/)")
    p.add_argument("--readme", type=Path, default=README, help="the README whose results block is rewritten")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 if REPORT.md, a table or README's block differs from what the "
                        "runs give now")
    p.add_argument("--paper", type=Path, default=None,
                   help="the paper budget's set, a folder holding runs/ (default: EVIDENCE/paper)")


def run(args) -> int:
    changed = publish(args.evidence, args.readme, args.check, args.paper)
    for p in changed:
        print(f"{'differs' if args.check else 'updated'}: {p}")
    if not changed:
        print("the report and README's results block are current")
    return 1 if args.check and changed else 0
