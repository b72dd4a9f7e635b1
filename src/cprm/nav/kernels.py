"""Compiled per-robot loops of the navigation simulator (numba): clearance and lidar.

Floors are packed (see :class:`cprm.nav.floors.FloorSet`): ``blocked`` and ``field``
are the flat concatenation of every floor's cells, row ``ix`` major, and floor ``f``
starts at ``offset[f]`` with ``nx[f] x ny[f]`` cells of side ``res[f]`` from
``(ox[f], oy[f])``. Anything outside a floor's grid is blocked.

Why loops: a ray walks a different number of cells, and a clearance query needs an
exact search only near walls, so neither vectorizes without doing the worst case for
every robot. One robot's 64 rays cost a few microseconds here.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True, nogil=True, inline="always")
def _is_blocked(blocked, offset, nx, ny, f, i, j):
    if i < 0 or j < 0 or i >= nx[f] or j >= ny[f]:
        return True
    return blocked[offset[f] + i * ny[f] + j] != 0


@numba.njit(cache=True, nogil=True)
def clearance(px, py, floor, blocked, field, offset, nx, ny, res, ox, oy, cap):
    """Distance from each point to the nearest blocked cell (a closed square), exact
    below ``cap``; points farther than ``cap`` from every blocked cell get a lower bound
    of at least ``cap``. Negative (-1) inside a blocked cell.

    The distance field ``D`` at the point's cell (centre to nearest blocked centre)
    bounds the answer: it is at least ``D - res * sqrt(2)``, and the nearest blocked
    square's centre lies within ``D + res * sqrt(2)`` of the point. So only points whose
    lower bound falls under ``cap`` search, and only the cells that close.
    """
    n = px.shape[0]
    out = np.empty(n)
    for k in range(n):
        f = floor[k]
        r = res[f]
        gx = (px[k] - ox[f]) / r
        gy = (py[k] - oy[f]) / r
        i = int(math.floor(gx))
        j = int(math.floor(gy))
        if _is_blocked(blocked, offset, nx, ny, f, i, j):
            out[k] = -1.0
            continue
        d_field = field[offset[f] + i * ny[f] + j]
        lower = d_field - r * _SQRT2
        if lower >= cap:
            out[k] = lower
            continue
        w = int(math.ceil(min(d_field + r * _SQRT2, cap + r) / r)) + 1
        best = cap
        x_rel = gx - i  # the point inside its cell, in cells
        y_rel = gy - j
        for a in range(-w, w + 1):
            # gap along x from the point to cell column i + a, in cells
            gap_x = max(a - x_rel, 0.0, x_rel - (a + 1))
            if gap_x * r >= best:
                continue
            for b in range(-w, w + 1):
                if not _is_blocked(blocked, offset, nx, ny, f, i + a, j + b):
                    continue
                gap_y = max(b - y_rel, 0.0, y_rel - (b + 1))
                d = r * math.sqrt(gap_x * gap_x + gap_y * gap_y)
                if d < best:
                    best = d
        out[k] = max(best, lower)
    return out


@numba.njit(cache=True, nogil=True)
def lidar_exact(px, py, heading, floor, blocked, field, offset, nx, ny, res, ox, oy, angles, max_range):
    """Ranges along ``heading + angles`` by exact grid traversal (Amanatides & Woo 1987),
    ``float[n, rays]``: each ray visits the cells it crosses in order and stops where it
    enters the first blocked one, capped at ``max_range``.

    Open space is skipped with the distance field, which keeps the answer exact: from a
    point whose cell has field value ``D``, no blocked cell lies within
    ``D - res * sqrt(2)``, so the ray may jump that far. The traversal runs only where
    walls are within two cells.
    """
    n = px.shape[0]
    m = angles.shape[0]
    out = np.empty((n, m))
    for k in range(n):
        f = floor[k]
        r = res[f]
        base = offset[f]
        nxf = nx[f]
        nyf = ny[f]
        gx = (px[k] - ox[f]) / r
        gy = (py[k] - oy[f]) / r
        limit = max_range / r
        for q in range(m):
            a = heading[k] + angles[q]
            dx = math.cos(a)
            dy = math.sin(a)
            step_i = 1 if dx > 0 else -1
            step_j = 1 if dy > 0 else -1
            t_delta_x = abs(1.0 / dx) if dx != 0.0 else math.inf
            t_delta_y = abs(1.0 / dy) if dy != 0.0 else math.inf
            t = 0.0  # in cells
            hit = False
            while not hit and t < limit:
                x = gx + t * dx
                y = gy + t * dy
                i = int(math.floor(x))
                j = int(math.floor(y))
                if i < 0 or j < 0 or i >= nxf or j >= nyf or blocked[base + i * nyf + j] != 0:
                    hit = True
                    break
                jump = field[base + i * nyf + j] / r - _SQRT2
                if jump > 2.0:
                    t += jump
                    continue
                # traverse cell borders from the point at t, up to 4 cells
                t_max_x = t + ((i + (dx > 0)) - x) / dx if dx != 0.0 else math.inf
                t_max_y = t + ((j + (dy > 0)) - y) / dy if dy != 0.0 else math.inf
                for _ in range(4):
                    if t_max_x < t_max_y:
                        t = t_max_x
                        t_max_x += t_delta_x
                        i += step_i
                    else:
                        t = t_max_y
                        t_max_y += t_delta_y
                        j += step_j
                    if t >= limit:
                        break
                    if i < 0 or j < 0 or i >= nxf or j >= nyf or blocked[base + i * nyf + j] != 0:
                        hit = True
                        break
                if not hit and t < limit:
                    # restart just inside the current cell so the floor above finds it
                    t += 1e-9
            out[k, q] = min(t, limit) * r
    return out


@numba.njit(cache=True, nogil=True)
def lidar_sphere_traced(px, py, heading, floor, blocked, field, offset, nx, ny, res, ox, oy, angles, max_range):
    """Ranges by sphere tracing on the distance field, the fast approximate alternative
    to :func:`lidar_exact`: step along the ray by the field's lower bound on the free
    distance (``D - res * sqrt(2)``, which never passes a wall), but at least half a
    cell, until the point lands in a blocked cell. The minimum step keeps grazing rays
    moving; it lets a range read up to half a cell long and can clip a wall's corner.
    ``benchmarks/bench_nav_sim.py`` measures the error against the exact traversal.
    """
    n = px.shape[0]
    m = angles.shape[0]
    out = np.empty((n, m))
    for k in range(n):
        f = floor[k]
        r = res[f]
        for q in range(m):
            a = heading[k] + angles[q]
            dx = math.cos(a)
            dy = math.sin(a)
            t = 0.0
            while t < max_range:
                x = px[k] + t * dx
                y = py[k] + t * dy
                i = int(math.floor((x - ox[f]) / r))
                j = int(math.floor((y - oy[f]) / r))
                if _is_blocked(blocked, offset, nx, ny, f, i, j):
                    break
                t += max(field[offset[f] + i * ny[f] + j] - r * _SQRT2, 0.5 * r)
            out[k, q] = min(t, max_range)
    return out
