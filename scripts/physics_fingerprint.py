"""A fingerprint of the physics that this MuJoCo build steps: 16 robots per terrain, 100 policy
steps of seeded random actions, from the same reset; the SHA-256 of every observation and reward.
First, the contacts of a 3 cm sphere resting 2 s on a flat height field and on a plane.

    python scripts/physics_fingerprint.py [--terrains flat,rough,stairs_up]

Two installs step the same physics where their fingerprints are equal. On 2026-12-19 (2-core AMD
EPYC, torch AVX512) MuJoCo 4.1.0 and 4.2.0 gave equal fingerprints on flat (a plane) and different
ones on every height-field terrain, and the sphere on the height field 6 contacts under 4.1.0, 1
(as on the plane) under 4.2.0 (docs/determinism.md).
"""
import argparse
import hashlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


SPHERES = """<mujoco><option timestep="0.005"/>
<asset><hfield name="h" nrow="3" ncol="3" size="1 1 0.1 0.5"/></asset>
<worldbody><geom type="hfield" hfield="h"/><geom type="plane" size="1 1 .1" pos="3 0 0"/>
<body pos="0 0 0.3"><freejoint/><geom type="sphere" size="0.03" mass="1"/></body>
<body pos="3 0 0.3"><freejoint/><geom type="sphere" size="0.03" mass="1"/></body></worldbody></mujoco>"""


def sphere_contacts() -> dict:
    """{"height field"|"plane": (contacts, deepest penetration in m)} of a 3 cm sphere resting 2 s on
    a flat height field (all heights 0.05 m) and on a plane."""
    import mujoco
    import numpy as np
    m = mujoco.MjModel.from_xml_string(SPHERES)
    m.hfield_data[:] = 0.5
    d = mujoco.MjData(m)
    for _ in range(400):
        mujoco.mj_step(m, d)
    ground = {mujoco.mjtGeom.mjGEOM_HFIELD: "height field", mujoco.mjtGeom.mjGEOM_PLANE: "plane"}
    out: dict = {}
    for c in d.contact[:d.ncon]:
        kind = ground[int(m.geom_type[c.geom1])]
        n, deepest = out.get(kind, (0, 0.0))
        out[kind] = (n + 1, float(np.maximum(deepest, -c.dist)))
    return out


def fingerprint(terrain: str, steps: int = 100, num_envs: int = 16) -> tuple[str, float]:
    """(hex digest, mean base height at the end) of `steps` random-action steps on `terrain`."""
    import torch

    from ecim_ref.env import AnymalEnv
    env = AnymalEnv(terrain, num_envs=num_envs, seed=1, nthread=1)
    env.reset()
    g, h = torch.Generator().manual_seed(3), hashlib.sha256()
    for _ in range(steps):
        obs, rew, _, _ = env.step(torch.randn(num_envs, 12, generator=g))
        h.update(obs.numpy().tobytes())
        h.update(rew.numpy().tobytes())
    return h.hexdigest()[:16], float(env.engine.qpos[:, 2].mean())


def main(argv=None) -> int:
    from ecim_ref.config import TERRAINS
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--terrains", default="flat,rough,stairs_up")
    a = p.parse_args(argv)
    names = [t for t in a.terrains.split(",") if t]
    bad = [t for t in names if t not in TERRAINS]
    if not names or bad:
        print(f"error: --terrains: unknown terrain {bad[0] if bad else a.terrains!r}", file=sys.stderr)
        return 2
    import mujoco
    print(f"MuJoCo {mujoco.__version__}")
    for kind, (n, deep) in sphere_contacts().items():
        print(f"a sphere on a {kind}: {n} contact(s), deepest {deep * 1e3:.3f} mm")
    for t in names:
        digest, z = fingerprint(t)
        print(f"{t:16s} {digest}  final mean base height {z:.6f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
