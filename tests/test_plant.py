"""plant.py: legged_gym's ANYmal C as named settings, each old value still available."""

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from ecim_ref import plant, settings
from ecim_ref import terrain as T
from ecim_ref.config import PRE_PLANT, EnvConfig, TrainConfig, to_dict
from ecim_ref.env import load_model

pytestmark = pytest.mark.mujoco
FLAT = T.make_terrain("flat", num_rows=2, num_cols=1, tile_size=8.0, seed=0)


def _model(**kw):
    return load_model(FLAT, dataclasses.replace(EnvConfig(), **kw))


def test_default_plant_is_legged_gyms_robot():
    m = _model()
    assert m.body_mass.sum() == pytest.approx(26.373 + 4 * (2.781 + 3.071 + 0.58842), abs=1e-6)  # 52.13 kg
    assert m.body_mass[m.body("base").id] == pytest.approx(26.373)
    assert np.allclose(m.body_ipos[m.body("base").id], (-0.0178, -0.0002, 0.0085))
    assert sorted(m.body_inertia[m.body("base").id]) == pytest.approx([0.2135, 1.7841, 1.8379], abs=2e-4)
    haa = [m.joint(f"{leg}_HAA").id for leg in plant.LEGS]
    assert not m.jnt_limited[haa].any()  # no hip stop to brace on
    assert np.all(m.dof_damping[6:] == 0) and np.all(m.dof_frictionloss[6:] == 0)
    assert np.all(m.actuator_biastype == mujoco.mjtBias.mjBIAS_NONE)  # motors: the task's lagged PD law
    assert np.allclose(m.actuator_gainprm[:, 0], 1.0) and np.allclose(m.actuator_forcerange, [[-80, 80]] * 12)


def test_pre_plant_settings_give_back_the_old_model_exactly():
    old = _model(**PRE_PLANT)
    ref = mujoco.MjSpec.from_file(str(plant_path()))
    ref.worldbody.add_geom(name="terrain", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], contype=1,
                           conaffinity=2)
    r = ref.compile()
    for f in ("body_mass", "body_inertia", "body_ipos", "jnt_limited", "jnt_range", "dof_damping",
              "dof_frictionloss", "actuator_gainprm", "actuator_biasprm"):
        assert np.array_equal(getattr(old, f), getattr(r, f)), f
    assert old.opt.noslip_iterations == r.opt.noslip_iterations and old.opt.timestep == r.opt.timestep


def plant_path():
    from ecim_ref.env import MODEL_PATH
    return MODEL_PATH


def test_a_config_written_before_the_plant_settings_loads_with_the_old_plant():
    d = json.loads(json.dumps(to_dict(TrainConfig())))
    for k in PRE_PLANT:
        d["env"].pop(k)
    old = settings.from_dict(d).env
    assert {k: getattr(old, k) for k in PRE_PLANT} == PRE_PLANT
    assert settings.from_dict(json.loads(json.dumps(to_dict(TrainConfig())))).env == EnvConfig()


def test_contact_settings_reach_the_feet_and_the_options():
    m = _model(foot_solref=(0.01, 1.0), cone="elliptic", impratio=50.0, noslip_iterations=0, sim_dt=0.0025,
               joint_armature=0.02)
    g = m.geom("LF_FOOT").id
    assert tuple(m.geom_solref[g]) == (0.01, 1.0)
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.impratio == 50.0
    assert m.opt.noslip_iterations == 0 and m.opt.timestep == 0.0025
    assert np.allclose(m.dof_armature[6:], 0.02)
