"""play.py / video.py: frames of a policy to GIF (and MP4 with the video extra), the GL hint, training clips."""

from __future__ import annotations

import types
from pathlib import Path

import numpy as np
import pytest

from ecim_ref.media import play, video

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "evidence" / "archive" / "ppo_flat_1000" / "policy.pt"  # a committed trained policy


def test_schedule_parsing():
    s = video.parse_schedule("0:1,0,0; 4:0,0,1;8:0,0,0")
    assert s == ((0.0, (1.0, 0.0, 0.0)), (4.0, (0.0, 0.0, 1.0)), (8.0, (0.0, 0.0, 0.0)))
    assert video.command_at(s, 3.99) == (1.0, 0.0, 0.0)
    assert video.command_at(s, 4.0) == (0.0, 0.0, 1.0)
    assert video.command_at(s, 100.0) == (0.0, 0.0, 0.0)
    assert video.parse_schedule("demo") == video.DEMO_SCHEDULE
    assert video.parse_schedule("2:1,0,0")[0] == (0.0, (0.0, 0.0, 0.0))  # stand until the first entry
    for bad in ("", "1,0,0", "0:1,0", "x:1,0,0", "-1:0,0,0"):
        with pytest.raises(ValueError):
            video.parse_schedule(bad)


def _gl_or_skip():
    import mujoco
    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1 1 0.1' type='plane'/></worldbody></mujoco>")
    try:
        video.make_renderer(m, 32, 24).close()
    except video.GLBackendMissing as e:
        pytest.skip(f"no GL backend here: {e}")


def _args(out, *extra):
    p = play.add_arguments(__import__("argparse").ArgumentParser())
    return p.parse_args([str(POLICY), "--out", str(out), "--seconds", "0.2", "--width", "64", "--height", "48",
                         "--no-progress", *extra])


@pytest.mark.mujoco
def test_play_writes_a_gif_of_the_policy(tmp_path, capsys):
    Image = pytest.importorskip("PIL.Image")
    _gl_or_skip()
    out = tmp_path / "walk.gif"
    assert play.run(_args(out, "--command", "1,0,0")) == 0
    assert "wrote" in capsys.readouterr().out
    im = Image.open(out)
    assert im.size == (64, 48) and im.n_frames == 6  # 0.2 s at 25 fps, both ends
    frames = []
    for i in range(im.n_frames):
        im.seek(i)
        frames.append(np.asarray(im.convert("RGB"), dtype=np.int32))
    assert frames[0].std() > 5  # not a blank frame
    assert np.abs(frames[-1] - frames[0]).mean() > 0.1  # the robot moved


@pytest.mark.mujoco
def test_two_robots_side_by_side_and_a_schedule(tmp_path):
    Image = pytest.importorskip("PIL.Image")
    _gl_or_skip()
    out = tmp_path / "two.gif"
    assert play.run(_args(out, "--command=0,0.5,0", "--command=1,0,0", "--no-label")) == 0
    assert Image.open(out).size == (128, 48)
    out2 = tmp_path / "sched.gif"
    assert play.run(_args(out2, "--schedule", "0:1,0,0;0.1:0,0,1", "--stochastic")) == 0
    assert out2.stat().st_size > 0


@pytest.mark.mujoco
def test_two_checkpoints_walk_side_by_side_each_with_its_own_policy(tmp_path, capsys):
    Image = pytest.importorskip("PIL.Image")
    _gl_or_skip()
    runs = ROOT / "evidence" / "runs" / "ppo" / "flat"
    p = play.add_arguments(__import__("argparse").ArgumentParser())
    out = tmp_path / "pair.gif"
    args = p.parse_args([str(runs / "seed1" / "policy.pt"), str(runs / "seed2" / "policy.pt"), "--out", str(out),
                         "--seconds", "1", "--width", "64", "--height", "48", "--no-progress", "--no-label"])
    assert play.run(args) == 0
    im = Image.open(out)
    assert im.size == (128, 48)
    im.seek(im.n_frames - 1)
    last = np.asarray(im.convert("RGB"), dtype=np.int32)
    assert np.abs(last[:, :64] - last[:, 64:]).mean() > 0.5  # two policies, two gaits: the panels differ
    args.checkpoint = [runs / "seed1" / "policy.pt", POLICY]  # another plant: not one task configuration
    assert play.run(args) == 2
    assert "another task configuration" in capsys.readouterr().err


@pytest.mark.mujoco
def test_play_writes_an_mp4_with_the_video_extra(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    iio = pytest.importorskip("imageio.v2")
    _gl_or_skip()
    out = tmp_path / "walk.mp4"
    assert play.run(_args(out)) == 0
    r = iio.get_reader(out)
    assert r.count_frames() == 6
    r.close()


def test_missing_gl_backend_prints_the_install_hint(tmp_path, monkeypatch, capsys):
    def no_backend(name):
        raise ImportError(f"cannot load {name}")
    monkeypatch.setattr(video, "_backend_class", no_backend)
    assert play.run(_args(tmp_path / "x.gif")) == 3
    err = capsys.readouterr().err
    assert video.GL_HINT in err and "apt-get install" in err and "Traceback" not in err
    assert not (tmp_path / "x.gif").exists()


def test_cli_with_a_gl_backend_that_is_not_installed(tmp_path):
    """MUJOCO_GL=osmesa where libOSMesa is missing: `import mujoco` itself fails; play prints the hint, rc 3."""
    import os
    import subprocess
    import sys
    env = dict(os.environ, MUJOCO_GL="osmesa")
    env.pop("PYOPENGL_PLATFORM", None)  # as in a fresh shell (this process's EGL import set it)
    r = subprocess.run([sys.executable, "-m", "ecim_ref", "play", str(POLICY), "--seconds", "0.04", "--width", "32",
                        "--height", "24", "--no-progress", "--out", str(tmp_path / "x.gif")],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    if r.returncode == 0:
        pytest.skip("OSMesa is installed here: the video was rendered")
    assert r.returncode == 3, r.stderr
    assert "Traceback" not in r.stderr and video.GL_HINT in r.stderr


def test_bad_arguments_exit_2(tmp_path, capsys):
    assert play.run(_args(tmp_path / "x.avi")) == 2
    args = _args(tmp_path / "x.gif")
    args.robots = 0  # a caller past argparse (which refuses --robots 0 itself)
    assert play.run(args) == 2
    with pytest.raises(SystemExit):
        _args(tmp_path / "x.gif", "--robots", "0")
    p = play.add_arguments(__import__("argparse").ArgumentParser())
    assert play.run(p.parse_args([str(tmp_path / "none.pt"), "--out", str(tmp_path / "x.gif")])) == 2
    assert capsys.readouterr().err.count("error:") == 4
    assert not (tmp_path / "x.gif").exists()


@pytest.mark.mujoco
def test_video_evaluator_writes_clips_at_evaluation_time(tmp_path):
    pytest.importorskip("PIL.Image")
    _gl_or_skip()
    import torch
    from ecim_ref import config as C
    from ecim_ref.evaluate import load_policy
    ac, _ = load_policy(POLICY)
    cfg = C.TrainConfig(variant="ppo", terrain="flat", budget="smoke", iterations=8, nthread=1)
    tr = types.SimpleNamespace(ac=ac, cfg=cfg, out=tmp_path, iteration=0, budget=cfg.resolved_budget(),
                               device=torch.device("cpu"), eval_seed=0)
    calls = []
    ev = video.video_evaluator(lambda t: calls.append(t.iteration) or {"iteration": t.iteration}, every=4,
                               seconds=0.1, width=48, height=32, suffix=".gif")
    for it in (2, 4, 6, 8):
        tr.iteration = it
        assert ev(tr) == {"iteration": it}  # the evaluation row, unchanged
    assert calls == [2, 4, 6, 8]
    assert sorted(p.name for p in (tmp_path / "videos").iterdir()) == ["iter_000002.gif", "iter_000004.gif",
                                                                        "iter_000008.gif"]
    with pytest.raises(ValueError):
        video.video_evaluator(lambda t: {}, every=0)
    with pytest.raises(ValueError, match="no-eval"):
        video.video_evaluator(None, every=10)


@pytest.mark.mujoco
def test_training_clips_change_no_number_of_training(tmp_path):
    pytest.importorskip("PIL.Image")
    _gl_or_skip()
    from ecim_ref import config as C
    from ecim_ref.evaluate import make_evaluator
    from ecim_ref.train import train

    def run(out, wrap):
        cfg = C.TrainConfig(variant="ppo", terrain="flat", budget="smoke", seed=2, nthread=1, torch_threads=1)
        ev = make_evaluator(out)
        if wrap:
            ev = video.video_evaluator(ev, every=2, seconds=0.1, width=32, height=24, suffix=".gif")
        train(cfg, out, progress=False, evaluator=ev)
        return (out / "metrics.csv").read_text(), (out / "eval.csv").read_text()

    assert run(tmp_path / "plain", False) == run(tmp_path / "video", True)
    assert sorted(p.name for p in (tmp_path / "video" / "videos").iterdir()) == ["iter_000002.gif", "iter_000003.gif"]


def test_frame_labels_keep_their_spaces_and_fit_their_box():
    """The label is drawn in a fixed-width font (6 px a character): a space is as wide as a letter,
    so "ppo seed 1" does not read "pposeed 1", and the text ends inside its white box."""
    pytest.importorskip("PIL")

    def ink_columns(text):  # on a white image: the columns holding ink, and the white box's last column
        img = video._label(np.full((20, 200, 3), 255, np.uint8), text)
        cols = np.flatnonzero((img[:16, :, 0] < 128).any(axis=0))
        plain = video._label(np.zeros((20, 200, 3), np.uint8), text)
        box = np.flatnonzero((plain[0] == 255).all(axis=1))
        return cols, box

    for text in ("ab", "a b", "a    b"):
        cols, box = ink_columns(text)
        assert cols.max() < box.max()
    cols1, _ = ink_columns("ab")
    cols4, _ = ink_columns("a    b")
    assert (cols4.max() - cols4.min()) - (cols1.max() - cols1.min()) == 4 * 6
