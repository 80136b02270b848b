"""`cut`: a run's first N iterations are the run folder of N iterations, bit for bit."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ecim_ref import config as C
from ecim_ref.evaluate import make_evaluator
from ecim_ref.evidence.cut import cut_run
from ecim_ref.run_folder import CONFIG, EVAL, METRICS, POLICY, TIMING, CheckpointError, load_checkpoint, policy_at
from ecim_ref.train import train

pytestmark = [pytest.mark.mujoco, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]


def _cfg(iterations):
    cfg = C.TrainConfig(variant="ecim", terrain="rough", budget="smoke", seed=1, nthread=1, torch_threads=1,
                        ecim=C.variant_config("ecim"))
    cfg.iterations = iterations
    return cfg


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A run of 4 iterations that kept its policy at 2, and a run of 2."""
    d = tmp_path_factory.mktemp("cut")
    ev = make_evaluator()
    train(_cfg(4), d / "long", progress=False, evaluator=ev, keep_policy_at=(2,))
    train(_cfg(2), d / "short", progress=False, evaluator=ev)
    return d


def test_the_cut_of_a_long_run_is_the_short_run(runs):
    out = cut_run(runs / "long", 2, runs / "cut")
    assert sorted(p.name for p in out.iterdir()) == sorted([CONFIG, METRICS, TIMING, EVAL, POLICY])
    for name in (METRICS, EVAL):  # deterministic logs: the same text
        assert (out / name).read_text() == (runs / "short" / name).read_text(), name
    cut_t, short_t = ((p / TIMING).read_text().splitlines() for p in (out, runs / "short"))
    assert cut_t[0] == short_t[0] and len(cut_t) == len(short_t) == 3  # same columns and rows; wall clock differs
    a, b = load_checkpoint(out / POLICY), load_checkpoint(runs / "short" / POLICY)
    assert a["iteration"] == b["iteration"] == 2 and a["config"] == b["config"]
    assert set(a["ac"]) == set(b["ac"]) and all((a["ac"][k] == b["ac"][k]).all() for k in a["ac"])
    ca, cb = (json.loads((p / CONFIG).read_text()) for p in (out, runs / "short"))
    assert ca.pop("cut") == {"from_iterations": 4, "policy": policy_at(2)}
    del ca["code"], cb["code"]  # the commit each ran at
    assert ca == cb
    # the long run kept only the one extra file, and a resume of the cut run trains nothing
    assert (runs / "long" / policy_at(2)).is_file() and not (runs / "long" / policy_at(4)).exists()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert train(_cfg(2), out, resume=True, progress=False).iteration == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_cut_that_cannot_be_made_is_refused_and_writes_nothing(runs, tmp_path):
    with pytest.raises(ValueError, match="multiple of the run's evaluation interval 2"):
        cut_run(runs / "long", 3, tmp_path / "a")
    with pytest.raises(ValueError, match="between 0 and the run's 4"):
        cut_run(runs / "long", 4, tmp_path / "a")
    train(_cfg(4), tmp_path / "partial", progress=False, stop_after=1, keep_policy_at=(2,))
    with pytest.raises(ValueError, match="has logged 1 iterations, fewer than --iterations 2"):
        cut_run(tmp_path / "partial", 2, tmp_path / "a")
    shutil.rmtree(tmp_path / "partial")
    nokeep = tmp_path / "nokeep"
    shutil.copytree(runs / "long", nokeep)
    (nokeep / policy_at(2)).unlink()
    with pytest.raises(CheckpointError, match="did not keep its policy at 2"):
        cut_run(nokeep, 2, tmp_path / "a")
    shutil.rmtree(nokeep)
    assert not (tmp_path / "a").exists()
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(ValueError, match="exists and is not an empty folder"):
        cut_run(runs / "long", 2, tmp_path / "full")
    r = subprocess.run([sys.executable, "-m", "ecim_ref", "cut", str(runs / "long"), "--iterations", "3",
                        "--out", str(tmp_path / "b")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and r.stderr.startswith("error: --iterations")
    assert not (tmp_path / "b").exists() and list(tmp_path.iterdir()) == [tmp_path / "full"]
