"""Posts: small obstacles scattered over training floors, so a policy learns that a
short lidar return is something to steer round.

A raw SLAM map is speckled with obstacles a few centimetres wide: chair and table legs,
and noise the mapper kept. :func:`speckle_density` counts them, and
``benchmarks/bench_speckles.py`` prints it for the shipped maps along with what the
policies' collisions there hit. The procedural floors and the simulated training maps
hold no speckles, so a policy trained on them meets a lone short return only at test
time. Scattering posts over the training floors, at a density each floor draws for
itself, is our domain randomisation for that; the test floors stay as they are. As
tried so far (preset ``office-ppo-posts-near``) it slowed learning and did not make
the policy hit speckles less: the "Posts" part of docs/floor-plans.md has the numbers.

Posts go only where the floor is at least ``clearance`` from any obstacle, so a
single post never closes a door or a corridor the disc could pass.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from cprm.errors import CprmInputError
from cprm.worlds.grid import GridWorld


def scatter_posts(world: GridWorld, density: float, size: float, clearance: float,
                  rng: np.random.Generator) -> GridWorld:
    """A copy of ``world`` with square posts of side ``size`` (world units, at least
    one cell) on cells at least ``clearance`` from any blocked cell: a Poisson number
    of them, ``density`` per unit area of that part of the floor on average. The three
    settings are non-negative numbers, as :class:`~cprm.nav.training.FloorSpec` checks."""
    if world.dim != 2:
        raise CprmInputError(f"posts go on 2D floor plans, got a {world.dim}D grid", field="posts")
    room = np.flatnonzero((world.distance_field >= clearance).ravel())
    count = int(rng.poisson(density * room.size * world.resolution ** 2)) if density > 0 else 0
    count = min(count, room.size)
    if count == 0:
        return world
    side = max(1, round(size / world.resolution))
    centres = np.unravel_index(rng.choice(room, count, replace=False), world.shape)
    cells = world.cells.copy()
    lo = np.column_stack(centres) - (side - 1) // 2
    for i, j in np.clip(lo, 0, np.array(world.shape) - side):
        cells[i: i + side, j: j + side] = 100
    out = GridWorld(cells, world.resolution, world.origin, world.occupied_at, world.unknown_is_obstacle, world.units)
    out.name = f"{world.name or 'floor'}+{count} posts"
    return out


def obstacle_sizes(world: GridWorld) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Blocked components of a floor (8-connected): each blocked cell's component label
    (0 on free cells) and each component's cell count, label k at index k - 1."""
    labels, n = ndimage.label(world.blocked, structure=np.ones((3, 3), dtype=bool))
    return labels.astype(np.int64), np.bincount(labels.ravel(), minlength=n + 1)[1:].astype(np.int64)


def speckle_density(world: GridWorld, max_cells: int = 4, min_cells: int = 1) -> float:
    """Blocked components of ``min_cells`` to ``max_cells`` cells per unit area of free
    floor: how speckled a map is."""
    _, sizes = obstacle_sizes(world)
    free_area = float((~world.blocked).sum()) * world.resolution ** 2
    return float(((sizes >= min_cells) & (sizes <= max_cells)).sum()) / free_area if free_area else 0.0
