"""Independent path validation, at a finer resolution than the planner's.

This is the referee for every path a planner returns, so it deliberately shares no
code with :mod:`cprm.collision`: it walks each segment densely, endpoints included,
and tests every state against the world's raw description (each box by its exact
distance formula, or the grid cell by cell). Agreement between the two is evidence
that the fast checker is right, not an assumption.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cprm.robots import RigidBody, robot_for
from cprm.spaces import FloatArray, StateSpace
from cprm.worlds.base import World
from cprm.worlds.box import BoxWorld
from cprm.worlds.grid import GridWorld


@dataclass
class PathReport:
    """Outcome of validating one path."""

    valid: bool
    #: Index of the first bad segment (``-1`` if none; ``0`` with one state means the state).
    bad_segment: int
    #: The first state found in collision, or ``None``.
    bad_state: FloatArray | None
    states_checked: int
    length: float


def _balls_hit(world: World, centers: FloatArray, radius: float) -> np.ndarray:
    """Reference ball test, written from the world's definition alone."""
    lo, hi = world.bounds[:, 0], world.bounds[:, 1]
    hit = np.any((centers - radius < lo) | (centers + radius > hi), axis=1)
    if isinstance(world, BoxWorld):
        for bmin, bmax in zip(world.mins, world.maxs):
            nearest = np.clip(centers, bmin, bmax)
            hit |= np.linalg.norm(centers - nearest, axis=1) <= radius
    elif isinstance(world, GridWorld):
        idx = np.floor((centers - world.origin) / world.resolution).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < np.array(world.shape)), axis=1)
        idx = np.clip(idx, 0, np.array(world.shape) - 1)
        if radius > 0:
            clearance = world.distance_field[tuple(idx.T)] - world.resolution * math.sqrt(world.dim)
            hit |= clearance < radius
        else:
            hit |= world.blocked[tuple(idx.T)]
        hit |= ~inside
    else:
        hit |= world.spheres_collide(centers, radius)
    return hit


def validate_path(
    world: World,
    space: StateSpace,
    path: ArrayLike,
    resolution: float,
    robot: RigidBody | None = None,
) -> PathReport:
    """Check ``path`` (``float[K, D]``) with states at most ``resolution`` apart."""
    body = robot_for(space, robot)
    states = np.asarray(path, dtype=np.float64).reshape(-1, space.dim)
    if len(states) == 0:
        return PathReport(False, -1, None, 0, math.inf)
    segments = [states[:1]] if len(states) == 1 else []
    lengths = space.distance(states[:-1], states[1:]) if len(states) > 1 else np.zeros(0)
    for k in range(len(states) - 1):
        n = max(int(math.ceil(lengths[k] / resolution)), 1)
        t = np.linspace(0.0, 1.0, n + 1)
        segments.append(space.interpolate(np.repeat(states[k : k + 1], n + 1, 0), np.repeat(states[k + 1 : k + 2], n + 1, 0), t))
    checked = 0
    for k, dense in enumerate(segments):
        centers = body.world_centers(space, dense)
        bad = np.zeros(len(dense), dtype=bool)
        for s, radius in enumerate(body.radii):
            bad |= _balls_hit(world, centers[:, s, :], float(radius))
        checked += len(dense)
        if bad.any():
            return PathReport(False, k, dense[int(np.argmax(bad))], checked, float(lengths.sum()))
    return PathReport(True, -1, None, checked, float(lengths.sum()))
