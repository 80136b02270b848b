"""Terrain tiles for the six training terrains, as one MuJoCo height field.

Paper section
    Fig. 4 and Sec. 4.1: training on flat, sloped, rough, stair-climbing,
    stair-descending and stepping-stones terrain, built on the setup of Rudin
    et al.; robots start at the centre of their terrain. The abstract lists
    upward and downward slopes instead of stepping stones, so both slope
    directions are here (seven names). The paper gives no terrain parameters;
    those below are the curriculum values of Rudin et al.'s terrain generator.

What the paper leaves open and what we chose
    * A terrain is a pure function of (name, difficulties, seed). The grid has
      ``num_rows`` x ``num_cols`` square tiles (8 m); difficulty rises with the
      row, d_i = i / num_rows by default (row 0 is d = 0, the top row
      (n-1)/n), as in Rudin et al.; the columns are replicas with their own
      random streams (seed, row, col). A flat border at height 0 surrounds them.
    * World frame: tile (r, c) covers x in [r L, (r+1) L], y in [c L, (c+1) L]
      and ``heights[i, j]`` is the height at x = -border + i h, y = -border + j h
      (h = horizontal_scale). The grid has rows*L/h + 2*border/h + 1 samples
      along x, so it spans exactly [-border, rows L + border] (defaults, legged_gym's
      grid of 10 x 20 tiles inside 25 m: 1301 x 2101 samples, 130 m x 210 m, from
      (-25, -25) to (105, 185); before it, 10 x 4 tiles inside 5 m, 90 m x 42 m).
    * Every tile has a flat square spawn platform at its centre (3 m side; 4 m
      for stepping stones, as in Rudin et al.) and every tile edge is at height
      0, so tiles join their neighbours and the border without a jump.
      origins[r, c] = (platform centre x, y, platform height).
    * slope / slope_down: a square frustum with gradient 0.4 d (Chebyshev
      distance), platform at the bottom (slope: the robot walks up) or top.
      Rudin et al. use a product of two tent functions instead, whose gradient
      is 0.4 d only on the axes through the centre.
    * rough: slope (up) + noise drawn on a 0.2 m lattice in 0.005 m steps in
      [-0.05, 0.05] and bilinearly interpolated (as Rudin et al.); we leave the
      platform noise-free, they do not. |rough - slope| <= 0.05 holds exactly
      before the float32 cast (which adds < 1e-7).
    * stairs_up / stairs_down: treads of 0.31 m and risers 0.05 + 0.18 d, counted
      outward from the platform edge; the outermost tread is at height 0 and at
      least one tread wide; the platform is a pit (up) or a summit (down).
      Rudin et al. count the steps inward from the tile edge instead.
    * stepping_stones: square stones 1.5 (1.05 - d) m with gaps of 0.05 m at
      d = 0 and 0.1 m otherwise (Rudin et al.'s code; "0.05 + 0.05 d" would be
      a smooth variant), laid as their code lays them: bands of stones along y,
      each band shifted along x by its own random offset. Stone tops at 0,
      holes `stone_depth` deep: 10 m by default, as Rudin et al.'s (1 m in the
      runs trained before legged_gym's grid; with 10 m the height scan's
      points inside a hole's V read the clip's full depth but for its outer
      tenth, as their lookup of the lowest neighbouring sample does).
    * Lengths are snapped to whole samples (nearest, halves up, at least one):
      with h = 0.1 a tread is 0.3 m. The stones' size and gap are truncated
      instead, as Rudin et al.'s code does (int(length / h)): with h = 0.1 the
      d = 0 gap of 0.05 m is 0 samples, so their bottom row, and ours, is flat
      ground, and every other gap is one sample. A run of n equal samples is
      n h wide at half height of its flanks, because MuJoCo's surface is linear
      over each cell (a one-sample hole is a V 2 h wide at the top; Isaac Gym's
      slope correction leaves the same V, since a single low vertex is pulled
      both ways). Use a finer h for exact values.
    * ``height_at`` evaluates MuJoCo's own piecewise-linear surface: each cell
      is split along the diagonal from (i, j) to (i+1, j+1), which is what both
      mj_ray and hfield collision use (checked in tests). So it matches the
      physics to float precision, including across stair edges.

References
    N. Rudin, D. Hoeller, P. Reist, M. Hutter. "Learning to Walk in Minutes
    Using Massively Parallel Deep Reinforcement Learning." CoRL 2021.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco

import numpy as np
import torch

TERRAINS = ("flat", "slope", "slope_down", "rough", "stairs_up", "stairs_down", "stepping_stones")
"""The terrains this module builds; in ecim_ref: config.TERRAINS, the same names (a test checks)."""

PLATFORM = 3.0            # m, spawn platform side
STONES_PLATFORM = 4.0     # m, platform side on stepping stones
SLOPE_PER_DIFFICULTY = 0.4
ROUGH_AMPLITUDE = 0.05    # m, noise in [-A, A]
ROUGH_STEP = 0.005        # m, noise quantum
ROUGH_CELL = 0.2          # m, spacing of the noise lattice
TREAD = 0.31              # m
STONE_DEPTH = 10.0        # m below the stones (Rudin et al.'s), make_terrain's default
BASE = 1.0                # m, thickness of the hfield's solid base below its lowest point


def _bad_shapes(fn: str, expected: str, **given) -> ValueError:
    """The error of `fn` given arrays of the wrong shapes: the shapes it expects, and those it got."""
    got = ", ".join(f"{k} {tuple(np.shape(v))}" for k, v in given.items())
    return ValueError(f"{fn}: expected {expected}; got {got}")


def _broadcast(a: tuple, b: tuple) -> bool:
    """Whether numpy (and torch) broadcast shapes a and b together."""
    try:
        np.broadcast_shapes(tuple(a), tuple(b))
        return True
    except ValueError:
        return False


def riser(d: float) -> float:
    return 0.05 + 0.18 * d


def stone_size(d: float) -> float:
    return 1.5 * (1.05 - d)


def stone_gap(d: float) -> float:
    return 0.05 if d == 0 else 0.1


def _px(length: float, hs: float) -> int:
    """A length in whole samples: nearest, halves up, at least one."""
    return max(1, int(np.floor(length / hs + 0.5 + 1e-9)))


def _px_floor(length: float, hs: float) -> int:
    """A length in whole samples, truncated as Rudin et al.'s generator does (int(length / h)); may be 0."""
    return int(np.floor(length / hs + 1e-9))


def _noise(n: int, hs: float, rng: np.random.Generator) -> np.ndarray:
    """[n, n] noise in [-A, A]: lattice values every ROUGH_CELL, bilinear in between."""
    q = _px(ROUGH_CELL, hs)
    m = (n - 1) // q + 2
    levels = int(round(ROUGH_AMPLITUDE / ROUGH_STEP))
    coarse = rng.integers(-levels, levels + 1, size=(m, m)) * ROUGH_STEP
    k = np.arange(n)
    w = (k % q) / q
    interp = np.zeros((n, m))                      # row k: weights of lattice points
    interp[k, k // q] = 1.0 - w
    interp[k, k // q + 1] += w
    return np.clip(interp @ coarse @ interp.T, -ROUGH_AMPLITUDE, ROUGH_AMPLITUDE)


def _tile(name: str, d: float, n: int, hs: float, rng: np.random.Generator,
          stone_depth: float = STONE_DEPTH) -> np.ndarray:
    """Heights [n, n] of one tile; sample (0, 0) is its corner, (n/2, n/2) its centre."""
    c = n // 2
    k = np.arange(n)
    ring = np.maximum(np.abs(k[:, None] - c), np.abs(k[None, :] - c))  # Chebyshev, samples
    half = _px(PLATFORM / 2, hs)                   # platform: ring <= half
    if name == "flat":
        return np.zeros((n, n))
    if name in ("slope", "slope_down", "rough"):
        sign = 1.0 if name == "slope_down" else -1.0
        h = sign * SLOPE_PER_DIFFICULTY * d * hs * (c - np.maximum(ring, half))
        if name == "rough":
            h = h + np.where(ring <= half, 0.0, _noise(n, hs, rng))
        return h
    if name in ("stairs_up", "stairs_down"):
        tread = _px(TREAD, hs)
        steps = (c - half) // tread                # risers between platform and edge
        step = np.clip(-(-(ring - half) // tread), 0, steps)   # ceil: 0 on the platform
        sign = -1.0 if name == "stairs_up" else 1.0
        return sign * riser(d) * (steps - step)
    return _stones(d, n, hs, rng, ring, stone_depth)


def _stones(d: float, n: int, hs: float, rng: np.random.Generator, ring: np.ndarray,
            stone_depth: float = STONE_DEPTH) -> np.ndarray:
    """Heights [n, n] of a stepping-stones tile: bands of stones along y, each band shifted along x by
    its own random offset in [0, size) samples (Rudin et al.'s layout), stone size and gap truncated to
    whole samples as their code does (so a gap under one sample vanishes: with h = 0.1 the d = 0 row is
    flat ground), the platform (4 m) at 0."""
    size, gap = max(1, _px_floor(stone_size(d), hs)), _px_floor(stone_gap(d), hs)
    period = size + gap
    k = np.arange(n)
    on_y = k % period < size                       # bands of stones along y, holes between them
    offsets = rng.integers(0, size, size=-(-n // period))   # one x offset per band
    on_x = (k[:, None] - offsets[k // period][None, :]) % period < size   # [x, y]
    h = np.where(on_x & on_y[None, :], 0.0, -stone_depth)
    h[ring <= _px(STONES_PLATFORM / 2, hs)] = 0.0
    return h


@dataclass(frozen=True, eq=False)
class Terrain:
    """A height grid plus tile origins; see the module docstring for conventions."""

    name: str
    heights: np.ndarray          # float32 [nx, ny], heights[i, j] at (-border + i h, -border + j h)
    horizontal_scale: float
    tile_size: float
    border: float
    difficulties: np.ndarray     # [num_rows]
    origins: np.ndarray          # [num_rows, num_cols, 3] platform centres, world frame

    @property
    def corner(self) -> tuple[float, float]:
        """World (x, y) of heights[0, 0]."""
        return (-self.border, -self.border)

    @functools.cached_property
    def _flat_heights(self) -> np.ndarray:
        """The grid as one float64 vector (cached: height_at runs every policy step)."""
        return self.heights.astype(np.float64).ravel()

    def height_at(self, x, y) -> np.ndarray:
        """Height of MuJoCo's surface at world (x, y); the edge height outside the grid."""
        if not _broadcast(np.shape(x), np.shape(y)):
            raise _bad_shapes("Terrain.height_at", "x and y of one shape, e.g. [N] (or shapes that broadcast)",
                              x=x, y=y)
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        nx, ny = self.heights.shape
        gx = np.clip((x + self.border) / self.horizontal_scale, 0, nx - 1)
        gy = np.clip((y + self.border) / self.horizontal_scale, 0, ny - 1)
        i = np.minimum(gx.astype(np.int64), nx - 2)  # floor: gx >= 0
        j = np.minimum(gy.astype(np.int64), ny - 2)
        u, v = gx - i, gy - j
        h, k = self._flat_heights, i * ny + j  # flat index of corner (i, j)
        h00, h10, h01, h11 = h[k], h[k + ny], h[k + 1], h[k + ny + 1]
        lower = h00 + (h10 - h00) * u + (h11 - h10) * v   # triangle (00, 10, 11), u >= v
        upper = h00 + (h11 - h01) * u + (h01 - h00) * v   # triangle (00, 01, 11), v > u
        return np.where(u >= v, lower, upper)

    @functools.cached_property
    def constant_height(self) -> float | None:
        """The height of a terrain whose grid is one constant (flat), else None."""
        lo, hi = float(self.heights.min()), float(self.heights.max())
        return lo if lo == hi else None

    def _triangle_planes(self, dtype=np.float64) -> np.ndarray:
        """[2 * cells, 3]: for triangle t of cell (i, j), row 2 (i (ny - 1) + j) + t holds
        (h00, A, B) with h = h00 + A max(u, v) + B min(u, v) on it: t = 0 is the
        triangle (00, 10, 11) where u >= v, t = 1 the triangle (00, 01, 11). Computed
        in float64 and stored as `dtype`, a band of rows at a time, and not kept (in
        float64 the table of the default grid is 131 MB)."""
        h = self.heights.astype(np.float64)
        out = np.empty((h.shape[0] - 1, h.shape[1] - 1, 2, 3), dtype)
        for a in range(0, h.shape[0] - 1, 128):
            b = min(a + 128, h.shape[0] - 1)
            h00, h10, h01, h11 = h[a:b, :-1], h[a + 1:b + 1, :-1], h[a:b, 1:], h[a + 1:b + 1, 1:]
            out[a:b, :, 0] = np.stack([h00, h10 - h00, h11 - h10], axis=-1)  # u >= v: h00 + (h10-h00) u + (h11-h10) v
            out[a:b, :, 1] = np.stack([h00, h01 - h00, h11 - h01], axis=-1)  # v > u:  h00 + (h01-h00) v + (h11-h01) u
        return out.reshape(-1, 3)

    @functools.cached_property
    def _torch_planes(self) -> dict:
        """`_triangle_planes` as torch tensors, one per (device, dtype) asked for."""
        return {}

    def height_at_torch(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """`height_at` in torch, on x's device and dtype (for a height scan every policy step; in ecim_ref: env.py's).

        The same surface as `height_at` (each cell split along its diagonal
        into two planar triangles), looked up from a table of the triangles'
        planes: one gather of the point's triangle instead of four corners.
        """
        if not _broadcast(x.shape, y.shape):
            raise _bad_shapes("Terrain.height_at_torch", "x and y of one shape, e.g. [N, points] (or shapes that "
                              "broadcast)", x=x, y=y)
        key = (x.device, x.dtype)
        if key not in self._torch_planes:
            table = self._triangle_planes(np.float32 if x.dtype == torch.float32 else np.float64)
            self._torch_planes[key] = torch.as_tensor(table, dtype=x.dtype, device=x.device)
        planes = self._torch_planes[key]
        nx, ny = self.heights.shape
        inv = 1.0 / self.horizontal_scale
        gx = (x + self.border).mul_(inv).clamp_(0, nx - 1)
        gy = (y + self.border).mul_(inv).clamp_(0, ny - 1)
        i = gx.long().clamp_(max=nx - 2)  # floor: gx >= 0
        j = gy.long().clamp_(max=ny - 2)
        u, v = gx.sub_(i), gy.sub_(j)
        row = i.mul_(2 * (ny - 1)).add_(j, alpha=2).add_(u < v)  # 2 * cell + triangle
        p = planes.index_select(0, row.reshape(-1)).view(*row.shape, 3)
        h00, A, B = p.unbind(-1)
        return torch.maximum(u, v).mul_(A).add_(torch.minimum(u, v).mul_(B)).add_(h00)

    def tile_of(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) of the tile under world (x, y), clipped to the grid of tiles."""
        if not _broadcast(np.shape(x), np.shape(y)):
            raise _bad_shapes("Terrain.tile_of", "x and y of one shape, e.g. [N] (or shapes that broadcast)", x=x, y=y)
        rows, cols = self.origins.shape[:2]
        r = np.floor(np.asarray(x, float) / self.tile_size).astype(np.int64)
        c = np.floor(np.asarray(y, float) / self.tile_size).astype(np.int64)
        return np.clip(r, 0, rows - 1), np.clip(c, 0, cols - 1)

    def _hfield(self):
        """(normalised data [nrow=ny, ncol=nx], size[4], geom pos[3]) in MuJoCo's layout."""
        lo, hi = float(self.heights.min()), float(self.heights.max())
        zrange = hi - lo if hi > lo else 1.0
        data = ((self.heights.astype(np.float64) - lo) / zrange).T   # rows along y
        nx, ny = self.heights.shape
        sx, sy = (nx - 1) * self.horizontal_scale / 2, (ny - 1) * self.horizontal_scale / 2
        pos = np.array([-self.border + sx, -self.border + sy, lo])
        return np.ascontiguousarray(data, np.float32), np.array([sx, sy, zrange, BASE]), pos

    def add_to_spec(self, spec: mujoco.MjSpec, name: str = "terrain") -> None:
        """Add the hfield asset and a static world geom, friction 1 (Rudin et al.).

        contype 1 / conaffinity 2, as a flat world's plane (in ecim_ref: env.py's): it collides with the
        robot's geoms (contype 2 / conaffinity 1) and with any default geom.
        """
        data, size, pos = self._hfield()
        spec.add_hfield(name=name, size=size.tolist(), nrow=data.shape[0],
                        ncol=data.shape[1], userdata=data.ravel())
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=name,
                                pos=pos.tolist(), friction=[1.0, 0.005, 0.0001],
                                contype=1, conaffinity=2, condim=3, rgba=[0.55, 0.55, 0.5, 1])

    def write_hfield(self, model: mujoco.MjModel, name: str = "terrain") -> None:
        """Overwrite a compiled model's hfield `name` (same grid shape) with this terrain.

        Writes the data, the vertical scale, the geom's z and its bounding volumes
        (aabb centre z = (size2 - base)/2, half z = (size2 + base)/2, rbound =
        |(sx, sy, size2)|, as MuJoCo's compiler sets them). Call mj_forward after;
        re-upload with mjr_uploadHField to see it rendered.
        """
        hid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, name)
        if hid < 0:
            raise ValueError(f"model has no hfield named {name!r}")
        data, size, pos = self._hfield()
        if (model.hfield_nrow[hid], model.hfield_ncol[hid]) != data.shape:
            raise ValueError(f"hfield {name!r} is {model.hfield_nrow[hid]}x"
                             f"{model.hfield_ncol[hid]}, terrain needs {data.shape}")
        adr = model.hfield_adr[hid]
        model.hfield_data[adr:adr + data.size] = data.ravel()
        model.hfield_size[hid] = size
        for g in np.flatnonzero((model.geom_type == mujoco.mjtGeom.mjGEOM_HFIELD)
                                & (model.geom_dataid == hid)):
            model.geom_pos[g] = pos
            model.geom_aabb[g, 2] = (size[2] - size[3]) / 2
            model.geom_aabb[g, 5] = (size[2] + size[3]) / 2
            model.geom_rbound[g] = np.linalg.norm(size[:3])


def make_terrain(name: str, num_rows: int = 10, num_cols: int = 20, tile_size: float = 8.0,
                 border: float = 25.0, horizontal_scale: float = 0.1, seed: int = 0,
                 difficulties=None, stone_depth: float = STONE_DEPTH) -> Terrain:
    """Build terrain `name` (one of TERRAINS); see the module docstring (`stone_depth`: the holes
    between stepping stones, m)."""
    if name not in TERRAINS:
        raise ValueError(f"unknown terrain {name!r}; valid names: {', '.join(TERRAINS)}")
    for key, val in (("num_rows", num_rows), ("num_cols", num_cols), ("seed", seed)):
        if not isinstance(val, (int, np.integer)) or val < (0 if key == "seed" else 1):
            raise ValueError(f"{key} must be an integer >= {0 if key == 'seed' else 1}, got {val!r}")
    hs = float(horizontal_scale)
    if not (hs > 0 and tile_size > 0 and border >= 0):
        raise ValueError("need horizontal_scale > 0, tile_size > 0, border >= 0")
    if not stone_depth > 0:
        raise ValueError(f"stone_depth must be > 0, got {stone_depth!r}")
    n, nb = int(round(tile_size / hs)), int(round(border / hs))
    if abs(n * hs - tile_size) > 1e-6 or n % 2 or abs(nb * hs - border) > 1e-6:
        raise ValueError("tile_size must be an even and border a whole number of "
                         f"horizontal_scale ({hs}) steps")
    if _px(STONES_PLATFORM / 2, hs) >= n // 2:
        raise ValueError(f"tile_size {tile_size} is too small for a {STONES_PLATFORM} m platform")
    if difficulties is None:
        difficulties = np.arange(num_rows) / num_rows
    difficulties = np.array(difficulties, float)
    if difficulties.shape != (num_rows,) or not np.all((difficulties >= 0) & (difficulties <= 1)):
        raise ValueError(f"make_terrain: difficulties must be {num_rows} values in [0, 1], shape [{num_rows}]; "
                         f"got shape {tuple(difficulties.shape)}")
    heights = np.zeros((num_rows * n + 2 * nb + 1, num_cols * n + 2 * nb + 1))
    origins = np.zeros((num_rows, num_cols, 3))
    for r in range(num_rows):
        for c in range(num_cols):
            rng = np.random.default_rng([int(seed), r, c])
            tile = _tile(name, float(difficulties[r]), n, hs, rng, float(stone_depth))
            heights[nb + r * n: nb + (r + 1) * n, nb + c * n: nb + (c + 1) * n] = tile
            origins[r, c, :2] = (r + 0.5) * tile_size, (c + 0.5) * tile_size
    heights = heights.astype(np.float32) + np.float32(0)      # + 0 turns -0.0 into 0.0
    centre = nb + n // 2 + n * np.arange(max(num_rows, num_cols))     # platform centre samples
    origins[..., 2] = heights[np.ix_(centre[:num_rows], centre[:num_cols])]
    for a in (heights, origins, difficulties):
        a.flags.writeable = False
    return Terrain(name, heights, hs, float(tile_size), float(border), difficulties, origins)
