"""The map points at code that runs: every function PAPER_NOTES.md names for eqs. (1)-(16)
is called by one smoke iteration of ECIM training, and every one it names for eqs. (17)-(26)
by an evaluation or the report (traced with sys.setprofile)."""

import re
import sys
import tempfile

import pytest

from conftest import ROOT
from ecim_ref import config as C
from ecim_ref.train import Trainer

pytestmark = pytest.mark.mujoco

ALGORITHM_ROWS = re.compile(r"^Eq\. \((\d+)\)$|^Sec\. 2\.3")


def mapped_functions(first: int = 1, last: int = 16, sections: bool = True) -> dict:
    """{paper row: [(path, qualified name), ...]} of the map rows for eqs. (first)-(last) (and Sec. 2.3)."""
    text = (ROOT / "PAPER_NOTES.md").read_text()
    section = text.split("## Map: paper -> code", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3:
            continue
        m = ALGORITHM_ROWS.match(cells[0])
        if not m or (m.group(1) and not first <= int(m.group(1)) <= last) or (not m.group(1) and not sections):
            continue
        refs = re.findall(r"`(ecim_ref/[\w/]+\.py):([\w.]+)`", cells[2])
        rows[cells[0]] = refs
    return rows


def traced(fn) -> set:
    """(file, qualified name) of every Python function that fn() calls."""
    seen = set()

    def profile(frame, event, arg):
        if event == "call":
            seen.add((frame.f_code.co_filename, frame.f_code.co_qualname))

    sys.setprofile(profile)
    try:
        fn()
    finally:
        sys.setprofile(None)
    return seen


def traced_calls(cfg: C.TrainConfig) -> set:
    """(file, qualified name) of every Python function called by one training iteration."""
    with tempfile.TemporaryDirectory() as d:
        return traced(lambda: Trainer(cfg, d).iterate())


def _missing(rows: dict, calls: set) -> list[str]:
    missing = []
    for paper, refs in rows.items():
        for path, name in refs:
            file = str(ROOT / path)
            qual = f"{name}.__init__" if name[:1].isupper() and "." not in name else name  # a class: its constructor
            if (file, qual) not in calls:
                missing.append(f"{paper}: {path}:{name}")
    return missing


def test_the_map_names_every_algorithm_equation():
    rows = mapped_functions()
    for n in range(1, 17):
        assert any(k == f"Eq. ({n})" for k in rows), f"eq. ({n}) has no map row"
    assert all(refs for refs in rows.values()), [k for k, v in rows.items() if not v]


def test_every_function_the_map_names_for_eqs_1_to_16_runs_in_training():
    rows = mapped_functions()
    calls = set()
    for schedule in ("decay", "paper"):  # eq. (6) has two readings; each schedule runs one
        cfg = C.TrainConfig(variant="ecim", terrain="rough", budget="smoke", seed=1, nthread=1, torch_threads=1)
        cfg.ecim = C.variant_config("ecim")
        cfg.ecim.entropy_schedule = schedule
        calls |= traced_calls(cfg)
    missing = _missing(rows, calls)
    assert not missing, "mapped but never called by training: " + "; ".join(missing)


def test_every_function_the_map_names_for_eqs_17_to_26_runs_in_an_evaluation_or_the_report(tmp_path):
    """An evaluation of a committed policy (eqs. (17)-(21), (23)-(25)) and the report of the archived
    evidence set (eqs. (22), (26) and Table 9's spread), both traced."""
    from ecim_ref.evaluate import evaluate_policy, load_policy
    from ecim_ref.evidence.report import build_report
    from ecim_ref.settings import from_dict
    rows = mapped_functions(17, 26, sections=False)
    assert sorted(int(k[5:-1]) for k in rows) == list(range(17, 27)), sorted(rows)
    archive = ROOT / "evidence" / "archive"
    ac, cfg = load_policy(archive / "runs" / "ppo" / "flat" / "seed1" / "policy.pt")
    calls = traced(lambda: evaluate_policy(ac.act_inference, "flat", 2, 0.1, 0, 1, env_cfg=from_dict(cfg).env))
    calls |= traced(lambda: build_report(archive, tmp_path / "report", n_boot=20))
    missing = _missing(rows, calls)
    assert not missing, "mapped but never called by an evaluation or the report: " + "; ".join(missing)
