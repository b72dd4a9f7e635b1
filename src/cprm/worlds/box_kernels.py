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


@numba.njit(cache=True, nogil=True, inline="always")
def _ball_leaves(cx: float, cy: float, cz: float, radius: float, bounds: np.ndarray) -> bool:
    """Whether a 3D ball sticks out of ``bounds``."""
    return (cx < bounds[0, 0] + radius or cx > bounds[0, 1] - radius or cy < bounds[1, 0] + radius
            or cy > bounds[1, 1] - radius or cz < bounds[2, 0] + radius or cz > bounds[2, 1] - radius)


@numba.njit(cache=True, nogil=True, inline="always")
def _ball_meets_box(cx: float, cy: float, cz: float, radius: float, mins: np.ndarray, maxs: np.ndarray) -> bool:
    """Whether a 3D ball meets one of the (closed) boxes."""
    r2 = radius * radius
    for j in range(mins.shape[0]):
        g = max(mins[j, 0] - cx, 0.0, cx - maxs[j, 0])
        d2 = g * g
        if d2 > r2:
            continue
        g = max(mins[j, 1] - cy, 0.0, cy - maxs[j, 1])
        d2 += g * g
        if d2 > r2:
            continue
        g = max(mins[j, 2] - cz, 0.0, cz - maxs[j, 2])
        d2 += g * g
        if d2 <= r2:
            return True
    return False


@numba.njit(cache=True, nogil=True, inline="always")
def _body_hits(px: float, py: float, pz: float, w: float, i: float, j: float, k: float, body: np.ndarray,
               radius: float, reach: float, mins: np.ndarray, maxs: np.ndarray, bounds: np.ndarray) -> bool:
    """Equal balls at body-frame ``body[S, 3]`` placed at one SE(3) pose (unit quaternion
    ``w, i, j, k``). The ball of ``reach`` (the farthest centre plus ``radius``) around
    the pose contains them all: where it meets no box, the balls are tested against the
    bounds only, and where it also stays inside the bounds, not at all."""
    near_box = _ball_meets_box(px, py, pz, reach, mins, maxs)
    near_bounds = _ball_leaves(px, py, pz, reach, bounds)
    if not (near_box or near_bounds):
        return False
    r00, r01, r02 = 1 - 2 * (j * j + k * k), 2 * (i * j - k * w), 2 * (i * k + j * w)
    r10, r11, r12 = 2 * (i * j + k * w), 1 - 2 * (i * i + k * k), 2 * (j * k - i * w)
    r20, r21, r22 = 2 * (i * k - j * w), 2 * (j * k + i * w), 1 - 2 * (i * i + j * j)
    for s in range(body.shape[0]):
        bx, by, bz = body[s, 0], body[s, 1], body[s, 2]
        cx = px + r00 * bx + r01 * by + r02 * bz
        cy = py + r10 * bx + r11 * by + r12 * bz
        cz = pz + r20 * bx + r21 * by + r22 * bz
        if near_bounds and _ball_leaves(cx, cy, cz, radius, bounds):
            return True
        if near_box and _ball_meets_box(cx, cy, cz, radius, mins, maxs):
            return True
    return False


@numba.njit(cache=True, nogil=True)
def _reach(body: np.ndarray, radius: float) -> float:
    """Radius of the ball around the reference point that holds every ball of the body."""
    reach = radius
    for s in range(body.shape[0]):
        reach = max(reach, radius + np.sqrt(body[s, 0] ** 2 + body[s, 1] ** 2 + body[s, 2] ** 2))
    return reach


@numba.njit(cache=True, nogil=True)
def rigid_bodies_hit_boxes(poses: np.ndarray, body: np.ndarray, radius: float, mins: np.ndarray,
                           maxs: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """``True`` where equal balls of ``radius`` at body-frame ``body[S, 3]``, placed at
    SE(3) poses ``poses[N, 7]`` (position, unit quaternion scalar first), meet a box or
    leave ``bounds``: the placement and test of every ball in one pass, no temporaries."""
    n = poses.shape[0]
    reach = _reach(body, radius)
    out = np.zeros(n, dtype=np.bool_)
    for a in range(n):
        out[a] = _body_hits(poses[a, 0], poses[a, 1], poses[a, 2], poses[a, 3], poses[a, 4], poses[a, 5],
                            poses[a, 6], body, radius, reach, mins, maxs, bounds)
    return out


@numba.njit(cache=True, nogil=True)
def rigid_motions_hit_boxes(a: np.ndarray, b: np.ndarray, t: np.ndarray, body: np.ndarray, radius: float,
                            mins: np.ndarray, maxs: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """``True`` where some pose of motion ``a[m] -> b[m]`` at the fractions ``t[m, K]``
    hits (:func:`rigid_bodies_hit_boxes`), the poses interpolated as
    :meth:`cprm.spaces.SE3Space.interpolate` does (linear position, slerp on the short
    arc). Each motion stops at its first hit."""
    m = a.shape[0]
    reach = _reach(body, radius)
    out = np.zeros(m, dtype=np.bool_)
    for r in range(m):
        dot = a[r, 3] * b[r, 3] + a[r, 4] * b[r, 4] + a[r, 5] * b[r, 5] + a[r, 6] * b[r, 6]
        sign = -1.0 if dot < 0.0 else 1.0
        dot = min(max(dot * sign, -1.0), 1.0)
        omega = np.arccos(dot)
        sin_omega = np.sin(omega)
        for c in range(t.shape[1]):
            u = t[r, c]
            if sin_omega < 1e-9:
                wa, wb = 1.0 - u, u
            else:
                wa, wb = np.sin((1.0 - u) * omega) / sin_omega, np.sin(u * omega) / sin_omega
            wb *= sign
            qw = wa * a[r, 3] + wb * b[r, 3]
            qx = wa * a[r, 4] + wb * b[r, 4]
            qy = wa * a[r, 5] + wb * b[r, 5]
            qz = wa * a[r, 6] + wb * b[r, 6]
            norm = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            if _body_hits(a[r, 0] + u * (b[r, 0] - a[r, 0]), a[r, 1] + u * (b[r, 1] - a[r, 1]),
                          a[r, 2] + u * (b[r, 2] - a[r, 2]), qw / norm, qx / norm, qy / norm, qz / norm,
                          body, radius, reach, mins, maxs, bounds):
                out[r] = True
                break
    return out
