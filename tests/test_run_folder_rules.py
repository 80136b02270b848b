"""A run folder is never overwritten: refused without --resume, continued only as the same run, one
writer at a time, faults that lose at most the iterations since the last checkpoint, and every command
that writes beside runs kept off a run's own files (run_folder.py's rules, train.open_folder)."""
import errno
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT

from ecim_ref import config as C
from ecim_ref import run_folder as R
from ecim_ref import settings as S

SMOKE = ["--budget", "smoke", "--nthread", "1", "--torch-threads", "1", "--no-progress", "--no-eval"]


class _Result:
    def __init__(self, returncode, stderr, stdout=""):
        self.returncode, self.stderr, self.stdout = returncode, stderr, stdout


@pytest.fixture
def cli(capsys):
    """`python -m ecim_ref ARGS` in this process (ecim_ref.__main__.main: the command line's own error
    handling), its exit status and output."""
    from ecim_ref.__main__ import main

    def run(*args):
        capsys.readouterr()
        try:
            rc = main([str(a) for a in args])
        except SystemExit as e:  # argparse: --help, a bad option
            rc = e.code
        out = capsys.readouterr()
        return _Result(rc, out.err, out.out)
    return run


def _cfg(**kw) -> C.TrainConfig:
    return C.TrainConfig(**{**dict(variant="ppo", terrain="flat", seed=1, budget="smoke", nthread=1,
                                   torch_threads=1), **kw})


def _fake_run(out: Path, cfg: C.TrainConfig, rows: int = 3, policy: bool = True) -> dict:
    """A folder holding what a smoke run of cfg leaves (no training): {name: bytes} of its files."""
    out.mkdir(parents=True, exist_ok=True)
    d = {**S.expected_config(cfg), "code": {"commit": "f" * 40, "dirty": False}}
    (out / R.CONFIG).write_text(json.dumps(d, indent=2, sort_keys=True) + "\n")
    (out / R.METRICS).write_text("iteration,x\n" + "".join(f"{i},0.5\n" for i in range(1, rows + 1)))
    if policy:
        (out / R.POLICY).write_bytes(b"a policy")
    return _snapshot(out)


def _snapshot(out: Path) -> dict:
    """{path inside OUT: bytes} of every file under OUT."""
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(Path(out).rglob("*")) if p.is_file()}


def _one_line(r) -> str:
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


# ------------------------------------------------------------------------------------ 1. refused without --resume
def test_a_folder_holding_a_run_is_refused_without_resume_and_left_as_it_was(tmp_path, cli):
    before = _fake_run(tmp_path / "run", _cfg())
    line = _one_line(cli("train", *SMOKE, "--out", tmp_path / "run"))
    assert "already holds a run (config.json, metrics.csv, policy.pt)" in line
    assert "--resume" in line and "another --out" in line
    assert _snapshot(tmp_path / "run") == before  # nothing written, not even the lock
    only_config = tmp_path / "c"
    only_config.mkdir()
    (only_config / R.CONFIG).write_text("{}")
    assert "already holds a run (config.json)" in _one_line(cli("train", *SMOKE, "--out", only_config))
    assert "is a file, not a run folder" in _one_line(cli("train", *SMOKE, "--out", only_config / R.CONFIG))


def test_run_files_lists_the_files_of_a_run_and_only_those(tmp_path):
    assert R.run_files(tmp_path) == [] == R.run_files(tmp_path / "absent")
    (tmp_path / R.LOCK).write_text("{}")
    (tmp_path / "notes.txt").write_text("")
    assert R.run_files(tmp_path) == []  # a lock or a stray file is not a run
    (tmp_path / "policy_it50.pt").write_bytes(b"")
    (tmp_path / R.EVAL).write_text("")
    assert R.run_files(tmp_path) == [R.EVAL, "policy_it50.pt"]


# ------------------------------------------------------------------------------- 2. --resume: the same run only
def test_resume_names_the_fields_in_which_config_json_differs_and_keeps_it(tmp_path, cli):
    d = tmp_path / "run"
    d.mkdir()
    (d / R.CONFIG).write_text('{"terrain": "rough", "seed": 5}')
    line = _one_line(cli("train", "--resume", *SMOKE, "--out", d))
    assert "config.json holds another run than this command's" in line
    assert "seed (5 there, 1 here)" in line and "terrain (rough there, flat here)" in line
    assert "budget (standard there, smoke here)" in line
    assert _snapshot(d) == {R.CONFIG: b'{"terrain": "rough", "seed": 5}'}


def test_resume_of_an_unreadable_config_json_is_an_error_naming_the_file(tmp_path, cli):
    for text in ('{"terrain": ', '["a list"]', '{"no_such_field": 1}'):
        d = tmp_path / str(len(text))
        d.mkdir()
        (d / R.CONFIG).write_text(text)
        line = _one_line(cli("train", "--resume", *SMOKE, "--out", d))
        assert line.startswith(f"error: cannot read {d / R.CONFIG}: "), line
        assert _snapshot(d) == {R.CONFIG: text.encode()}


def test_config_differences_is_the_one_comparison_of_a_saved_configuration():
    cfg = _cfg(variant="ecim", terrain="rough")
    saved = S.expected_config(cfg)
    assert S.config_differences(saved, cfg) == {}
    other = {**saved, "nthread": 7, "device": "cuda", "code": {"commit": "x"}, "resumed": [], "evaluation": {}}
    assert S.config_differences(other, cfg) == {}  # where and how it runs, and training's records: the same run
    assert S.config_differences({**saved, "seed": 2}, cfg) == {"seed": (2, 1)}
    changed = json.loads(json.dumps(saved))
    changed["resolved_budget"]["num_steps"] = 9  # the budget as recorded, not as defined today
    assert list(S.config_differences(changed, cfg)) == ["resolved_budget.num_steps"]
    assert S.config_differences({"variant": "ecim", "terrain": "rough", "budget": "smoke"}, cfg) == {}  # defaults
    unset = dict(saved, ecim=None)  # an ECIM variant without its configuration gets the variant's (as training)
    assert S.config_differences(unset, cfg) == {}
    with pytest.raises(ValueError, match="unknown config key"):
        S.config_differences({"bogus": 1}, cfg)


@pytest.mark.mujoco
@pytest.mark.slow
def test_resume_of_a_folder_holding_only_a_runs_config_json_trains_it_and_keeps_the_file(tmp_path, monkeypatch):
    """A run killed before its first checkpoint leaves config.json alone: --resume starts it at iteration 0
    with that file left as it is (not rewritten: the same inode), ending where an uninterrupted run ends."""
    from ecim_ref import train as T
    cfg = _cfg(variant="ecim")
    T.train(cfg, tmp_path / "full", progress=False)
    d = tmp_path / "killed"
    T.Trainer(_cfg(variant="ecim"), d).write_config()  # what the killed run left
    ino, text = os.stat(d / R.CONFIG).st_ino, (d / R.CONFIG).read_text()
    T.train(_cfg(variant="ecim"), d, resume=True, progress=False)
    assert os.stat(d / R.CONFIG).st_ino == ino and (d / R.CONFIG).read_text() == text
    assert (d / R.METRICS).read_text() == (tmp_path / "full" / R.METRICS).read_text()
    # used only as what a run wrote, by this code: a hand-written one or another commit's is refused
    hand = tmp_path / "hand"
    hand.mkdir()
    (hand / R.CONFIG).write_text(json.dumps(C.to_dict(cfg)))
    with pytest.raises(R.FolderError, match="was not written by a run .*lacks resolved_budget, code"):
        T.train(cfg, hand, resume=True, progress=False)
    other = tmp_path / "other"
    T.Trainer(_cfg(variant="ecim"), other).write_config()
    monkeypatch.setattr(T, "code_version", lambda: {"commit": "0" * 40, "dirty": False})
    with pytest.raises(R.FolderError, match="records commit .*this code is 000000000000"):
        T.train(cfg, other, resume=True, progress=False)
    assert R.run_files(hand) == R.run_files(other) == [R.CONFIG]


# ---------------------------------------------------------------------------------------- 3. one writer at a time
HOLD = ("import sys, time; from ecim_ref.run_folder import WriterLock; WriterLock(sys.argv[1]).acquire(); "
        "print('held', flush=True); time.sleep(120)")


def test_a_second_writer_is_refused_with_the_holders_pid_and_a_dead_holders_lock_is_taken_over(tmp_path, capsys,
                                                                                                  cli):
    d = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(d)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert holder.stdout.readline().strip() == "held"
        line = _one_line(cli("train", *SMOKE, "--out", d))
        assert f"is being written by pid {holder.pid} on " in line and "another --out" in line
        assert _snapshot(d).keys() == {R.LOCK}  # the second writer wrote nothing
        with pytest.raises(R.FolderError, match=f"pid {holder.pid}"):
            R.WriterLock(d).acquire()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert json.loads((d / R.LOCK).read_text())["pid"] == holder.pid  # left behind by the kill
    with R.WriterLock(d):
        assert f"was left by pid {holder.pid}" in capsys.readouterr().err
        assert json.loads((d / R.LOCK).read_text())["pid"] == os.getpid()
    assert not (d / R.LOCK).exists()


def test_a_lock_naming_a_live_process_without_flock_is_held_and_a_reused_pid_is_dead(tmp_path):
    import socket
    me = dict(pid=os.getpid(), host=socket.gethostname(), start=R._proc_start(os.getpid()))
    parent = dict(me, pid=os.getppid(), start=R._proc_start(os.getppid()))
    (tmp_path / R.LOCK).write_text(json.dumps(parent))  # a live process on this host named in it
    with pytest.raises(R.FolderError, match=f"pid {os.getppid()}"):
        R.WriterLock(tmp_path).acquire()
    assert R._runs(os.getppid(), parent["start"]) and not R._runs(os.getppid(), "1")  # "1": another start
    (tmp_path / R.LOCK).write_text(json.dumps(dict(parent, host="elsewhere")))
    with pytest.raises(R.FolderError, match="another host: remove .*writer.lock"):
        R.WriterLock(tmp_path).acquire()


def test_a_refused_lock_leaves_no_folder_it_made(tmp_path):
    lock = R.WriterLock(tmp_path / "new" / "run").acquire()
    lock.release()
    assert not (tmp_path / "new" / "run").exists()


# ------------------------------------------------------------------------ 4. faults lose at most since a checkpoint
def test_temp_files_a_killed_writer_left_are_removed_and_nothing_else(tmp_path):
    for name in (".checkpoint.pt.tmp123", ".metrics.csv.tmp9", ".policy_it50.pt.tmp4", ".notes.tmp1", "a.tmp2"):
        (tmp_path / name).write_text("")
    assert sorted(R.remove_stale_temp_files(tmp_path)) == [".checkpoint.pt.tmp123", ".metrics.csv.tmp9",
                                                           ".policy_it50.pt.tmp4"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [".notes.tmp1", "a.tmp2"]


def _full_disk(monkeypatch, name: str, nth: int):
    """files.open: the nth temp file of run file `name` fills the disk halfway through its write."""
    from ecim_ref import files
    seen = []

    class Full:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.f.close()

        def write(self, data):
            self.f.write(data[:len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __getattr__(self, k):
            return getattr(self.f, k)

    def fake_open(path, mode="r", *a, **k):
        f = open(path, mode, *a, **k)
        if Path(path).name.startswith(f".{name}.tmp"):
            seen.append(path)
            if len(seen) == nth:
                return Full(f)
        return f
    monkeypatch.setattr(files, "open", fake_open, raising=False)


@pytest.mark.mujoco
@pytest.mark.slow
@pytest.mark.parametrize("name", [R.CHECKPOINT, R.METRICS])
def test_a_full_disk_stops_the_run_with_one_line_and_keeps_the_last_checkpoint_and_every_row(tmp_path, monkeypatch,
                                                                                           capsys, name):
    from ecim_ref import train as T
    from ecim_ref.__main__ import main
    full = tmp_path / "full"
    T.train(_cfg(), full, progress=False)
    d = tmp_path / "run"
    _full_disk(monkeypatch, name, nth=2)  # the second checkpoint (iteration 2), or the logs written with it
    assert main(["train", *SMOKE, "--out", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"cannot write {d / name}: No space left on device" in err[0], err
    assert "stopped at iteration 2" in err[0] and "checkpoint of iteration" in err[0] and "--resume" in err[0]
    assert not [p.name for p in d.iterdir() if ".tmp" in p.name]  # no half-written temp file left
    assert not (d / R.LOCK).exists()
    kept = R.load_checkpoint(d / R.CHECKPOINT)["iteration"]
    assert kept == (1 if name == R.CHECKPOINT else 2)  # the previous checkpoint, or the new one if it was written
    rows = (d / R.METRICS).read_text().splitlines()
    assert rows == (full / R.METRICS).read_text().splitlines()[:2]  # every row logged before: intact
    monkeypatch.undo()
    T.train(_cfg(), d, resume=True, progress=False)
    assert (d / R.METRICS).read_text() == (full / R.METRICS).read_text()


@pytest.mark.mujoco
@pytest.mark.slow
def test_a_run_that_dies_right_after_a_checkpoint_has_the_policy_kept_at_that_iteration(tmp_path, monkeypatch):
    """The slim policies are written before the checkpoint of their iteration: a run that dies right after
    that checkpoint resumes from it with the policy on disk (written after it, the policy would be lost:
    the resume starts past its iteration)."""
    from ecim_ref import train as T
    T.train(_cfg(), tmp_path / "full", progress=False, keep_policy_at=(2,))
    real = T.Trainer.save

    def die_after_2(self):
        real(self)
        if self.iteration == 2:
            raise KeyboardInterrupt  # the process ends here
    monkeypatch.setattr(T.Trainer, "save", die_after_2)
    with pytest.raises(KeyboardInterrupt):
        T.train(_cfg(), tmp_path / "run", progress=False, keep_policy_at=(2,))
    monkeypatch.undo()
    T.train(_cfg(), tmp_path / "run", resume=True, progress=False, keep_policy_at=(2,))
    a, b = (R.load_checkpoint(tmp_path / x / "policy_it2.pt") for x in ("full", "run"))
    assert a["iteration"] == b["iteration"] == 2
    assert all((a["ac"][k] == b["ac"][k]).all() for k in a["ac"])


@pytest.mark.mujoco
@pytest.mark.slow
def test_a_run_that_dies_between_its_last_checkpoint_and_its_logs_gets_them_on_resume(tmp_path, monkeypatch):
    """The last checkpoint is the whole run: a resume from it writes the logs it holds (a kill left them at
    the checkpoint before) and trains nothing; config.json is not rewritten (the same inode)."""
    from ecim_ref import train as T
    full = tmp_path / "full"
    T.train(_cfg(), full, progress=False)
    real = T.Trainer.write_logs

    def die_at_end(self):
        if self.iteration == self.budget.iterations:
            raise KeyboardInterrupt  # the process ends between checkpoint.pt and metrics.csv
        real(self)
    monkeypatch.setattr(T.Trainer, "write_logs", die_at_end)
    with pytest.raises(KeyboardInterrupt):
        T.train(_cfg(), tmp_path / "run", progress=False)
    monkeypatch.undo()
    run = tmp_path / "run"
    assert R.logged_iterations(run) == 2 and R.load_checkpoint(run / R.CHECKPOINT)["iteration"] == 3
    ino = os.stat(run / R.CONFIG).st_ino
    assert T.train(_cfg(), run, resume=True, progress=False).iteration == 3
    assert (run / R.METRICS).read_text() == (full / R.METRICS).read_text()
    assert os.stat(run / R.CONFIG).st_ino == ino


# ------------------------------------------------------------------- 5. every command that writes beside runs
def test_files_written_beside_runs_never_land_on_a_runs_own_file(tmp_path, cli):
    run = tmp_path / "run"
    before = _fake_run(run, _cfg())
    (run / "videos").mkdir()
    (run / "videos" / "iter_000002.gif").write_bytes(b"GIF89a")
    before["videos/iter_000002.gif"] = b"GIF89a"  # a training clip
    cases = [(["export", run / "policy.pt", "--out", run / "policy.pt"], "--out"),
             (["export", run / "policy.pt", "--out", run / "config"], "--out"),  # its FILE.json: run/config.json
             (["play", run / "policy.pt", "--out", run / "videos" / "iter_000002.gif"], "--out"),
             (["plot", run, "--out", run / "metrics.csv"], "--out"),
             (["gait", run / "policy.pt", "--out", run / "eval.csv"], "--out"),
             (["evaluate", run / "policy.pt", "--json", run / "config.json"], "--json"),
             (["report", tmp_path, "--out", run], "--out")]
    for args, option in cases:
        line = _one_line(cli(*args))
        assert f"error: {option} " in line and "give another" in line, (args, line)
    assert _snapshot(run) == before


def test_a_report_is_regenerated_in_its_own_folder_but_never_into_a_run_or_a_results_folder(tmp_path):
    from ecim_ref.evidence.report import build_report
    _fake_run(tmp_path / "results" / "runs" / "ppo" / "flat" / "seed1", _cfg())
    for out in (tmp_path / "results", tmp_path / "results" / "runs" / "ppo" / "flat" / "seed1"):
        with pytest.raises(R.FolderError, match="holds a run .*give another --out"):
            build_report(tmp_path / "results", out)
    R.refuse_run_folder(tmp_path / "results" / "report")  # a report folder (absent or holding a report): fine
    R.refuse_run_file(tmp_path / "results" / "walk.gif")
    R.refuse_run_file(tmp_path / "results" / "runs" / "ppo" / "flat" / "seed1" / "policy.ts")  # a new file


def test_a_sweep_into_a_run_folder_is_refused(tmp_path, cli):
    _fake_run(tmp_path / "run", _cfg())
    line = _one_line(cli("sweep", "--out", tmp_path / "run", "--budget", "smoke"))
    assert "is a run's folder" in line and "another --out" in line


def test_reproduce_checks_every_run_folder_before_it_trains_any(tmp_path):
    """A plan whose later run folder would be refused (here a hand-written config.json, which the plan's
    comparison finds equal) trains nothing: the first run's folder is never made."""
    from ecim_ref.evidence.plan import make_plan
    from ecim_ref.evidence.reproduce import reproduce
    plan = make_plan("smoke", out=tmp_path)
    last = plan[-1]
    last.out.mkdir(parents=True)
    (last.out / R.CONFIG).write_text(json.dumps(C.to_dict(last.cfg)))  # no resolved budget, no code record
    with pytest.raises(R.FolderError, match="was not written by a run"):
        reproduce("smoke", out=tmp_path, calibration=False, progress=False, echo=lambda *a: None)
    assert not plan[0].out.exists()


def test_train_help_says_what_resume_does_with_a_folder_holding_only_config_json(cli):
    r = cli("train", "--help")
    text = " ".join(r.stdout.split())
    assert "holding only the config.json a run wrote at its start" in text and "never rewritten" in text
    assert "writer.lock" in text


def test_the_lock_holds_its_writers_pid_host_and_start(tmp_path):
    import socket
    with R.WriterLock(tmp_path) as lock:
        d = json.loads(lock.path.read_text())
        assert (d["pid"], d["host"]) == (os.getpid(), socket.gethostname()) and d["since"]
        assert d["start"] == R._proc_start(os.getpid())
