"""The map points at code that runs: every function PAPER_NOTES.md names for eqs. (1)-(16)
is called by one smoke iteration of ECIM training (traced with sys.setprofile)."""

import re
import sys
import tempfile

import pytest

from conftest import ROOT
from ecim_ref import config as C
from ecim_ref.train import Trainer

pytestmark = pytest.mark.mujoco

ALGORITHM_ROWS = re.compile(r"^Eq\. \((\d+)\)$|^Sec\. 2\.3")


def mapped_functions() -> dict:
    """{paper row: [(path, qualified name), ...]} of the map rows for eqs. (1)-(16) and Sec. 2.3."""
    text = (ROOT / "PAPER_NOTES.md").read_text()
    section = text.split("## Map: paper -> code", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3:
            continue
        m = ALGORITHM_ROWS.match(cells[0])
        if not m or (m.group(1) and int(m.group(1)) > 16):
            continue
        refs = re.findall(r"`(ecim_ref/[\w/]+\.py):([\w.]+)`", cells[2])
        rows[cells[0]] = refs
    return rows


def traced_calls(cfg: C.TrainConfig) -> set:
    """(file, qualified name) of every Python function called by one training iteration."""
    seen = set()

    def profile(frame, event, arg):
        if event == "call":
            seen.add((frame.f_code.co_filename, frame.f_code.co_qualname))

    with tempfile.TemporaryDirectory() as d:
        sys.setprofile(profile)
        try:
            Trainer(cfg, d).iterate()
        finally:
            sys.setprofile(None)
    return seen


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
    missing = []
    for paper, refs in rows.items():
        for path, name in refs:
            file = str(ROOT / path)
            qual = f"{name}.__init__" if name[:1].isupper() and "." not in name else name  # a class: its constructor
            if (file, qual) not in calls:
                missing.append(f"{paper}: {path}:{name}")
    assert not missing, "mapped but never called by training: " + "; ".join(missing)
