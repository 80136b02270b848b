"""Tests for ecim_ref/evidence/paper_audit.py: transcription against the .tex, the
audit's verdicts, atomic output, and PAPER_NOTES.md's code map."""
import ast
import os
import pathlib
import re

import pytest

from ecim_ref.evidence import paper_audit as PA

ROOT = pathlib.Path(__file__).resolve().parents[2]
# the paper's source (Gong et al., arXiv 2512.06486) lies in shared/paper/ beside the checkout, or where
# ECIM_PAPER_TEX names it
TEX = pathlib.Path(os.environ.get("ECIM_PAPER_TEX", ROOT.parent / "shared" / "paper" / "ecim_paper.tex"))
NOTES = ROOT / "PAPER_NOTES.md"


def _tex_rows(label):
    tex = TEX.read_text()
    i = tex.index(r"\label{" + label + "}")
    body = tex[i:tex.index(r"\end{tabular}", i)]
    rows = {}
    for line in body.splitlines():
        line = line.strip()
        if "&" in line and line.endswith(r"\\"):
            cells = [re.sub(r"\\textbf\{(.*?)\}", r"\1", c).strip() for c in line[:-2].split("&")]
            rows[cells[0].replace(r"\_", "_")] = cells[1:]
    return rows


needs_tex = pytest.mark.skipif(not TEX.exists(), reason="paper .tex not available")
LABELS = {"PPO": "tab:ppo_results", "ECIM": "tab:ECIM", "ECIM_minus_AECPOM": "tab:ECIM_minus_aecpom",
          "ECIM_minus_MCRF": "tab:ECIM_minus_mcrf", "ECIM_minus_IMDEEM": "tab:ECIM_minus_imdeem"}
ROW = {"steps": "Steps-to-R*", "pitch": "Pitch RMS", "acc": "Acc RMS", "torque": "Torque RMS"}


@needs_tex
@pytest.mark.parametrize("variant", list(LABELS))
def test_tables_3_to_7_match_tex(variant):
    rows = _tex_rows(LABELS[variant])
    for m, name in ROW.items():
        assert list(PA.TABLES[variant][m]) == rows[name], (variant, m)


@needs_tex
def test_tables_8_9_2_1_match_tex():
    t8 = _tex_rows("tab:attribution_gain")
    for mod, row in PA.TABLE8.items():
        assert [row[k] for k in ("reward", "steps", "pitch", "acc", "torque")] == t8[mod]
    t9 = _tex_rows("tab:std_deviation")
    for v, row in PA.TABLE9.items():
        assert [row[k] for k in ("steps", "pitch", "acc", "torque", "reward")] == t9[v]
    t2 = _tex_rows("tab:performance_summary")
    names = {"reward": r"Cumulative Reward (\%)", "pitch": r"Pitch Angle RMS (\%)",
             "joint_acc": r"Joint Acceleration RMS (\%)", "torque": r"Torque RMS (\%)"}
    for m, name in names.items():
        simple, medium, cplx, overall = t2[name]
        row = PA.TABLE2[m]
        assert (row["simple"], row["medium"], row["overall"]) == (simple, medium, overall)
        assert [float(x) for x in row["complex"]] == [
            float(x) if i == 0 else math_sign(cplx) * abs(float(x))
            for i, x in enumerate(cplx.split("--"))]
    t1 = _tex_rows("tab:hyper-parameters")
    assert int(t1["Batch size"][0]) == PA.TABLE1["batch"]
    assert int(t1["Mini-bach size"][0]) == PA.TABLE1["minibatch"]
    assert float(t1["Discount factor"][0]) == PA.TABLE1["discount"]
    assert float(t1["GAE discount factor"][0]) == PA.TABLE1["gae_discount"]


def math_sign(s):
    return -1.0 if s.startswith("-") else 1.0


def test_within_rounding_rule():
    assert PA.within("-0.0040", -0.00405)  # an exact half holds
    assert PA.within("853.5", 853.538)
    assert not PA.within("0.0548", 0.05395)
    assert PA.within("25", 25.4) and not PA.within("25", 26.3)


def _by_claim(checks, text, where=None):
    hits = [c for c in checks if text in c.claim and (where is None or where in c.where)]
    assert hits, text
    return hits


def test_audit_verdicts():
    checks = PA.build_checks()
    # Table 8 and Table 9 reproduce from Tables 3-7 wherever checkable
    ag = [c for c in checks if c.claim.startswith("AG(") and "Reward" not in c.claim]
    sd = [c for c in checks if c.claim.startswith("Std(") and "Reward" not in c.claim]
    assert len(ag) == 12 and all(c.holds for c in ag)
    assert len(sd) == 20 and all(c.holds for c in sd)
    assert all(c.holds is None for c in checks if "Reward" in c.claim and c.claim.startswith(("AG(", "Std(")))
    # known discrepancies of the text (recomputed, not assumed)
    assert _by_claim(checks, "Steps-to-R* decrease vs PPO")[0].holds is False  # 35.2 %
    assert _by_claim(checks, "ECIM average Pitch RMS")[0].holds is False  # 0.0548
    assert _by_claim(checks, "ECIM average Steps-to-R*")[0].holds is True  # 853.5
    assert _by_claim(checks, "average Torque RMS", "4.4.4")[0].holds is True  # 0.0849
    assert _by_claim(checks, "average Steps-to-R*", "4.4.4")[0].holds is False  # 885.0
    assert _by_claim(checks, "sign convention")[0].holds is True
    t2 = [c for c in checks if c.section.startswith("Table 2: % change") and c.holds is not None]
    assert t2 and not any(c.holds for c in t2)
    assert all(c.holds for c in checks if "(vs Table 2)" in c.claim and c.holds is not None)
    assert {c.holds for c in checks} == {True, False, None}
    assert all(type(c.holds) in (bool, type(None)) for c in checks)  # no np.bool_


def test_render_has_header_and_all_checks():
    checks = PA.build_checks()
    text = PA.render(checks)
    assert PA.COMMAND in text.splitlines()[2]
    assert sum(1 for line in text.splitlines() if re.match(r"\| \d+ \|", line)) == len(checks)


def test_main_writes_atomically(tmp_path, capsys):
    out = tmp_path / "audit.md"
    assert PA.main(["--out", str(out), "--quiet"]) == 0
    assert out.read_text() == PA.render(PA.build_checks())
    assert [p.name for p in tmp_path.iterdir()] == ["audit.md"]
    assert capsys.readouterr().out == ""


def test_main_unwritable_out(tmp_path, capsys):
    missing = tmp_path / "no_such_dir" / "audit.md"
    assert PA.main(["--out", str(missing)]) != 0
    err = capsys.readouterr()
    assert err.err.strip().startswith("error:") and len(err.err.strip().splitlines()) == 1
    assert err.out == "" and not missing.exists()
    target = tmp_path / "is_a_dir"
    target.mkdir()
    assert PA.main(["--out", str(target), "--quiet"]) != 0
    assert target.is_dir() and [p.name for p in tmp_path.iterdir() if not p.name.startswith(".")] == ["is_a_dir"]


def _failed_replace(tmp_path, monkeypatch):
    out = tmp_path / "audit.md"
    out.write_text("old")

    def boom(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", boom)  # the audit writes through ecim_ref.files
    assert PA.main(["--out", str(out), "--quiet"]) != 0
    return out


def test_failed_replace_keeps_old_file(tmp_path, monkeypatch):
    out = _failed_replace(tmp_path, monkeypatch)
    assert out.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir() if not p.name.startswith(".")] == ["audit.md"]


def test_failed_replace_leaves_no_temp_file(tmp_path, monkeypatch):
    _failed_replace(tmp_path, monkeypatch)
    assert [p.name for p in tmp_path.iterdir()] == ["audit.md"]


def test_generated_doc_is_current():
    doc = ROOT / "docs" / "paper_audit.md"
    assert doc.read_text() == PA.render(PA.build_checks()), \
        "regenerate: python -m ecim_ref audit --out docs/paper_audit.md"


# --- PAPER_NOTES.md map: paper -> code -----------------------------------
def _map_rows():
    """(paper, [(path, name, planned)]) for each row of the map table."""
    text = NOTES.read_text()
    sec = text.split("## Map: paper -> code", 1)[1].split("\n## ", 1)[0]
    rows = [r for r in sec.splitlines() if r.startswith("|") and "`ecim_ref/" in r]
    ref = re.compile(r"`(ecim_ref/[\w/]+\.py):([\w.]+)`( \(planned\))?")
    return [(r.split("|")[1].strip(), [(p, n, bool(pl)) for p, n, pl in ref.findall(r)])
            for r in rows]


def _defined(path, dotted):
    tree = ast.parse((ROOT / path).read_text())
    scope = tree.body
    for part in dotted.split("."):
        found = [n for n in scope if getattr(n, "name", None) == part
                 or any(getattr(t, "id", None) == part
                        for t in getattr(n, "targets", [getattr(n, "target", None)]))]
        if not found:
            return False
        scope = getattr(found[0], "body", [])
    return True


def test_paper_notes_map():
    rows = _map_rows()
    papers = {p for p, _ in rows}
    for n in range(1, 27):
        assert any(re.search(rf"\({n}\)", p) for p in papers), f"eq. ({n}) missing"
    for t in range(1, 10):
        assert any(re.search(rf"Table {t}\b", p) for p in papers), f"Table {t} missing"
    for f in range(4, 10):
        assert any(re.search(rf"Fig\. {f}\b", p) for p in papers), f"Fig. {f} missing"
    for paper, refs in rows:
        assert refs, paper
        for path, name, planned in refs:
            if not (ROOT / path).exists():
                assert planned, f"{paper}: {path} missing and not marked (planned)"
            elif not planned:
                assert _defined(path, name), f"{paper}: {path}:{name} not defined"
    own = [(p, n) for _, refs in rows for p, n, _ in refs
           if p in ("ecim_ref/metrics.py", "ecim_ref/evidence/paper_audit.py")]
    assert own and all(_defined(p, n) for p, n in own)


def _docstring(path, dotted):
    scope = ast.parse((ROOT / path).read_text()).body
    node = None
    for part in dotted.split("."):
        node = next(n for n in scope if getattr(n, "name", None) == part)
        scope = getattr(node, "body", [])
    return ast.get_docstring(node) or ""


def _cited(doc: str) -> set:
    """Equation numbers a docstring cites: "eq. (8)", "eqs (5)-(7)", "Eq. (13)", "eqs. (2), (4)"."""
    nums = set()
    for m in re.finditer(r"[Ee]qs?\.?\s*((?:\(\d+\)(?:\s*(?:-|–|,|and|to)\s*)?)+)", doc):
        found = [int(x) for x in re.findall(r"\((\d+)\)", m.group(1))]
        if re.search(r"\)\s*(?:-|–|to)\s*\(", m.group(1)) and len(found) == 2:
            found = list(range(found[0], found[1] + 1))
        nums.update(found)
    return nums


def test_paper_notes_map_has_nothing_planned_and_docstrings_cite_the_equation():
    for paper, refs in _map_rows():
        for path, name, planned in refs:
            assert not planned, f"{paper}: {path}:{name} still marked (planned)"
        m = re.fullmatch(r"Eq\. \((\d+)\)", paper)
        if m:
            n = int(m.group(1))
            for path, name, _ in refs:
                assert n in _cited(_docstring(path, name)), f"{path}:{name} does not cite eq. ({n})"
