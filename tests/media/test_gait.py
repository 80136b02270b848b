"""gait.py: the gait figures at every physics step, on hand-made contacts and on a committed policy."""

import numpy as np
import pytest

from conftest import ROOT, load_module
from ecim_ref.media import gait

OLD_POLICY = ROOT / "evidence" / "archive" / "runs" / "ppo" / "flat" / "seed1" / "policy.pt"
"""A policy of the plant before legged_gym's robot (its config.json loads with config.PRE_PLANT)."""
H = 0.005


def test_a_foot_with_a_bounce_and_a_slide():
    """Stance 40 steps, air 40, stance 40 with a 2-step bounce (10 ms) 10 steps in, air 38: the bounce is
    one contact after a short gap and is bridged into the stance; the foot slides at 0.5 m/s only in the
    first 8 steps of each stance and penetrates 4 mm."""
    c = np.zeros(160, bool)
    c[0:40] = True
    c[80:90] = True
    c[92:122] = True
    v = np.zeros((160, 2))
    v[0:8, 0] = v[80:88, 0] = 0.5
    v[~c] = 3.0  # a swinging foot is fast: never counted as slip
    depth = np.where(c, 0.004, -0.05)
    depth[90:92] = -0.0005  # in the bounce the force is gone but the foot stays within 1 mm of the ground
    f = gait.foot_figures(c, v, depth, H)
    assert f["contacts_per_s"] == pytest.approx(3 / (160 * H))  # onsets at 0, 80, 92
    assert f["short_gap_share"] == pytest.approx(1 / 3)  # the onset at 92 follows 2 steps in the air
    assert f["stances"] == 2
    # by geometry the foot never left the ground in the 10 ms bounce: 2 contacts, no short gap
    assert f["lift_contacts_per_s"] == pytest.approx(2 / (160 * H)) and f["lift_short_gap_share"] == 0.0
    assert f["slip_per_stance_m"] == pytest.approx(8 * 0.5 * H)  # 2 cm in each stance
    assert f["landing_slip_m"] == pytest.approx(8 * 0.5 * H)  # all of it in the first 60 ms
    assert f["touchdown_speed_mps"] == pytest.approx(0.5)
    assert f["duty"] == pytest.approx(80 / 160)
    assert f["penetration_m"] == pytest.approx(0.004)


def test_a_trot_pairs_the_diagonals_and_the_stop_time_counts_joints_at_their_range():
    T, n = 200, 1
    phase = (np.arange(T) // 25) % 2 == 0
    C = np.stack([phase, ~phase, ~phase, phase], axis=1)[:, None, :]  # LF, RF, LH, RH
    stop = np.zeros((T, n, 12), bool)
    stop[:50, 0, 0] = True  # LF_HAA at its stop a quarter of the time
    kin = dict(height=np.full((T, n), 0.5), roll=np.full((T, n), np.radians(2.0)),
               feet_b=np.tile(np.array([[0.3, 0.25, -0.5], [0.3, -0.25, -0.5], [-0.3, 0.25, -0.5],
                                        [-0.3, -0.25, -0.5]]), (T, n, 1, 1)),
               v_low=np.zeros((T, n, 4, 2)), depth=np.zeros((T, n, 4)), stop=stop, haa=np.zeros((T, n, 4)))
    (r,) = gait.figures(C, kin, H, [(1.0, 0.0, 0.0)])
    assert r["diagonal_pairing"] == pytest.approx({"LF-RH": 1.0, "RF-LH": 1.0})
    assert r["contact_correlation"]["LF-RF"] == pytest.approx(-1.0)
    assert r["roll_deg"] == pytest.approx(2.0) and r["base_height_m"] == pytest.approx(0.5)
    assert r["stop_time"]["LF_HAA"] == pytest.approx(0.25) and max(list(r["stop_time"].values())[1:]) == 0
    assert r["duty"] == pytest.approx({leg: 0.5 for leg in gait.LEGS})
    assert r["contacts_per_s"]["RF"] == pytest.approx(4 / (T * H))  # RF lands at steps 25, 75, 125, 175
    assert r["feet"]["LF"]["y"] == pytest.approx(0.25)
    png = gait.contact_diagram(C[:, 0], H, "trot")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.mujoco
def test_the_instrument_sees_the_old_plants_brace_and_bounce():
    """The old plant's ppo/flat/seed1 at 1 m/s: its LF hip abduction rests on its stop and its right hind foot
    bounces (most of its contacts after gaps of at most 20 ms), as the study of that plant measured."""
    from ecim_ref.env import AnymalEnv
    from ecim_ref.evaluate import load_policy
    from ecim_ref.media.video import env_config_of
    ac, cfg = load_policy(OLD_POLICY)
    env = AnymalEnv("flat", 1, seed=0, nthread=1, cfg=env_config_of(cfg))
    (r,), C = gait.measure(ac, env, [(1.0, 0.0, 0.0)], seconds=2.0, settle=1.0)
    assert C.shape == (int(round(2.0 / 0.005)), 1, 4)  # every physics step of the old plant's 5 ms
    assert r["stop_time"]["LF_HAA"] > 0.9
    assert r["short_gap_share"]["RH"] > 0.5 and r["contacts_per_s"]["RH"] > 10
    assert 0.3 < r["base_height_m"] < 0.7
    f = r["feet"]
    assert f["LF"]["y"] > 0 > f["RF"]["y"] and min(f["LF"]["x"], f["RF"]["x"]) > 0 > max(f["LH"]["x"], f["RH"]["x"])


@pytest.mark.mujoco
def test_robustness_counts_falls_per_robot_episode_under_pushes():
    from ecim_ref.tools import bench
    r = bench.bench_robustness(OLD_POLICY, "flat", robots=8, seconds=2.0, push_interval_s=0.5, nthread=1)
    assert r["robot_episodes"] == pytest.approx(8 * 2.0 / 20.0) and r["max_push_vel_xy"] == 1.0
    assert 0 <= r["falls"] <= 8 and r["fall_rate"] == pytest.approx(r["falls"] / r["robot_episodes"])
    assert len(r["fall_commands"]) == r["falls"] and all(len(c) == 3 for c in r["fall_commands"])


@pytest.mark.mujoco
def test_robustness_without_pushes_repeats_from_its_seed():
    """No pushes: the commands alone, reported as such; the same seed gives the same falls and commands."""
    from ecim_ref.tools import bench
    a, b = (bench.bench_robustness(OLD_POLICY, "flat", robots=16, seconds=3.0, push_interval_s=None, nthread=1)
            for _ in range(2))
    assert a["max_push_vel_xy"] == 0.0 and a["push_interval_s"] is None
    assert a["falls"] == b["falls"] and a["fall_commands"] == b["fall_commands"]


def _script(name):
    """scripts/<name>.py as a module (the scripts folder is not a package)."""
    return load_module(ROOT / "scripts" / f"{name}.py")


def test_a_force_flicker_is_a_short_gap_the_task_cannot_see_and_no_lift():
    """At h = 2.5 ms and 8 physics steps per policy step: a stance of 64 steps whose force drops to 0 for
    3 steps (7.5 ms) at step 20 while the foot stays 0.2 mm in the ground, then 64 steps 5 cm up, then a
    stance of 32 steps. The touch sensor sees 3 contacts, one after a short gap that the task's 50 Hz
    filtered contact never sees (it reads steps 7, 15, 23, ...: step 23 is in contact); by geometry the
    foot made 2 contacts and no short gap."""
    h, dec = 0.0025, 8
    f = np.zeros(160)
    f[0:64] = 100.0
    f[20:23] = 0.0
    f[128:160] = 100.0
    depth = np.where(np.arange(160) < 64, 0.0002, -0.05)
    depth[128:] = 0.001
    v = np.zeros((160, 2))
    r = _script("bounce_study").foot_view(f, v, depth, h, dec)
    assert r["contacts_per_s"] == pytest.approx(3 / (160 * h))
    assert r["short_gap_share"] == pytest.approx(1 / 3)
    assert r["task_touchdowns_per_s"] == pytest.approx(2 / (160 * h))
    assert r["short_gaps_seen_by_task"] == 0.0
    assert r["short_gap_clearance_mm"] == pytest.approx(-0.2)
    assert r["short_gap_place_in_stance"] == pytest.approx(20 / 64)
    assert r["geometric_contacts_per_s"] == pytest.approx(2 / (160 * h))
    assert r["geometric_short_gap_share"] == 0.0
    assert r["bounce_stance_share"] == pytest.approx(0.5)


def test_a_gap_over_two_policy_samples_is_seen_by_the_task():
    """A 20-step gap (50 ms) at h = 2.5 ms covers policy samples 3 and 4 (steps 31 and 39): the filtered
    contact is off at sample 4, so the task sees it (it is no short gap, so it is not in the share);
    a 7-step gap covering sample 1 only (step 15) is bridged by the filter and unseen."""
    h, dec = 0.0025, 8
    f = np.full(96, 50.0)
    f[10:17] = 0.0  # 17.5 ms: a short gap over step 15
    f[24:44] = 0.0
    depth = np.where(f > 0, 0.001, -0.01)
    r = _script("bounce_study").foot_view(f, np.zeros((96, 2)), depth, h, dec)
    assert r["short_gap_share"] == pytest.approx(1 / 3)
    assert r["short_gaps_seen_by_task"] == 0.0
    assert r["task_touchdowns_per_s"] == pytest.approx(2 / (96 * h))


def test_gait_table_makes_its_diagram_folder_and_names_a_bad_one(tmp_path, capsys):
    """--diagrams DIR is made when missing (one PNG per run in it); a DIR that cannot be made is a
    one-line error naming --diagrams, exit 2."""
    runs = tmp_path / "res" / "runs" / "ppo" / "flat" / "seed1"
    runs.mkdir(parents=True)
    (runs / "policy.pt").write_bytes(OLD_POLICY.read_bytes())
    (runs / "config.json").write_bytes((OLD_POLICY.parent / "config.json").read_bytes())
    mod = _script("gait_table")
    out = tmp_path / "new" / "diagrams"
    assert mod.main([str(tmp_path / "res"), "--diagrams", str(out)]) == 0
    assert [p.name for p in out.iterdir()] == ["ppo_flat_seed1.png"]
    assert "ppo seed1" in capsys.readouterr().out
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    assert mod.main([str(tmp_path / "res"), "--diagrams", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --diagrams:") and "\n" not in err
