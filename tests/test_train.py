"""The shared training loop: determinism, resume, checkpoints, the CLI and every variant."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from ecim_ref import config as C
from ecim_ref.evaluate import make_evaluator
from ecim_ref.run_folder import CHECKPOINT, METRICS, CheckpointError, FolderError, load_checkpoint
from ecim_ref.train import train

pytestmark = [pytest.mark.mujoco, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]


def _cfg(variant="ppo", terrain="flat", seed=1):
    return C.TrainConfig(variant=variant, terrain=terrain, budget="smoke", seed=seed, nthread=1, torch_threads=1)


def _same(a, b, path="") -> None:
    """Recursive exact equality of checkpoint contents (tensors, arrays, dicts, lists)."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for k in a:
            if k != "timing":  # wall-clock figures are kept apart on purpose
                _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]")
    elif torch.is_tensor(a):
        assert torch.equal(a, b), path
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b), path
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), path
    else:
        assert a == b, path


def test_same_seed_gives_identical_logs_and_checkpoints(tmp_path):
    ev = make_evaluator()
    train(_cfg("ecim", "rough"), tmp_path / "a", progress=False, evaluator=ev)
    train(_cfg("ecim", "rough"), tmp_path / "b", progress=False, evaluator=ev)
    assert (tmp_path / "a" / METRICS).read_text() == (tmp_path / "b" / METRICS).read_text()
    assert (tmp_path / "a" / "eval.csv").read_text() == (tmp_path / "b" / "eval.csv").read_text()
    _same(load_checkpoint(tmp_path / "a" / CHECKPOINT), load_checkpoint(tmp_path / "b" / CHECKPOINT))
    train(_cfg("ecim", "rough", seed=2), tmp_path / "c", progress=False)
    assert (tmp_path / "a" / METRICS).read_text() != (tmp_path / "c" / METRICS).read_text()


@pytest.mark.parametrize("variant", ["ppo", "ecim"])
def test_interrupted_and_resumed_run_equals_an_uninterrupted_one(tmp_path, variant):
    full = train(_cfg(variant, "rough"), tmp_path / "full", progress=False)
    part = train(_cfg(variant, "rough"), tmp_path / "part", progress=False, stop_after=1)
    assert part.iteration == 1
    resumed = train(_cfg(variant, "rough"), tmp_path / "part", resume=True, progress=False)
    assert resumed.iteration == full.iteration == C.BUDGETS["smoke"].iterations
    assert (tmp_path / "full" / METRICS).read_text() == (tmp_path / "part" / METRICS).read_text()
    _same(load_checkpoint(tmp_path / "full" / CHECKPOINT), load_checkpoint(tmp_path / "part" / CHECKPOINT))


def test_a_run_resumes_only_on_its_own_environment(tmp_path):
    """The checkpoint holds the robots' rows, origins and simulation state of its environment: resumed on
    another grid (a run started before legged_gym's grid, resumed with today's defaults), its robots would stand
    on tiles of the other grid, so it is an error naming the settings, and the settings it ran with resume it."""
    import dataclasses
    old = _cfg("ppo", "rough")
    old.env = dataclasses.replace(old.env, **C.PRE_GRID)
    train(old, tmp_path, progress=False, stop_after=1)
    with pytest.raises(FolderError, match=r"another run than this command's: env.border \(5.0 there, 25.0 here\), "
                                        r"env.num_cols \(4 there, 20 here\)"):
        train(_cfg("ppo", "rough"), tmp_path, resume=True, progress=False)
    again = _cfg("ppo", "rough")
    again.env = dataclasses.replace(again.env, **C.PRE_GRID)
    assert train(again, tmp_path, resume=True, progress=False).iteration == C.BUDGETS["smoke"].iterations


def test_a_shorter_budget_is_the_prefix_of_a_longer_one(tmp_path):
    """Nothing in training depends on the total iterations: a run of N iterations is the
    first N iterations of a longer run, logs, evaluations and learner state alike (N a multiple
    of eval_every, so that both evaluate at N). This is what lets a plateau seen in a long run
    stand for the shorter budget."""
    ev = make_evaluator()
    short, long_ = _cfg("ecim", "rough"), _cfg("ecim", "rough")
    short.iterations, long_.iterations = 2, 4
    train(short, tmp_path / "short", progress=False, evaluator=ev)
    train(long_, tmp_path / "long", progress=False, evaluator=ev)
    for name in (METRICS, "eval.csv"):
        a = (tmp_path / "short" / name).read_text().splitlines()
        b = (tmp_path / "long" / name).read_text().splitlines()
        assert len(b) > len(a) > 1, name
        assert b[:len(a)] == a, name
    train(long_, tmp_path / "long_at_2", progress=False, evaluator=ev, stop_after=2)
    a, b = load_checkpoint(tmp_path / "short" / CHECKPOINT), load_checkpoint(tmp_path / "long_at_2" / CHECKPOINT)
    for k in ("iteration", "env_steps", "lr", "ac", "optimizer", "gen_act", "gen_mb", "objective",
              "env", "obs", "rows", "evals"):
        _same(a[k], b[k], k)


def test_a_resumed_run_keeps_its_first_commit_and_records_each_resume(tmp_path, monkeypatch):
    import json
    from ecim_ref import train as T
    monkeypatch.setattr(T, "code_version", lambda: {"commit": "a" * 40, "dirty": False})
    train(_cfg("ppo", "flat"), tmp_path, progress=False, stop_after=1)
    monkeypatch.setattr(T, "code_version", lambda: {"commit": "b" * 40, "dirty": True})
    train(_cfg("ppo", "flat"), tmp_path, resume=True, progress=False)
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["code"] == {"commit": "a" * 40, "dirty": False}
    assert cfg["resumed"] == [{"iteration": 1, "commit": "b" * 40, "dirty": True}]
    train(_cfg("ppo", "flat"), tmp_path, resume=True, progress=False)  # finished: opened, not resumed
    assert json.loads((tmp_path / "config.json").read_text())["resumed"] == cfg["resumed"]
    fresh = tmp_path / "fresh"
    train(_cfg("ppo", "flat"), fresh, progress=False)
    assert "resumed" not in json.loads((fresh / "config.json").read_text())
    assert _same_config(tmp_path, fresh)


def test_config_records_the_machine_and_library_versions(tmp_path):
    import json
    import mujoco
    train(_cfg("ppo", "flat"), tmp_path, progress=False, stop_after=1)
    m = json.loads((tmp_path / "config.json").read_text())["code"]["machine"]
    assert (m["torch"], m["mujoco"], m["numpy"]) == (torch.__version__, mujoco.__version__, np.__version__)
    assert m["python"] == "%d.%d.%d" % sys.version_info[:3] and m["cpu"] and m["arch"]
    assert m["torch_cpu"] == torch.backends.cpu.get_cpu_capability()
    info = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").is_file() else ""
    first = dict(re.findall(r"^(vendor_id|cpu family|model|stepping)\s*:\s*(.*?)\s*$", info.split("\n\n")[0], re.M))
    if len(first) == 4:  # the first processor's generation, which one model name ("AMD EPYC") does not tell
        assert m["cpu_id"] == (f"{first['vendor_id']} family {first['cpu family']} model {first['model']} "
                               f"stepping {first['stepping']}")


def test_config_records_how_the_run_is_evaluated_and_still_loads(tmp_path):
    import json
    from ecim_ref.evaluate import DEFAULT_COMMANDS, EVAL_SEED, make_evaluator
    from ecim_ref.settings import load_config
    cfg = _cfg("ppo", "flat")
    train(cfg, tmp_path, progress=False, stop_after=1, evaluator=make_evaluator(tmp_path))
    ev = json.loads((tmp_path / "config.json").read_text())["evaluation"]
    b = cfg.resolved_budget()
    assert ev["seed"] == EVAL_SEED and (ev["episodes"], ev["seconds"], ev["every"]) == (
        b.eval_episodes, b.eval_seconds, b.eval_every)
    assert ev["commands"][0] == list(DEFAULT_COMMANDS[0]) and len(ev["commands"]) == b.eval_episodes
    assert ev["switched_off"]["push_robots"] is False and ev["switched_off"]["add_noise"] is False
    assert load_config(tmp_path) == cfg  # a derived key: the configuration reads back the same


def test_resume_of_a_committed_run_without_checkpoint_trains_nothing(tmp_path):
    """A committed run keeps its slim policy, not its checkpoint: `train --resume` (the --plan
    commands) must leave it as it is, and must refuse to overwrite a partial run's logs."""
    from ecim_ref.run_folder import POLICY
    run = tmp_path / "run"
    train(_cfg("ppo", "flat"), run, progress=False)
    (run / CHECKPOINT).unlink()
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    tr = train(_cfg("ppo", "flat"), run, resume=True, progress=False)
    assert tr.iteration == C.BUDGETS["smoke"].iterations
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before  # nothing trained or rewritten
    with pytest.raises(FolderError, match=r"config.json holds another run than this command's: seed \(1 there, 2 here\)"):
        train(_cfg("ppo", "flat", seed=2), run, resume=True, progress=False)
    (run / POLICY).unlink()
    with pytest.raises(CheckpointError, match="holds 3 logged iterations but no checkpoint.pt; refusing"):
        train(_cfg("ppo", "flat"), run, resume=True, progress=False)


def _same_config(a, b) -> bool:
    """The two runs' configurations are one run's for the plan and the loader (resumes aside)."""
    from ecim_ref import settings as S
    return S.load_config(a) == S.load_config(b)


@pytest.mark.parametrize("variant", C.VARIANTS)
def test_smoke_run_of_every_variant_logs_its_modules(tmp_path, variant):
    tr = train(_cfg(variant, "stairs_up"), tmp_path, progress=False)
    header = (tmp_path / METRICS).read_text().splitlines()[0].split(",")
    assert tr.iteration == 3 and {"surrogate_loss", "value_loss", "kl", "entropy", "beta_t"} <= set(header)
    cfg = C.variant_config(variant)
    assert ("L_T" in header) == bool(cfg and cfg.use_mcrf)
    assert ("r_rnd_mean" in header) == bool(cfg and cfg.use_imdeem)
    assert ("R_t" in header) == bool(cfg and cfg.use_aecpom)


def test_missing_and_corrupt_checkpoints_get_clear_errors(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot read"):
        load_checkpoint(bad)


def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "ecim_ref", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def test_cli_help_lists_the_subcommands():
    r = _cli("--help")
    assert r.returncode == 0
    for sub in ("train", "evaluate", "bench", "audit"):
        assert sub in r.stdout


def test_cli_errors_are_one_line_and_non_zero(tmp_path):
    r = _cli("train", "--variant", "sac", "--budget", "smoke", "--out", str(tmp_path / "x"))
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "ecim_minus_mcrf" in r.stderr
    r = _cli("evaluate", str(tmp_path / "missing.pt"))
    assert r.returncode != 0 and "Traceback" not in r.stderr and "no checkpoint" in r.stderr
    r = _cli("train", "--terrain", "lava", "--budget", "smoke", "--out", str(tmp_path / "y"))
    assert r.returncode != 0 and "Traceback" not in r.stderr and "stepping_stones" in r.stderr
    assert not (tmp_path / "y" / CHECKPOINT).exists()


def test_cli_train_then_evaluate(tmp_path):
    out = tmp_path / "run"
    r = _cli("train", "--variant", "ppo", "--terrain", "flat", "--budget", "smoke", "--out", str(out),
             "--nthread", "1", "--torch-threads", "1", "--no-progress")
    assert r.returncode == 0, r.stderr
    for f in ("config.json", "metrics.csv", "timing.csv", "eval.csv", "checkpoint.pt"):
        assert (out / f).is_file()
    r = _cli("evaluate", str(out / CHECKPOINT), "--command", "1.0,0,0", "--command", "0,0,1", "--seconds", "0.5")
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stdout.splitlines() if x.startswith("command")]
    assert len(lines) == 2 and "distance" in lines[0] and "falls" in lines[0]
    r = _cli("plot", str(out), "--out", str(tmp_path / "curve.png"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = _cli("plot", str(tmp_path / "nowhere"), "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2 and "no metrics.csv" in r.stderr and not (tmp_path / "x.png").exists()


def test_a_finished_run_writes_a_slim_policy_that_acts_as_its_checkpoint(tmp_path):
    from ecim_ref.evaluate import load_policy
    from ecim_ref.run_folder import POLICY
    out = tmp_path / "run"
    train(_cfg(), out, progress=False)
    slim, ck = load_checkpoint(out / POLICY), load_checkpoint(out / CHECKPOINT)
    assert set(slim) == {"iteration", "env_steps", "ac", "config"} and slim["iteration"] == ck["iteration"]
    assert (out / POLICY).stat().st_size < (out / CHECKPOINT).stat().st_size / 2
    obs = torch.randn(5, 235, generator=torch.Generator().manual_seed(0))
    a1 = load_policy(out / POLICY)[0].act_inference(obs)
    a2 = load_policy(out / CHECKPOINT)[0].act_inference(obs)
    assert torch.equal(a1, a2)
