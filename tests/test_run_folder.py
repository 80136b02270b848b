"""run_folder.py: a run folder's files, read without the training loop."""
import subprocess
import sys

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
