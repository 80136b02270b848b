"""The benchmarks' timing rules: variants take turns iteration by iteration, and every part is attributed."""

from ecim_ref.tools import bench


def test_rounds_give_every_trainer_each_place_in_turn():
    order = list(bench._rounds(["ppo", "ecim", "ppo2"], 3))
    assert order == [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (1, 0), (2, 2), (2, 0), (2, 1)]
    firsts = [i for k, (r, i) in enumerate(order) if k % 3 == 0]
    assert sorted(firsts) == [0, 1, 2]  # each trainer leads one round: no place in the round favours one


def test_profile_learn_times_each_variants_own_parts():
    rows = bench.profile_learn(["ppo", "ecim"], "flat", "smoke", 2, 1, 1)
    ppo, ecim = rows
    assert (ppo["variant"], ecim["variant"]) == ("ppo", "ecim")
    assert ppo["mcrf_wall"] == ppo["icm.update_wall"] == ppo["icm.reward_wall"] == 0.0
    assert ecim["mcrf_wall"] > 0 and ecim["icm.update_wall"] > 0 and ecim["rnd.reward_wall"] > 0
    for r in rows:
        assert r["learn_wall"] >= r["ppo_update_wall"] > r["evaluate_wall"] > 0


def test_bench_train_times_every_variant_on_the_same_rounds():
    rows = bench.bench_train(["ppo", "ecim"], "flat", "smoke", 2, 1, 1)
    assert [r["variant"] for r in rows] == ["ppo", "ecim"]
    assert rows[0]["ratio_to_ppo"] == 1.0
    assert all(r["iteration_s"] == r["collect_s"] + r["learn_s"] > 0 for r in rows)
