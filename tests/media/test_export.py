"""export.py: the exported policy gives the checkpoint's actions; the JSON describes the real observation."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from ecim_ref.media import export
from ecim_ref.__main__ import main as cli
from ecim_ref.evaluate import load_policy

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "evidence" / "archive" / "ppo_flat_1000" / "policy.pt"  # a committed trained policy


@pytest.fixture(scope="module")
def policy():
    return load_policy(POLICY)


def _random_obs(n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, 235, generator=g) * 2.0


def test_torchscript_gives_the_checkpoints_actions(tmp_path, policy):
    ac, _ = policy
    out, js = export.export_policy(POLICY, "torchscript", tmp_path / "policy.ts")
    with warnings.catch_warnings():  # torch >= 2.10 calls TorchScript deprecated; it still loads
        warnings.simplefilter("ignore", DeprecationWarning)
        m = torch.jit.load(str(out))
    obs = _random_obs()
    with torch.no_grad():
        want = ac.act_inference(obs)
        got = m(obs)
    assert got.shape == (64, 12)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(m(obs[:1]), want[:1], rtol=1e-5, atol=1e-5)  # any batch size
    spec = json.loads(js.read_text())
    assert spec["input"]["shape"] == ["batch", 235] and spec["output"]["shape"] == ["batch", 12]


def test_onnx_gives_the_checkpoints_actions(tmp_path, policy):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    ac, _ = policy
    out, _ = export.export_policy(POLICY, "onnx", tmp_path / "policy.onnx")
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    obs = _random_obs(37, seed=1)
    got = sess.run(None, {"obs": obs.numpy()})[0]
    with torch.no_grad():
        want = ac.act_inference(obs).numpy()
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


def test_json_layout_and_action_fields(policy):
    _, cfg = policy
    spec = export.policy_spec(cfg)
    layout = spec["observation"]
    assert [p["name"] for p in layout][0] == "lin_vel" and layout[-1]["name"] == "height_scan"
    starts = [p["start"] for p in layout]
    assert starts == sorted(starts) and starts[0] == 0
    assert sum(p["size"] for p in layout) == 235 == layout[-1]["start"] + layout[-1]["size"]
    sc = {p["name"]: p["scale"] for p in layout}
    assert sc["lin_vel"] == [2.0] and sc["ang_vel"] == [0.25] and sc["commands"] == [2.0, 2.0, 0.25]
    assert sc["dof_vel"] == [0.05] and sc["height_scan"] == [5.0]
    assert len(spec["height_scan"]["x"]) * len(spec["height_scan"]["y"]) == 187
    assert spec["action"]["scale"] == 0.5
    assert len(spec["default_joint_angles"]) == len(spec["joints"]) == 12 == len(spec["pd"]["kp"])
    assert spec["pd"]["kp"][0] == 80.0 and spec["pd"]["kd"][0] == 2.0
    assert spec["timing"]["policy_dt_s"] == pytest.approx(0.02)
    json.dumps(spec)  # plain JSON


def test_json_names_the_actuator_the_run_trained_with():
    """A config with the plant settings (today's defaults) ran the lagged PD at 2.5 ms x 8; the committed
    policy's config has none and ran MuJoCo's PD at 5 ms x 4 (config.PRE_PLANT)."""
    from ecim_ref.config import EnvConfig, TrainConfig, to_dict
    spec = export.policy_spec(to_dict(TrainConfig()))
    e = EnvConfig()
    assert spec["pd"]["model"] == "lagged_pd" and spec["pd"]["lag_s"] == e.actuator_lag_s
    assert spec["pd"]["kp"] == [e.actuator_kp] * 12 and spec["pd"]["kd"] == [e.actuator_kd] * 12
    assert spec["timing"] == {"policy_dt_s": pytest.approx(0.02), "sim_dt_s": e.sim_dt, "decimation": e.decimation}
    assert export.policy_spec({"env": {}})["pd"]["model"] == "pd"


@pytest.mark.mujoco
def test_json_layout_matches_the_environments_observation():
    """Build an observation with the env and read it back with the JSON's layout."""
    from ecim_ref.config import EVAL_OFF, EnvConfig
    from ecim_ref.env import AnymalEnv
    spec = export.policy_spec({"env": {}})
    part = {p["name"]: p for p in spec["observation"]}
    env = AnymalEnv("flat", 1, seed=0, nthread=1, cfg=dataclasses.replace(EnvConfig(), **EVAL_OFF))
    env.reset()
    cmd = [0.6, -0.3, 0.4]
    env.set_commands([cmd], heading=False)
    obs = env.observe()[0].numpy()

    def read(name):
        p = part[name]
        return obs[p["start"]:p["start"] + p["size"]] / np.asarray(p["scale"])

    np.testing.assert_allclose(read("commands"), cmd, atol=1e-6)
    np.testing.assert_allclose(read("gravity"), [0, 0, -1], atol=1e-3)
    np.testing.assert_allclose(read("dof_pos"), 0.0, atol=1e-6)  # reset: the default pose
    np.testing.assert_allclose(read("actions"), 0.0)
    z = env.robot_qpos()[0, 2]
    np.testing.assert_allclose(read("height_scan"), np.clip(z - spec["height_scan"]["offset_m"], -1, 1), atol=1e-5)
    q = env.robot_qpos()[0, 7:]
    np.testing.assert_allclose(q, spec["default_joint_angles"], atol=1e-6)


def test_cli_export_and_errors(tmp_path, capsys):
    assert cli(["export", str(POLICY), "--format", "torchscript", "--out", str(tmp_path / "p.ts")]) == 0
    assert (tmp_path / "p.ts").is_file() and (tmp_path / "p.ts.json").is_file()
    assert "wrote" in capsys.readouterr().out
    assert cli(["export", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "x.ts")]) == 2
    assert "error:" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli(["export", str(POLICY), "--format", "tflite", "--out", str(tmp_path / "x")])
