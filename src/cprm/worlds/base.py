"""What every obstacle world offers to collision checking."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class World(ABC):
    """An obstacle world in a bounded workspace of dimension 2 or 3.

    The only question collision checking asks is :meth:`spheres_collide`: does a ball
    of a given radius at each of these centres touch an obstacle or leave the bounds?
    Rigid robots are unions of such balls (discs in 2D), so one query serves all.
    """

    #: ``float[d, 2]`` workspace bounds.
    bounds: FloatArray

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

    def points_collide(self, points: FloatArray) -> BoolArray:
        """``True`` where a point is inside an obstacle or outside the bounds."""
        return self.spheres_collide(points, 0.0)

    @abstractmethod
    def free_volume_fraction_hint(self) -> float:
        """Fraction of the workspace that is free, used when no estimate is at hand."""

    def out_of_bounds(self, centers: FloatArray, radius: float) -> BoolArray:
        """Balls that stick out of the workspace bounds."""
        flat = centers.reshape(-1, centers.shape[-1])
        out = np.zeros(flat.shape[0], dtype=bool)
        for k in range(flat.shape[1]):
            c = flat[:, k]
            out |= (c < self.bounds[k, 0] + radius) | (c > self.bounds[k, 1] - radius)
        return out.reshape(centers.shape[:-1])
