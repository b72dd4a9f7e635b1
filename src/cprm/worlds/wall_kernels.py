"""Compiled disc-against-oriented-rectangle tests (numba).

A wall is a rectangle with centre ``c``, unit direction ``u`` (along its length),
half-length ``a`` and half-thickness ``b``. A point ``p`` has local coordinates
``s = (p - c) . u`` and ``t = (p - c) . u_perp``; its distance to the rectangle is
``hypot(max(|s| - a, 0), max(|t| - b, 0))`` outside and
``-min(a - |s|, b - |t|)`` inside, both exact. A disc of radius ``r`` meets the closed
rectangle iff that signed distance is ``<= r``.

Each query point looks up its cell of a coarse bucket grid and tests only the walls
listed there (CSR arrays ``starts``, ``walls``): walls whose distance from the cell is
within the radius the grid was built for. Like the box kernels, the loop exits at a
disc's first hit and allocates nothing.

The per-disc bucket lookup is written out in :func:`discs_hit_walls`,
:func:`_planar_body_hits` and :func:`planar_bodies_clearance` (which also repeats
:func:`signed_distances`' per-wall distance) rather than shared through a helper:
called once per disc, a helper taking the wall arrays made these kernels several
times slower (numba passes each array with reference counting, even with
``inline="always"``).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def signed_distances(points: np.ndarray, centers: np.ndarray, dirs: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Exact signed distance from each point to the union of the walls (``inf`` with none)."""
    n = points.shape[0]
    out = np.full(n, np.inf)
    for i in range(n):
        best = np.inf
        for j in range(centers.shape[0]):
            dx = points[i, 0] - centers[j, 0]
            dy = points[i, 1] - centers[j, 1]
            s = abs(dx * dirs[j, 0] + dy * dirs[j, 1]) - half[j, 0]
            t = abs(-dx * dirs[j, 1] + dy * dirs[j, 0]) - half[j, 1]
            if s > 0.0 or t > 0.0:
                gs = max(s, 0.0)
                gt = max(t, 0.0)
                d = np.sqrt(gs * gs + gt * gt)
            else:
                d = max(s, t)
            best = min(best, d)
        out[i] = best
    return out


@numba.njit(cache=True, nogil=True)
def discs_hit_walls(points: np.ndarray, radius: float, centers: np.ndarray, dirs: np.ndarray, half: np.ndarray,
                    bounds: np.ndarray, cells: int, starts: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """``True`` where a disc of ``radius`` at ``points[i]`` meets a wall or leaves ``bounds``.

    ``starts``/``walls`` list, per bucket cell (row-major, ``cells`` per axis), the
    walls within ``radius`` of the cell.
    """
    n = points.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    r2 = radius * radius
    sx = cells / (bounds[0, 1] - bounds[0, 0])
    sy = cells / (bounds[1, 1] - bounds[1, 0])
    for i in range(n):
        x = points[i, 0]
        y = points[i, 1]
        if (x < bounds[0, 0] + radius or x > bounds[0, 1] - radius
                or y < bounds[1, 0] + radius or y > bounds[1, 1] - radius):
            out[i] = True
            continue
        cx = min(max(int((x - bounds[0, 0]) * sx), 0), cells - 1)
        cy = min(max(int((y - bounds[1, 0]) * sy), 0), cells - 1)
        cell = cx * cells + cy
        for k in range(starts[cell], starts[cell + 1]):
            j = walls[k]
            dx = x - centers[j, 0]
            dy = y - centers[j, 1]
            gs = abs(dx * dirs[j, 0] + dy * dirs[j, 1]) - half[j, 0]
            gt = abs(-dx * dirs[j, 1] + dy * dirs[j, 0]) - half[j, 1]
            gs = max(gs, 0.0)
            gt = max(gt, 0.0)
            if gs * gs + gt * gt <= r2:
                out[i] = True
                break
    return out


@numba.njit(cache=True, nogil=True)
def _planar_body_hits(x0: float, y0: float, c: float, s: float, body: np.ndarray, radius: float,
                      centers: np.ndarray, dirs: np.ndarray, half: np.ndarray, bounds: np.ndarray, cells: int,
                      starts: np.ndarray, walls: np.ndarray) -> bool:
    """Whether the body's discs at position ``(x0, y0)``, heading ``(cos, sin) = (c, s)``,
    meet a wall or leave ``bounds``; stops at the first disc that does."""
    r2 = radius * radius
    sx = cells / (bounds[0, 1] - bounds[0, 0])
    sy = cells / (bounds[1, 1] - bounds[1, 0])
    for b in range(body.shape[0]):
        x = x0 + c * body[b, 0] - s * body[b, 1]
        y = y0 + s * body[b, 0] + c * body[b, 1]
        if (x < bounds[0, 0] + radius or x > bounds[0, 1] - radius
                or y < bounds[1, 0] + radius or y > bounds[1, 1] - radius):
            return True
        cx = min(max(int((x - bounds[0, 0]) * sx), 0), cells - 1)
        cy = min(max(int((y - bounds[1, 0]) * sy), 0), cells - 1)
        cell = cx * cells + cy
        for k in range(starts[cell], starts[cell + 1]):
            j = walls[k]
            dx = x - centers[j, 0]
            dy = y - centers[j, 1]
            gs = max(abs(dx * dirs[j, 0] + dy * dirs[j, 1]) - half[j, 0], 0.0)
            gt = max(abs(-dx * dirs[j, 1] + dy * dirs[j, 0]) - half[j, 1], 0.0)
            if gs * gs + gt * gt <= r2:
                return True
    return False


@numba.njit(cache=True, nogil=True)
def planar_bodies_hit_walls(poses: np.ndarray, body: np.ndarray, radius: float, centers: np.ndarray,
                            dirs: np.ndarray, half: np.ndarray, bounds: np.ndarray, cells: int,
                            starts: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """``True`` where a rigid body of equal discs (body-frame centres ``body[S, 2]``) at
    pose ``poses[i] = (x, y, theta)`` meets a wall or leaves ``bounds``: the discs are
    placed inside the loop and a pose stops at its first hit, so nothing is allocated
    per disc."""
    n = poses.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        out[i] = _planar_body_hits(poses[i, 0], poses[i, 1], np.cos(poses[i, 2]), np.sin(poses[i, 2]), body, radius,
                                   centers, dirs, half, bounds, cells, starts, walls)
    return out


@numba.njit(cache=True, nogil=True)
def planar_bodies_clearance(poses: np.ndarray, body: np.ndarray, radius: float, cap: float, centers: np.ndarray,
                            dirs: np.ndarray, half: np.ndarray, bounds: np.ndarray, cells: int,
                            starts: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """How far the body of :func:`planar_bodies_hit_walls` at each pose is from touching
    a wall or a bound, ``min(clearance, cap)``: the least, over its discs, of the
    distance from the disc's centre to the walls and bounds, less ``radius``; negative
    where a disc overlaps one. The buckets list the walls within ``radius + cap`` of
    each cell, so the walls left out are farther than the cap and the capped answer is
    exact."""
    n = poses.shape[0]
    out = np.empty(n)
    reach = radius + cap
    sx = cells / (bounds[0, 1] - bounds[0, 0])
    sy = cells / (bounds[1, 1] - bounds[1, 0])
    for i in range(n):
        c = np.cos(poses[i, 2])
        s = np.sin(poses[i, 2])
        best = reach
        for b in range(body.shape[0]):
            x = poses[i, 0] + c * body[b, 0] - s * body[b, 1]
            y = poses[i, 1] + s * body[b, 0] + c * body[b, 1]
            best = min(best, x - bounds[0, 0], bounds[0, 1] - x, y - bounds[1, 0], bounds[1, 1] - y)
            cx = min(max(int((x - bounds[0, 0]) * sx), 0), cells - 1)
            cy = min(max(int((y - bounds[1, 0]) * sy), 0), cells - 1)
            cell = cx * cells + cy
            for k in range(starts[cell], starts[cell + 1]):
                j = walls[k]
                dx = x - centers[j, 0]
                dy = y - centers[j, 1]
                gs = abs(dx * dirs[j, 0] + dy * dirs[j, 1]) - half[j, 0]
                gt = abs(-dx * dirs[j, 1] + dy * dirs[j, 0]) - half[j, 1]
                if gs > 0.0 or gt > 0.0:
                    d = np.sqrt(max(gs, 0.0) ** 2 + max(gt, 0.0) ** 2)
                else:
                    d = max(gs, gt)
                best = min(best, d)
        out[i] = best - radius
    return out


@numba.njit(cache=True, nogil=True)
def planar_motions_hit_walls(a: np.ndarray, b: np.ndarray, t: np.ndarray, body: np.ndarray, radius: float,
                             centers: np.ndarray, dirs: np.ndarray, half: np.ndarray, bounds: np.ndarray, cells: int,
                             starts: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """``True`` where one of the poses at fractions ``t[M, K]`` (or ``t[1, K]``, shared)
    of the SE(2) motion ``a[m] -> b[m]`` collides as in :func:`planar_bodies_hit_walls`.
    Positions move linearly and the heading along the short arc, as
    ``SE2Space.interpolate``; a motion stops at its first colliding pose."""
    m = a.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    shared = t.shape[0] == 1
    for i in range(m):
        dx = b[i, 0] - a[i, 0]
        dy = b[i, 1] - a[i, 1]
        dth = (b[i, 2] - a[i, 2] + np.pi) % (2.0 * np.pi) - np.pi
        row = 0 if shared else i
        for k in range(t.shape[1]):
            f = t[row, k]
            th = (a[i, 2] + f * dth + np.pi) % (2.0 * np.pi) - np.pi  # wrapped as SE2Space.interpolate does
            if _planar_body_hits(a[i, 0] + f * dx, a[i, 1] + f * dy, np.cos(th), np.sin(th), body, radius,
                                 centers, dirs, half, bounds, cells, starts, walls):
                out[i] = True
                break
    return out


@numba.njit(cache=True, nogil=True)
def _field_clearance(x0: float, y0: float, c: float, s: float, body: np.ndarray, reach: np.ndarray, radius: float,
                     field: np.ndarray, bounds: np.ndarray) -> tuple[float, float, float]:
    """Bounds on the least distance from the body's disc centres at pose ``(x0, y0)``,
    heading ``(c, s)``, to the walls and bounds: the field is 1-Lipschitz, so its value
    at a centre's cell minus (plus) the centre's offset from the cell's centre bounds
    the centre's own from below (above). Third, the arc length the pose may move along
    its motion before a disc of ``radius`` can touch: the least over discs of their
    clearance bound beyond ``radius`` times ``reach[b]``, the arc length per unit of
    that disc's own movement on this motion."""
    g = field.shape[0]
    hx = (bounds[0, 1] - bounds[0, 0]) / g
    hy = (bounds[1, 1] - bounds[1, 0]) / g
    sx = 1.0 / hx  # multiplied, not divided, per disc
    sy = 1.0 / hy
    low = np.inf
    high = np.inf
    step = np.inf
    for b in range(body.shape[0]):
        x = x0 + c * body[b, 0] - s * body[b, 1] - bounds[0, 0]
        y = y0 + s * body[b, 0] + c * body[b, 1] - bounds[1, 0]
        i = min(max(int(x * sx), 0), g - 1)
        j = min(max(int(y * sy), 0), g - 1)
        ex = x - (i + 0.5) * hx
        ey = y - (j + 0.5) * hy
        off = np.sqrt(ex * ex + ey * ey)
        v = field[i, j]
        low = min(low, v - off)
        high = min(high, v + off)
        step = min(step, (v - off - radius) * reach[b])
    return low, high, step


@numba.njit(cache=True, nogil=True)
def planar_motions_trace_walls(a: np.ndarray, b: np.ndarray, lengths: np.ndarray, body: np.ndarray, radius: float,
                               margin: float, levers: np.ndarray, field: np.ndarray,
                               centers: np.ndarray, dirs: np.ndarray, half: np.ndarray, bounds: np.ndarray,
                               cells: int, starts: np.ndarray, walls: np.ndarray) -> tuple[np.ndarray, int]:
    """``True`` where the SE(2) motion ``a[m] -> b[m]`` (of metric length
    ``lengths[m]``, both ends valid with ``margin``) may collide, stepping by clearance;
    and the number of poses placed.

    Positions move linearly by ``dp`` and the heading by ``dth`` along the short arc,
    so at arc length ``u = f lengths[m]`` disc ``b``, ``levers[b]`` from the reference
    point, moves per unit of ``u`` at most ``rate_b = (|dp| + levers[b] |dth|) /
    lengths[m]``: this motion's own rate, which Cauchy-Schwarz keeps at or below the
    metric's worst case over directions and which is far smaller for discs near the
    reference point and for translation-dominated motions. Each checked pose at ``u``
    certifies a free interval ``u +- rho``: where every disc's ``field`` clearance
    ``c_b`` beyond ``radius`` is at least ``margin``, ``rho = min_b c_b / rate_b``;
    otherwise the exact test of discs of ``radius + margin`` (bucket arrays built for
    that radius) must pass (a field bound from above that puts a disc inside a wall
    fails the pose at once), and ``rho = margin / max_b rate_b``, the least any passing
    pose certifies. The next pose sits at ``u + rho + margin / max_b rate_b``, so it
    covers back to ``u + rho``: an accepted motion is free along its whole length, and
    in open space the steps are far longer than fixed ones. The rates are rounded up
    and kept above zero (a disc that does not move would give ``0 * inf``); a motion of
    length 0 moves nothing, and its valid ends cover it.
    """
    m = a.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    reach = np.empty(body.shape[0])  # per disc, this motion's arc length per unit of its movement
    poses = 0
    for i in range(m):
        length = lengths[i]
        if length <= 0.0:
            continue
        dx = b[i, 0] - a[i, 0]
        dy = b[i, 1] - a[i, 1]
        dth = (b[i, 2] - a[i, 2] + np.pi) % (2.0 * np.pi) - np.pi
        move = np.sqrt(dx * dx + dy * dy)
        turn = abs(dth)
        fastest = 0.0
        for k in range(body.shape[0]):
            rate = max((move + levers[k] * turn) / length, 1e-12)
            reach[k] = (1.0 - 1e-9) / rate  # rounded down
            fastest = max(fastest, rate)
        least = margin * (1.0 - 1e-9) / fastest  # the radius any pose that passes certifies
        th = a[i, 2]
        rho = max(_field_clearance(a[i, 0], a[i, 1], np.cos(th), np.sin(th), body, reach, radius, field,
                                   bounds)[2], least)
        th = b[i, 2]
        rho_end = max(_field_clearance(b[i, 0], b[i, 1], np.cos(th), np.sin(th), body, reach, radius, field,
                                       bounds)[2], least)
        u = 0.0
        while True:
            if u + rho >= length - rho_end:
                break  # the end pose covers the rest
            u += rho + least
            poses += 1
            f = u / length
            th = (a[i, 2] + f * dth + np.pi) % (2.0 * np.pi) - np.pi  # wrapped as SE2Space.interpolate does
            x = a[i, 0] + f * dx
            y = a[i, 1] + f * dy
            c = np.cos(th)
            s = np.sin(th)
            low, high, step = _field_clearance(x, y, c, s, body, reach, radius, field, bounds)
            if low - radius >= margin:
                rho = step
            elif high <= radius * (1.0 - 1e-9) or _planar_body_hits(x, y, c, s, body, radius + margin, centers,
                                                                     dirs, half, bounds, cells, starts, walls):
                out[i] = True
                break
            else:
                rho = least
    return out, poses
