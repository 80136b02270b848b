"""config.py as the one source of configuration: --set parsing by annotation,
to_dict -> from_dict round trips, legacy files, validation, --help-config."""

import argparse
import dataclasses
import json

import pytest
from conftest import ROOT

from ecim_ref import config as C
from ecim_ref import arguments
from ecim_ref import settings as S


def _set(*items, cfg=None):
    return S.apply_overrides(cfg or C.TrainConfig(), list(items))


def test_set_parses_every_annotated_type():
    c = _set("env.push_robots=false", "env.curriculum=Yes", "ppo.learning_rate=3e-4", "seed=7", "device=cuda:1",
             "ppo.actor_hidden=128,64,32", "env.friction_range=0.4,1.1", "env.rewards.torques=-2e-5",
             "env.command_ranges=-1,1;-0.5,0.5;-1,1;-3,3", "ppo.critic_hidden=(64,)", "ppo.schedule=fixed")
    assert c.env.push_robots is False and c.env.curriculum is True
    assert c.ppo.learning_rate == 3e-4 and isinstance(c.ppo.learning_rate, float)
    assert c.seed == 7 and isinstance(c.seed, int) and c.device == "cuda:1" and c.ppo.schedule == "fixed"
    assert c.ppo.actor_hidden == (128, 64, 32) and c.ppo.critic_hidden == (64,)
    assert c.env.friction_range == (0.4, 1.1) and c.env.rewards.torques == -2e-5
    assert c.env.command_ranges == ((-1.0, 1.0), (-0.5, 0.5), (-1.0, 1.0), (-3.0, 3.0))
    assert all(isinstance(x, float) for r in c.env.command_ranges for x in r)
    assert _set("env.noise_level=2").env.noise_level == 2.0  # an integer for a number
    full = C.TrainConfig(variant="ecim", ecim=C.ECIMConfig())
    for name in S.field_names():  # format_value is the parser's inverse for every default
        value = full
        for part in name.split("."):
            value = getattr(value, part)
        assert S.parse_value(name, S.format_value(value)) == value, name


@pytest.mark.parametrize("item, message", [
    ("env.push_robots=maybe", "env.push_robots must be true or false"),
    ("seed=1.5", "seed must be an integer"),
    ("ppo.learning_rate=fast", "ppo.learning_rate must be a number"),
    ("ppo.learning_rate=nan", "finite"),
    ("env.friction_range=0.5,1,2", "env.friction_range must be 2 comma-separated numbers"),
    ("ppo.actor_hidden=128,x", "ppo.actor_hidden must be an integer"),
    ("env.rewards=1", "env.rewards is a group"),
    ("ppo.learning_rat=1", "did you mean ppo.learning_rate"),
    ("env.sim_dt.x=1", "unknown setting"),
    ("ppo.learning_rate", "use NAME=VALUE"),
    ("ecim.beta_max=0.02", "variant 'ppo' has no ECIM configuration"),
])
def test_bad_settings_are_one_line_value_errors(item, message):
    with pytest.raises(ValueError, match=message) as e:
        _set(item)
    assert "\n" not in str(e.value)


def test_ecim_settings_apply_to_the_variants_ecim_config():
    c = _set("ecim.beta_max=0.02", "variant=ecim_minus_mcrf", "ecim.lambda_T=0")  # the variant goes first
    assert c.variant == "ecim_minus_mcrf" and c.ecim.use_mcrf is False
    assert c.ecim.beta_max == 0.02 and c.ecim.lambda_T == 0.0 and c.ecim.beta_min == C.ECIMConfig().beta_min
    c = _set("ecim.tau=10", cfg=C.TrainConfig(variant="ecim"))  # ecim None: the variant's defaults, then the change
    assert c.ecim == dataclasses.replace(C.ECIMConfig(), tau=10)
    assert _set("variant=ppo", cfg=c).ecim is None
    assert S.apply_overrides(C.TrainConfig(), ["ecim.tau=3"], ppo_skips_ecim=True) == C.TrainConfig()
    base = C.TrainConfig(variant="ecim", ecim=C.ECIMConfig())
    _set("ecim.tau=3", "env.num_rows=3", cfg=base)
    assert base == C.TrainConfig(variant="ecim", ecim=C.ECIMConfig())  # overrides copy, never modify


@pytest.mark.parametrize("cfg", [
    C.TrainConfig(),
    S.apply_overrides(C.TrainConfig(), ["variant=ecim", "ecim.beta_max=0.02", "ppo.actor_hidden=64,32",
                                        "env.command_ranges=-2,2;0,0;-1,1;-3,3", "env.push_robots=false",
                                        "budget=smoke", "terrain=stairs_up"]),
    C.TrainConfig(variant="ecim_minus_imdeem", ecim=C.variant_config("ecim_minus_imdeem"), seed=4),
])
def test_to_dict_from_dict_round_trip(cfg):
    d = json.loads(json.dumps(C.to_dict(cfg)))  # as config.json holds it: tuples are lists
    back = S.from_dict(d)
    assert back == cfg and isinstance(back.env.command_ranges[0], tuple) and isinstance(back.env.rewards,
                                                                                          C.RewardScales)
    assert (back.ecim is None) == (cfg.ecim is None)


def test_a_legacy_config_loads_with_todays_defaults_for_missing_fields(tmp_path):
    d = json.loads(json.dumps(C.to_dict(C.TrainConfig(budget="smoke"))))
    d["resolved_budget"] = C.to_dict(C.BUDGETS["smoke"])  # written by train.py beside the fields
    d["code"] = {"commit": None, "dirty": None}
    d["env"]["randomize"] = d["env"].pop("randomize_reset")  # the name before the flags were split
    d["env"]["randomize"] = True
    for k in ("push_robots", "add_noise", "randomize_base_mass"):  # fields older files do not have
        del d["env"][k]
    del d["ppo"]["max_grad_norm"]
    (tmp_path / "config.json").write_text(json.dumps(d))
    c = S.load_config(tmp_path)  # a run folder or the file itself
    assert c == S.load_config(tmp_path / "config.json")
    assert c.env.randomize_reset is True and c.env.push_robots == C.EnvConfig().push_robots
    assert c.ppo.max_grad_norm == C.PPOConfig().max_grad_norm and c.budget == "smoke"
    old = ROOT / "tests" / "data" / "legacy_config_first_landing.json"  # a file the first landing wrote
    legacy = S.load_config(old)
    assert legacy.variant == "ppo" and legacy.env.randomize_reset is False and legacy.ppo.actor_hidden == (512, 256, 128)


def test_a_config_written_before_the_grid_field_runs_on_the_old_grid():
    """A config.json without env.border was written when the grid was 10 x 4 tiles inside 5 m and the stepping
    stones' holes 1 m deep (config.PRE_GRID): it loads that ground, so a committed run re-runs on what it was
    trained on; a recorded num_cols is kept."""
    from ecim_ref.terrain import make_terrain
    committed = json.loads((ROOT / "evidence/runs/ppo/stepping_stones/seed1/config.json").read_text())
    assert "border" not in committed["env"]
    env = S.load_config(ROOT / "evidence/runs/ppo/stepping_stones/seed1").env
    assert (env.num_cols, env.border, env.stone_depth) == (4, 5.0, 1.0)
    t = make_terrain("stepping_stones", num_rows=env.num_rows, num_cols=env.num_cols, tile_size=env.tile_size,
                     border=env.border, stone_depth=env.stone_depth)
    assert t.heights.shape == (901, 421) and t.heights.min() == -1.0  # 90 m x 42 m, holes 1 m deep, as it was
    d = json.loads(json.dumps(C.to_dict(C.TrainConfig())))
    assert S.from_dict(d).env == C.EnvConfig() and (C.EnvConfig().num_cols, C.EnvConfig().border) == (20, 25.0)
    for k in C.PRE_GRID:
        del d["env"][k]
    assert {k: getattr(S.from_dict(d).env, k) for k in C.PRE_GRID} == C.PRE_GRID
    d["env"]["num_cols"] = 7
    assert (S.from_dict(d).env.num_cols, S.from_dict(d).env.border) == (7, 5.0)


def test_unknown_and_contradictory_keys_in_a_file_are_errors(tmp_path):
    d = json.loads(json.dumps(C.to_dict(C.TrainConfig())))
    bad = json.loads(json.dumps(d))
    bad["env"]["warp_speed"] = 1
    with pytest.raises(ValueError, match="unknown config key env.warp_speed"):
        S.from_dict(bad)
    bad = json.loads(json.dumps(d))
    bad["env"]["randomize"] = False
    with pytest.raises(ValueError, match="both env.randomize"):
        S.from_dict(bad)
    bad = json.loads(json.dumps(d))
    bad["ppo"]["actor_hidden"] = "512"
    with pytest.raises(ValueError, match="ppo.actor_hidden must be"):
        S.from_dict(bad)
    bad = json.loads(json.dumps(d))
    bad["env"]["curriculum"] = 1  # an int is not a bool
    with pytest.raises(ValueError, match="env.curriculum must be true/false"):
        S.from_dict(bad)
    (tmp_path / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match="cannot read"):
        S.load_config(tmp_path)
    with pytest.raises(FileNotFoundError):
        S.load_config(tmp_path / "nowhere.json")


INVALID = [  # (overrides on TrainConfig(), the field the message must name)
    (["variant=sac"], "variant"), (["terrain=lava"], "terrain"), (["budget=huge"], "budget"),
    (["seed=-1"], "seed"), (["num_envs=-4"], "num_envs"), (["iterations=-1"], "iterations"),
    (["nthread=0"], "nthread"), (["torch_threads=0"], "torch_threads"), (["device=gpu"], "device"),
    (["env.sim_dt=0"], "env.sim_dt"), (["env.decimation=0"], "env.decimation"),
    (["env.episode_length_s=-1"], "env.episode_length_s"), (["env.action_scale=0"], "env.action_scale"),
    (["env.clip_actions=0"], "env.clip_actions"), (["env.tracking_sigma=0"], "env.tracking_sigma"),
    (["env.feet_air_time_target=-0.1"], "env.feet_air_time_target"),
    (["env.command_ranges=-1,1;-1,1;-1,1"], "env.command_ranges"),
    (["env.command_ranges=1,-1;-1,1;-1,1;-3,3"], "env.command_ranges"),
    (["env.resampling_time_s=0"], "env.resampling_time_s"), (["env.min_command_norm=-1"], "env.min_command_norm"),
    (["env.terminate_tilt_rad=-1"], "env.terminate_tilt_rad"), (["env.base_contact_force=0"], "env.base_contact_force"),
    (["env.max_init_terrain_level=-1"], "env.max_init_terrain_level"), (["env.num_rows=0"], "env.num_rows"),
    (["env.num_cols=0"], "env.num_cols"), (["env.tile_size=0"], "env.tile_size"), (["env.border=-1"], "env.border"),
    (["env.stone_depth=0"], "env.stone_depth"),
    (["env.ground_friction=0"], "env.ground_friction"), (["env.foot_friction=0"], "env.foot_friction"),
    (["env.friction_range=1.2,0.5"], "env.friction_range"), (["env.friction_range=-0.1,0.5"], "env.friction_range"),
    (["env.actuator_kp=-1"], "env.actuator_kp"), (["env.actuator_kd=-1"], "env.actuator_kd"),
    (["env.actuator_lag_s=-0.01"], "env.actuator_lag_s"), (["env.joint_damping=-1"], "env.joint_damping"),
    (["env.joint_frictionloss=-1"], "env.joint_frictionloss"), (["env.joint_armature=-1"], "env.joint_armature"),
    (["env.impratio=0.5"], "env.impratio"), (["env.noslip_iterations=-1"], "env.noslip_iterations"),
    (["env.base_inertia=urdf"], "env.base_inertia"), (["env.actuator=network"], "env.actuator"),
    (["env.cone=round"], "env.cone"), (["env.foot_solref=0.01"], "env.foot_solref"),
    (["env.foot_solimp=0.9,0.95"], "env.foot_solimp"),
    (["env.added_mass_range=5,-5"], "env.added_mass_range"), (["env.push_interval_s=0"], "env.push_interval_s"),
    (["env.max_push_vel_xy=-1"], "env.max_push_vel_xy"), (["env.noise_level=-1"], "env.noise_level"),
    (["ppo.actor_hidden=()"], "ppo.actor_hidden"), (["ppo.critic_hidden=64,0"], "ppo.critic_hidden"),
    (["ppo.init_std=0"], "ppo.init_std"), (["ppo.gamma=1.5"], "ppo.gamma"), (["ppo.gamma=0"], "ppo.gamma"),
    (["ppo.lam=1.1"], "ppo.lam"), (["ppo.clip_param=0"], "ppo.clip_param"),
    (["ppo.value_loss_coef=-1"], "ppo.value_loss_coef"), (["ppo.entropy_coef=-0.1"], "ppo.entropy_coef"),
    (["ppo.num_learning_epochs=0"], "ppo.num_learning_epochs"), (["ppo.num_mini_batches=0"], "ppo.num_mini_batches"),
    (["budget=smoke", "ppo.num_mini_batches=65"], "ppo.num_mini_batches"),
    (["ppo.learning_rate=0"], "ppo.learning_rate"), (["ppo.schedule=cosine"], "ppo.schedule"),
    (["ppo.desired_kl=0"], "ppo.desired_kl"), (["ppo.max_grad_norm=0"], "ppo.max_grad_norm"),
    (["variant=ecim", "ecim.use_mcrf=false"], "ecim.use_mcrf"),
    (["variant=ecim_minus_aecpom", "ecim.use_aecpom=true"], "ecim.use_aecpom"),
    (["variant=ecim", "ecim.entropy_schedule=linear"], "ecim.entropy_schedule"),
    (["variant=ecim", "ecim.beta_max=-1"], "ecim.beta_max"), (["variant=ecim", "ecim.beta_min=-1"], "ecim.beta_min"),
    (["variant=ecim", "ecim.beta_min=0.5"], "ecim.beta_min"), (["variant=ecim", "ecim.tau=0"], "ecim.tau"),
    (["variant=ecim", "ecim.R_max=-1"], "ecim.R_max"), (["variant=ecim", "ecim.lambda_T=-1"], "ecim.lambda_T"),
    (["variant=ecim", "ecim.lambda_S=-1"], "ecim.lambda_S"), (["variant=ecim", "ecim.sigma=-1"], "ecim.sigma"),
    (["variant=ecim", "ecim.reward_outlier_sigma=-1"], "ecim.reward_outlier_sigma"),
    (["variant=ecim", "ecim.intrinsic_cap=-1"], "ecim.intrinsic_cap"),
    (["variant=ecim", "ecim.mcrf_subsample=0"], "ecim.mcrf_subsample"),
    (["variant=ecim", "ecim.mcrf_subsample=1.5"], "ecim.mcrf_subsample"),
    (["variant=ecim", "ecim.eta_icm=-1"], "ecim.eta_icm"), (["variant=ecim", "ecim.eta_rnd=-1"], "ecim.eta_rnd"),
    (["variant=ecim", "ecim.eta_cnt=-1"], "ecim.eta_cnt"),
    (["variant=ecim", "ecim.pseudo_count_form=exact"], "ecim.pseudo_count_form"),
    (["variant=ecim", "ecim.novelty_state=all"], "ecim.novelty_state"),
    (["variant=ecim", "ecim.intrinsic_lr=0"], "ecim.intrinsic_lr"),
    (["variant=ecim", "ecim.intrinsic_epochs=0"], "ecim.intrinsic_epochs"),
]


@pytest.mark.parametrize("items, field", INVALID, ids=[" ".join(i) for i, _ in INVALID])
def test_validate_rejects_each_invalid_value_naming_the_field(items, field):
    try:
        cfg = S.apply_overrides(C.TrainConfig(), items)
    except ValueError as e:  # refused while parsing (unknown variant, a malformed tuple)
        msg = str(e)
    else:
        with pytest.raises(ValueError) as e:
            S.validate(cfg)
        msg = str(e.value)
    assert field in msg and "\n" not in msg, msg


def test_validate_accepts_the_defaults_and_checks_python_built_configs():
    for v in C.VARIANTS:
        for b in C.BUDGETS:
            assert S.validate(C.TrainConfig(variant=v, budget=b)) is not None
            S.validate(C.TrainConfig(variant=v, budget=b, ecim=C.variant_config(v)))
    with pytest.raises(ValueError, match="ppo.actor_hidden must be"):
        S.validate(C.TrainConfig(ppo=C.PPOConfig(actor_hidden=[512, 256])))  # a list is not the tuple
    with pytest.raises(ValueError, match="'ppo' takes no ECIM"):
        S.validate(C.TrainConfig(ecim=C.ECIMConfig()))
    with pytest.raises(ValueError, match="env must be a EnvConfig"):
        S.validate(C.TrainConfig(env={}))
    every = {name for items, _ in INVALID for name in [items[-1].partition("=")[0]]}
    untested = [n for n in S.field_names() if n in {*S.RANGES, *S.CHOICES} and n not in every]
    assert not untested, f"ranged fields without an invalid-value case: {untested}"


def test_choices_agree_with_the_modules_that_use_them():
    from ecim_ref.ecim import NOVELTY_STATES
    assert set(S.CHOICES["ecim.novelty_state"]) == set(NOVELTY_STATES)
    assert set(S.CHOICES["budget"]) == set(C.BUDGETS) and S.CHOICES["terrain"] == C.TERRAINS
    assert S.CHOICES["variant"] == C.VARIANTS
    # the standalone algorithm module keeps its own names (it imports nothing of the package)
    from ecim_ref.entropy import AdaptiveEntropy
    assert set(S.CHOICES["ecim.entropy_schedule"]) == set(AdaptiveEntropy.SCHEDULES)
    # CHOICES is read from the Literal annotations: a field's type says its names
    import typing
    assert typing.get_args(typing.get_type_hints(C.EnvConfig)["cone"]) == S.CHOICES["env.cone"]


def test_every_field_has_a_docstring_and_help_config_lists_it_with_its_default():
    for cls in (C.TrainConfig, C.EnvConfig, C.RewardScales, C.PPOConfig, C.ECIMConfig):
        docs = S.field_docs(cls)
        assert [f.name for f in dataclasses.fields(cls)] == list(docs) and all(docs.values()), cls
    text = S.help_config()
    for name in S.field_names():
        assert f"  {name} = " in text, name
    assert "  ecim.beta_max = 0.005  (number, >= 0)" in text and "  env.push_robots = true  (true/false)" in text
    assert "  ecim.mcrf_subsample = 0.25  (number, in (0, 1])" in text  # a field's range, from its annotation
    assert S.field_docs(C.PPOConfig)["learning_rate"] in text
    # a reward weight's help says what its term computes, from the term's one docstring in task.py
    from ecim_ref.task import REWARD_TERMS
    for name, term in REWARD_TERMS.items():
        assert " ".join(term.__doc__.split()) in text, name


def test_cli_shorthands_take_their_defaults_from_the_dataclass():
    p = argparse.ArgumentParser()
    base = C.TrainConfig(nthread=7, terrain="rough")
    arguments.add_cli_arguments(p, ("nthread", "terrain", "seed"), base)
    assert "default 7" in p.format_help() and "default rough" in p.format_help()
    args = p.parse_args([])
    assert arguments.config_from_args(args, ("nthread", "terrain", "seed"), base) == base
    args = p.parse_args(["--seed", "3", "--set", "seed=5", "--set", "ppo.gamma=0.9"])
    cfg = arguments.config_from_args(args, ("nthread", "terrain", "seed"), base)
    assert cfg.seed == 5 and cfg.ppo.gamma == 0.9 and cfg.nthread == 7  # --set after the shorthands


def test_bounds_come_from_the_annotations_and_hold_at_their_ends():
    assert S.RANGES["env.sim_dt"] == C.Bounds(0, open_low=True) and S.RANGES["ppo.lam"] == C.Bounds(0, 1)
    assert S.RANGES["ecim.tau"] == C.Bounds(1) and "env.rewards.orientation" not in S.RANGES
    frac, prob, pos, ge1 = C.Bounds(0, 1, open_low=True), C.Bounds(0, 1), C.Bounds(0, open_low=True), C.Bounds(1)
    assert [frac.holds(v) for v in (0, 1e-9, 1, 1.0001)] == [False, True, True, False]
    assert [prob.holds(v) for v in (-1e-9, 0, 1, 1.0001)] == [False, True, True, False]
    assert [pos.holds(v) for v in (0, 1e-300, float("nan"))] == [False, True, False]
    assert [ge1.holds(v) for v in (0, 1, 10**9)] == [False, True, True]
    assert [str(b) for b in (frac, prob, pos, ge1)] == ["in (0, 1]", "in [0, 1]", "> 0", ">= 1"]
    with pytest.raises(ValueError, match=r"^ppo.gamma must be in \(0, 1\], got 0.0$"):
        S.validate(S.apply_overrides(C.TrainConfig(), ["ppo.gamma=0"]))
