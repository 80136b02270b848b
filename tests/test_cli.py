"""The command line: one table of subcommands, imported lazily; --set on
train, sweep and reproduce; one-line errors."""

import json
import re
import subprocess
import sys

import pytest
from conftest import ROOT

from ecim_ref import __main__ as M
from ecim_ref import config as C
from ecim_ref import settings as S


def _cli(*args, importtime=False, cwd=ROOT, timeout=300):
    flags = ["-X", "importtime"] if importtime else []
    return subprocess.run([sys.executable, *flags, "-m", "ecim_ref", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout)


def _heavy_imports(stderr: str) -> list[str]:
    """torch / mujoco in a `-X importtime` log (lines `import time: self | cumulative | name`)."""
    return sorted({m.group(1) for m in re.finditer(r"\|\s*(torch|mujoco)\s*$", stderr, re.M)})


def _errors(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if not line.startswith("import time:")]


@pytest.mark.parametrize("args", [["--help"], ["report", "--help"], ["plot", "--help"], ["audit"],
                                  ["report", "{tmp}/no_results"], ["plot", "{tmp}/no_results", "--out", "{tmp}/x.png"],
                                  ["train", "--help"], ["train", "--help-config"],
                                  ["sweep", "--help"], ["reproduce", "--help"], ["evaluate", "--help"]],
                         ids=lambda a: " ".join(a))
def test_commands_that_need_no_simulation_start_without_torch_or_mujoco(args, tmp_path):
    r = _cli(*[a.format(tmp=tmp_path) for a in args], importtime=True)
    assert "Traceback" not in r.stderr, r.stderr
    assert r.returncode == (2 if any("no_results" in a for a in args) else 0), _errors(r.stderr)
    assert _heavy_imports(r.stderr) == [], f"{' '.join(args)} imported {_heavy_imports(r.stderr)}"


def test_help_lists_every_registered_command_and_each_command_has_help():
    r = _cli("--help")
    for name in M.COMMANDS:
        assert name in r.stdout
    for name in M.COMMANDS:
        r = _cli(name, "--help")
        unavailable = r.returncode == 2 and _errors(r.stderr) == [
            f"error: command {name!r} is not available: module ecim_ref.{name} is missing"]
        assert (r.returncode == 0 and "usage:" in r.stdout) or unavailable, (name, r.stderr)
        assert "Traceback" not in r.stderr


@pytest.mark.parametrize("target, message", [
    ("ecim_ref.no_such_command", "command 'ghost' is not available: module ecim_ref.no_such_command is missing"),
    ("ecim_ref.files", "command 'ghost': module ecim_ref.files has no add_arguments or run()"),
    ("cli_needs_missing_package", "command 'ghost' needs the Python package 'no_such_package_xyz'"),
])
def test_an_unavailable_command_is_a_one_line_error(target, message, monkeypatch, tmp_path, capsys):
    (tmp_path / "cli_needs_missing_package.py").write_text("import no_such_package_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(M.COMMANDS, "ghost", (target, "a command whose module is not there"))
    assert M.main(["ghost", "--help"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {message}") and len(err.strip().splitlines()) == 1, err
    assert M.main(["audit", "--out", str(tmp_path / "a.md")]) == 0  # the other commands are unaffected


@pytest.mark.parametrize("args, fragment", [
    (["train", "--set", "ppo.learning_rate=-1"], "ppo.learning_rate must be > 0"),
    (["train", "--set", "env.push_robots=perhaps"], "env.push_robots must be true or false"),
    (["train", "--set", "ecim.beta_max=0.02"], "variant 'ppo' has no ECIM configuration"),
    (["train", "--variant", "ecim", "--set", "ecim.use_imdeem=false"], "use variant ecim_minus_imdeem"),
    (["train", "--variant", "sac"], "ecim_minus_mcrf"),
    (["train", "--terrain", "lava"], "stepping_stones"),
    (["train", "--num-envs", "-3"], "num_envs must be >= 0"),
    (["train", "--set", "env.num_rowz=3"], "did you mean env.num_rows"),
    (["sweep", "--grid", "ecim.tau=0.5"], "ecim.tau must be an integer"),
    (["sweep", "--grid", "ecim.tau=0"], "ecim.tau must be >= 1"),
    (["sweep", "--set", "ppo.schedule=cosine"], "unknown ppo.schedule 'cosine'"),
    (["reproduce", "--smoke", "--set", "terrain=flat"], "the plan sets"),
    (["reproduce", "--smoke", "--set", "env.decimation=0"], "env.decimation must be >= 1"),
])
def test_bad_configuration_values_give_one_line_errors_exit_2_before_any_simulation(args, fragment, tmp_path):
    r = _cli(*args, "--out", tmp_path / "out", importtime=True)
    errs = _errors(r.stderr)
    assert r.returncode == 2 and len(errs) == 1 and errs[0].startswith("error: ") and fragment in errs[0], errs
    assert _heavy_imports(r.stderr) == []
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, fragment", [
    (["evaluate", "P", "--seconds", "-5"], "argument --seconds: must be a positive number"),
    (["evaluate", "P", "--seconds", "nan"], "argument --seconds: must be a positive number"),
    (["evaluate", "P", "--command", "nan,0,0"], "argument --command: a command is vx,vy,yaw_rate"),
    (["evaluate", "P", "--command", "1,0"], "argument --command: a command is vx,vy,yaw_rate"),
    (["evaluate", "P", "--robots", "0"], "argument --robots: must be a positive integer"),
    (["gait", "P", "--settle", "-1"], "argument --settle: must be a non-negative number"),
    (["gait", "P", "--command=1,inf,0"], "argument --command: a command is vx,vy,yaw_rate"),
    (["play", "P", "--out", "{tmp}/x.gif", "--fps", "0"], "argument --fps: must be a positive number"),
    (["bench", "robust", "--policy", "P", "--seconds", "inf"], "argument --seconds: must be a positive number"),
])
def test_bad_command_line_values_are_one_line_errors_naming_the_argument(args, fragment, tmp_path):
    policy = ROOT / "evidence" / "archive" / "runs" / "ppo" / "flat" / "seed1" / "policy.pt"
    r = _cli(*[str(policy) if a == "P" else a.format(tmp=tmp_path) for a in args], "--json", tmp_path / "r.json")
    errs = _errors(r.stderr)
    assert r.returncode == 2 and len(errs) == 1 and errs[0].startswith("error: ") and fragment in errs[0], errs
    assert not (tmp_path / "r.json").exists() and not (tmp_path / "x.gif").exists()


def test_reproduce_passes_settings_to_every_run_and_ecim_ones_to_the_ecim_variants(tmp_path):
    from ecim_ref.evidence.plan import make_plan
    plan = make_plan("smoke", out=tmp_path, overrides=["env.push_robots=false", "ecim.beta_max=0.02"])
    assert {r.cfg.variant for r in plan} == {"ppo", "ecim"}
    for r in plan:
        assert r.cfg.env.push_robots is False
        assert r.cfg.ecim is None if r.cfg.variant == "ppo" else r.cfg.ecim.beta_max == 0.02
    with pytest.raises(ValueError, match="the plan sets"):
        make_plan("smoke", out=tmp_path, overrides=["variant=ecim"])


@pytest.mark.mujoco
def test_train_with_settings_writes_them_to_a_config_that_loads_back(tmp_path):
    out = tmp_path / "run"
    sets = ["env.push_robots=false", "ppo.actor_hidden=32,16", "ecim.beta_max=0.02", "env.rewards.torques=-2e-5",
            "ppo.learning_rate=3e-4"]
    r = _cli("train", "--variant", "ecim", "--budget", "smoke", "--iterations", "1", "--nthread", "1",
             "--torch-threads", "1", "--no-progress", "--no-eval", "--out", out,
             *[a for s in sets for a in ("--set", s)])
    assert r.returncode == 0, r.stderr
    want = S.validate(S.apply_overrides(C.TrainConfig(variant="ecim", budget="smoke", iterations=1, nthread=1,
                                                      torch_threads=1), sets))
    assert S.load_config(out) == want
    d = json.loads((out / "config.json").read_text())
    assert d["ppo"]["actor_hidden"] == [32, 16] and d["ecim"]["beta_max"] == 0.02


def test_a_command_that_needs_an_extra_names_it_in_one_line(tmp_path):
    import shutil
    run = tmp_path / "runs" / "ppo" / "flat" / "seed1"
    run.mkdir(parents=True)
    for name in ("config.json", "metrics.csv", "eval.csv"):
        shutil.copy(ROOT / "evidence" / "runs" / "ppo" / "flat" / "seed1" / name, run / name)
    code = ("import sys; sys.modules['matplotlib'] = None  # as if the report extra were not installed\n"
            "from ecim_ref.__main__ import main\n"
            f"sys.exit(main(['report', {str(tmp_path)!r}, '--out', {str(tmp_path / 'r')!r}]))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        "error: this needs the Python package 'matplotlib': pip install -e '.[report]'"], r.stderr[-2000:]
