"""Worlds made of axis-aligned boxes, checked exactly and fast.

Collision queries are exact. With few boxes, one vectorized pass per box is fastest.
With many, each ball radius gets a lazily built uniform
*acceleration grid* over the workspace: a cell is marked free when no inflated box
touches it, blocked when it lies inside one, and mixed otherwise. A query looks up its
cell and runs the exact box test only for points that land in mixed cells (a thin shell
around obstacle boundaries), so most of a batch costs one array lookup.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cprm.errors import CprmInputError
from cprm.worlds.base import BoolArray, FloatArray, World, check_bounds
from cprm.worlds.box_kernels import (
    balls_hit_boxes,
    rigid_bodies_hit_boxes,
    rigid_motions_hit_boxes,
    segments_hit_boxes,
)
from cprm.worlds.grid import GridWorld

_FREE, _BLOCKED, _MIXED = 0, 1, 2


@dataclass
class Query:
    """A start/goal pair stored with a world."""

    start: FloatArray
    goal: FloatArray


@dataclass
class Passage:
    """A narrow passage: the box-shaped slot ``[lo, hi]`` through a wall, crossed along
    ``axis`` (its mouths are the faces at ``lo[axis]`` and ``hi[axis]``)."""

    lo: FloatArray
    hi: FloatArray
    axis: int = 0

    def __post_init__(self) -> None:
        self.lo = np.asarray(self.lo, dtype=np.float64)
        self.hi = np.asarray(self.hi, dtype=np.float64)

    @property
    def width(self) -> float:
        """The slot's narrowest side across the passage axis."""
        across = np.delete(self.hi - self.lo, self.axis)
        return float(across.min())

    @property
    def depth(self) -> float:
        """The slot's length along the passage axis (the wall's thickness)."""
        return float(self.hi[self.axis] - self.lo[self.axis])

    @property
    def centre(self) -> FloatArray:
        return (self.lo + self.hi) / 2

    def distance(self, points: FloatArray) -> FloatArray:
        """Euclidean distance from each point to the slot (0 inside it)."""
        gap = np.maximum(np.maximum(self.lo - points, points - self.hi), 0.0)
        return np.sqrt(np.einsum("...d,...d->...", gap, gap))


@dataclass(eq=False)
class BoxWorld(World):
    """Axis-aligned boxes ``[mins[k], maxs[k]]`` inside ``bounds``.

    ``family``, ``seed``, ``params`` and ``exact`` record how a generator made the world
    and its exact representation for learning; ``queries`` are default problems.
    """

    bounds: FloatArray
    mins: FloatArray
    maxs: FloatArray
    family: str | None = None
    seed: int | None = None
    params: dict[str, Any] = field(default_factory=dict)
    exact: FloatArray | None = None
    queries: list[Query] = field(default_factory=list)
    #: The world's narrow passages, when its generator knows them (coverage, the oracle).
    passages: list[Passage] = field(default_factory=list)
    #: Acceleration-grid cells per axis (the finer, the thinner the mixed shell).
    accel_cells: int | None = None
    #: Up to this many boxes, testing every box directly beats the grid lookup.
    direct_test_max_boxes: int = 12

    def __post_init__(self) -> None:
        self.bounds = check_bounds(self.bounds)
        d = self.dim
        self.mins = np.ascontiguousarray(self.mins, dtype=np.float64)
        self.maxs = np.ascontiguousarray(self.maxs, dtype=np.float64)
        for name, arr in (("mins", self.mins), ("maxs", self.maxs)):
            if arr.size == 0:
                arr.shape = (0, d)
            elif arr.ndim != 2 or arr.shape[1] != d:
                raise CprmInputError(f"box {name} must be an array [boxes, {d}] for a {d}D world, got shape {arr.shape}")
        if self.mins.shape != self.maxs.shape:
            raise CprmInputError(f"box mins {self.mins.shape} and maxs {self.maxs.shape} must have the same shape")
        bad = np.any(self.mins > self.maxs, axis=1) | ~np.all(np.isfinite(self.mins) & np.isfinite(self.maxs), axis=1)
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise CprmInputError(f"box {k} needs finite min <= max, got min {self.mins[k].tolist()} max {self.maxs[k].tolist()}")
        if self.exact is not None:
            self.exact = np.asarray(self.exact, dtype=np.float64)
        if self.accel_cells is None:
            self.accel_cells = 512 if d == 2 else 96
        self._accel: dict[float, tuple[np.ndarray, FloatArray]] = {}
        self._py_boxes: list[tuple[list[float], list[float]]] | None = None
        self._py_bounds: list[list[float]] = []

    @property
    def n_boxes(self) -> int:
        return int(self.mins.shape[0])

    # -- exact tests ---------------------------------------------------------------
    def _exact_collide(self, centers: FloatArray, radius: float) -> BoolArray:
        """Exact ball-versus-boxes test (bounds included), compiled: each ball stops at
        its first hit."""
        return balls_hit_boxes(np.ascontiguousarray(centers, dtype=np.float64), float(radius), self.mins, self.maxs,
                               self.bounds)

    def _accel_grid(self, radius: float) -> tuple[np.ndarray, FloatArray]:
        """Cell labels (free/blocked/mixed) for balls of ``radius``, built once."""
        key = float(radius)
        if key not in self._accel:
            g = int(self.accel_cells or 0)
            lo, hi = self.bounds[:, 0], self.bounds[:, 1]
            size = (hi - lo) / g
            labels = np.full((g,) * self.dim, _FREE, dtype=np.uint8)
            for blo, bhi in zip(self.mins, self.maxs):
                # Cells the inflated box may touch are mixed; one extra cell each side
                # absorbs rounding in the point-to-cell map, so a free label is certain.
                t_lo = np.floor((blo - radius - lo) / size).astype(int) - 1
                t_hi = np.floor((bhi + radius - lo) / size).astype(int) + 2
                touch = tuple(slice(max(a, 0), min(b, g)) for a, b in zip(t_lo, t_hi))
                if any(s.stop <= s.start for s in touch):
                    continue
                sub = labels[touch]
                sub[sub == _FREE] = _MIXED
                # Cells with a one-cell margin inside the un-inflated box are blocked for
                # every radius (a ball centred inside a box always touches it).
                i_lo = np.ceil((blo - lo) / size).astype(int) + 1
                i_hi = np.floor((bhi - lo) / size).astype(int) - 1
                inner = tuple(slice(max(a, 0), min(b, g)) for a, b in zip(i_lo, i_hi))
                if all(s.stop > s.start for s in inner):
                    labels[inner] = _BLOCKED
            self._accel[key] = (labels, size)
        return self._accel[key]

    def prepare(self, radii: list[float]) -> None:
        if self.n_boxes > self.direct_test_max_boxes:
            for r in radii:
                self._accel_grid(r)

    def clear_caches(self) -> None:
        self._accel.clear()
        self._py_boxes = None

    def spheres_collide(self, centers: FloatArray, radius: float) -> BoolArray:
        centers = np.asarray(centers, dtype=np.float64)
        flat = centers.reshape(-1, self.dim)
        if self.n_boxes <= self.direct_test_max_boxes:
            hit = self._exact_collide(flat, radius)
        else:
            hit = self._accelerated_collide(flat, radius) | self.out_of_bounds(flat, radius)
        return hit.reshape(centers.shape[:-1])

    def rigid_bodies_collide(self, poses: FloatArray, body: FloatArray, radius: float) -> BoolArray:
        """``True`` where equal balls of ``radius`` at body-frame centres ``body[S, 3]``,
        placed at SE(3) poses ``(x, y, z, qw, qx, qy, qz)``, meet a box or leave the
        bounds (one compiled pass; the answer of placing the balls and calling
        :meth:`spheres_collide`)."""
        return rigid_bodies_hit_boxes(np.ascontiguousarray(poses, dtype=np.float64), np.ascontiguousarray(body),
                                      float(radius), self.mins, self.maxs, self.bounds)

    def rigid_motions_collide(self, a: FloatArray, b: FloatArray, t: FloatArray, body: FloatArray,
                              radius: float) -> BoolArray:
        """``True`` where one of the SE(3) poses at fractions ``t[M, K]`` of motion
        ``a[m] -> b[m]`` collides as in :meth:`rigid_bodies_collide`, the poses
        interpolated (slerp) inside the compiled loop."""
        return rigid_motions_hit_boxes(np.ascontiguousarray(a), np.ascontiguousarray(b), np.ascontiguousarray(t),
                                       np.ascontiguousarray(body), float(radius), self.mins, self.maxs, self.bounds)

    def _accelerated_collide(self, flat: FloatArray, radius: float) -> BoolArray:
        labels, size = self._accel_grid(radius)
        g = labels.shape[0]
        cell = np.zeros(flat.shape[0], dtype=np.intp)
        for k in range(self.dim):
            i = ((flat[:, k] - self.bounds[k, 0]) * (1.0 / size[k])).astype(np.intp)
            np.clip(i, 0, g - 1, out=i)
            cell = cell * g + i
        lab = labels.ravel().take(cell)
        hit = lab == _BLOCKED
        mixed = np.flatnonzero(lab == _MIXED)
        if mixed.size:
            hit[mixed] = self._exact_collide(flat[mixed], radius)
        return hit

    def ball_collides(self, center: tuple[float, ...], radius: float) -> bool:
        if self._py_boxes is None:
            self._py_boxes = list(zip(self.mins.tolist(), self.maxs.tolist()))
            self._py_bounds = self.bounds.tolist()
        for c, (low, high) in zip(center, self._py_bounds):
            if c - radius < low or c + radius > high:
                return True
        r2 = radius * radius
        for lo, hi in self._py_boxes:
            d2 = 0.0
            for c, a, b in zip(center, lo, hi):
                g = a - c if c < a else (c - b if c > b else 0.0)
                d2 += g * g
            if d2 <= r2:
                return True
        return False

    # -- exact segment tests -------------------------------------------------------
    def segments_collide(self, a: FloatArray, b: FloatArray) -> BoolArray:
        """``True`` where the segment ``a[i] -> b[i]`` touches a (closed) box.

        The slab method, exact and with no discretization (compiled, see
        :mod:`cprm.worlds.box_kernels`). Segments between in-bounds endpoints stay in the
        (convex) bounds, so the bounds need no test.
        """
        a = np.ascontiguousarray(a, dtype=np.float64)
        b = np.ascontiguousarray(b, dtype=np.float64)
        if self.n_boxes == 0 or len(a) == 0:
            return np.zeros(len(a), dtype=bool)
        return segments_hit_boxes(a, b, self.mins, self.maxs)

    def segment_collides(self, a: tuple[float, ...], b: tuple[float, ...]) -> bool:
        """One segment in plain Python (for per-motion callers such as OMPL's motion validator)."""
        if self._py_boxes is None:
            self._py_boxes = list(zip(self.mins.tolist(), self.maxs.tolist()))
            self._py_bounds = self.bounds.tolist()
        for lo, hi in self._py_boxes:
            enter, leave = 0.0, 1.0
            for p, q, blo, bhi in zip(a, b, lo, hi):
                d = q - p
                if d == 0.0:
                    if p < blo or p > bhi:
                        break
                    continue
                t1, t2 = (blo - p) / d, (bhi - p) / d
                if t1 > t2:
                    t1, t2 = t2, t1
                enter, leave = max(enter, t1), min(leave, t2)
                if enter > leave:
                    break
            else:
                return True
        return False

    def free_fraction(self) -> float:
        """Free fraction of the bounds; exact for disjoint boxes (a lower bound otherwise)."""
        lo = np.clip(self.mins, self.bounds[:, 0], self.bounds[:, 1])
        hi = np.clip(self.maxs, self.bounds[:, 0], self.bounds[:, 1])
        blocked = float(np.prod(hi - lo, axis=1).sum()) if self.n_boxes else 0.0
        total = float(np.prod(self.bounds[:, 1] - self.bounds[:, 0]))
        return max(1.0 - blocked / total, 1e-6)

    def rasterize(self, cells_per_axis: int | tuple[int, ...]) -> GridWorld:
        """An occupancy grid of this world: a cell is occupied iff its centre is in a box.

        ``cells_per_axis`` may be one number or one per axis; cells are square only when
        the bounds are, so pass per-axis counts proportional to the extents otherwise.
        """
        occupied = self.occupancy(cells_per_axis)
        resolution = float((self.bounds[0, 1] - self.bounds[0, 0]) / occupied.shape[0])
        return GridWorld(np.where(occupied, 100, 0), resolution, self.bounds[:, 0])

    def occupancy(self, cells_per_axis: int | tuple[int, ...]) -> NDArray[np.bool_]:
        """The blocked cells of :meth:`rasterize`, without building a grid world (the
        conditioning grid of every Critical PRM build needs only these)."""
        shape = (cells_per_axis,) * self.dim if isinstance(cells_per_axis, int) else tuple(cells_per_axis)
        if len(shape) != self.dim or min(shape) < 1:
            raise CprmInputError(f"rasterize needs {self.dim} positive cell counts, got {shape}")
        ext = self.bounds[:, 1] - self.bounds[:, 0]
        res = ext / np.array(shape)
        if not np.allclose(res, res[0], rtol=1e-9):
            raise CprmInputError(f"cells must be square: extents {ext.tolist()} over {shape} give sizes {res.tolist()}")
        # The cells whose centre lies in [min, max] of a box, per axis, for all boxes at once.
        axes = [self.bounds[k, 0] + res[k] * (np.arange(shape[k]) + 0.5) for k in range(self.dim)]
        first = np.stack([np.searchsorted(axes[k], self.mins[:, k], "left") for k in range(self.dim)], axis=1)
        stop = np.stack([np.searchsorted(axes[k], self.maxs[:, k], "right") for k in range(self.dim)], axis=1)
        occupied = np.zeros(shape, dtype=bool)
        for a, b in zip(first.tolist(), stop.tolist()):
            occupied[tuple(slice(i, j) for i, j in zip(a, b))] = True
        return occupied

    def __repr__(self) -> str:
        return f"BoxWorld(family={self.family!r}, seed={self.seed}, boxes={self.n_boxes}, bounds={self.bounds.tolist()})"

