"""Worlds of oriented rectangular walls in the plane, checked exactly.

Walls at any angle (the borders of a Voronoi diagram) cannot be axis-aligned boxes, and
a grid would blur the passages a robot has to fit through, so a :class:`WallWorld`
holds each wall exactly: centre, angle, half-length and half-thickness. Signed
distances are exact (:mod:`cprm.worlds.wall_kernels`); disc queries, which rigid bodies
made of discs reduce to, test only the walls listed in their cell of a coarse bucket
grid built once per disc radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cprm.errors import CprmInputError
from cprm.worlds.base import BoolArray, FloatArray, World, check_bounds
from cprm.worlds.box import Query
from cprm.worlds.grid import GridWorld
from cprm.worlds.wall_kernels import (
    discs_hit_walls,
    planar_bodies_clearance,
    planar_bodies_hit_walls,
    planar_motions_hit_walls,
    planar_motions_trace_walls,
    signed_distances,
)
from cprm.worlds.wall_segments import planar_motions_sure_hits, segments_near_walls


@dataclass
class WallPassage:
    """A gap cut in a wall: centred at ``centre``, ``gap`` wide along the wall's unit
    direction ``along``, through a wall ``thickness`` thick (crossed along the normal)."""

    centre: FloatArray
    along: FloatArray
    gap: float
    thickness: float

    def __post_init__(self) -> None:
        self.centre = np.asarray(self.centre, dtype=np.float64)
        self.along = np.asarray(self.along, dtype=np.float64)

    @property
    def width(self) -> float:
        return float(self.gap)

    @property
    def depth(self) -> float:
        return float(self.thickness)

    def local(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Coordinates along the wall and along its normal, from the gap's centre."""
        d = points - self.centre
        return d @ self.along, d @ np.array([-self.along[1], self.along[0]])

    def distance(self, points: FloatArray) -> FloatArray:
        """Euclidean distance from each point to the slot (0 inside it)."""
        s, t = self.local(points)
        gs = np.maximum(np.abs(s) - self.gap / 2, 0.0)
        gt = np.maximum(np.abs(t) - self.thickness / 2, 0.0)
        return np.hypot(gs, gt)


@dataclass(eq=False)
class WallWorld(World):
    """Oriented rectangles inside axis-aligned 2D ``bounds``.

    Wall ``k`` has centre ``centers[k]``, angle ``angles[k]`` (of its length axis, in
    radians), half-length ``half[k, 0]`` and half-thickness ``half[k, 1]``. ``sites`` and
    ``links`` record a Voronoi generator's regions (a point lies in the region of its
    nearest site) and which pairs of regions a passage joins; ``queries`` hold full
    poses for the robot the world was made for.
    """

    bounds: FloatArray
    centers: FloatArray
    angles: FloatArray
    half: FloatArray
    family: str | None = None
    seed: int | None = None
    params: dict[str, Any] = field(default_factory=dict)
    queries: list[Query] = field(default_factory=list)
    passages: list[WallPassage] = field(default_factory=list)
    sites: FloatArray | None = None
    links: NDArray[np.intp] | None = None
    #: Bucket-grid cells per axis.
    bucket_cells: int = 32
    #: Cells per axis of the clearance field that motion checks step by.
    field_cells: int = 256

    def __post_init__(self) -> None:
        self.bounds = check_bounds(self.bounds)
        if self.dim != 2:
            raise CprmInputError(f"wall worlds are 2D, got bounds for {self.dim} axes")
        centers, angles, half = (np.asarray(a, dtype=np.float64) for a in (self.centers, self.angles, self.half))
        w = len(centers) if centers.ndim else -1
        if (centers.shape not in ((w, 2), (0,)) or angles.shape not in ((w,), (0,))
                or half.shape not in ((w, 2), (0,)) or w < 0 or (w > 0 and 0 in (angles.size, half.size))):
            raise CprmInputError(f"walls need centers[W, 2], angles[W] and half[W, 2]; got shapes {centers.shape}, "
                                 f"{angles.shape} and {half.shape}")
        self.centers = np.ascontiguousarray(centers.reshape(-1, 2))
        self.angles = np.ascontiguousarray(angles.reshape(-1))
        self.half = np.ascontiguousarray(half.reshape(-1, 2))
        if self.angles.shape != (w,) or self.half.shape != (w, 2):
            raise CprmInputError(f"walls need centers[W, 2], angles[W] and half[W, 2]; got {w} centres, "
                                 f"{self.angles.size} angles and {self.half.size} half-sizes")
        finite = np.isfinite(self.centers).all(1) & np.isfinite(self.angles) & np.isfinite(self.half).all(1)
        bad = ~finite | np.any(self.half <= 0, axis=1)
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise CprmInputError(f"wall {k} needs a finite centre and angle and positive half-sizes, got centre "
                                 f"{self.centers[k].tolist()}, angle {self.angles[k]}, half {self.half[k].tolist()}")
        self.dirs = np.ascontiguousarray(np.column_stack([np.cos(self.angles), np.sin(self.angles)]))
        reach = np.abs(self.dirs) * self.half[:, :1] + np.abs(self.dirs[:, ::-1]) * self.half[:, 1:]
        #: Centre, direction, half-sizes and axis-aligned bounding box ``(xmin, ymin, xmax,
        #: ymax)`` per wall, ``float[W, 10]``: the segment kernels' one array.
        self.table = np.ascontiguousarray(np.hstack([self.centers, self.dirs, self.half, self.centers - reach,
                                                     self.centers + reach]))
        if self.sites is not None:
            self.sites = np.asarray(self.sites, dtype=np.float64).reshape(-1, 2)
        if self.links is not None:
            self.links = np.asarray(self.links, dtype=np.intp).reshape(-1, 2)
        self._buckets: dict[float, tuple[NDArray[np.int64], NDArray[np.int64]]] = {}
        self._field: FloatArray | None = None

    @property
    def n_walls(self) -> int:
        return int(self.centers.shape[0])

    def corners(self) -> FloatArray:
        """Each wall's four corners, ``float[W, 4, 2]`` (counter-clockwise)."""
        u = self.dirs * self.half[:, :1]
        v = np.column_stack([-self.dirs[:, 1], self.dirs[:, 0]]) * self.half[:, 1:]
        signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64)
        return self.centers[:, None, :] + signs[None, :, :1] * u[:, None, :] + signs[None, :, 1:] * v[:, None, :]

    # -- exact distances -----------------------------------------------------------
    def signed_distance(self, points: FloatArray) -> FloatArray:
        """Exact signed distance to the nearest wall (negative inside one); the bounds
        are not walls here (:meth:`free_radius` includes them)."""
        p = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        if self.n_walls == 0:
            return np.full(len(p), np.inf)
        return signed_distances(p, self.centers, self.dirs, self.half)

    def free_radius(self, points: FloatArray) -> FloatArray:
        """Radius of the largest free disc centred at each point: the distance field of
        disc robots (a disc of radius ``r`` is free iff this exceeds ``r``; at equality
        it touches a wall, a hit, or the bounds, which :meth:`spheres_collide` allows
        as box worlds do)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        to_bounds = np.minimum(p - self.bounds[:, 0], self.bounds[:, 1] - p).min(axis=1)
        return np.minimum(self.signed_distance(p), to_bounds)

    def _bucket(self, radius: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Per bucket cell, the walls a disc of ``radius`` centred in the cell may touch."""
        key = float(radius)
        if key not in self._buckets:
            g = self.bucket_cells
            size = (self.bounds[:, 1] - self.bounds[:, 0]) / g
            axes = [self.bounds[k, 0] + size[k] * (np.arange(g) + 0.5) for k in range(2)]
            centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 2)
            reach = radius + 0.5 * float(np.hypot(*size)) * (1 + 1e-9) + 1e-12
            rows, cols = [], []
            for j in range(self.n_walls):
                d = signed_distances(centres, self.centers[j : j + 1], self.dirs[j : j + 1], self.half[j : j + 1])
                hit = np.flatnonzero(d <= reach)
                rows.append(hit)
                cols.append(np.full(hit.size, j))
            cell = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
            wall = np.concatenate(cols) if cols else np.zeros(0, dtype=np.int64)
            order = np.argsort(cell, kind="stable")
            starts = np.searchsorted(cell[order], np.arange(g * g + 1)).astype(np.int64)
            self._buckets[key] = (starts, wall[order].astype(np.int64))
        return self._buckets[key]

    def clearance_field(self) -> FloatArray:
        """:meth:`free_radius` at the centres of ``field_cells``² cells, ``float[G, G]``
        (x-major), built once; being a distance, it is 1-Lipschitz, so a cell's value
        minus a point's offset from the cell centre bounds the point's own from below."""
        if self._field is None:
            g = self.field_cells
            size = (self.bounds[:, 1] - self.bounds[:, 0]) / g
            axes = [self.bounds[k, 0] + size[k] * (np.arange(g) + 0.5) for k in range(2)]
            centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 2)
            self._field = np.ascontiguousarray(self.free_radius(centres).reshape(g, g))
        return self._field

    def prepare(self, radii: list[float]) -> None:
        for r in radii:
            self._bucket(r)

    def clear_caches(self) -> None:
        self._buckets.clear()
        self._field = None

    def spheres_collide(self, centers: FloatArray, radius: float) -> BoolArray:
        c = np.asarray(centers, dtype=np.float64)
        flat = np.ascontiguousarray(c.reshape(-1, 2))
        starts, walls = self._bucket(radius)
        hit = discs_hit_walls(flat, float(radius), self.centers, self.dirs, self.half, self.bounds,
                              self.bucket_cells, starts, walls)
        return hit.reshape(c.shape[:-1])

    def planar_bodies_collide(self, poses: FloatArray, body: FloatArray, radius: float) -> BoolArray:
        """``True`` where equal discs of ``radius`` at body-frame centres ``body[S, 2]``,
        placed at SE(2) poses ``(x, y, theta)``, meet a wall or leave the bounds (one
        compiled pass; the same answer as placing the discs and calling
        :meth:`spheres_collide`)."""
        starts, walls = self._bucket(radius)
        return planar_bodies_hit_walls(np.ascontiguousarray(poses, dtype=np.float64), np.ascontiguousarray(body),
                                       float(radius), self.centers, self.dirs, self.half, self.bounds,
                                       self.bucket_cells, starts, walls)

    def planar_bodies_clearance(self, poses: FloatArray, body: FloatArray, radius: float, cap: float) -> FloatArray:
        """How far the discs of :meth:`planar_bodies_collide` at each pose are from
        touching a wall or a bound, capped at ``cap`` (negative where one overlaps)."""
        starts, walls = self._bucket(radius + cap)
        return planar_bodies_clearance(np.ascontiguousarray(poses, dtype=np.float64), np.ascontiguousarray(body),
                                       float(radius), float(cap), self.centers, self.dirs, self.half, self.bounds,
                                       self.bucket_cells, starts, walls)

    def planar_motions_collide(self, a: FloatArray, b: FloatArray, t: FloatArray, body: FloatArray,
                               radius: float) -> BoolArray:
        """``True`` where one of the SE(2) poses at fractions ``t[M, K]`` (or ``t[1, K]``)
        of motion ``a[m] -> b[m]`` collides as in :meth:`planar_bodies_collide`, the
        poses interpolated inside the compiled loop."""
        starts, walls = self._bucket(radius)
        return planar_motions_hit_walls(np.ascontiguousarray(a, dtype=np.float64),
                                        np.ascontiguousarray(b, dtype=np.float64),
                                        np.ascontiguousarray(t, dtype=np.float64), np.ascontiguousarray(body),
                                        float(radius), self.centers, self.dirs, self.half, self.bounds,
                                        self.bucket_cells, starts, walls)

    def planar_motions_trace(self, a: FloatArray, b: FloatArray, lengths: FloatArray, body: FloatArray,
                             radius: float, margin: float, levers: FloatArray) -> tuple[BoolArray, int]:
        """``True`` where the SE(2) motion ``a[m] -> b[m]`` (ends valid with ``margin``)
        may collide, checked by stepping along the clearance field at the rate each
        disc, ``levers[S]`` from the reference point, moves on that motion
        (:func:`~cprm.worlds.wall_kernels.planar_motions_trace_walls`); and the number
        of poses placed."""
        starts, walls = self._bucket(radius + margin)
        return planar_motions_trace_walls(np.ascontiguousarray(a, dtype=np.float64),
                                          np.ascontiguousarray(b, dtype=np.float64),
                                          np.ascontiguousarray(lengths, dtype=np.float64), np.ascontiguousarray(body),
                                          float(radius), float(margin),
                                          np.ascontiguousarray(levers, dtype=np.float64), self.clearance_field(),
                                          self.centers, self.dirs, self.half, self.bounds, self.bucket_cells,
                                          starts, walls)

    def planar_motions_surely_collide(self, a: FloatArray, b: FloatArray, lengths: FloatArray, reference: float,
                                      offsets: FloatArray, radius: float, chords_from: float) -> BoolArray:
        """``True`` where the SE(2) motion ``a[m] -> b[m]`` certainly meets a wall, by
        exact tests of the segment its reference point sweeps (``reference``: the disc
        about that point inside the body) and, for motions of metric ``lengths`` of at
        least ``chords_from``, of chords of the paths of discs of ``radius`` at body
        ``offsets`` (:func:`~cprm.worlds.wall_segments.planar_motions_sure_hits`)."""
        if self.n_walls == 0:
            return np.zeros(len(a), dtype=bool)
        return planar_motions_sure_hits(np.ascontiguousarray(a, dtype=np.float64),
                                        np.ascontiguousarray(b, dtype=np.float64),
                                        np.ascontiguousarray(lengths, dtype=np.float64), float(reference),
                                        np.ascontiguousarray(offsets, dtype=np.float64).reshape(-1, 2),
                                        float(radius), float(chords_from), self.clearance_field(), self.bounds,
                                        self.table)

    def segments_near(self, a: FloatArray, b: FloatArray, radius: float) -> BoolArray:
        """``True`` where a disc of ``radius`` swept along the segment ``a[i] -> b[i]``
        meets a wall (exact; the bounds are not tested)."""
        a = np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(-1, 2))
        b = np.ascontiguousarray(np.asarray(b, dtype=np.float64).reshape(-1, 2))
        if self.n_walls == 0:
            return np.zeros(len(a), dtype=bool)
        return segments_near_walls(a, b, float(radius), self.table)

    # -- grids ---------------------------------------------------------------------
    def occupancy(self, cells_per_axis: int | tuple[int, ...]) -> NDArray[np.bool_]:
        """Cells whose centre lies in a wall (closed), the rule box worlds use."""
        shape = (cells_per_axis,) * 2 if isinstance(cells_per_axis, int) else tuple(cells_per_axis)
        if len(shape) != 2 or min(shape) < 1:
            raise CprmInputError(f"rasterize needs 2 positive cell counts, got {shape}")
        ext = self.bounds[:, 1] - self.bounds[:, 0]
        res = ext / np.array(shape)
        if not np.allclose(res, res[0], rtol=1e-9):
            raise CprmInputError(f"cells must be square: extents {ext.tolist()} over {shape} give sizes {res.tolist()}")
        axes = [self.bounds[k, 0] + res[k] * (np.arange(shape[k]) + 0.5) for k in range(2)]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 2)
        return (self.signed_distance(centres) <= 0.0).reshape(shape)

    def rasterize(self, cells_per_axis: int | tuple[int, ...]) -> GridWorld:
        """An occupancy grid of this world (the network's input), by :meth:`occupancy`."""
        occupied = self.occupancy(cells_per_axis)
        resolution = float((self.bounds[0, 1] - self.bounds[0, 0]) / occupied.shape[0])
        return GridWorld(np.where(occupied, 100, 0), resolution, self.bounds[:, 0])

    # -- regions -------------------------------------------------------------------
    def region_of(self, points: FloatArray) -> NDArray[np.intp]:
        """The Voronoi region (nearest site) of each point."""
        if self.sites is None:
            raise CprmInputError("this wall world records no Voronoi sites, so it has no regions")
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        d = np.linalg.norm(p[:, None, :] - self.sites[None, :, :], axis=2)
        return np.argmin(d, axis=1)

    def region_hops(self) -> NDArray[np.int64]:
        """Borders crossed between every pair of regions, through passages (``-1`` if
        none joins them)."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import shortest_path

        if self.sites is None or self.links is None:
            raise CprmInputError("this wall world records no Voronoi regions")
        s = len(self.sites)
        a = coo_matrix((np.ones(len(self.links)), (self.links[:, 0], self.links[:, 1])), shape=(s, s)).tocsr()
        hops = shortest_path(a, directed=False, unweighted=True)
        return np.where(np.isinf(hops), -1, hops).astype(np.int64)

    def __repr__(self) -> str:
        return f"WallWorld(family={self.family!r}, seed={self.seed}, walls={self.n_walls}, bounds={self.bounds.tolist()})"


def wall_from_segment(p: FloatArray, q: FloatArray, thickness: float,
                      extend: float = 0.0) -> tuple[FloatArray, float, FloatArray]:
    """Centre, angle and half-sizes of the wall along segment ``p -> q`` (each end
    pushed out by ``extend``)."""
    p, q = np.asarray(p, dtype=np.float64), np.asarray(q, dtype=np.float64)
    d = q - p
    length = float(np.hypot(*d))
    if not length > 0:
        raise CprmInputError(f"a wall needs two distinct end points, got {p.tolist()} twice")
    return (p + q) / 2, math.atan2(d[1], d[0]), np.array([length / 2 + extend, thickness / 2])
