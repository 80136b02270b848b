"""Tests for ecim_ref.terrain: geometry of each terrain, purity, and agreement
of Terrain.height_at with the surface MuJoCo ray-casts and collides with."""
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ecim_ref.config import TERRAINS
from ecim_ref.terrain import make_terrain

ROOT = Path(__file__).resolve().parents[1]


GROUPS_0_TO_2 = np.array([1, 1, 1, 0, 0, 0], np.uint8)   # rays see the terrain, not probes


def tile_block(t, r, c):
    """Heights of tile (r, c) including its far (shared) edge: [n + 1, n + 1]."""
    hs = t.horizontal_scale
    n, nb = round(t.tile_size / hs), round(t.border / hs)
    return t.heights[nb + r * n: nb + (r + 1) * n + 1, nb + c * n: nb + (c + 1) * n + 1]


def runs(line):
    """(values, lengths) of the runs of equal consecutive values."""
    starts = np.r_[0, np.flatnonzero(np.diff(line) != 0) + 1]
    return line[starts], np.diff(np.r_[starts, len(line)])


def compiled(t, extra=None):
    spec = mujoco.MjSpec()
    t.add_to_spec(spec)
    if extra is not None:
        extra(spec)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def ray_heights(m, d, x, y, top):
    gid, out = np.zeros(1, np.int32), []
    for xi, yi in zip(x, y):
        dist = mujoco.mj_ray(m, d, np.array([xi, yi, top]), np.array([0.0, 0.0, -1.0]),
                             GROUPS_0_TO_2, 1, -1, gid)
        assert dist >= 0 and gid[0] == 0, (xi, yi)
        out.append(top - dist)
    return np.array(out)


def probe_points(t, rng, n_uniform=200, n_edge=100):
    """Uniform points over the grid plus points inside cells whose corners differ."""
    hs, (x0, y0) = t.horizontal_scale, t.corner
    nx, ny = t.heights.shape
    x = rng.uniform(x0, x0 + (nx - 1) * hs, n_uniform)
    y = rng.uniform(y0, y0 + (ny - 1) * hs, n_uniform)
    h = t.heights
    corners = np.stack([h[:-1, :-1], h[1:, :-1], h[:-1, 1:], h[1:, 1:]])
    ci, cj = np.nonzero(corners.max(0) - corners.min(0) > 1e-3)
    pick = rng.integers(0, len(ci), n_edge)
    xe = x0 + (ci[pick] + rng.uniform(0, 1, n_edge)) * hs
    ye = y0 + (cj[pick] + rng.uniform(0, 1, n_edge)) * hs
    return np.r_[x, xe], np.r_[y, ye], n_uniform


@pytest.mark.mujoco
def test_defaults_shape_and_frame():
    t = make_terrain("flat")
    assert t.heights.shape == (1301, 2101) and t.heights.dtype == np.float32   # legged_gym's grid
    assert not t.heights.any() and t.corner == (-25.0, -25.0)
    assert np.allclose(t.difficulties, np.arange(10) / 10)
    r, c = np.meshgrid(np.arange(10), np.arange(20), indexing="ij")
    assert np.allclose(t.origins[..., 0], (r + 0.5) * 8) and np.allclose(t.origins[..., 1], (c + 0.5) * 8)
    assert not t.origins[..., 2].any()
    m, _ = compiled(t)
    assert (m.hfield_nrow[0], m.hfield_ncol[0]) == (2101, 1301)
    assert np.allclose(m.hfield_size[0, :2], [65.0, 105.0]) and np.allclose(m.geom_pos[0, :2], [40, 80])
    assert np.allclose(m.geom_friction[0, 0], 1.0)
    assert (m.geom_contype[0], m.geom_conaffinity[0]) == (1, 2)       # robot geoms are 2 / 1


@pytest.mark.parametrize("name", TERRAINS)
def test_platform_flat_and_origin_z(name):
    t = make_terrain(name, num_rows=4, num_cols=2, difficulties=[0, 0.3, 0.6, 0.9], seed=3)
    hs, (x0, y0) = t.horizontal_scale, t.corner
    gx = x0 + np.arange(t.heights.shape[0]) * hs
    gy = y0 + np.arange(t.heights.shape[1]) * hs
    for r in range(4):
        for c in range(2):
            ox, oy, oz = t.origins[r, c]
            inside = (np.abs(gx - ox)[:, None] <= 1.5 + 1e-6) & (np.abs(gy - oy)[None, :] <= 1.5 + 1e-6)
            assert inside.sum() == 31 * 31
            assert np.ptp(t.heights[inside]) == 0 and t.heights[inside][0] == np.float32(oz)
            assert t.tile_of(ox, oy) == (r, c)
            px, py = ox + np.linspace(-1.5, 1.5, 7), oy + np.linspace(1.5, -1.5, 7)
            assert np.allclose(t.height_at(px, py), oz, atol=1e-7)


@pytest.mark.parametrize("name,sign", [("slope", 1), ("slope_down", -1)])
def test_slope_gradient(name, sign):
    d = np.array([0.0, 0.25, 0.5, 1.0])
    t = make_terrain(name, num_rows=4, num_cols=1, difficulties=d)
    for r in range(4):
        b = tile_block(t, r, 0).astype(np.float64)
        for line in (b[40:, 40], b[40:, 50], b[40::-1, 40], b[40, 40:]):   # out of the platform
            grad = np.diff(line[15:]) / 0.1                      # platform edge -> tile edge
            assert np.allclose(grad, sign * 0.4 * d[r], atol=1e-5)
            assert np.all(line[:16] == line[0]) and line[-1] == 0
        assert t.origins[r, 0, 2] == (b.min() if sign > 0 else b.max())
        assert np.all(b[0] == 0) and np.all(b[:, 0] == 0) and np.all(b[-1] == 0)


def test_rough_noise_bound():
    d = [0.0, 0.5, 0.9]
    rough = make_terrain("rough", num_rows=3, num_cols=3, difficulties=d, seed=7)
    slope = make_terrain("slope", num_rows=3, num_cols=3, difficulties=d, seed=7)
    noise = rough.heights.astype(np.float64) - slope.heights
    assert np.abs(noise).max() <= 0.05 + 1e-6
    assert noise.max() > 0.04 and noise.min() < -0.04
    assert not np.array_equal(tile_block(rough, 1, 0), tile_block(rough, 1, 1))   # replicas differ


@pytest.mark.parametrize("hs,tread", [(0.1, 3), (0.01, 31)])
@pytest.mark.parametrize("name,sign", [("stairs_up", 1), ("stairs_down", -1)])
def test_stairs_geometry(name, sign, hs, tread):
    d = np.array([0.2, 0.7])
    t = make_terrain(name, num_rows=2, num_cols=1, border=1.0, horizontal_scale=hs, difficulties=d)
    n, half = round(8 / hs), round(1.5 / hs)
    for r in range(2):
        b = tile_block(t, r, 0).astype(np.float64)
        for line in (b[n // 2:, n // 2], b[n // 2::-1, n // 2], b[n // 2, n // 2:]):
            values, lengths = runs(line)
            assert lengths[0] == half + 1                        # platform, centre to its edge
            assert np.all(lengths[1:-1] == tread) and lengths[-1] >= tread
            assert np.allclose(np.diff(values), sign * (0.05 + 0.18 * d[r]), atol=1e-5)
            assert values[-1] == 0 and len(values) - 1 == (n // 2 - half) // tread
        assert t.origins[r, 0, 2] == (b.min() if sign > 0 else b.max())


def test_stepping_stones_geometry():
    """Rudin et al.'s layout: bands of stones along y, each band shifted along x by its own offset;
    stone size and gap truncated to whole samples."""
    hs, d = 0.025, [0.0, 0.5]
    t = make_terrain("stepping_stones", num_rows=2, num_cols=1, border=1.0,
                     horizontal_scale=hs, difficulties=d, seed=1)
    expected = {0: (63, 2), 1: (33, 4)}           # int(1.5(1.05 - d) / hs), int((0.05 | 0.1) / hs)
    n, half = 320, 80                             # 4 m platform on stepping stones
    for r in range(2):
        size, gap = expected[r]
        b = tile_block(t, r, 0).astype(np.float64)
        assert set(np.unique(b)) == {0.0, -10.0}                     # holes 10 m deep, as legged_gym's
        off = np.flatnonzero(np.abs(np.arange(n) - n // 2) > half)   # lines off the platform
        x_stones, x_holes, y_stones, y_holes, phases = [], [], [], [], set()
        for j in off:                                                # along x, one line per y
            values, lengths = runs(b[:n, j])
            if len(values) > 2:                                      # a line inside a band of stones
                x_stones += list(lengths[1:-1][values[1:-1] == 0])
                x_holes += list(lengths[1:-1][values[1:-1] < 0])
                phases.add(int(np.flatnonzero(b[:n, j] < 0)[0]) % (size + gap))
        for i in off:                                                # along y, one line per x
            values, lengths = runs(b[i, :n])
            y_stones += list(lengths[1:-1][values[1:-1] == 0])
            y_holes += list(lengths[1:-1][values[1:-1] < 0])
        assert len(x_stones) > 10 and set(x_stones) == {size} and set(x_holes) == {gap}
        assert set(y_stones) == {size}                               # the bands
        assert all((h - gap) % (size + gap) == 0 for h in y_holes) and gap in y_holes  # a band's hole, or several
        assert len(phases) > 1                                       # the bands are shifted, not a lattice


def test_stepping_stones_bottom_row_is_flat_at_the_default_scale():
    """int(0.05 m / 0.1 m) = 0: Rudin et al.'s d = 0 row has no gaps, and the rows above one-sample gaps."""
    t = make_terrain("stepping_stones", num_rows=10, num_cols=2, seed=3)
    assert t.horizontal_scale == 0.1
    assert np.all(tile_block(t, 0, 0)[:80] == 0) and np.all(tile_block(t, 0, 1)[:80] == 0)  # its own samples
    b = tile_block(t, 1, 0).astype(np.float64)
    assert (b < 0).any() and set(runs(b[:80, 2])[1][runs(b[:80, 2])[0] < 0]) == {1}


def test_pure_and_deterministic():
    kw = dict(num_rows=3, num_cols=2)
    for name in TERRAINS:
        a, b = make_terrain(name, seed=5, **kw), make_terrain(name, seed=5, **kw)
        assert np.array_equal(a.heights, b.heights) and np.array_equal(a.origins, b.origins)
        other = make_terrain(name, seed=6, **kw)
        changes = name in ("rough", "stepping_stones")
        assert np.array_equal(a.heights, other.heights) != changes, name
    assert not make_terrain("rough").heights.flags.writeable


@pytest.mark.mujoco
@pytest.mark.parametrize("name", ["rough", "stairs_up", "stairs_down", "stepping_stones", "slope"])
def test_height_at_matches_mujoco_rays(name):
    t = make_terrain(name, num_rows=3, num_cols=2, seed=2, difficulties=[0.3, 0.6, 0.9])
    m, d = compiled(t)
    x, y, n_uniform = probe_points(t, np.random.default_rng(0))
    ray = ray_heights(m, d, x, y, top=float(t.heights.max()) + 1.0)
    assert np.abs(t.height_at(x, y) - ray).max() < 1e-5
    if name != "slope":   # on step/hole edges the cell's diagonal matters: bilinear is off
        hs, (x0, y0) = t.horizontal_scale, t.corner
        gx, gy = (x[n_uniform:] - x0) / hs, (y[n_uniform:] - y0) / hs
        i, j = np.floor(gx).astype(int), np.floor(gy).astype(int)
        u, v, h = gx - i, gy - j, t.heights.astype(np.float64)
        bilinear = ((1 - u) * (1 - v) * h[i, j] + u * (1 - v) * h[i + 1, j]
                    + (1 - u) * v * h[i, j + 1] + u * v * h[i + 1, j + 1])
        assert np.abs(bilinear - ray[n_uniform:]).max() > 1e-3


@pytest.mark.mujoco
def test_height_at_matches_mujoco_collision():
    t = make_terrain("stairs_up", num_rows=3, num_cols=1, difficulties=[0.3, 0.6, 0.9])
    rng, radius, gap = np.random.default_rng(1), 0.005, 0.003
    x, y, _ = probe_points(t, rng, n_uniform=0, n_edge=400)
    hs, (x0, y0) = t.horizontal_scale, t.corner
    u, v = ((x - x0) / hs) % 1, ((y - y0) / hs) % 1
    keep = (np.minimum(u, v) > 0.2) & (np.maximum(u, v) < 0.8) & (np.abs(u - v) > 0.2)
    x, y = x[keep][:30], y[keep][:30]           # well inside one triangle each
    e = 1e-6
    gxy = np.stack([t.height_at(x + e, y) - t.height_at(x - e, y),
                    t.height_at(x, y + e) - t.height_at(x, y - e)]) / (2 * e)
    cos = 1 / np.sqrt(1 + (gxy ** 2).sum(0))
    z = t.height_at(x, y) + (radius + gap) / cos   # sphere centre `gap` above the plane

    def spheres(spec):
        for k in range(len(x)):
            body = spec.worldbody.add_body(pos=[x[k], y[k], z[k]])
            body.add_freejoint()
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], margin=0.01)
    m, d = compiled(t, spheres)
    dist = np.full(len(x), np.inf)
    for con in d.contact[:d.ncon]:
        k = max(con.geom) - 1
        dist[k] = min(dist[k], con.dist)
    assert np.allclose(dist, gap, atol=1e-4)


@pytest.mark.mujoco
def test_write_hfield_replaces_terrain():
    kw = dict(num_rows=3, num_cols=2, difficulties=[0.3, 0.6, 0.9])
    new = make_terrain("stairs_down", **kw)
    summit = new.origins[2, 0]                   # 1.7 m up, far above the rough hfield

    def sphere(spec):
        body = spec.worldbody.add_body(pos=summit + [0, 0, 0.004])
        body.add_freejoint()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.005, 0, 0], group=3)
    m, d = compiled(make_terrain("rough", **kw), sphere)
    assert d.ncon == 0
    new.write_hfield(m)
    mujoco.mj_forward(m, d)
    assert d.ncon > 0 and np.allclose([c.dist for c in d.contact[:d.ncon]], -0.001, atol=1e-6)
    fresh, _ = compiled(new)                     # what the compiler makes of the new terrain
    assert np.allclose(m.hfield_data, fresh.hfield_data, atol=1e-6)
    for field in ("hfield_size", "geom_pos", "geom_aabb", "geom_rbound"):   # geom 0: the terrain
        assert np.allclose(getattr(m, field)[0], getattr(fresh, field)[0], atol=1e-6), field
    x, y, _ = probe_points(new, np.random.default_rng(3))
    ray = ray_heights(m, d, x, y, top=float(new.heights.max()) + 1.0)
    assert np.abs(new.height_at(x, y) - ray).max() < 1e-5
    with pytest.raises(ValueError):
        make_terrain("flat", num_rows=2, num_cols=2).write_hfield(m)
    with pytest.raises(ValueError):
        new.write_hfield(m, name="nope")


def test_height_at_shapes_outside_and_tile_of():
    t = make_terrain("slope", num_rows=2, num_cols=2)
    x = np.random.default_rng(0).uniform(-10, 30, (2, 3, 4))
    assert t.height_at(x, 3.0).shape == (2, 3, 4) and t.height_at(4.0, 4.0).shape == ()
    assert np.all(t.height_at([-100, 100, 8.0], [8.0, 8.0, -50]) == 0)
    rows, cols = t.tile_of([-3, 0.1, 8.5, 99], [5, 5, -2, 15.9])
    assert rows.tolist() == [0, 0, 1, 1] and cols.tolist() == [0, 0, 0, 1]


def test_invalid_arguments():
    with pytest.raises(ValueError) as err:
        make_terrain("lava")
    assert all(name in str(err.value) for name in TERRAINS)
    bad = [dict(num_rows=0), dict(num_cols=-1), dict(num_rows=2.5), dict(seed=-1),
           dict(horizontal_scale=0), dict(border=-1.0), dict(tile_size=8.05),
           dict(tile_size=3.0), dict(difficulties=[0.1, 0.2]), dict(num_rows=2, difficulties=[0, 1.5])]
    for kw in bad:
        with pytest.raises(ValueError):
            make_terrain("stairs_up", **kw)


@pytest.mark.parametrize("name", TERRAINS)
def test_height_at_torch_is_the_same_surface_as_height_at(name):
    import torch
    t = make_terrain(name, num_rows=4, num_cols=2, seed=2)
    g = np.random.default_rng(1)
    x, y = g.uniform(-7, 40, 20000), g.uniform(-7, 23, 20000)  # inside, on edges and outside the grid
    ref = t.height_at(x, y)
    got64 = t.height_at_torch(torch.tensor(x), torch.tensor(y)).numpy()
    got32 = t.height_at_torch(torch.tensor(x, dtype=torch.float32), torch.tensor(y, dtype=torch.float32)).numpy()
    assert np.abs(got64 - ref).max() < 1e-12 * max(1.0, np.abs(ref).max())  # holes 10 m deep
    assert np.abs(got32 - ref).max() < 1e-4 * max(1.0, np.abs(ref).max())


@pytest.mark.mujoco
def test_a_foot_on_a_flat_height_field_touches_as_on_the_plane():
    """Every terrain but flat is a height field, so its contact must be the plane's: MuJoCo 4.2.0 (the
    pinned build) gives a resting sphere one contact of the plane's depth; 4.1.0 gave it 6 shallower
    ones, a stiffer ground (docs/determinism.md)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("physics_fingerprint", ROOT / "scripts" / "physics_fingerprint.py")
    pf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pf)
    c = pf.sphere_contacts()
    assert c["plane"][0] == 1 and c["height field"][0] == 1
    assert c["height field"][1] == pytest.approx(c["plane"][1], rel=1e-6)


@pytest.mark.mujoco
@pytest.mark.parametrize("name", [t for t in TERRAINS if t != "flat"])
def test_no_robot_in_training_conditions_can_leave_the_height_field_within_an_episode(name):
    """The border covers one episode: a robot that spawns at any tile's origin (the curriculum reaches every
    row, the robots are spread over every column) and moves for a whole episode at the fastest speed of the
    training conditions (the largest command |(vx, vy)|, which the heading command can point anywhere, or a
    push's, whichever is larger; plus the reset's xy offset when it is randomised) stays on the height field.
    Off it a robot meets no ground and learns from falls that nothing ends (scripts/edge_study.py)."""
    import math
    from ecim_ref.config import EnvConfig
    from ecim_ref.env import AnymalEnv
    cfg = EnvConfig()  # training conditions: the defaults
    env = AnymalEnv(name, 1, cfg=cfg)
    (vx_lo, vx_hi), (vy_lo, vy_hi) = cfg.command_ranges[:2]
    speed = math.hypot(max(abs(vx_lo), abs(vx_hi)), max(abs(vy_lo), abs(vy_hi)))
    if cfg.push_robots:
        speed = max(speed, math.sqrt(2) * cfg.max_push_vel_xy)
    reach = speed * env.max_episode_length * env.dt + (math.sqrt(2) if cfg.randomize_reset else 0.0)
    t = env.terrain
    (x0, y0), h = t.corner, t.horizontal_scale
    x1, y1 = x0 + (t.heights.shape[0] - 1) * h, y0 + (t.heights.shape[1] - 1) * h
    o = env._origins_table.numpy()[..., :2].reshape(-1, 2)  # every tile a robot can spawn on
    assert len(o) == cfg.num_rows * cfg.num_cols
    room = np.minimum.reduce([o[:, 0] - x0, x1 - o[:, 0], o[:, 1] - y0, y1 - o[:, 1]])
    assert reach < room.min(), (f"{name}: a robot can move {reach:.2f} m in one episode, the border leaves "
                                f"{room.min():.2f} m from the nearest origin")


def test_the_height_scan_reads_every_hole_it_crosses_at_the_clips_full_depth():
    """Holes between stepping stones are one sample wide, a V 0.2 m wide at the top on MuJoCo's surface. 10 m deep
    (legged_gym's), every line of the height scan (17 points 0.1 m apart) that crosses one has a point whose
    observation clip(z - 0.5 - h, -1, 1) is at the clip, for any position and heading over the stones: the hole
    reads as deep as legged_gym's lookup of the lowest neighbouring sample makes it. (1 m deep, the nearest
    point reads only half the depth: the clip is not reached.)"""
    from ecim_ref import task
    t = make_terrain("stepping_stones", num_rows=10, num_cols=2, border=1.0, seed=4)
    depth = -float(t.heights.min())
    g = np.random.default_rng(0)
    n = 3000
    x, y, yaw = g.uniform(8.0, 80.0, n), g.uniform(0.0, 16.0, n), g.uniform(-np.pi, np.pi, n)  # rows 1-9
    c, s = np.cos(yaw)[:, None, None], np.sin(yaw)[:, None, None]
    sx, sy = np.asarray(task.SCAN_X), np.asarray(task.SCAN_Y)
    fine = np.linspace(sx[0], sx[-1], 321)

    def world(bx):  # body (x [k], y [11]) -> world [n, 11, k]
        bx, by = bx[None, None, :], sy[None, :, None]
        return x[:, None, None] + c * bx - s * by, y[:, None, None] + s * bx + c * by
    crosses = t.height_at(*world(fine)).min(-1) < -0.5 * depth     # the line's ground dips into a hole
    base_z = 0.55                                                  # standing on the stones (tops at 0)
    obs = np.clip(base_z - task.HEIGHT_OFFSET - t.height_at(*world(sx)), -1.0, 1.0).max(-1)
    assert crosses.sum() > 10000
    assert np.all(obs[crosses] == 1.0), f"{(obs[crosses] < 1).sum()} of {crosses.sum()} lines read a hole shallower"
