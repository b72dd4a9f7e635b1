"""Geodesic distance to goals, for shaping the policy's training reward.

A reward for straight-line progress pays a robot for pressing against the wall between
it and its goal, and charges it for the detour through the door: the policy learns the
local minimum (the old policy timed out on a third of its 5 m goals). Paying progress
along the shortest way the disc can drive instead removes that trap. The policy still
sees only its lidar and the goal's bearing, so it stays map-free when deployed; only
its training reward reads the map.

Shortest ways are computed once, before training, for a pool of goals per floor:
Dijkstra (scipy) on the 8-connected grid of cells whose centre clears the robot, out to
``limit`` metres, stored as centimetres in ``uint16``. Episodes then draw their goal
from the pool and their start around it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from cprm.errors import CprmInputError
from cprm.nav.floors import FloatArray, FloorSet

#: Stored value of a cell farther than ``limit`` or not reachable.
FAR = np.iinfo(np.uint16).max
_STEPS = ((1, 0, 1.0), (0, 1, 1.0), (1, 1, np.sqrt(2.0)), (1, -1, np.sqrt(2.0)))


def check_pool(goals_per_floor: int, limit: float) -> None:
    """One-line errors for a goal pool's size and its fields' reach."""
    if isinstance(goals_per_floor, bool) or not isinstance(goals_per_floor, int) or goals_per_floor < 1:
        raise CprmInputError(f"goals_per_floor must be an integer >= 1, got {goals_per_floor!r}", field="goals_per_floor")
    if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not 0 < limit < FAR / 100:
        raise CprmInputError(f"limit must be in (0, {FAR / 100:g}) m, got {limit!r}", field="limit")


def grid_graph(passable: NDArray[np.bool_], resolution: float) -> coo_matrix:
    """The 8-connected graph over ``passable`` cells (flat row-major indices), metres.

    A diagonal move needs both cells it cuts past to be passable too, so no path slips
    between two blocked corners.
    """
    nx, ny = passable.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, weights = [], [], []
    for dx, dy, length in _STEPS:
        a = (slice(0, nx - dx), slice(max(0, -dy), ny - max(0, dy)))
        b = (slice(dx, nx), slice(max(0, dy), ny + min(0, dy)))
        ok = passable[a] & passable[b]
        if dx and dy:
            ok &= passable[slice(dx, nx), a[1]] & passable[a[0], b[1]]
        rows.append(index[a][ok])
        cols.append(index[b][ok])
        weights.append(np.full(int(ok.sum()), length * resolution))
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    return coo_matrix((np.concatenate([w, w]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                      shape=(nx * ny, nx * ny))


class GoalFields:
    """Goals (indices into ``floors.free_xy``), each with its geodesic distance field
    over its floor's grid. :meth:`random` draws a pool of them per floor."""

    def __init__(self, floors: FloorSet, cells: NDArray[np.intp], limit: float = 25.0):
        check_pool(1, limit)
        cells = np.asarray(cells, dtype=np.intp).ravel()
        if cells.size == 0 or cells.min() < 0 or cells.max() >= len(floors.free_xy):
            raise CprmInputError(f"goal cells must index the {len(floors.free_xy)} free cells", field="cells")
        self.floors = floors
        self.limit = float(limit)
        #: Per goal: its index in ``floors.free_xy``, its floor and where its field starts.
        self.cell = cells
        self.floor = (np.searchsorted(floors.free_start, cells, side="right") - 1).astype(np.int64)
        size = floors.nx[self.floor] * floors.ny[self.floor]
        self.field_start = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
        self.fields = np.empty(int(size.sum()), dtype=np.uint16)
        for f in np.unique(self.floor):
            nx, ny = int(floors.nx[f]), int(floors.ny[f])
            lo = int(floors.offset[f])
            passable = floors.passable_region[lo: lo + nx * ny].reshape(nx, ny) >= 0
            graph = grid_graph(passable, float(floors.res[f])).tocsr()
            mine = np.flatnonzero(self.floor == f)
            for chunk in np.array_split(mine, max(1, mine.size // 32)):
                dist = dijkstra(graph, indices=floors.free_flat[cells[chunk]], limit=self.limit)
                cm = np.where(np.isfinite(dist), np.round(dist * 100.0), FAR).astype(np.uint16)
                for k, row in zip(chunk, cm, strict=True):
                    self.fields[self.field_start[k]: self.field_start[k] + nx * ny] = row

    @classmethod
    def random(cls, floors: FloorSet, goals_per_floor: int, rng: np.random.Generator, limit: float = 25.0) -> GoalFields:
        """``goals_per_floor`` distinct free cells of each floor (all of a smaller one's)."""
        check_pool(goals_per_floor, limit)
        cells = [floors.free_start[f] + rng.choice(floors.free_count[f], min(goals_per_floor, floors.free_count[f]),
                                                   replace=False) for f in range(floors.n_floors)]
        return cls(floors, np.concatenate(cells), limit)

    def __len__(self) -> int:
        return len(self.cell)

    def sample(self, rng: np.random.Generator, n: int) -> NDArray[np.intp]:
        """``n`` pool goals, uniformly."""
        return rng.integers(0, len(self.cell), n)

    def distance(self, goal: NDArray[np.intp], xy: FloatArray) -> FloatArray:
        """Geodesic distance (m) from ``xy[k]`` to pool goal ``goal[k]``: the least of
        ``field(c) + |xy - c|`` over the four cell centres around the point, capped at
        ``limit`` (also where none of the four is reachable)."""
        fl = self.floors
        g = np.asarray(goal, dtype=np.intp)
        f = self.floor[g]
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        res = fl.res[f][:, None]
        u = (p - np.column_stack([fl.ox[f], fl.oy[f]])) / res - 0.5
        base = np.floor(u).astype(np.int64)
        best = np.full(len(g), self.limit)
        for di in (0, 1):
            for dj in (0, 1):
                c = base + [di, dj]
                inside = (c[:, 0] >= 0) & (c[:, 1] >= 0) & (c[:, 0] < fl.nx[f]) & (c[:, 1] < fl.ny[f])
                at = self.field_start[g] + np.where(inside, c[:, 0] * fl.ny[f] + c[:, 1], 0)
                value = self.fields[at]
                ok = inside & (value != FAR)
                d = value / 100.0 + np.linalg.norm(u - c, axis=1) * res[:, 0]
                best = np.where(ok, np.minimum(best, d), best)
        return best
