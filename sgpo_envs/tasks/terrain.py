"""Rough terrain for the legged tasks: a seeded height field, and the height scan of Isaac Lab's rough tasks.

The terrain is a MuJoCo height field on the scene's ``floor`` geom (so the scene's foot-contact sensors keep
working). :class:`HeightScanner` reads the heights of whatever height field the floor carries (generated
here or shipped with the scene) straight from the compiled model, with MuJoCo's own triangulation, so a scan
costs a few numpy operations instead of one ``mj_ray`` per point (a test checks it against ``mj_ray``).
"""

import math
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class RoughTerrain:
    """A square height field of uniform noise on a grid, as Isaac Lab's ``random_uniform`` terrain.

    Heights are drawn from ``noise_range`` in steps of ``noise_step`` on a grid ``downsample`` times coarser
    than ``resolution`` and interpolated; a flat square of side ``2 * flat_half_size`` around the origin gives
    the robot a level start. ``seed`` fixes the terrain (the episode seed does not change it).
    """

    size: float = 40.0  # m, side of the square
    resolution: float = 0.1  # m between height samples
    noise_range: tuple[float, float] = (0.0, 0.06)  # m
    noise_step: float = 0.01  # m
    downsample: int = 2
    flat_half_size: float = 1.0  # m
    seed: int = 0

    def heights(self) -> np.ndarray:
        """Heights in metres, shape (n, n); row i is y = -size/2 + i * resolution, column j the same in x."""
        n = int(round(self.size / self.resolution)) + 1
        coarse_n = (n - 1) // self.downsample + 2
        rng = np.random.default_rng(self.seed)
        low, high = self.noise_range
        levels = np.arange(low, high + self.noise_step / 2, self.noise_step)
        coarse = rng.choice(levels, size=(coarse_n, coarse_n))
        fine = np.arange(n) / self.downsample
        i0 = np.floor(fine).astype(int)
        t = fine - i0
        rows = coarse[i0] * (1 - t)[:, None] + coarse[i0 + 1] * t[:, None]  # along y
        heights = rows[:, i0] * (1 - t)[None, :] + rows[:, i0 + 1] * t[None, :]  # along x
        axis = np.linspace(-self.size / 2, self.size / 2, n)
        flat = (np.abs(axis)[:, None] <= self.flat_half_size) & (np.abs(axis)[None, :] <= self.flat_half_size)
        heights[flat] = low
        return heights


def add_height_field(spec: "mujoco.MjSpec", terrain: RoughTerrain, floor: str = "floor") -> None:
    """Turn the scene's plane ``floor`` into a height field of ``terrain`` (edits the spec before compiling)."""
    heights = terrain.heights()
    low, high = float(heights.min()), float(heights.max())
    span = max(high - low, 1e-6)
    n = heights.shape[0]
    half = terrain.size / 2
    # MuJoCo scales elevation data in [0, 1] by size[2]; size[3] is the depth of the solid below it
    spec.add_hfield(name="terrain", size=[half, half, span, 0.5], nrow=n, ncol=n, userdata=((heights - low) / span).ravel().tolist())
    geom = spec.geom(floor)
    geom.type = mujoco.mjtGeom.mjGEOM_HFIELD
    geom.hfieldname = "terrain"
    geom.pos = [0.0, 0.0, low]


class HeightScanner:
    """Terrain heights on a yaw-aligned grid around the base (Isaac Lab's GridPattern, ``attach_yaw_only``).

    :param model: the compiled model; its ``floor`` geom must be a height field or a plane (height 0)
    :param pattern_size: (length along the heading, width) of the grid in metres (Isaac Lab: 1.6 x 1.0)
    :param resolution: grid spacing in metres (Isaac Lab: 0.1), giving 17 x 11 = 187 points by default
    """

    def __init__(self, model: "mujoco.MjModel", floor: str = "floor", pattern_size: tuple[float, float] = (1.6, 1.0), resolution: float = 0.1):
        length, width = pattern_size
        xs = np.linspace(-length / 2, length / 2, int(round(length / resolution)) + 1)
        ys = np.linspace(-width / 2, width / 2, int(round(width / resolution)) + 1)
        grid_x, grid_y = np.meshgrid(xs, ys, indexing="ij")
        self.offsets = np.stack([grid_x.ravel(), grid_y.ravel()], axis=1)  # (n_points, 2), base heading frame
        geom = model.geom(floor)
        self.is_plane = int(geom.type[0]) == mujoco.mjtGeom.mjGEOM_PLANE
        if not self.is_plane:
            if int(geom.type[0]) != mujoco.mjtGeom.mjGEOM_HFIELD:
                raise ValueError(f"the {floor!r} geom must be a plane or a height field for the height scan")
            if np.any(geom.quat != [1.0, 0.0, 0.0, 0.0]):
                raise ValueError(f"the {floor!r} height field must not be rotated")
            hfield = model.hfield(int(model.geom_dataid[geom.id]))
            self.nrow, self.ncol = int(hfield.nrow[0]), int(hfield.ncol[0])
            size = hfield.size
            # (origin x, y, z) and half extents as plain floats: the per-step scalar paths read them
            self.origin = tuple(float(c) for c in geom.pos)
            self.half = (float(size[0]), float(size[1]))
            self.to_grid = ((self.ncol - 1) / (2 * size[0]), (self.nrow - 1) / (2 * size[1]))  # metres -> cells
            self.grid_max = (self.ncol - 1 - 1e-9, self.nrow - 1 - 1e-9)
            self.grid_origin = np.array([self.origin[0] - self.half[0], self.origin[1] - self.half[1]])  # world xy of cell (0, 0)
            # Per grid cell (row-major, row = y) its corner heights (z00, z01, z10, z11) in world z, z01 the next
            # column: one gather per point instead of four
            elevation = hfield.data.reshape(self.nrow, self.ncol).astype(np.float64) * float(size[2]) + self.origin[2]
            self.corners = np.stack(
                [elevation[:-1, :-1], elevation[:-1, 1:], elevation[1:, :-1], elevation[1:, 1:]], axis=-1
            ).reshape(-1, 4)
            self.cell_stride = np.array([1, self.ncol - 1])  # (column, row) -> cell index

    @property
    def n_points(self) -> int:
        return len(self.offsets)

    def contains(self, xy: np.ndarray) -> bool:
        """Whether a world (x, y) lies over the terrain (always, for a plane)."""
        if self.is_plane:
            return True
        x, y = xy.tolist()
        return abs(x - self.origin[0]) < self.half[0] and abs(y - self.origin[1]) < self.half[1]

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Terrain height under world points, (n, 2) -> (n,); points beyond the edge take the edge's height."""
        if self.is_plane:
            return np.zeros(len(xy))
        grid = xy - self.grid_origin
        grid *= self.to_grid
        return self._interpolate(grid)

    def _interpolate(self, grid: np.ndarray) -> np.ndarray:
        """Heights at (column, row) grid coordinates, (n, 2) -> (n,), clamped to the grid in place.

        MuJoCo splits each grid cell into two triangles along the diagonal from (i, j) to (i+1, j+1); with
        a = max(fu, fv), b = min(fu, fv) and the corner z_c on the point's side of it (z01 if fu >= fv,
        else z10), both triangles read z = z00 + a (z_c - z00) + b (z11 - z_c).
        (Plain ufuncs with ``out=``: at 187 points numpy's per-call overhead, not the arithmetic, is the cost.)
        """
        np.maximum(grid, 0.0, out=grid)
        np.minimum(grid, self.grid_max, out=grid)
        cell = grid.astype(np.int64)
        fu, fv = (grid - cell).T
        z00, z01, z10, z11 = self.corners[cell @ self.cell_stride].T
        z_c = np.where(fu >= fv, z01, z10)
        z = np.maximum(fu, fv) * (z_c - z00)
        z += np.minimum(fu, fv) * (z11 - z_c)
        z += z00
        return z

    def height_under(self, x: float, y: float) -> float:
        """``height_at`` for one point in plain Python floats (the per-step base height: no array overhead)."""
        if self.is_plane:
            return 0.0
        u = min(max((x - self.origin[0] + self.half[0]) * self.to_grid[0], 0.0), self.grid_max[0])
        v = min(max((y - self.origin[1] + self.half[1]) * self.to_grid[1], 0.0), self.grid_max[1])
        j, i = int(u), int(v)
        fu, fv = u - j, v - i
        z00, z01, z10, z11 = self.corners[i * (self.ncol - 1) + j].tolist()
        z_c = z01 if fu >= fv else z10
        return z00 + max(fu, fv) * (z_c - z00) + min(fu, fv) * (z11 - z_c)

    def points(self, base_position: np.ndarray, yaw: float) -> np.ndarray:
        """World (x, y) of the grid around a base at ``base_position`` facing ``yaw``: (n_points, 2)."""
        cos, sin = math.cos(yaw), math.sin(yaw)
        rotated = self.offsets @ np.array([[cos, sin], [-sin, cos]])
        return rotated + base_position[:2]

    def scan(self, base_position: np.ndarray, yaw: float, offset: float = 0.5) -> np.ndarray:
        """Isaac Lab's height_scan observation: base z - terrain z - offset per point, clipped to [-1, 1]."""
        x, y, z = base_position.tolist()
        if self.is_plane:
            scan = np.full(self.n_points, z - offset)
        else:  # the grid's points straight in grid coordinates: rotation, translation and scaling as one product
            cos, sin = math.cos(yaw), math.sin(yaw)
            (to_u, to_v), (x0, y0) = self.to_grid, self.grid_origin.tolist()
            grid = self.offsets @ np.array([[cos * to_u, sin * to_v], [-sin * to_u, cos * to_v]])
            grid += ((x - x0) * to_u, (y - y0) * to_v)
            scan = self._interpolate(grid)
            np.subtract(z - offset, scan, out=scan)
        np.maximum(scan, -1.0, out=scan)
        return np.minimum(scan, 1.0, out=scan)
