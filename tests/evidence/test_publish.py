"""`python -m ecim_ref publish`: README's results block is the committed report's, word for word, and
README stays a front page; publish writes both from a results folder's finished runs, and --check finds
what is out of date."""
import shutil
from pathlib import Path

import pytest

from ecim_ref.__main__ import main
from ecim_ref.evidence import publish as P

ROOT = Path(__file__).resolve().parents[2]
README_MAX_LINES = 250


def test_readmes_results_block_is_the_committed_reports():
    readme = P.block_of((ROOT / "README.md").read_text(), "README.md")
    report = P.block_of((ROOT / "evidence" / P.REPORT_NAME).read_text(), "evidence/REPORT.md")
    assert readme == report, "README's results block differs from evidence/REPORT.md's: run python -m ecim_ref publish"
    assert 0 < len(readme) <= P.MAX_BLOCK_LINES


def test_readme_is_a_front_page():
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, (f"README.md has {n} lines, more than {README_MAX_LINES}: what has grown belongs "
                                   "in the report (python -m ecim_ref publish) or on a page under docs/")


def test_readme_links_the_report_beside_its_block():
    lines = (ROOT / "README.md").read_text().split("\n")
    after = lines[lines.index(P.END) + 1:lines.index(P.END) + 4]
    assert any("](evidence/REPORT.md)" in line for line in after), after


def test_the_block_states_the_budget_and_seeds_first_and_never_a_reproduction():
    block = P.block_of((ROOT / "README.md").read_text())
    first = block[0]
    assert first.startswith("**Budget") and "Seeds:" in first and "iterations" in first
    assert "% of the paper's" in first and "not a reproduction" in first


def _evidence(tmp_path) -> Path:
    """A results folder of six committed runs: PPO and ECIM on flat ground, seeds 1-3."""
    out = tmp_path / "evidence"
    for v in ("ppo", "ecim"):
        for s in (1, 2, 3):
            src = ROOT / "evidence" / "runs" / v / "flat" / f"seed{s}"
            dst = out / "runs" / v / "flat" / f"seed{s}"
            dst.mkdir(parents=True)
            for name in ("config.json", "metrics.csv", "eval.csv"):
                shutil.copy(src / name, dst / name)
    return out


def test_publish_writes_the_report_and_the_block_and_check_finds_what_is_stale(tmp_path):
    evidence, readme = _evidence(tmp_path), tmp_path / "README.md"
    readme.write_text(f"# before\n\n{P.BEGIN}\nold text\n{P.END}\n\nafter\n")
    (evidence / P.ASSETS / "tables").mkdir(parents=True)
    (evidence / P.ASSETS / "tables" / "gone.csv").write_text("a\n1\n")  # a table of an earlier report
    changed = P.publish(evidence, readme)
    assert evidence / P.REPORT_NAME in changed and readme in changed
    text, md = readme.read_text(), (evidence / P.REPORT_NAME).read_text()
    assert text.startswith(f"# before\n\n{P.BEGIN}\n") and text.endswith(f"{P.END}\n\nafter\n")
    block = P.block_of(text)
    assert block == P.block_of(md) and len(block) <= P.MAX_BLOCK_LINES
    assert "**Budget `standard`, 6 finished runs:**" in block[0] and "500 iterations on flat" in block[0]
    assert "Seeds: PPO and ECIM 1, 2, 3 on every terrain." in block[0]
    assert "| Cumulative Reward | " in "\n".join(block)
    assert "](report/figures/" in md and "](figures/" not in md  # the links point into evidence/report/
    assert (evidence / P.ASSETS / "tables" / "table2.csv").is_file()
    assert (evidence / P.ASSETS / "figures" / "fig5_reward_curves.png").is_file()
    assert not (evidence / P.ASSETS / "tables" / "gone.csv").exists()
    assert P.publish(evidence, readme, check=True) == []  # current
    readme.write_text(text.replace(block[0], "a number typed by hand"))
    (evidence / P.ASSETS / "tables" / "claims.csv").write_text("claim\nx\n")
    assert main(["publish", "--check", "--evidence", str(evidence), "--readme", str(readme)]) == 1
    assert sorted(P.publish(evidence, readme, check=True)) == sorted(
        [readme, evidence / P.ASSETS / "tables" / "claims.csv"])
    assert "a number typed by hand" in readme.read_text()  # --check writes nothing
    assert main(["publish", "--evidence", str(evidence), "--readme", str(readme)]) == 0
    assert readme.read_text() == text


def test_a_readme_without_its_markers_is_an_error_before_anything_is_written(tmp_path, capsys):
    evidence, readme = _evidence(tmp_path), tmp_path / "README.md"
    readme.write_text(f"# no block\n{P.BEGIN}\n")
    assert main(["publish", "--evidence", str(evidence), "--readme", str(readme)]) == 2
    assert "markers" in capsys.readouterr().err
    assert not (evidence / P.REPORT_NAME).exists()


@pytest.mark.slow
def test_the_committed_report_is_what_the_committed_runs_give():
    stale = P.publish(check=True)
    assert not stale, f"out of date: {[str(p.relative_to(ROOT)) for p in stale]}; run python -m ecim_ref publish"


def test_the_paper_budget_is_a_set_of_its_own_beside_the_standard_one(tmp_path):
    """evidence/paper's runs get their own report once one has finished, never a cell of the standard
    one's; evidence/REPORT.md sets the two side by side, and README's block gives the paper set's state."""
    evidence, readme = _evidence(tmp_path), tmp_path / "README.md"
    readme.write_text(f"# before\n\n{P.BEGIN}\nold text\n{P.END}\n")
    paper = evidence / P.PAPER_SET
    part = paper / "runs" / "ppo" / "flat" / "seed1"
    part.mkdir(parents=True)
    src = evidence / "runs" / "ppo" / "flat" / "seed1"
    for name in ("config.json", "eval.csv"):
        shutil.copy(src / name, part / name)
    rows = (src / "metrics.csv").read_text().splitlines()
    (part / "metrics.csv").write_text("\n".join(rows[:201]) + "\n")  # 200 of its 500 iterations
    P.publish(evidence, readme)
    md = (evidence / P.REPORT_NAME).read_text()
    assert "## Each budget beside the other" in md
    assert "* **paper**: 0 finished runs; partial (iterations done/planned): ppo/flat/seed1 (200/500)" in md
    assert "| standard | first search | 500 | 12,288,000 | 3 |" in md  # ECIM - PPO at the last evaluation
    assert "](report/figures/over_samples.png)" in md and (evidence / P.ASSETS / "figures" / "over_samples.png").is_file()
    assert P.block_of(readme.read_text())[-1].endswith("0 finished runs; partial (iterations done/planned): "
                                                       "ppo/flat/seed1 (200/500).")
    assert not (paper / P.REPORT_NAME).exists()  # nothing finished: no report of its own
    for v in ("ppo", "ecim"):  # the paper set finished: its own report, and each claim at both budgets
        for s in (1, 2, 3):
            dst = paper / "runs" / v / "flat" / f"seed{s}"
            shutil.rmtree(dst, ignore_errors=True)
            shutil.copytree(evidence / "runs" / v / "flat" / f"seed{s}", dst)
    P.publish(evidence, readme)
    md, pmd = (evidence / P.REPORT_NAME).read_text(), (paper / P.REPORT_NAME).read_text()
    assert "| Claim | Paper | standard | paper |" in md
    assert "* **paper**: 6 finished runs (PPO and ECIM; flat)" in md
    assert (paper / P.ASSETS / "tables" / "claims.csv").is_file() and "](report/figures/" in pmd
    assert P.publish(evidence, readme, check=True) == []
