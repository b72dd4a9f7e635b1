"""Brute-force references the tests compare the fast code against.

Each is written from the definitions alone, one state and one box at a time, and shares
no code with cprm's collision checking.
"""

from __future__ import annotations

import math

import numpy as np

from cprm.worlds import BoxWorld


def brute_force_ball_hits(world: BoxWorld, centers: np.ndarray, radius: float) -> np.ndarray:
    """One ball, one box at a time, straight from the definition."""
    hits = np.zeros(len(centers), dtype=bool)
    for n, c in enumerate(centers):
        if np.any(c - radius < world.bounds[:, 0]) or np.any(c + radius > world.bounds[:, 1]):
            hits[n] = True
            continue
        for lo, hi in zip(world.mins, world.maxs):
            if math.dist(c, np.clip(c, lo, hi)) <= radius:
                hits[n] = True
                break
    return hits


def motion_is_free(world: BoxWorld, a: np.ndarray, b: np.ndarray, resolution: float, clearance: float) -> bool:
    """The documented discretisation of a straight motion: ``ceil(L / resolution)`` equal
    segments, endpoints included, each state at least ``clearance`` from every obstacle."""
    n = max(math.ceil(float(np.linalg.norm(b - a)) / resolution), 1)
    pts = a + np.outer(np.arange(n + 1) / n, b - a)
    return not brute_force_ball_hits(world, pts, clearance).any()


def segment_meets_box(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Separating-axis test of a segment against a closed box (no code shared with the
    slab method): they meet iff no axis separates their projections. The candidate
    axes are the box's own axes and, in 2D, the segment's normal; in 3D, the cross
    products of the segment's direction with the box's axes."""
    a, b, lo, hi = (np.asarray(v, dtype=float) for v in (a, b, lo, hi))
    d = b - a
    dim = len(a)
    axes = [np.eye(dim)[k] for k in range(dim)]
    if dim == 2:
        axes.append(np.array([-d[1], d[0]]))
    else:
        axes += [np.cross(d, e) for e in np.eye(3)]
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    for u in axes:
        if not np.any(u):
            continue
        s0, s1 = sorted((float(a @ u), float(b @ u)))
        c, r = float(centre @ u), float(np.abs(u) @ half)
        if s1 < c - r or s0 > c + r:
            return False
    return True


def exact_motion_is_free(world: BoxWorld, a: np.ndarray, b: np.ndarray) -> bool:
    """The exact motion test, by separating axes: free iff the segment meets no box."""
    return not any(segment_meets_box(a, b, lo, hi) for lo, hi in zip(world.mins, world.maxs))


def reference_motion_free(checker, a: np.ndarray, b: np.ndarray) -> bool:  # type: ignore[no-untyped-def]
    """What the checker's sweep promises for one motion between valid states, from the
    definitions alone: the exact segment test, or the documented discretisation."""
    if checker.sweep == "exact":
        return exact_motion_is_free(checker.world, a, b)
    return motion_is_free(checker.world, a, b, checker.resolution, checker.sweep_margin)
