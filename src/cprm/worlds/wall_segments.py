"""Compiled exact tests of segments against oriented-rectangle walls (numba): the
SE(2) pretests that prove a motion collides before any pose is placed.

Walls are rectangles as in :mod:`cprm.worlds.wall_kernels`, packed one row per wall in
``table`` (centre, direction, half-sizes, axis-aligned box; ``WallWorld.table``): numba
passes one array faster than four. A segment's distance to a rectangle is found in the
rectangle's frame, exactly (:func:`_segment_near_wall`); batches whose segments share
their first point (a critical state's links, a query's) test per-direction candidate
lists instead of every wall (:func:`_segments_near_walls_into`), with the same answers.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _point_segment_sq(px: float, py: float, ax: float, ay: float, dx: float, dy: float) -> float:
    """Squared distance from ``p`` to the segment ``a -> a + d``."""
    dd = dx * dx + dy * dy
    t = 0.0 if dd == 0.0 else min(max(((px - ax) * dx + (py - ay) * dy) / dd, 0.0), 1.0)
    ex = ax + t * dx - px
    ey = ay + t * dy - py
    return ex * ex + ey * ey


@numba.njit(cache=True, nogil=True)
def _segment_near_wall(ax0: float, ay0: float, bx0: float, by0: float, radius: float, cx: float, cy: float,
                       ux: float, uy: float, hs: float, ht: float) -> bool:
    """Whether the segment ``a -> b`` passes within ``radius`` of the wall centred at
    ``(cx, cy)``, of unit direction ``(ux, uy)`` and half-sizes ``hs``, ``ht``.

    Exact: in the wall's frame the segment either crosses the rectangle (slab clipping)
    or its distance is attained at one of its end points or at one of the rectangle's
    corners, the closest points of two disjoint convex sets. A wall whose bounding
    circle is out of reach of the segment is skipped first. Scalars only, so that the
    callers' loops stay fast (module docstring).
    """
    # the segment in the wall's frame: p + t d, t in [0, 1]
    ax = ax0 - cx
    ay = ay0 - cy
    bx = bx0 - cx
    by = by0 - cy
    ps = ax * ux + ay * uy
    pt = -ax * uy + ay * ux
    ds = (bx * ux + by * uy) - ps
    dt = (-bx * uy + by * ux) - pt
    reach = np.sqrt(hs * hs + ht * ht) + radius
    if _point_segment_sq(0.0, 0.0, ps, pt, ds, dt) > reach * reach:
        return False
    # slab clipping against [-hs, hs] x [-ht, ht]
    lo = 0.0
    hi = 1.0
    for p0, d, h in ((ps, ds, hs), (pt, dt, ht)):
        if d == 0.0:
            if abs(p0) > h:
                hi = -1.0
        else:
            t0 = (-h - p0) / d
            t1 = (h - p0) / d
            lo = max(lo, min(t0, t1))
            hi = min(hi, max(t0, t1))
    if lo <= hi:
        return True
    best = np.inf
    for qs, qt in ((ps, pt), (ps + ds, pt + dt)):
        gs = max(abs(qs) - hs, 0.0)
        gt = max(abs(qt) - ht, 0.0)
        best = min(best, gs * gs + gt * gt)
    for cs, ct in ((hs, ht), (-hs, ht), (-hs, -ht), (hs, -ht)):
        best = min(best, _point_segment_sq(cs, ct, ps, pt, ds, dt))
    return best <= radius * radius


@numba.njit(cache=True, nogil=True)
def _segment_near_walls(ax: float, ay: float, bx: float, by: float, radius: float, table: np.ndarray) -> bool:
    """Whether the segment ``a -> b`` passes within ``radius`` of a wall, every wall
    tested (:func:`_segment_near_wall`) unless its axis-aligned box grown by ``radius``
    misses the segment's. ``table[j]`` holds wall ``j``'s centre, direction,
    half-sizes and box ``(xmin, ymin, xmax, ymax)``: one array, which numba passes
    faster than four."""
    x_lo = min(ax, bx) - radius
    x_hi = max(ax, bx) + radius
    y_lo = min(ay, by) - radius
    y_hi = max(ay, by) + radius
    for j in range(table.shape[0]):
        if (table[j, 6] > x_hi) | (table[j, 8] < x_lo) | (table[j, 7] > y_hi) | (table[j, 9] < y_lo):
            continue  # one branch, not four hard to predict
        if _segment_near_wall(ax, ay, bx, by, radius, table[j, 0], table[j, 1], table[j, 2], table[j, 3],
                              table[j, 4], table[j, 5]):
            return True
    return False


#: Segments from one point from which :func:`_segments_near_walls_into` lists
#: candidate walls for the point (shorter runs test every wall).
STAR_FROM = 32
#: Direction sectors of those lists.
SECTORS = 256


@numba.njit(cache=True, nogil=True)
def _sector(dx: float, dy: float) -> int:
    """The direction sector of ``(dx, dy) != 0``: its pseudo-angle, in ``[0, 4)`` and
    increasing with the angle, cut into :data:`SECTORS` equal parts."""
    if dy >= 0.0:
        p = dy / (dx + dy) if dx >= 0.0 else 1.0 - dx / (dy - dx)
    else:
        p = 2.0 - dy / (-dx - dy) if dx < 0.0 else 3.0 + dx / (dx - dy)
    return min(int(p * (SECTORS / 4.0)), SECTORS - 1)


@numba.njit(cache=True, nogil=True)
def _run_end(a: np.ndarray, i: int) -> int:
    """One past the last row from ``i`` on whose first two columns equal row ``i``'s."""
    end = i + 1
    while end < a.shape[0] and a[end, 0] == a[i, 0] and a[end, 1] == a[i, 1]:
        end += 1
    return end


@numba.njit(cache=True, nogil=True)
def _list_walls_by_sector(ax: float, ay: float, radius: float, slack: float, table: np.ndarray, dist: np.ndarray,
                          order: np.ndarray, first: np.ndarray, span: np.ndarray, starts: np.ndarray,
                          fill: np.ndarray, listed: np.ndarray) -> None:
    """For segments from ``o = (ax, ay)``: each wall's distance ``dist`` from ``o``, and,
    per direction sector about ``o``, the walls a ray in it can come within ``radius``
    of, nearest first (CSR ``starts``/``listed``; ``order``, ``first``, ``span`` and
    ``fill`` are scratch), as :func:`_segments_near_walls_into` describes. Once per
    point, so its many array arguments cost nothing that matters."""
    w = table.shape[0]
    for j in range(w):
        dx = ax - table[j, 0]
        dy = ay - table[j, 1]
        gs = max(abs(dx * table[j, 2] + dy * table[j, 3]) - table[j, 4], 0.0)
        gt = max(abs(-dx * table[j, 3] + dy * table[j, 2]) - table[j, 5], 0.0)
        dist[j] = np.sqrt(gs * gs + gt * gt)
        order[j] = j
    for q in range(1, w):  # insertion sort by distance: few walls, once per point
        j = order[q]
        k = q
        while k > 0 and dist[order[k - 1]] > dist[j]:
            order[k] = order[k - 1]
            k -= 1
        order[k] = j
    starts[:] = 0
    for j in range(w):
        d = dist[j]
        if d <= radius + 1e3 * slack:  # near o: every sector
            first[j] = 0
            span[j] = SECTORS
        else:
            cx = table[j, 0] - ax
            cy = table[j, 1] - ay
            mid = np.arctan2(cy, cx)
            lo = 0.0
            hi = 0.0
            for su, sv in ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)):
                px = cx + su * table[j, 4] * table[j, 2] - sv * table[j, 5] * table[j, 3]
                py = cy + su * table[j, 4] * table[j, 3] + sv * table[j, 5] * table[j, 2]
                rel = (np.arctan2(py, px) - mid + np.pi) % (2.0 * np.pi) - np.pi
                lo = min(lo, rel)
                hi = max(hi, rel)
            grow = np.arcsin(min((radius + slack) / (d - slack), 1.0)) + 1e-9
            lo = mid + lo - grow
            hi = mid + hi + grow
            if hi - lo >= np.pi:  # a wide interval: every sector
                first[j] = 0
                span[j] = SECTORS
            else:
                k0 = _sector(np.cos(lo), np.sin(lo))
                k1 = _sector(np.cos(hi), np.sin(hi))
                first[j] = k0
                span[j] = (k1 - k0) % SECTORS + 1
        for t in range(span[j]):
            starts[(first[j] + t) % SECTORS + 1] += 1
    for k in range(SECTORS):
        starts[k + 1] += starts[k]
        fill[k] = starts[k]
    for q in range(w):
        j = order[q]
        for t in range(span[j]):
            k = (first[j] + t) % SECTORS
            listed[fill[k]] = j
            fill[k] += 1


@numba.njit(cache=True, nogil=True)
def _segments_near_walls_into(a: np.ndarray, b: np.ndarray, radius: float, todo: np.ndarray, table: np.ndarray,
                              out: np.ndarray) -> None:
    """Sets ``out[i]`` where ``todo[i]`` and the segment ``a[i] -> b[i]`` (x, y in the
    first two columns) passes within ``radius`` of a wall: the answers of
    :func:`_segment_near_walls`, found faster for runs of segments from one point.

    A run of at least :data:`STAR_FROM` segments from one point ``o`` (the links of a
    critical state) first lists, per direction sector about ``o``, the walls whose
    disc-grown shape some ray in the sector meets, nearest to ``o`` first. A segment
    within ``radius`` of a wall has a point in that grown shape, so (unless the point
    is ``o``, and walls that near ``o`` are listed everywhere) it points, from ``o``,
    within ``asin(radius / d)`` of the wall's corners, ``d`` the wall's distance from
    ``o``; and ``d <= length + radius``. So testing the walls listed in its sector, up
    to that distance, with the box and exact tests of :func:`_segment_near_walls`,
    decides as testing them all does. Angles and distances are widened against
    rounding; walls within a millionth of the coordinates' scale beyond ``radius``
    from ``o`` are listed in every sector, and segments shorter than that, whose
    direction rounding blurs, test every wall.
    """
    m = a.shape[0]
    w = table.shape[0]
    far = 0.0  # the coordinates' scale, for rounding slack
    for j in range(w):
        far = max(far, abs(table[j, 0]) + abs(table[j, 1]) + table[j, 4] + table[j, 5])
    dist = np.empty(w)
    order = np.empty(w, dtype=np.int64)
    first = np.empty(w, dtype=np.int64)  # each wall's sector span, cyclic
    span = np.empty(w, dtype=np.int64)
    starts = np.zeros(SECTORS + 1, dtype=np.int64)
    fill = np.empty(SECTORS, dtype=np.int64)
    listed = np.empty(SECTORS * w, dtype=np.int64)
    run_end = 0
    star = False
    slack = 0.0
    for i in range(m):
        if not todo[i]:
            continue
        ax = a[i, 0]
        ay = a[i, 1]
        if i >= run_end:
            run_end = _run_end(a, i)
            slack = 1e-9 * (1.0 + abs(ax) + abs(ay) + far)
            star = run_end - i >= STAR_FROM
            if star:
                _list_walls_by_sector(ax, ay, radius, slack, table, dist, order, first, span, starts, fill, listed)
        bx = b[i, 0]
        by = b[i, 1]
        dx = bx - ax
        dy = by - ay
        length = np.sqrt(dx * dx + dy * dy)
        if not star or length <= 1e3 * slack:
            out[i] = _segment_near_walls(ax, ay, bx, by, radius, table)
            continue
        k = _sector(dx, dy)
        reach = length + radius + slack
        x_lo = min(ax, bx) - radius
        x_hi = max(ax, bx) + radius
        y_lo = min(ay, by) - radius
        y_hi = max(ay, by) + radius
        for q in range(starts[k], starts[k + 1]):
            j = listed[q]
            if dist[j] > reach:
                break
            if (table[j, 6] > x_hi) | (table[j, 8] < x_lo) | (table[j, 7] > y_hi) | (table[j, 9] < y_lo):
                continue  # as every-wall tests skip it
            if _segment_near_wall(ax, ay, bx, by, radius, table[j, 0], table[j, 1], table[j, 2], table[j, 3],
                                  table[j, 4], table[j, 5]):
                out[i] = True
                break


@numba.njit(cache=True, nogil=True)
def segments_near_walls(a: np.ndarray, b: np.ndarray, radius: float, table: np.ndarray) -> np.ndarray:
    """``True`` where the segment ``a[i] -> b[i]`` passes within ``radius`` of a wall
    of ``table`` (exact, :func:`_segments_near_walls_into`)."""
    out = np.zeros(a.shape[0], dtype=np.bool_)
    _segments_near_walls_into(a, b, radius, np.ones(a.shape[0], dtype=np.bool_), table, out)
    return out


@numba.njit(cache=True, nogil=True)
def _field_low(x: float, y: float, field: np.ndarray, bounds: np.ndarray) -> float:
    """A lower bound on the distance from ``(x, y)`` to the walls and bounds: the field
    at its cell minus its offset from the cell's centre (see
    :func:`~cprm.worlds.wall_kernels._field_clearance`)."""
    g = field.shape[0]
    hx = (bounds[0, 1] - bounds[0, 0]) / g
    hy = (bounds[1, 1] - bounds[1, 0]) / g
    i = min(max(int((x - bounds[0, 0]) / hx), 0), g - 1)
    j = min(max(int((y - bounds[1, 0]) / hy), 0), g - 1)
    ex = x - (bounds[0, 0] + (i + 0.5) * hx)
    ey = y - (bounds[1, 0] + (j + 0.5) * hy)
    return field[i, j] - np.sqrt(ex * ex + ey * ey)


@numba.njit(cache=True, nogil=True)
def _segment_far(low_a: float, low_b: float, length: float, radius: float) -> bool:
    """Whether a segment of ``length`` whose ends lie at least ``low_a`` and ``low_b``
    from every wall stays farther than ``radius`` from them: its point at fraction
    ``t`` lies at least ``max(low_a - t length, low_b - (1 - t) length)`` away, whose
    least over ``t`` is the largest of the three bounds below."""
    return max(0.5 * (low_a + low_b - length), low_a - length, low_b - length) > radius


@numba.njit(cache=True, nogil=True)
def planar_motions_sure_hits(a: np.ndarray, b: np.ndarray, lengths: np.ndarray, reference: float,
                             offsets: np.ndarray, radius: float, chords_from: float, field: np.ndarray,
                             bounds: np.ndarray, table: np.ndarray) -> np.ndarray:
    """``True`` where the SE(2) motion ``a[m] -> b[m]`` certainly collides, found by
    exact segment tests before any pose is placed.

    The reference point moves along the segment ``a -> b`` (SE(2) interpolates x and y
    linearly), so a segment within ``reference`` (the largest disc about it inside the
    body) of a wall means a hit. A disc centred at body offset ``o`` (``|o| = rho``)
    moves along an arc-like curve; over a stretch of the motion that turns by
    ``delta`` it stays within ``rho delta^2 / 8`` of the chord between its ends at
    equal fractions (the curve minus the chord vanishes at both ends and its second
    derivative has norm ``rho delta^2``). A chord within ``radius - rho delta^2 / 8``
    of a wall therefore puts the disc within ``radius`` of it at some pose. Each disc's
    motion is cut into stretches turning by at most ``sqrt(4 radius / rho)``, so the
    tested radius never drops below half the disc's. Only motions of metric
    ``lengths`` of at least ``chords_from`` have their chords tested (shorter ones cost
    the clearance steps a few poses, fewer than the chords would). A segment whose ends the
    clearance ``field`` (over ``bounds``) puts far enough from every wall
    (:func:`_segment_far`) skips the exact test, except for the reference point's
    segments in runs from one point, whose exact tests
    (:func:`_segments_near_walls_into`, in one batch) cost less than the field's.
    """
    m = a.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    if reference > 0.0:
        near = np.empty(m, dtype=np.bool_)
        run_end = 0
        star = False
        for i in range(m):
            if i >= run_end:
                run_end = _run_end(a, i)
                star = run_end - i >= STAR_FROM
            dx = b[i, 0] - a[i, 0]
            dy = b[i, 1] - a[i, 1]
            near[i] = star or not _segment_far(_field_low(a[i, 0], a[i, 1], field, bounds),
                                               _field_low(b[i, 0], b[i, 1], field, bounds),
                                               np.sqrt(dx * dx + dy * dy), reference)
        _segments_near_walls_into(a, b, reference, near, table, out)
    for i in range(m):
        if out[i] or lengths[i] < chords_from:
            continue
        dx = b[i, 0] - a[i, 0]
        dy = b[i, 1] - a[i, 1]
        dth = (b[i, 2] - a[i, 2] + np.pi) % (2.0 * np.pi) - np.pi
        for k in range(offsets.shape[0]):
            ox = offsets[k, 0]
            oy = offsets[k, 1]
            rho = np.sqrt(ox * ox + oy * oy)
            pieces = 1
            if rho > 0.0:
                pieces = max(int(np.ceil(abs(dth) / np.sqrt(4.0 * radius / rho))), 1)
            delta = abs(dth) / pieces
            tested = radius - rho * delta * delta / 8.0
            tested *= 1.0 - 1e-9  # rounding never turns a miss into a hit
            c = np.cos(a[i, 2])
            s = np.sin(a[i, 2])
            x0 = a[i, 0] + c * ox - s * oy
            y0 = a[i, 1] + s * ox + c * oy
            low0 = _field_low(x0, y0, field, bounds)
            hit = False
            for q in range(1, pieces + 1):
                f = q / pieces
                th = a[i, 2] + f * dth
                c = np.cos(th)
                s = np.sin(th)
                x1 = a[i, 0] + f * dx + c * ox - s * oy
                y1 = a[i, 1] + f * dy + s * ox + c * oy
                low1 = _field_low(x1, y1, field, bounds)
                ex = x1 - x0
                ey = y1 - y0
                if (not _segment_far(low0, low1, np.sqrt(ex * ex + ey * ey), tested)
                        and _segment_near_walls(x0, y0, x1, y1, tested, table)):
                    hit = True
                    break
                x0 = x1
                y0 = y1
                low0 = low1
            if hit:
                out[i] = True
                break
    return out
