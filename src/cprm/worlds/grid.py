"""Occupancy-grid worlds in 2D and 3D, each with a Euclidean distance field.

Cell values follow ``nav_msgs/OccupancyGrid``: ``0`` free, ``100`` occupied, values in
between are occupancy probabilities in percent (ROS ``scale`` mode) and ``-1`` is
unknown. The array is indexed ``cells[ix, iy(, iz)]`` (x first), so cell ``i`` covers
``origin + resolution * [i, i + 1)`` along each axis. File readers flip image rows.

A cell *blocks* the robot when its value is at least ``occupied_at`` or, if
``unknown_is_obstacle``, when it is unknown. The distance field holds, for each cell,
the distance from its centre to the centre of the nearest blocking cell (0 for blocking
cells), computed by ``scipy.ndimage.distance_transform_edt``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from cprm.errors import CprmInputError
from cprm.worlds.base import BoolArray, FloatArray, World, check_bounds


class GridWorld(World):
    """A world given by an occupancy grid.

    Points look up their cell. Balls no wider than a cell are tested exactly against
    the blocking cells around them. Wider balls use the distance field: a ball of
    radius ``r`` centred in a cell with field value ``D`` collides when
    ``D - resolution * sqrt(d) < r``, which is conservative (it never misses one).
    """

    # Set by generators (:mod:`cprm.worlds.office`); grids read from files leave them unset.
    #: Family, seed and parameters a generated grid came from.
    name: str | None = None
    family: str | None = None
    seed: int | None = None
    params: dict[str, Any] | None = None
    #: Office floors: rooms, corridors and doors as rectangles ``(x0, y0, x1, y1)`` in world
    #: units, the two rooms each door joins (``-1`` a corridor), rooms holding cubicles.
    rooms: tuple[tuple[float, float, float, float], ...] = ()
    corridors: tuple[tuple[float, float, float, float], ...] = ()
    doors: tuple[tuple[float, float, float, float], ...] = ()
    door_links: tuple[tuple[int, int], ...] = ()
    cubicle_rooms: tuple[int, ...] = ()
    clutter: tuple[tuple[float, float, float, float], ...] = ()

    def __init__(
        self,
        cells: ArrayLike,
        resolution: float,
        origin: ArrayLike | None = None,
        occupied_at: int = 50,
        unknown_is_obstacle: bool = True,
        units: str = "",
    ):
        c = np.asarray(cells)
        if c.ndim not in (2, 3) or min(c.shape) < 1:
            raise CprmInputError(f"grid cells must be a 2D or 3D array, got shape {c.shape}")
        if not np.issubdtype(c.dtype, np.integer):
            if c.dtype == np.bool_:
                c = np.where(c, 100, 0)
            else:
                raise CprmInputError(f"grid cells must be integers in -1..100 or booleans, got {c.dtype}")
        if c.size and (c.min() < -1 or c.max() > 100):
            raise CprmInputError("grid cells must lie in -1..100 (-1 unknown, 0 free, 100 occupied)")
        if not (resolution > 0 and math.isfinite(resolution)):
            raise CprmInputError(f"grid resolution must be a positive number, got {resolution}")
        if not (0 < occupied_at <= 100):
            raise CprmInputError(f"occupied_at must lie in 1..100, got {occupied_at}")
        self.cells: NDArray[np.int8] = c.astype(np.int8)
        self.resolution = float(resolution)
        o = np.zeros(c.ndim) if origin is None else np.asarray(origin, dtype=np.float64)
        if o.shape != (c.ndim,) or not np.all(np.isfinite(o)):
            raise CprmInputError(f"grid origin must be {c.ndim} finite numbers, got {np.asarray(origin).tolist()}")
        self.origin: FloatArray = o
        self.occupied_at = int(occupied_at)
        self.unknown_is_obstacle = bool(unknown_is_obstacle)
        self.units = units
        self.shape = tuple(int(s) for s in c.shape)
        self.bounds = check_bounds(np.stack([o, o + self.resolution * np.array(self.shape)], axis=1), "grid bounds")
        self.blocked: BoolArray = (self.cells >= self.occupied_at) | (
            (self.cells < 0) & self.unknown_is_obstacle
        )
        self._distance: FloatArray | None = None
        self._near: BoolArray | None = None

    @property
    def distance_field(self) -> FloatArray:
        """Distance (world units) from each cell centre to the nearest blocking cell centre."""
        if self._distance is None:
            if self.blocked.any():
                self._distance = ndimage.distance_transform_edt(~self.blocked) * self.resolution
            else:
                self._distance = np.full(self.shape, np.inf)
        return self._distance

    def prepare(self, radii: list[float]) -> None:
        if any(0.0 < r <= self.resolution for r in radii):
            _ = self.near_blocked
        if any(r > self.resolution for r in radii):
            _ = self.distance_field

    def clear_caches(self) -> None:
        self._distance = None
        self._near = None

    def free_radius(self, points: FloatArray) -> FloatArray:
        """A lower bound on each point's distance to the nearest blocked cell or bound.

        The field gives the distance ``D`` between cell centres; a point and an obstacle
        point each lie within half a cell diagonal of their centres, so ``D - resolution
        * sqrt(d)`` never overestimates. Negative inside blocked cells.
        """
        p = np.asarray(points, dtype=np.float64)
        idx, inside = self.cell_index(p)
        field = self.distance_field[tuple(idx.T)] - self.resolution * math.sqrt(self.dim)
        to_bounds = np.minimum(p - self.bounds[:, 0], self.bounds[:, 1] - p).min(axis=-1)
        return np.where(inside, np.minimum(field, to_bounds), -1.0)

    def cell_index(self, points: FloatArray) -> tuple[NDArray[np.intp], BoolArray]:
        """Integer cell indices of points, clipped into the grid, and an inside-mask."""
        idx = np.floor((np.asarray(points, dtype=np.float64) - self.origin) / self.resolution).astype(np.intp)
        shape = np.array(self.shape)
        inside = np.all((idx >= 0) & (idx < shape), axis=-1)
        return np.clip(idx, 0, shape - 1), inside

    def cell_centers(self) -> FloatArray:
        """Centres of all cells, ``float[*shape, d]``."""
        axes = [self.origin[k] + self.resolution * (np.arange(n) + 0.5) for k, n in enumerate(self.shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def spheres_collide(self, centers: FloatArray, radius: float) -> BoolArray:
        centers = np.asarray(centers, dtype=np.float64)
        flat = centers.reshape(-1, self.dim)
        idx, inside = self.cell_index(flat)
        if radius <= 0.0:
            hit = self.blocked[tuple(idx.T)]
        elif radius <= self.resolution:
            hit = self._balls_hit_neighbours(flat, idx, radius)
        else:
            slack = self.resolution * math.sqrt(self.dim)
            hit = self.distance_field[tuple(idx.T)] - slack < radius
        hit |= ~inside | self.out_of_bounds(flat, radius)
        return hit.reshape(centers.shape[:-1])

    @property
    def near_blocked(self) -> BoolArray:
        """Cells with a blocking cell among their 3^d neighbours (themselves included)."""
        if self._near is None:
            self._near = ndimage.binary_dilation(self.blocked, structure=np.ones((3,) * self.dim, dtype=bool))
        return self._near

    def _balls_hit_neighbours(self, points: FloatArray, idx: NDArray[np.intp], radius: float) -> BoolArray:
        """Exact test for balls no wider than a cell: only the 3^d cells around matter,
        and only cells next to a blocking one need more than a lookup."""
        key = tuple(idx.T)
        hit = self.blocked[key]
        near = np.flatnonzero(self.near_blocked[key] & ~hit)
        if near.size == 0:
            return hit
        pts, cells = points[near], idx[near]
        shape = np.array(self.shape)
        found = np.zeros(near.size, dtype=bool)
        for offset in np.ndindex(*(3,) * self.dim):
            step = np.array(offset) - 1
            if not step.any():
                continue
            cell = cells + step
            inside = np.all((cell >= 0) & (cell < shape), axis=1)
            cell = np.clip(cell, 0, shape - 1)
            cand = np.flatnonzero(inside & self.blocked[tuple(cell.T)] & ~found)
            if cand.size == 0:
                continue
            lo = self.origin + self.resolution * cell[cand]
            p = pts[cand]
            gap = np.maximum(np.maximum(lo - p, p - (lo + self.resolution)), 0.0)
            found[cand] = np.einsum("ij,ij->i", gap, gap) <= radius * radius
        hit[near] = found
        return hit

    def __repr__(self) -> str:
        return f"GridWorld(shape={self.shape}, resolution={self.resolution}, origin={self.origin.tolist()})"
