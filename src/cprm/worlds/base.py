"""What every obstacle world offers to collision checking."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from cprm.errors import CprmInputError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


#: World sides must lie in this range (in world units): outside it, metric and KD-tree
#: arithmetic loses its meaning.
MIN_SIDE, MAX_SIDE = 1e-6, 1e9


def check_bounds(bounds: FloatArray, what: str = "world bounds") -> FloatArray:
    """Validate ``float[d, 2]`` workspace bounds for d = 2 or 3 and return them."""
    b = np.asarray(bounds, dtype=np.float64)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] not in (2, 3):
        raise CprmInputError(f"{what} must be [[lo, hi]] for 2 or 3 axes, got {b.tolist()}")
    if not np.all(np.isfinite(b)) or np.any(b[:, 1] <= b[:, 0]):
        raise CprmInputError(f"{what} need finite lo < hi on every axis, got {b.tolist()}")
    sides = b[:, 1] - b[:, 0]
    if np.any(sides < MIN_SIDE) or np.any(sides > MAX_SIDE) or np.any(np.abs(b) > MAX_SIDE):
        raise CprmInputError(f"{what} {b.tolist()} must have sides between {MIN_SIDE:g} and {MAX_SIDE:g} within +-{MAX_SIDE:g}")
    return b


class World(ABC):
    """An obstacle world in a bounded workspace of dimension 2 or 3.

    The only question collision checking asks is :meth:`spheres_collide`: does a ball
    of a given radius at each of these centres touch an obstacle or leave the bounds?
    Rigid robots are unions of such balls (discs in 2D), so one query serves all.
    """

    #: ``float[d, 2]`` workspace bounds.
    bounds: FloatArray
    #: Length unit of the coordinates, for labels ("m" for ROS maps; "" = unitless).
    units: str = ""

    @property
    def dim(self) -> int:
        return int(self.bounds.shape[0])

    @abstractmethod
    def spheres_collide(self, centers: FloatArray, radius: float) -> BoolArray:
        """``True`` where a ball of ``radius`` at ``centers[i]`` hits an obstacle or a bound."""

    def ball_collides(self, center: tuple[float, ...], radius: float) -> bool:
        """One ball, for per-state callers such as OMPL's validity callback.

        Subclasses answer in plain Python, skipping numpy's per-call overhead.
        """
        return bool(self.spheres_collide(np.asarray([center], dtype=np.float64), radius)[0])

    def prepare(self, radii: list[float]) -> None:  # noqa: B027 - a world without lazy structures has nothing to do
        """Build the lazily made structures that queries with balls of these ``radii``
        use (acceleration grids, distance fields), so a planner can time them as world
        preparation instead of charging them to its first collision check."""

    def clear_caches(self) -> None:  # noqa: B027 - nor anything to drop
        """Drop those structures, so the next planner pays for them again (benchmarks)."""

    def points_collide(self, points: FloatArray) -> BoolArray:
        """``True`` where a point is inside an obstacle or outside the bounds."""
        return self.spheres_collide(points, 0.0)

    def out_of_bounds(self, centers: FloatArray, radius: float) -> BoolArray:
        """Balls that stick out of the workspace bounds."""
        flat = centers.reshape(-1, centers.shape[-1])
        out = np.zeros(flat.shape[0], dtype=bool)
        for k in range(flat.shape[1]):
            c = flat[:, k]
            out |= (c < self.bounds[k, 0] + radius) | (c > self.bounds[k, 1] - radius)
        return out.reshape(centers.shape[:-1])
