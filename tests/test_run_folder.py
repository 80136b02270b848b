"""run_folder.py: a run folder's files, read without the training loop."""
import subprocess
import sys
from pathlib import Path

import pytest

from ecim_ref import run_folder as R


def test_a_folder_is_finished_with_its_policy_and_every_metrics_row(tmp_path):
    assert R.logged_iterations(tmp_path) == 0 and not R.is_finished(tmp_path, 3)
    (tmp_path / R.METRICS).write_text("iteration,x\n1,0.5\n2,0.4\n3,0.3\n")
    assert R.logged_iterations(tmp_path) == 3 and not R.is_finished(tmp_path, 3)  # no policy yet
    (tmp_path / R.POLICY).write_bytes(b"")
    assert R.is_finished(tmp_path, 3) and not R.is_finished(tmp_path, 4)


def test_a_missing_or_damaged_checkpoint_is_a_one_line_checkpoint_error(tmp_path):
    with pytest.raises(R.CheckpointError, match="no checkpoint at"):
        R.load_checkpoint(tmp_path / "none.pt")
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(R.CheckpointError, match="cannot read checkpoint"):
        R.load_checkpoint(tmp_path / "bad.pt")


def test_importing_it_imports_neither_torch_nor_mujoco():
    code = ("import sys, ecim_ref.run_folder; "
            "bad = [m for m in ('torch', 'mujoco') if m in sys.modules]; assert not bad, bad")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_cpu_clock_counts_this_process_cpu_and_the_hosts_steal():
    import math
    import time
    from ecim_ref.run_folder import cpu_clock
    c0, s0 = cpu_clock()
    t = time.perf_counter()
    while cpu_clock()[0] - c0 < 0.15 and time.perf_counter() - t < 60:  # busy: CPU time grows
        pass                                                            # (however busy the machine is)
    c1, s1 = cpu_clock()
    assert 0.15 <= c1 - c0 <= time.perf_counter() - t + 0.01  # one thread: no more CPU than wall clock
    time.sleep(0.3)  # asleep: it hardly grows
    assert cpu_clock()[0] - c1 < 0.1
    if Path("/proc/stat").is_file():
        assert math.isfinite(s0) and 0.0 <= s0 <= s1
    else:
        assert math.isnan(s0)


def test_every_timing_row_has_its_cpu_and_steal_seconds(tmp_path):
    import math
    from ecim_ref import config as C
    from ecim_ref.files import read_numbers
    from ecim_ref.train import train
    cfg = C.TrainConfig(variant="ppo", terrain="flat", seed=1, budget="smoke", nthread=1, torch_threads=1)
    train(cfg, tmp_path, progress=False, stop_after=2)
    rows = read_numbers(tmp_path / "timing.csv")
    assert len(rows) == 2
    for r in rows:  # one thread of each: the process cannot use much more CPU than 2 x the iteration's wall
        assert 0.0 < r["cpu_s"] <= 2.0 * (r["collect_s"] + r["learn_s"]) + 0.05
        assert r["steal_s"] >= 0.0 or (math.isnan(r["steal_s"]) and not Path("/proc/stat").is_file())
