"""scripts/evidence_status.py: a run's status row names every machine type its processes ran on."""
import json

from conftest import ROOT, load_module


def _run(folder, resumed):
    folder.mkdir(parents=True)
    mach = lambda level: dict(cpu="AMD EPYC", torch_cpu=level, mujoco="4.2.0")  # noqa: E731
    cfg = dict(resolved_budget=dict(iterations=4), code=dict(commit="a" * 40, dirty=False, machine=mach("AVX512")),
               resumed=[dict(iteration=i, commit="b" * 40, dirty=False, machine=mach(lv)) for i, lv in resumed])
    (folder / "config.json").write_text(json.dumps(cfg))
    (folder / "timing.csv").write_text("iteration,collect_s,learn_s,eval_s\n1,30,30,\n2,30,30,60\n")
    (folder / "metrics.csv").write_text("iteration\n1\n2\n")
    return folder


def test_a_run_resumed_on_another_machine_type_says_from_which_iteration(tmp_path):
    es = load_module(ROOT / "scripts" / "evidence_status.py")
    row = es.status(_run(tmp_path / "runs/ppo/stairs_up/seed1", [(1, "AVX512"), (2, "AVX2"), (3, "AVX2")]))
    assert "| partial (2/4; no checkpoint) | 3.0 min | aaaaaaa + |" in row
    assert "| MuJoCo 4.2.0, AVX512; from iteration 3: MuJoCo 4.2.0, AVX2 |" in row  # at 1 and 3: no new type
    row = es.status(_run(tmp_path / "runs/ppo/stairs_up/seed2", [(1, "AVX512")]))
    assert "| MuJoCo 4.2.0, AVX512 | —" in row
