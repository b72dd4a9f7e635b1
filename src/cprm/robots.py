"""Robot bodies as unions of balls (discs in 2D) in the body frame.

VAMP's lesson: a robot made of spheres makes collision checking one batched
ball-versus-world query. A state places the body: its position translates the balls
and, for SE(2)/SE(3), its rotation turns their body-frame centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cprm.errors import CprmInputError
from cprm.spaces import BoxSpace, FloatArray, SE2Space, SE3Space, StateSpace

#: The L robot of the SE(2) experiment: arm length and width (unit-square worlds), and
#: how much wider than the arm its covering discs are.
L_ARM, L_WIDTH, L_COVER = 0.12, 0.02, 1.15
#: The I-rod of the SE(3) experiment: length end to end, radius (a capsule), and how
#: much wider than the rod its covering spheres are.
ROD_LENGTH, ROD_RADIUS, ROD_COVER = 0.22, 0.015, 1.3
#: Robots by name: ``point`` (the box space of the world), ``l-shape`` (SE(2)) and
#: ``rod`` (SE(3)).
ROBOTS = ("point", "l-shape", "rod")


@dataclass(frozen=True, eq=False)
class RigidBody:
    """Balls with body-frame ``centers[S, d]`` and ``radii[S]``."""

    centers: FloatArray
    radii: FloatArray
    name: str = "body"
    #: The exact body-frame polygon the balls cover (2D), ``float[V, 2]``, when the body
    #: stands for one (plots draw it; tests check paths against it).
    outline: FloatArray | None = None
    #: The exact capsule the spheres cover (3D rods): half the length of its segment,
    #: which runs along the body's x axis, and its radius.
    axis_half_length: float | None = None
    capsule_radius: float | None = None

    def __post_init__(self) -> None:
        c = np.atleast_2d(np.asarray(self.centers, dtype=np.float64))
        r = np.atleast_1d(np.asarray(self.radii, dtype=np.float64))
        if c.shape[0] != r.shape[0] or c.shape[1] not in (2, 3):
            raise CprmInputError(f"robot {self.name}: need centers[S, 2|3] and radii[S], got {c.shape} and {r.shape}")
        if np.any(r < 0) or not np.all(np.isfinite(r)) or not np.all(np.isfinite(c)):
            raise CprmInputError(f"robot {self.name}: radii must be finite and non-negative")
        object.__setattr__(self, "centers", c)
        object.__setattr__(self, "radii", r)
        if self.outline is not None:
            object.__setattr__(self, "outline", np.asarray(self.outline, dtype=np.float64).reshape(-1, 2))

    @classmethod
    def point(cls, dim: int) -> RigidBody:
        """A point robot: one ball of radius 0 at the origin."""
        return cls(np.zeros((1, dim)), np.zeros(1), "point")

    @classmethod
    def ball(cls, radius: float, dim: int) -> RigidBody:
        """A disc (2D) or sphere (3D) robot."""
        return cls(np.zeros((1, dim)), np.array([radius]), f"ball{radius:g}")

    @classmethod
    def l_shape(cls, arm: float = L_ARM, width: float = L_WIDTH, cover: float = L_COVER) -> RigidBody:
        """An L of two perpendicular arms ``arm`` long and ``width`` wide, its reference
        point at the corner (the centre of the square where the arms meet), arms along
        the body's +x and +y.

        Discs of radius ``cover * width / 2`` sit on each arm's centre line, spaced so
        that their union covers the arm's rectangle exactly to its corners (a disc of
        radius ``r`` covers a strip of half-width ``h`` over a length ``2 sqrt(r^2 - h^2)``),
        so a free set of discs means a free L. ``cover`` trades the discs' overreach
        (``(cover - 1) * width / 2`` on the long sides) against their number.
        """
        if not (arm > width > 0 and math.isfinite(arm)):
            raise CprmInputError(f"robot l-shape: need arm > width > 0, got arm {arm} and width {width}")
        if not cover > 1:
            raise CprmInputError(f"robot l-shape: cover must exceed 1 (discs wider than the arm), got {cover}")
        h = width / 2
        r = cover * h
        reach = 2 * math.sqrt(r * r - h * h)  # length of strip one disc covers

        def strip(start: float, stop: float) -> FloatArray:
            """Centres covering the strip from ``start`` to ``stop`` along an arm."""
            span = max(stop - start - reach, 0.0)
            count = int(math.ceil(span / reach - 1e-9)) + 1
            last = stop - reach / 2  # a strip shorter than one reach gets one disc flush with its tip
            return np.linspace(min(start + reach / 2, last), last, count)

        xs, ys = strip(-h, arm - h), strip(h, arm - h)  # the y arm starts past the corner square
        centers = np.vstack([np.column_stack([xs, np.zeros_like(xs)]), np.column_stack([np.zeros_like(ys), ys])])
        outline = np.array([[-h, -h], [arm - h, -h], [arm - h, h], [h, h], [h, arm - h], [-h, arm - h]])
        return cls(centers, np.full(len(centers), r), "l-shape", outline)

    @classmethod
    def rod(cls, length: float = ROD_LENGTH, radius: float = ROD_RADIUS, cover: float = ROD_COVER) -> RigidBody:
        """A capsule ``length`` long end to end and ``radius`` thick, along the body's x
        axis, its reference point at the centre (so the rod is symmetric end for end).

        Spheres of radius ``cover * radius`` sit on the axis from ``-(length/2 - radius)``
        to ``+(length/2 - radius)``, spaced so their union covers the cylinder between
        them (a sphere of radius ``R`` covers a cylinder of radius ``r`` over a length
        ``2 sqrt(R^2 - r^2)``); the end spheres cover the caps. A free set of spheres
        means a free capsule.
        """
        if not (length > 2 * radius > 0 and math.isfinite(length)):
            raise CprmInputError(f"robot rod: need length > 2 radius > 0, got length {length} and radius {radius}")
        if not cover > 1:
            raise CprmInputError(f"robot rod: cover must exceed 1 (spheres wider than the rod), got {cover}")
        big = cover * radius
        reach = 2 * math.sqrt(big * big - radius * radius)
        half = length / 2 - radius  # the capsule's segment runs over [-half, half]
        count = int(math.ceil(2 * half / reach - 1e-9)) + 1
        xs = np.linspace(-half, half, count)
        centers = np.column_stack([xs, np.zeros_like(xs), np.zeros_like(xs)])
        return cls(centers, np.full(count, big), "rod", axis_half_length=half, capsule_radius=radius)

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
        return pos[:, None, :] + np.matmul(rot, self.centers.T).transpose(0, 2, 1)

    def radius_groups(self) -> list[tuple[float, np.ndarray]]:
        """Ball indices grouped by radius, so each group is one world query."""
        radii = np.unique(self.radii)
        return [(float(r), np.flatnonzero(self.radii == r)) for r in radii]

    def to_dict(self) -> dict:
        out = {"name": self.name, "centers": self.centers.tolist(), "radii": self.radii.tolist()}
        if self.outline is not None:
            out["outline"] = self.outline.tolist()
        if self.axis_half_length is not None:
            out["capsule"] = {"half_length": self.axis_half_length, "radius": self.capsule_radius}
        return out

    def world_axes(self, space: StateSpace, states: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The ends of the capsule's segment placed at each state, two ``float[N, 3]``
        (rods; plots draw them, tests check paths against the capsule)."""
        if self.axis_half_length is None:
            raise CprmInputError(f"robot {self.name} has no capsule axis")
        rot = space.rotation_matrices(states)
        if rot is None or rot.shape[-1] != 3:
            raise CprmInputError(f"robot {self.name} needs an SE(3) space, got {space.name}")
        ends = np.array([[-self.axis_half_length, 0.0, 0.0], [self.axis_half_length, 0.0, 0.0]])
        placed = space.position(states)[:, None, :] + np.einsum("nij,vj->nvi", rot, ends)
        return placed[:, 0], placed[:, 1]

    def world_outlines(self, space: StateSpace, states: FloatArray) -> FloatArray:
        """The outline placed at each state, ``float[N, V, 2]`` (2D bodies with one)."""
        if self.outline is None:
            raise CprmInputError(f"robot {self.name} has no outline")
        pos = space.position(states)
        rot = space.rotation_matrices(states)
        if rot is None:
            return pos[:, None, :] + self.outline[None]
        return pos[:, None, :] + np.einsum("nij,vj->nvi", rot, self.outline)


def robot_for(space: StateSpace, body: RigidBody | None = None) -> RigidBody:
    """``body`` checked against the space, or the point robot when none is given."""
    if body is None:
        return RigidBody.point(space.workspace_dim)
    if body.dim != space.workspace_dim:
        raise CprmInputError(f"robot {body.name} is {body.dim}D but the {space.name} workspace is {space.workspace_dim}D")
    return body



def robot_setup(name: str, bounds: FloatArray) -> tuple[StateSpace, RigidBody | None]:
    """The state space and body of the robot called ``name`` in a world with ``bounds``.

    A rigid body's rotation weight is its lever arm (the farthest ball centre from the
    reference point), so a unit of the metric moves no body point much more than a unit
    of length.
    """
    if name == "point":
        return BoxSpace(bounds), None
    if name == "l-shape":
        body = RigidBody.l_shape()
        if bounds.shape[0] != 2:
            raise CprmInputError(f"robot l-shape moves in the plane, but the world is {bounds.shape[0]}D")
        return SE2Space(bounds, rotation_weight=round(body.bounding_radius, 3)), body
    if name == "rod":
        body = RigidBody.rod()
        if bounds.shape[0] != 3:
            raise CprmInputError(f"robot rod moves in 3D (SE(3)), but the world is {bounds.shape[0]}D")
        return SE3Space(bounds, rotation_weight=round(body.bounding_radius, 3)), body
    raise CprmInputError(f"unknown robot {name!r}; known: {', '.join(ROBOTS)}", field="robot")
