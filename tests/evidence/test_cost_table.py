"""scripts/cost_table.py: the cost figures are ratios of medians over the runs' own timing.csv."""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _load():
    spec = importlib.util.spec_from_file_location("cost_table", ROOT / "scripts" / "cost_table.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def _timing(folder: Path, collect, learn):
    folder.mkdir(parents=True)
    lines = ["iteration,collect_s,learn_s,collect_steps_per_s,total_steps_per_s,eval_s"]
    lines += [f"{i + 1},{c},{lr},1,1,{'2.0' if i == 1 else ''}" for i, (c, lr) in enumerate(zip(collect, learn))]
    (folder / "timing.csv").write_text("\n".join(lines) + "\n")


def test_medians_pool_every_iteration_of_a_variant_and_ratios_are_to_ppo_on_the_same_terrain(tmp_path):
    ct = _load()
    _timing(tmp_path / "runs/ppo/flat/seed1", [1, 2, 9], [1, 1, 1])
    _timing(tmp_path / "runs/ppo/flat/seed2", [3, 4], [1, 1])
    _timing(tmp_path / "runs/ecim/flat/seed1", [2, 3, 4], [3, 2, 4])
    m = ct.measured(tmp_path)
    assert m[("flat", "ppo")]["runs"] == 2 and m[("flat", "ppo")]["iterations"] == 5
    assert m[("flat", "ppo")]["collect_s"] == 3 and m[("flat", "ppo")]["iteration_s"] == 4  # median of 2,3,10,4,5
    assert m[("flat", "ppo")]["eval_s"] == 2.0  # only the rows with an evaluation
    rows = {r["variant"]: r for r in ct.ratios(m)}
    assert rows["ecim"]["iteration_ratio"] == pytest.approx(5 / 4)  # median of 5,5,8 over PPO's 4
    assert rows["ecim"]["learn_ratio"] == pytest.approx(3 / 1) and rows["ppo"]["iteration_ratio"] == 1
    assert ct._part_ratio(m, "ecim_minus_mcrf", "learn_s") == pytest.approx(3)  # no run yet: ECIM's ratio


def test_another_root_adds_its_timing_to_the_measurements(tmp_path):
    ct = _load()
    _timing(tmp_path / "evidence/runs/ppo/flat/seed1", [1, 1, 1], [1, 1, 1])
    _timing(tmp_path / "apart/runs/ppo/rough/seed1", [5, 6, 7], [2, 2, 2])
    _timing(tmp_path / "apart/runs/ppo/flat/seed2", [3, 3], [1, 1])
    assert ("rough", "ppo") not in ct.measured(tmp_path / "evidence")
    m = ct.measured(tmp_path / "evidence", tmp_path / "apart")
    assert m[("rough", "ppo")]["collect_s"] == 6 and m[("flat", "ppo")]["runs"] == 2
    assert m[("flat", "ppo")]["collect_s"] == 1  # median of 1, 1, 1, 3, 3


def test_the_budget_studys_training_fall_share_counts_episodes_beyond_the_time_outs():
    spec = importlib.util.spec_from_file_location("budget_study", ROOT / "scripts" / "budget_study.py")
    bs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bs)
    cfg = dict(resolved_budget=dict(num_envs=1000, num_steps=25), env=dict(episode_length_s=20.0, sim_dt=0.0025,
                                                                            decimation=8))
    # 1000 x 25 steps of 1000-step episodes end 25 time-outs per iteration; 50 episodes: half are falls
    metrics = [dict(iteration=str(i), episodes="50" if i > 50 else "25") for i in range(1, 101)]
    assert bs.training_fall_share(metrics, 100, cfg) == pytest.approx(0.5)
    assert bs.training_fall_share(metrics, 50, cfg) == 0.0
    assert bs.training_fall_share(metrics, 75, cfg) == pytest.approx((37.5 - 25) / 37.5)  # 25 of each, mean 37.5


def test_a_factor_scales_a_rough_run_measured_apart_but_not_one_of_the_evidence(tmp_path):
    ct = _load()
    f = lambda c, lr: dict(runs=1, iterations=10, collect_s=c, learn_s=lr, iteration_s=c + lr, eval_s=0.0)  # noqa: E731
    m = {("rough", "ppo"): f(4.0, 1.0), ("flat", "ppo"): f(2.0, 1.0), ("flat", "ecim"): f(2.0, 2.0)}
    for v in ("ecim_minus_aecpom", "ecim_minus_mcrf", "ecim_minus_imdeem"):
        m[("flat", v)] = f(2.0, 2.0)
    factors = dict(rough=0.5, slope=1.0, stairs_up=1.0, stairs_down=1.0, stepping_stones=1.0)
    # an empty evidence folder: every run of the plan is still to run, whatever is committed
    apart = {r["run"]: r for r in ct.estimate(m, factors, own={k for k in m if k[0] == "flat"}, evidence=tmp_path)}
    assert apart["ppo/rough/seed1"]["iteration_s"] == pytest.approx(4.0 * 0.5 + 1.0)
    assert apart["ppo/rough/seed1"]["basis"] == "PPO on rough, collection x 0.50"
    mine = {r["run"]: r for r in ct.estimate(m, factors, evidence=tmp_path)}  # rough measured in the evidence itself
    assert mine["ppo/rough/seed1"]["iteration_s"] == pytest.approx(5.0) and mine["ppo/rough/seed1"]["basis"] == "measured"


def test_a_resumed_runs_iterations_belong_to_the_machine_each_process_ran_on(tmp_path):
    import json
    ct = _load()
    run = tmp_path / "runs/ppo/stairs_up/seed1"
    _timing(run, [1, 2, 9, 8], [1, 1, 3, 3])
    mach = lambda level: dict(cpu="AMD EPYC", torch_cpu=level)  # noqa: E731
    (run / "config.json").write_text(json.dumps(dict(code=dict(commit="a", machine=mach("AVX512")),
                                                     resumed=[dict(iteration=2, commit="b", machine=mach("AVX2"))])))
    assert [ct.machine_of(run)(i) for i in (1, 2, 3, 4)] == ["AVX512", "AVX512", "AVX2", "AVX2"]
    fast, slow = ct.measured(tmp_path, machine="AVX512"), ct.measured(tmp_path, machine="AVX2")
    assert fast[("stairs_up", "ppo")]["iterations"] == 2 and fast[("stairs_up", "ppo")]["collect_s"] == 1.5
    assert slow[("stairs_up", "ppo")]["learn_s"] == 3 and slow[("stairs_up", "ppo")]["runs"] == 1
    split = ct.measured(tmp_path, by_machine=True)
    assert set(split) == {("stairs_up", "ppo", "AVX512"), ("stairs_up", "ppo", "AVX2")}
    assert ct.measured(tmp_path)[("stairs_up", "ppo")]["iterations"] == 4  # no filter: every iteration
    assert ct.machine_of(tmp_path / "none")(1) is None  # no config.json: no level
    _timing(tmp_path / "runs/ppo/stairs_up/seed2", [5], [5])  # unrecorded: kept by either filter
    assert ct.measured(tmp_path, machine="AVX2")[("stairs_up", "ppo")]["iterations"] == 3


def test_the_finished_runs_hours_sum_collection_learning_and_evaluation_per_machine(tmp_path):
    import json
    ct = _load()
    run = tmp_path / "runs/ppo/stairs_up/seed1"
    _timing(run, [1000, 2000, 900], [100, 100, 300])  # eval_s 2.0 on the second row
    mach = lambda level: dict(cpu="AMD EPYC", torch_cpu=level)  # noqa: E731
    (run / "config.json").write_text(json.dumps(dict(code=dict(commit="a", machine=mach("AVX512")),
                                                     resumed=[dict(iteration=2, commit="b", machine=mach("AVX2"))])))
    (run / "policy.pt").write_bytes(b"")
    _timing(tmp_path / "runs/ecim/stairs_up/seed1", [3600], [0])  # no policy.pt: not finished
    _timing(tmp_path / "runs/ppo/flat/seed1", [1800], [0])
    (tmp_path / "runs/ppo/flat/seed1/policy.pt").write_bytes(b"")  # no config.json: unrecorded
    done = ct.finished_hours(tmp_path)
    assert done["runs"] == 2
    assert done["by_level"]["AVX512"] == pytest.approx((1100 + 2102) / 3600)
    assert done["by_level"]["AVX2"] == pytest.approx(1200 / 3600)
    assert done["by_level"][None] == pytest.approx(0.5)
    assert done["hours"] == pytest.approx((1100 + 2102 + 1200 + 1800) / 3600)


def test_the_plan_left_is_read_from_the_evidence_folder_given(tmp_path, capsys):
    from ecim_ref.evidence.plan import EVIDENCE, make_plan
    ct = _load()
    _timing(tmp_path / "runs/ppo/rough/seed1", [4, 4, 4], [1, 1, 1])  # measured, but no policy.pt: not finished
    factors = [a for t in ("flat", "slope", "stairs_up", "stairs_down", "stepping_stones")
               for a in ("--terrain-factor", f"{t}=1")]
    assert ct.main([str(tmp_path)] + factors) == 0
    plan = [r for r in make_plan("standard", out=tmp_path) if (r.cfg.variant, r.cfg.terrain) not in EVIDENCE.optional]
    assert all(r.status != "finished" for r in plan)
    assert f"the plan left: {len(plan)} runs," in capsys.readouterr().out  # none of the committed runs counts here
