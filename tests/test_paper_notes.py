"""PAPER_NOTES.md is the reader's map: every equation, table and figure of the paper has a row that
names its function and the line it starts at (kept current by scripts/paper_map.py), and every
decision says what we chose and which flag changes it."""
import re

from conftest import ROOT, load_module

NOTES = ROOT / "PAPER_NOTES.md"
paper_map = load_module(ROOT / "scripts" / "paper_map.py", "paper_map")


def _map_rows() -> list[str]:
    text = NOTES.read_text()
    section = text.split("## Map: paper -> code", 1)[1].split("\n## ", 1)[0]
    return [line for line in section.split("\n") if line.startswith("| ") and not line.startswith("| Paper ")]


def test_every_equation_table_and_figure_has_a_row_with_a_function_and_its_line():
    rows = _map_rows()
    papers = " ".join(r.split("|")[1] for r in rows)
    for k in range(1, 27):
        assert f"Eq. ({k})" in papers, f"eq. ({k}) has no row"
    for k in range(1, 10):
        assert f"Table {k}" in papers and f"Fig. {k}" in papers, k
    for r in rows:
        assert paper_map.ENTRY.search(r.split("|")[3]), f"a row without a function and line: {r}"


def test_every_line_in_the_map_is_where_its_function_starts():
    text = NOTES.read_text()
    new, problems = paper_map.refresh(text)
    assert not problems, problems
    assert new == text, "a line number in PAPER_NOTES.md is stale: run python scripts/paper_map.py"


def test_the_map_finds_a_moved_function_and_refuses_a_missing_one(tmp_path):
    (tmp_path / "ecim_ref").mkdir()
    (tmp_path / "ecim_ref" / "m.py").write_text(
        "X = 1\n\n\nclass A:\n    def f(self):\n        pass\n\n\ndef g():\n    pass\n")
    m = "ecim_ref/m.py"
    text = (f"[`{m}:A.f`, line 1]({m}#L1) [`{m}:g`, line 9]({m}#L9) [`{m}:X`, line 3]({m}#L3) "
            f"[`{m}:h`, line 2]({m}#L2) [`ecim_ref/n.py:g`, line 9]({m}#L9)")
    new, problems = paper_map.refresh(text, tmp_path)
    assert f"[`{m}:A.f`, line 5]({m}#L5)" in new and f"[`{m}:g`, line 9]({m}#L9)" in new
    assert f"[`{m}:X`, line 1]({m}#L1)" in new
    assert problems == [f"{m}:h: not defined there", f"ecim_ref/n.py:g: its link goes to {m}"]


def test_every_decision_says_its_choice_and_its_flag():
    text = NOTES.read_text()
    section = text.split("## Where the paper is vague or inconsistent, and what we chose", 1)[1].split("\n## ", 1)[0]
    entries = re.split(r"\n### ", section)[1:]
    assert len(entries) >= 25
    for e in entries:
        title = e.split("\n", 1)[0]
        assert "*Choice" in e and "*Flag.*" in e, f"the decision {title!r} lacks its choice or its flag"


def test_the_notes_hold_no_results_and_point_to_where_they_are():
    text = NOTES.read_text()
    assert "evidence/REPORT.md" in text and "docs/studies/" in text and "docs/tuning.md" in text
    assert "docs/archive_results.md" in text
    for gone in ("## Claims against our measurements", "### The grid search", "### The contact study"):
        assert gone not in text, gone
