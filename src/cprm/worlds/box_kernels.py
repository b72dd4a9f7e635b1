"""Compiled ball- and segment-against-box tests (numba).

Both tests vectorize in numpy, but at the batch sizes of a small roadmap (tens to a few
hundred states or motions) numpy's per-call cost is the whole cost: the slab test on
120 segments and 6 boxes took 115 µs as one broadcast and 2.2 µs as this loop, which
also exits at a segment's first hit and allocates nothing (about 2x faster on 14,000
segments too). Boxes are closed: touching one counts as a hit.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def segments_hit_boxes(a: np.ndarray, b: np.ndarray, mins: np.ndarray, maxs: np.ndarray) -> np.ndarray:
    """``True`` where segment ``a[i] -> b[i]`` meets a box (the slab method).

    The segment ``a + t (b - a)``, ``t`` in [0, 1], meets a box iff the ``t``-intervals
    in which it lies inside the box's slab on each axis overlap.
    """
    m, dim = a.shape
    out = np.zeros(m, dtype=np.bool_)
    for i in range(m):
        for j in range(mins.shape[0]):
            enter, leave, meets = 0.0, 1.0, True
            for k in range(dim):
                p = a[i, k]
                d = b[i, k] - p
                if d == 0.0:
                    if p < mins[j, k] or p > maxs[j, k]:
                        meets = False
                        break
                    continue
                t1 = (mins[j, k] - p) / d
                t2 = (maxs[j, k] - p) / d
                if t1 > t2:
                    t1, t2 = t2, t1
                enter = max(enter, t1)
                leave = min(leave, t2)
                if enter > leave:
                    meets = False
                    break
            if meets:
                out[i] = True
                break
    return out


@numba.njit(cache=True, nogil=True)
def balls_hit_boxes(centers: np.ndarray, radius: float, mins: np.ndarray, maxs: np.ndarray,
                    bounds: np.ndarray) -> np.ndarray:
    """``True`` where a ball of ``radius`` at ``centers[i]`` meets a box or sticks out of ``bounds``."""
    n, dim = centers.shape
    out = np.zeros(n, dtype=np.bool_)
    r2 = radius * radius
    for i in range(n):
        hit = False
        for k in range(dim):
            c = centers[i, k]
            if c < bounds[k, 0] + radius or c > bounds[k, 1] - radius:
                hit = True
                break
        if not hit:
            for j in range(mins.shape[0]):
                d2 = 0.0
                for k in range(dim):
                    c = centers[i, k]
                    if c < mins[j, k]:
                        g = mins[j, k] - c
                    elif c > maxs[j, k]:
                        g = c - maxs[j, k]
                    else:
                        g = 0.0
                    d2 += g * g
                    if d2 > r2:
                        break
                if d2 <= r2:
                    hit = True
                    break
        out[i] = hit
    return out
