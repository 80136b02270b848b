"""scripts/tuning.py's rule (docs/tuning_protocol.md): each stage's winner is the highest final reward
among the points whose components tuned by then act, and a point short of a floor never wins over one
above it."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("tuning", ROOT / "scripts" / "tuning.py")
T = importlib.util.module_from_spec(spec)
sys.modules["tuning"] = T  # its dataclass looks its module up
spec.loader.exec_module(T)


def _row(reward, intr, mcrf):
    return dict(seeds=3, reward=reward, int_ext_ratio=intr, mcrf_grad_ratio=mcrf)


def test_stage_one_takes_the_best_reward_above_the_intrinsic_floor_whatever_mcrf_gives():
    pts = [T.Point(m, T.STAGE1_BETA, 1.0) for m in T.STAGE1_M]
    rows = {pts[0].name: _row(26.0, 0.012, 0.01), pts[1].name: _row(25.0, 0.06, 0.01),
            pts[2].name: _row(25.5, 0.20, 0.01), pts[3].name: _row(20.0, 0.50, 0.01)}
    best, why = T.pick(rows, pts, "int_ext_ratio", 1)
    assert best == pts[2] and why.startswith("highest")  # 26.0 is below the 5 % floor; MCRF is stage 3's


def test_stage_three_needs_every_floor_and_falls_back_to_the_closest_one():
    pts = [T.Point(8.0, 1.5, lam) for lam in T.STAGE3_LAMBDA]
    rows = {p.name: _row(25.0 + i, 0.06, 0.011 * p.lam) for i, p in enumerate(pts)}
    best, why = T.pick(rows, pts, "mcrf_grad_ratio", 3)
    assert best.lam == 10.0 and why.startswith("highest")  # only x 10 reaches 10 %
    rows[pts[-1].name]["mcrf_grad_ratio"] = 0.09
    best, why = T.pick(rows, pts, "mcrf_grad_ratio", 3)
    assert best.lam == 10.0 and why.startswith("no active point")


def test_a_stage_is_open_until_every_point_has_three_seeds():
    pts = [T.Point(m, T.STAGE1_BETA, 1.0) for m in T.STAGE1_M]
    rows = {p.name: _row(25.0, 0.1, 0.2) for p in pts}
    rows[pts[0].name]["seeds"] = 1
    assert T.pick(rows, pts, "int_ext_ratio", 1) == (None, "3 of 4 points finished")


class _Run:
    def __init__(self, **cols):
        import numpy as np
        self.cols = {k: np.asarray(v, dtype=float) for k, v in cols.items()}

    def col(self, key):
        return self.cols[key]


def test_no_task_reward_is_read_from_the_task_return_so_a_walking_ppo_run_is_not_counted():
    nan = float("nan")
    walking_ppo = _Run(mean_return=[14.0] * 100, int_ext_ratio=[nan] * 100)  # PPO has no int/ext ratio
    collapsed = _Run(mean_return=[2e-7] * 100, int_ext_ratio=[nan] * 100)
    assert not T.no_task_reward(walking_ppo)
    assert T.no_task_reward(collapsed)


def test_capped_iterations_counts_the_iterations_whose_bonus_the_cap_scaled_down():
    nan = float("nan")
    assert T.capped_iterations(_Run(int_scale=[0.01, 0.5, 1.0, 1.0, 0.99])) == 3
    assert T.capped_iterations(_Run(int_scale=[nan] * 4)) != T.capped_iterations(_Run(int_scale=[nan] * 4))
