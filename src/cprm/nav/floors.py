"""Floors packed for the batched simulator, with the free poses a disc robot can take.

A :class:`FloorSet` holds several :class:`~cprm.worlds.grid.GridWorld` floors (any
sizes and resolutions) as flat arrays, so one compiled call serves robots spread over
all of them: each robot carries the index of its floor. It also precomputes, per floor,
the cells whose centre clears the robot and the connected regions they form, which is
what sampling starts and reachable goals needs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from cprm.errors import CprmInputError
from cprm.nav import kernels
from cprm.worlds.grid import GridWorld

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
ArrayLikeInt = int | np.integer | Sequence[int] | NDArray[np.integer]
#: Clearances are exact up to this far beyond the robot's radius (metres).
CLEARANCE_CAP_MARGIN = 0.3


def _field_with_border(world: GridWorld) -> FloatArray:
    """The distance field with everything outside the grid blocked, as the kernels treat it."""
    padded = np.pad(world.blocked, 1, constant_values=True)
    return ndimage.distance_transform_edt(~padded)[1:-1, 1:-1] * world.resolution


class FloorSet:
    """Floors for a disc robot of radius ``robot_radius``.

    ``margin`` is how much more than the radius a sampled start or goal clears, so the
    robot does not begin touching a wall.
    """

    def __init__(self, worlds: Sequence[GridWorld], robot_radius: float, margin: float = 0.1):
        if not worlds:
            raise CprmInputError("a floor set needs at least one floor")
        for w in worlds:
            if not isinstance(w, GridWorld) or w.dim != 2:
                raise CprmInputError(f"floors must be 2D grid worlds (ROS maps), got {w!r}")
        self.worlds = list(worlds)
        self.robot_radius = float(robot_radius)
        self.margin = float(margin)
        self.cap = self.robot_radius + CLEARANCE_CAP_MARGIN
        shapes = np.array([w.shape for w in self.worlds], dtype=np.int64)
        self.nx, self.ny = shapes[:, 0].copy(), shapes[:, 1].copy()
        self.offset = np.concatenate([[0], np.cumsum(self.nx * self.ny)[:-1]]).astype(np.int64)
        self.res = np.array([w.resolution for w in self.worlds])
        self.ox = np.array([w.origin[0] for w in self.worlds])
        self.oy = np.array([w.origin[1] for w in self.worlds])
        self.blocked = np.concatenate([w.blocked.ravel() for w in self.worlds]).astype(np.uint8)
        self.field = np.concatenate([_field_with_border(w).ravel() for w in self.worlds])
        self._free_cells()

    def _free_cells(self) -> None:
        """Per floor: the cells whose centre clears the robot by ``margin`` (where starts
        and goals are drawn), and a label of the region (4-connected, through centres
        that clear the robot) each lies in, as flat tables aligned with ``blocked``: one
        for the free cells, one for every cell whose centre clears the robot."""
        centres, labels, tables, passable, flat = [], [], [], [], []
        for f, w in enumerate(self.worlds):
            c = w.cell_centers().reshape(-1, 2)
            clear = self.clearance(c, np.full(len(c), f))
            region, _ = ndimage.label((clear > self.robot_radius).reshape(w.shape))
            region = np.where(region.ravel() > 0, region.ravel() + self.offset[f], -1)  # unique across floors
            keep = clear > self.robot_radius + self.margin
            centres.append(c[keep])
            labels.append(region[keep])
            tables.append(np.where(keep, region, -1))
            passable.append(region)
            flat.append(np.flatnonzero(keep))
        self.free_xy = np.concatenate(centres)
        self.free_region = np.concatenate(labels)
        self.region_table = np.concatenate(tables)
        self.passable_region = np.concatenate(passable)
        #: Each free cell's flat index in its own floor's grid.
        self.free_flat = np.concatenate(flat)
        self._by_region = np.argsort(self.free_region, kind="stable")
        self._sorted_region = self.free_region[self._by_region]
        self.free_count = np.array([len(c) for c in centres], dtype=np.int64)
        self.free_start = np.concatenate([[0], np.cumsum(self.free_count)[:-1]]).astype(np.int64)
        self._free_index = np.full(len(self.blocked), -1, dtype=np.int64)  # flat cell -> free cell
        self._free_index[np.repeat(self.offset, self.free_count) + self.free_flat] = np.arange(len(self.free_flat))
        empty = [self.worlds[f] for f in np.flatnonzero(self.free_count == 0)]
        if empty:
            raise CprmInputError(f"floor {empty[0]!r} has no place where a robot of radius {self.robot_radius} fits")

    @property
    def n_floors(self) -> int:
        return len(self.worlds)

    def _floor_ids(self, floor: ArrayLikeInt, n: int) -> NDArray[np.int64]:
        ids = np.broadcast_to(np.asarray(floor, dtype=np.int64), (n,))
        if ids.size and (ids.min() < 0 or ids.max() >= self.n_floors):
            raise CprmInputError(f"floor index out of range 0..{self.n_floors - 1}")
        return np.ascontiguousarray(ids)

    def clearance(self, xy: FloatArray, floor: ArrayLikeInt) -> FloatArray:
        """Distance from each point to the nearest blocked cell (exact up to the robot's
        radius plus 0.3 m, a lower bound beyond; -1 inside a blocked cell)."""
        p = np.ascontiguousarray(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
        ids = self._floor_ids(floor, len(p))
        return kernels.clearance(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]), ids, self.blocked,
                                 self.field, self.offset, self.nx, self.ny, self.res, self.ox, self.oy, self.cap)

    def collides(self, xy: FloatArray, floor: ArrayLikeInt) -> NDArray[np.bool_]:
        """``True`` where the disc centred at ``xy`` overlaps a blocked cell."""
        return self.clearance(xy, floor) < self.robot_radius

    def free_area(self, floor: int = 0) -> float:
        """Area (m²) of the cells of ``floor`` where the robot's centre fits."""
        return float(self.free_count[floor]) * float(self.res[floor]) ** 2

    def segment_free(self, a: FloatArray, b: FloatArray, floor: ArrayLikeInt, step: float | None = None) -> NDArray[np.bool_]:
        """Whether the disc swept straight from each ``a[k]`` to ``b[k]`` stays off blocked
        cells, tested every ``step`` metres (default: a quarter of the finest cell)."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
        ids = self._floor_ids(floor, len(a))
        h = float(self.res.min()) / 4 if step is None else step
        count = max(2, int(np.ceil(np.linalg.norm(b - a, axis=1).max(initial=0.0) / h)) + 1)
        t = np.linspace(0.0, 1.0, count)
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
        hit = self.collides(pts.reshape(-1, 2), np.repeat(ids, count)).reshape(len(a), count)
        return np.asarray(~hit.any(axis=1))

    def lidar(self, poses: FloatArray, floor: ArrayLikeInt, angles: FloatArray, max_range: float,
              exact: bool = True) -> FloatArray:
        """Ranges from ``poses[n, 3]`` (x, y, heading) along ``heading + angles``."""
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        x, y, h = (np.ascontiguousarray(p[:, k]) for k in range(3))
        ids = self._floor_ids(floor, len(p))
        a = np.ascontiguousarray(angles, dtype=np.float64)
        if exact:
            return kernels.lidar_exact(x, y, h, ids, self.blocked, self.field, self.offset, self.nx, self.ny, self.res,
                                       self.ox, self.oy, a, float(max_range))
        return kernels.lidar_sphere_traced(x, y, h, ids, self.blocked, self.field, self.offset, self.nx, self.ny,
                                           self.res, self.ox, self.oy, a, float(max_range))

    def region(self, xy: FloatArray, floor: ArrayLikeInt, margin: bool = True) -> NDArray[np.int64]:
        """The region label of each point's cell, -1 where its centre does not clear the
        robot by ``margin`` (or lies off the grid); equal labels are joined for the robot.

        ``margin=False`` labels any point the robot fits at (a start or goal a user gives):
        its own cell's region, or, when that centre is too near a wall, the region of the
        first of its eight neighbours that has one.
        """
        ids, cell = self._cells(xy, floor)
        table = self.region_table if margin else self.passable_region
        out = self._lookup(table, ids, cell)
        if not margin:
            for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
                todo = out < 0
                if not todo.any():
                    break
                out[todo] = self._lookup(table, ids[todo], cell[todo] + np.array([dx, dy], dtype=np.int64))
        return out

    def free_cell(self, xy: FloatArray, floor: ArrayLikeInt) -> NDArray[np.int64]:
        """The index in :attr:`free_xy` of each point's cell (-1 where that is not a free
        cell): what :meth:`sample_starts` and :meth:`sample_goals` draw from."""
        return self._lookup(self._free_index, *self._cells(xy, floor))

    def _cells(self, xy: FloatArray, floor: ArrayLikeInt) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Each point's floor index and (i, j) grid cell on it (possibly off the grid)."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ids = self._floor_ids(floor, len(p))
        return ids, np.floor((p - np.column_stack([self.ox[ids], self.oy[ids]])) / self.res[ids, None]).astype(np.int64)

    def _lookup(self, table: NDArray[np.int64], ids: NDArray[np.int64], cell: NDArray[np.int64]) -> NDArray[np.int64]:
        inside = (cell >= 0).all(axis=1) & (cell[:, 0] < self.nx[ids]) & (cell[:, 1] < self.ny[ids])
        flat = self.offset[ids] + np.where(inside, cell[:, 0] * self.ny[ids] + cell[:, 1], 0)
        return np.where(inside, table[flat], -1)

    def sample_starts(self, rng: np.random.Generator, floor: ArrayLikeInt, n: int) -> tuple[FloatArray, IntArray]:
        """``n`` free positions on the given floors, and the index of each one's cell in
        the free-cell list. Positions are cell centres jittered (see :meth:`_jitter`)."""
        ids = self._floor_ids(floor, n)
        k = self.free_start[ids] + np.floor(rng.random(n) * self.free_count[ids]).astype(np.int64)
        return self.free_xy[k] + self._jitter(rng, ids), k

    def _jitter(self, rng: np.random.Generator, ids: NDArray[np.int64]) -> FloatArray:
        """Offsets from a cell centre, within a quarter cell and little enough that the
        point still clears the robot (each axis within ``margin / 2``)."""
        half = np.minimum(0.25 * self.res[ids], 0.5 * self.margin)[:, None]
        return (2.0 * rng.random((len(ids), 2)) - 1.0) * half

    def sample_goals(self, rng: np.random.Generator, floor: ArrayLikeInt, start_cells: IntArray,
                     distance_lo: FloatArray | float, distance_hi: FloatArray | float,
                     tries: int = 64) -> tuple[FloatArray, NDArray[np.bool_]]:
        """A goal per start, in the start's region, at a straight-line distance within
        ``[distance_lo, distance_hi]`` from the start's cell centre: ``tries`` candidates at
        uniform distances and directions, the first that lands on a free cell of the
        region wins. The mask says which found one; the rest get a random free cell of
        their own region instead, at whatever distance."""
        n = len(start_cells)
        ids = self._floor_ids(floor, n)
        lo = np.broadcast_to(np.asarray(distance_lo, dtype=np.float64), (n,))
        hi = np.broadcast_to(np.asarray(distance_hi, dtype=np.float64), (n,))
        start_xy = self.free_xy[start_cells]
        d = lo[:, None] + (hi - lo)[:, None] * rng.random((n, tries))
        a = rng.uniform(-np.pi, np.pi, (n, tries))
        cand = start_xy[:, None, :] + d[..., None] * np.stack([np.cos(a), np.sin(a)], axis=-1)
        # snap to cell centres, then keep those whose centre is still in range
        region = self.region(cand.reshape(-1, 2), np.repeat(ids, tries)).reshape(n, tries)
        res = self.res[ids, None, None]
        origin = np.column_stack([self.ox[ids], self.oy[ids]])[:, None, :]
        centre = origin + (np.floor((cand - origin) / res) + 0.5) * res
        dc = np.linalg.norm(centre - start_xy[:, None, :], axis=-1)
        ok = (region == self.free_region[start_cells, None]) & (dc >= lo[:, None]) & (dc <= hi[:, None])
        found = ok.any(axis=1)
        goal = centre[np.arange(n), ok.argmax(axis=1)]
        miss = np.flatnonzero(~found)
        if miss.size:  # fall back to a random free cell of the start's own region
            label = self.free_region[start_cells[miss]]
            first = np.searchsorted(self._sorted_region, label, side="left")
            count = np.searchsorted(self._sorted_region, label, side="right") - first
            pick = first + np.floor(rng.random(miss.size) * count).astype(np.int64)
            goal[miss] = self.free_xy[self._by_region[pick]]
        jitter = self._jitter(rng, ids)
        return goal + jitter, found
