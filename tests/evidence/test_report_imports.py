"""The report side loads light: `report`, `plot` and `paper_audit` import
neither torch nor MuJoCo, nothing of the report/plot code imports
`ecim_ref.train`, and its modules import each other without a cycle, not
even inside functions."""

import subprocess
import sys
from pathlib import Path

import pytest
from imports import imports

ROOT = Path(__file__).resolve().parents[2]
REPORT_SIDE = ("report", "report_claims", "report_rules", "report_figures", "report_runs", "analysis", "stats", "plot",
               "paper_audit", "paper_tables")
"""Modules of ecim_ref/evidence/."""


def _ecim_imports(name: str) -> set:
    """The ecim_ref modules that ecim_ref/evidence/<name>.py imports anywhere, the report side's without
    their folder ('report' for evidence.report)."""
    found = imports(ROOT / "ecim_ref" / "evidence" / f"{name}.py")
    return {d.split(".", 1)[1] if d.startswith("evidence.") else d for d in found}


def test_no_module_of_the_report_side_imports_train_or_loads_modules_dynamically():
    for name in REPORT_SIDE:
        imports = _ecim_imports(name)
        assert "train" not in imports and "<dynamic>" not in imports, (name, imports)


def test_the_report_modules_import_each_other_without_a_cycle():
    graph = {n: _ecim_imports(n) & set(REPORT_SIDE) for n in REPORT_SIDE}
    done, stack = set(), []

    def visit(n):
        assert n not in stack, "import cycle: " + " -> ".join(stack[stack.index(n):] + [n])
        if n in done:
            return
        stack.append(n)
        for m in sorted(graph[n]):
            visit(m)
        stack.pop()
        done.add(n)
    for n in REPORT_SIDE:
        visit(n)
    # the shared analysis is imported by the three that render it, and imports none of them
    assert {"analysis"} <= graph["report_claims"] & graph["report_figures"] & graph["report"]
    assert not graph["analysis"] & {"report", "report_claims", "report_figures"}


@pytest.mark.parametrize("modules", [("ecim_ref.evidence.report", "ecim_ref.evidence.plot", "ecim_ref.evidence.paper_audit")])
def test_report_plot_and_audit_import_without_torch_or_mujoco(modules):
    code = "\n".join([
        "import importlib, sys",
        *(f"importlib.import_module({m!r})" for m in modules),
        "bad = sorted(k for k in sys.modules if k.split('.')[0] in ('torch', 'mujoco'))",
        "assert not bad, bad[:5]",
        "print('ok')"])
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


def test_the_report_command_runs_without_torch_or_mujoco(tmp_path):
    """`python -m ecim_ref report` end to end on a synthetic results directory, torch and MuJoCo never loaded."""
    from test_report import write_run
    for v in ("ppo", "ecim"):
        for s in (1, 2):
            write_run(tmp_path, v, "flat", s)
    code = "\n".join([
        "import sys",
        "from ecim_ref.__main__ import main",
        f"assert main(['report', {str(tmp_path)!r}]) == 0",
        "bad = sorted(k for k in sys.modules if k.split('.')[0] in ('torch', 'mujoco'))",
        "assert not bad, bad[:5]"])
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "report" / "report.md").is_file() and r.stdout.strip().endswith("report.md")
