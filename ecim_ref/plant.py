"""The simulated robot: `anymal/anymal_c.xml` with the settings that make it legged_gym's ANYmal C.

Not an equation of the paper. The paper trains legged_gym's ANYmal C (Sec.
4.1); `anymal/anymal_c.xml` is written from Menagerie's figures, which differ
from legged_gym's robot in ways a policy exploits. Each difference is a named
`EnvConfig` field whose old value stays available (`config.PRE_PLANT` holds
them all, and config.json files written before these fields existed load
with them):

* `haa_stop`: Menagerie's hip-abduction range as a joint stop. legged_gym's
  URDF gives HAA only an effort and a velocity limit; policies trained with
  the stop held one HAA on it as a free brace. Off: the joints are unlimited.
* `base_inertia`: legged_gym's base with every link fixed to it (shells,
  battery, handle, face, cameras, lidar and the four HAA drive housings):
  26.373 kg at (-0.0178, -0.0002, 0.0085) with the full inertia below; the
  legs are Menagerie's in both (6.44 kg each).
* `actuator`: "lagged_pd" (actuator.py, computed by the task at every physics
  step and applied through motor actuators) or "pd" (MuJoCo position
  actuators of the MJCF, kp 80, kv 2, integrated implicitly).
* `joint_damping`, `joint_frictionloss`, `joint_armature`: legged_gym's joints
  have none of the first two (Menagerie: 1 N m s/rad and 0.1 N m).
* contact and integration: `sim_dt` (with `decimation` keeping the policy at
  50 Hz), `foot_solref`, `foot_solimp`, `cone`, `impratio`,
  `noslip_iterations`; the study that chose them is in PAPER_NOTES.md.

References: Rudin et al., CoRL 2021 (legged_gym, `resources/robots/anymal_c`);
MuJoCo 4 documentation (solref, solimp, cone, noslip).
"""

from __future__ import annotations

import mujoco

LEGGED_GYM_BASE = dict(mass=26.373, ipos=(-0.0178, -0.0002, 0.0085),
                       fullinertia=(0.2157, 1.7841, 1.8358, 0.0082, 0.0579, -0.0012))
"""legged_gym's base with its fixed links: mass kg, centre of mass in the base frame, inertia about it
(ixx, iyy, izz, ixy, ixz, iyz) kg m^2."""

LEGS = ("LF", "RF", "LH", "RH")
JOINTS = tuple(f"{leg}_{j}" for leg in LEGS for j in ("HAA", "HFE", "KFE"))
"""The 12 actuated joints, in actuator order."""


def apply(spec: mujoco.MjSpec, cfg) -> None:
    """Edit the robot of `spec` (from anymal_c.xml) to the plant that EnvConfig `cfg` names."""
    for name in JOINTS:
        j = spec.joint(name)
        if name.endswith("HAA") and not cfg.haa_stop:
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        j.damping[0] = cfg.joint_damping
        j.frictionloss = cfg.joint_frictionloss
        j.armature = cfg.joint_armature
    if cfg.base_inertia == "legged_gym":
        b = spec.body("base")
        b.mass, b.ipos, b.fullinertia = LEGGED_GYM_BASE["mass"], LEGGED_GYM_BASE["ipos"], LEGGED_GYM_BASE["fullinertia"]
        b.inertia, b.iquat = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)  # the full inertia replaces the diagonal one
    if cfg.actuator == "lagged_pd":  # motors: the task computes the torque (actuator.LaggedPD)
        for a in spec.actuators:
            a.gainprm[:3] = (1.0, 0.0, 0.0)
            a.biastype = mujoco.mjtBias.mjBIAS_NONE
            a.biasprm[:3] = (0.0, 0.0, 0.0)
    for leg in LEGS:
        g = spec.geom(f"{leg}_FOOT")
        g.solref[:] = cfg.foot_solref
        g.solimp[:] = cfg.foot_solimp
    o = spec.option
    o.timestep = cfg.sim_dt
    o.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if cfg.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    o.impratio = cfg.impratio
    o.noslip_iterations = cfg.noslip_iterations
