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
