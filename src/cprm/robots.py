"""Robot bodies as unions of balls (discs in 2D) in the body frame.

VAMP's lesson: a robot made of spheres makes collision checking one batched
ball-versus-world query. A state places the body: its position translates the balls
and, for SE(2)/SE(3), its rotation turns their body-frame centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cprm.errors import CprmInputError
from cprm.spaces import FloatArray, StateSpace


@dataclass(frozen=True, eq=False)
class RigidBody:
    """Balls with body-frame ``centers[S, d]`` and ``radii[S]``."""

    centers: FloatArray
    radii: FloatArray
    name: str = "body"

    def __post_init__(self) -> None:
        c = np.atleast_2d(np.asarray(self.centers, dtype=np.float64))
        r = np.atleast_1d(np.asarray(self.radii, dtype=np.float64))
        if c.shape[0] != r.shape[0] or c.shape[1] not in (2, 3):
            raise CprmInputError(f"robot {self.name}: need centers[S, 2|3] and radii[S], got {c.shape} and {r.shape}")
        if np.any(r < 0) or not np.all(np.isfinite(r)) or not np.all(np.isfinite(c)):
            raise CprmInputError(f"robot {self.name}: radii must be finite and non-negative")
        object.__setattr__(self, "centers", c)
        object.__setattr__(self, "radii", r)

    @classmethod
    def point(cls, dim: int) -> RigidBody:
        """A point robot: one ball of radius 0 at the origin."""
        return cls(np.zeros((1, dim)), np.zeros(1), "point")

    @classmethod
    def ball(cls, radius: float, dim: int) -> RigidBody:
        """A disc (2D) or sphere (3D) robot."""
        return cls(np.zeros((1, dim)), np.array([radius]), f"ball{radius:g}")

    @property
    def dim(self) -> int:
        return int(self.centers.shape[1])

    @property
    def is_point(self) -> bool:
        return self.centers.shape[0] == 1 and not np.any(self.centers) and self.radii[0] == 0.0

    @property
    def bounding_radius(self) -> float:
        """Distance from the body origin to the farthest ball centre (the lever arm of rotations)."""
        return float(np.linalg.norm(self.centers, axis=1).max())

    def world_centers(self, space: StateSpace, states: FloatArray) -> FloatArray:
        """Ball centres in the world for each state, ``float[N, S, d]``."""
        pos = space.position(states)
        rot = space.rotation_matrices(states)
        if rot is None:
            return pos[:, None, :] + self.centers[None, :, :]
        return pos[:, None, :] + np.einsum("nij,sj->nsi", rot, self.centers)

    def radius_groups(self) -> list[tuple[float, np.ndarray]]:
        """Ball indices grouped by radius, so each group is one world query."""
        radii = np.unique(self.radii)
        return [(float(r), np.flatnonzero(self.radii == r)) for r in radii]

    def to_dict(self) -> dict:
        return {"name": self.name, "centers": self.centers.tolist(), "radii": self.radii.tolist()}


def robot_for(space: StateSpace, body: RigidBody | None = None) -> RigidBody:
    """``body`` checked against the space, or the point robot when none is given."""
    if body is None:
        return RigidBody.point(space.workspace_dim)
    if body.dim != space.workspace_dim:
        raise CprmInputError(f"robot {body.name} is {body.dim}D but the {space.name} workspace is {space.workspace_dim}D")
    return body

