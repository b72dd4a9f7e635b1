"""Batched collision checking of states and straight-line motions.

``check_states(X) -> bool[N]`` and ``check_motions(A, B) -> bool[M]`` return ``True``
for *valid* (collision-free, in-bounds) states and motions.

How motions are checked (``CollisionConfig.sweep``)
---------------------------------------------------
``exact`` (the default for a point robot among boxes)
    The slab method tests each segment against every box exactly
    (:meth:`BoxWorld.segments_collide`): no discretization, so an accepted motion is
    free along its whole length by construction, and states need no clearance.
``conservative`` (the default everywhere else)
    Checked states along a motion are at most ``resolution`` apart, and each must have
    a clearance of ``resolution / 2`` times the body's Lipschitz bound, so the balls
    around them cover the whole motion: an accepted motion is free along its whole
    length. Among occupancy grids, a robot that does not rotate steps along each motion
    by the distance field's certified clearance (sphere tracing), which takes far fewer
    checks than a fixed step in open space and falls back to ``resolution`` steps near
    obstacles (see :meth:`CollisionChecker._trace_motions`).
    Among walls, an SE(2) motion is first tested exactly along the straight segment its
    reference point sweeps, with the largest disc about that point inside the body: a
    segment that comes that close to a wall means a collision, so most long motions
    that cross a wall are rejected by one test per wall before any pose is placed.
    This changes no answer, only the cost. The poses left are then stepped by
    clearance as on grids: the world's clearance field bounds every disc's distance to
    the walls from below, and a pose that far from them certifies the stretch of
    motion around it that moves no disc farther (the body's Lipschitz bound), so open
    regions take a few long steps; near walls it falls back to ``resolution`` steps
    with the sweep margin. ``CollisionConfig.trace = False`` keeps fixed steps
    everywhere (the same guarantee; answers may differ only where a motion is within a
    margin of a wall, as two step placements differ).
``discrete``
    Bare states every ``resolution``, as OMPL's ``DiscreteMotionValidator`` (may clip
    obstacle corners thinner than a step).

Fixed-step order (a "raked" bisection)
--------------------------------------
A motion of length ``L`` is split into ``n = max(1, ceil(L / resolution))`` equal
segments and its ``n - 1`` interior states are checked (the endpoints too unless the
caller vouches for them, ``endpoints_valid=True``, as a roadmap does for its nodes: a
promise that they pass :meth:`CollisionChecker.check_states`, margin included).
Motions are bucketed by segment count and each bucket advances as one dense
``[motions, states]`` array, in rounds. Round 0 checks the midpoint and every
``rake``-th state on either side of it (the rake); each later round halves the spacing
(``rake = 8``: offsets 4, then 2 and 6, then the odd ones), which is bisection applied
to every tooth of the rake. A motion leaves its bucket as soon as a state fails, so an
obstacle wider than ``rake * resolution`` is found in round 0. Buckets are exact up to
16 segments and powers of two above, so padding costs at most 2x on long motions and
nothing on short ones (VAMP's rake, in numpy).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cprm.errors import CprmInputError
from cprm.robots import RigidBody, robot_for, robot_setup
from cprm.spaces import BoxSpace, FloatArray, SE2Space, SE3Space, StateSpace, format_state
from cprm.worlds.base import World
from cprm.worlds.box import BoxWorld
from cprm.worlds.grid import GridWorld
from cprm.worlds.walls import WallWorld

BoolArray = NDArray[np.bool_]
#: The default resolution as a fraction of the world's longest side.
DEFAULT_RESOLUTION_FRACTION = 0.005
#: A motion across the whole space may be split into at most this many states.
MAX_STATES_PER_MOTION = 1_000_000
SWEEPS = ("auto", "exact", "conservative", "discrete")


@dataclass
class CollisionConfig:
    """How motions are checked."""

    #: Largest metric distance between consecutive checked states along a motion;
    #: ``None`` = ``DEFAULT_RESOLUTION_FRACTION`` of the world's longest side (0.005 in
    #: the unit square, 0.1 m on a 20 m map).
    resolution: float | None = None
    #: Spacing, in states, of the first round's rake (a power of two); each later
    #: round halves it.
    rake: int = 8
    #: ``"auto"`` (``exact`` where the world has an exact segment test for the robot,
    #: else ``conservative``), ``"exact"``, ``"conservative"`` or ``"discrete"``: see
    #: the module docstring.
    sweep: str = "auto"
    #: Conservative sweeps step by the world's certified clearance where it has one
    #: (grids for a ball that does not rotate, walls for SE(2) bodies); ``False``: fixed
    #: steps of ``resolution`` everywhere (the same guarantee, for comparison).
    trace: bool = True

    def __post_init__(self) -> None:
        if self.resolution is not None and not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise CprmInputError(f"resolution must be a positive number, got {self.resolution}", field="resolution")
        if self.rake < 1 or self.rake & (self.rake - 1):
            raise CprmInputError(f"collision rake must be a power of two, got {self.rake}")
        if self.sweep not in SWEEPS:
            raise CprmInputError(f"sweep must be one of {', '.join(SWEEPS)}, got {self.sweep!r}", field="sweep")


@dataclass
class CollisionStats:
    """Counters, in the spirit of OMPL's valid/invalid segment counts."""

    states_checked: int = 0
    motions_checked: int = 0
    #: States checked along motions (fixed steps and sphere-tracing steps).
    motion_states_checked: int = 0
    motions_invalid: int = 0
    #: Exact segment tests: against boxes (one per motion in ``exact`` mode), or of an
    #: SE(2) body's reference segment against walls (one per motion before the sweep).
    segment_tests: int = 0

    def reset(self) -> None:
        for name in self.__dataclass_fields__:
            setattr(self, name, 0)

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


def rake_levels(rake: int) -> NDArray[np.intp]:
    """Round of each phase ``p = (j - mid) mod rake``: 0 for the rake itself (p = 0),
    then one level per halving of the spacing (``rake = 8``: p = 4, then 2 and 6, then odd)."""
    bits = rake.bit_length() - 1
    trailing = np.array([(p & -p).bit_length() - 1 if p else bits for p in range(rake)])
    return bits - trailing


@functools.lru_cache(maxsize=256)
def bisection_rounds(width: int, rake: int) -> list[NDArray[np.intp]]:
    """Interior slots ``1..width-1`` grouped into the raked-bisection rounds.

    Shared by every checker, so a benchmark's first planner does not pay for them.
    """
    slots = np.arange(1, width)
    level = rake_levels(rake)[(slots - width // 2) % rake]
    return [slots[level == v] for v in np.unique(level)]


def extreme_discs(centers: FloatArray) -> FloatArray:
    """Body-frame centres ``[K, 2]`` of the discs farthest along each body axis (+x, -x,
    +y, -y), without repeats, keeping those at least half as far from the reference
    point as the farthest disc: the ones whose swept chords
    :meth:`CollisionChecker.check_motions` tests before placing poses."""
    reach = np.linalg.norm(centers, axis=1)
    picks = {int(np.argmax(sign * centers[:, axis])) for axis in (0, 1) for sign in (1.0, -1.0)}
    keep = sorted(k for k in picks if reach[k] >= 0.5 * reach.max() and reach[k] > 0)
    return centers[keep].astype(np.float64)


class CollisionChecker:
    """Checks states and motions of ``robot`` (default: a point) in ``world`` over ``space``."""

    def __init__(self, world: World, space: StateSpace, robot: RigidBody | None = None,
                 config: CollisionConfig | None = None):
        self.world = world
        self.space = space
        self.robot: RigidBody = robot_for(space, robot)
        self.stats = CollisionStats()
        if self.space.workspace_dim != self.world.dim:
            raise CprmInputError(
                f"the {self.space.name} space is {self.space.workspace_dim}D but the world is {self.world.dim}D"
            )
        self._groups = self.robot.radius_groups()
        config = config or CollisionConfig()
        sides = self.world.bounds[:, 1] - self.world.bounds[:, 0]
        #: Largest distance between consecutive checked states of a motion (the config's,
        #: or its default fraction of the world's longest side).
        self.resolution: float = (
            config.resolution if config.resolution is not None else DEFAULT_RESOLUTION_FRACTION * float(sides.max())
        )
        #: The sweep actually used (``auto`` resolved).
        self.sweep = self._resolve_sweep(config.sweep)
        self.config = dataclasses.replace(config, resolution=self.resolution, sweep=self.sweep)
        longest = self.space.extent()
        if longest / self.resolution > MAX_STATES_PER_MOTION:
            raise CprmInputError(
                f"collision resolution {self.resolution:g} is too fine for a space of extent {longest:g}: "
                f"a motion across it would need more than {MAX_STATES_PER_MOTION:,} checked states",
                field="resolution",
            )
        #: Clearance every valid state must have (0 for discrete checking): checked
        #: states along a motion are at most ``resolution`` apart, so every point of it
        #: lies within half of that, times the body's Lipschitz bound, of one of them.
        #: How far a ball centre moves per unit of the metric, at most.
        self._lipschitz = self.space.workspace_lipschitz(self.robot.bounding_radius)
        #: Each ball's distance from the reference point: the clearance steps bound how
        #: fast it moves on each motion from it.
        self._levers = np.linalg.norm(self.robot.centers, axis=1)
        self.sweep_margin = 0.0
        if self.sweep == "conservative":
            self.sweep_margin = 0.5 * self.resolution * self._lipschitz
        #: Sphere tracing applies to a ball robot that does not rotate, on a grid.
        #: Equal discs in SE(2) among walls: one compiled pass per batch of poses.
        self._planar = (isinstance(self.world, WallWorld) and isinstance(self.space, SE2Space)
                        and len(self._groups) == 1)
        #: Equal balls in SE(3) among a few boxes: poses placed and tested (and motions
        #: interpolated) in one compiled pass.
        self._rigid3 = (isinstance(self.world, BoxWorld) and isinstance(self.space, SE3Space)
                        and len(self._groups) == 1 and self.world.n_boxes <= self.world.direct_test_max_boxes)
        #: Radius of the largest disc about the body's reference point inside one of its
        #: discs. That point moves along a straight segment (SE(2) interpolates x and y
        #: linearly), so a motion whose segment passes within this radius of a wall
        #: collides: one exact segment test rejects it before any pose is placed.
        self._reference_disc = 0.0
        #: Body offsets of the discs whose swept chords are tested too: the farthest along
        #: each body axis, where they reach at least half as far as the farthest disc
        #: (discs nearer the reference point add little to its segment's test). For the
        #: L, its two arm tips. Only motions of at least twice the body's reach have them
        #: tested: shorter ones cost the clearance steps a few poses, fewer than the chords.
        self._chord_discs = np.zeros((0, 2))
        self._chords_from = 0.0
        if self._planar and self.sweep != "discrete":
            inner = float(np.max(self.robot.radii - np.linalg.norm(self.robot.centers, axis=1)))
            self._reference_disc = max(inner, 0.0) * (1 - 1e-9)  # never rejects what the sweep would accept
            self._chord_discs = extreme_discs(self.robot.centers)
            self._chords_from = 2.0 * self.robot.bounding_radius
        self._traced = (self.sweep == "conservative" and config.trace and isinstance(self.world, GridWorld)
                        and len(self.robot.radii) == 1 and not np.any(self.robot.centers)
                        and self.space.dim == self.space.workspace_dim)
        #: SE(2) among walls steps along motions by the clearance field's bound.
        self._planar_traced = self._planar and self.sweep == "conservative" and config.trace

    def _resolve_sweep(self, sweep: str) -> str:
        exact_ok = isinstance(self.world, BoxWorld) and self.robot.is_point and isinstance(self.space, BoxSpace)
        if sweep == "auto":
            return "exact" if exact_ok else "conservative"
        if sweep == "exact" and not exact_ok:
            raise CprmInputError("sweep 'exact' needs a point robot among boxes; use 'conservative' here", field="sweep")
        return sweep

    @property
    def _has_pretests(self) -> bool:
        """Whether SE(2) motions get the segment tests of :meth:`surely_collide`."""
        return self._reference_disc > 0 or len(self._chord_discs) > 0

    @property
    def reference_disc(self) -> float:
        """Radius of the segment pre-test of SE(2) motions among walls (0: none)."""
        return self._reference_disc

    @classmethod
    def point_robot(cls, world: World, config: CollisionConfig | None = None) -> CollisionChecker:
        """A point robot in the box space spanned by the world's bounds."""
        return cls(world, BoxSpace(world.bounds), None, config or CollisionConfig())

    @classmethod
    def for_robot(cls, world: World, robot: str, config: CollisionConfig | None = None) -> CollisionChecker:
        """The robot called ``robot`` (:data:`cprm.robots.ROBOTS`) in its space over the world."""
        space, body = robot_setup(robot, world.bounds)
        return cls(world, space, body, config or CollisionConfig())

    def prepare(self) -> None:
        """Build the world's lazy collision structures for this robot's balls now."""
        self.world.prepare([radius + self.sweep_margin for radius, _ in self._groups])
        if self._planar_traced:
            assert isinstance(self.world, WallWorld)
            self.world.clearance_field()

    # -- states --------------------------------------------------------------------
    def _valid(self, states: FloatArray, margin: float | None = None) -> BoolArray:
        """Validity with every ball grown by ``margin`` (default: the sweep margin), uncounted."""
        margin = self.sweep_margin if margin is None else margin
        if self.robot.is_point:
            return ~self.world.spheres_collide(self.space.position(states), margin)
        if self._planar:
            assert isinstance(self.world, WallWorld)
            return ~self.world.planar_bodies_collide(states, self.robot.centers, float(self.robot.radii[0]) + margin)
        if self._rigid3:
            assert isinstance(self.world, BoxWorld)
            return ~self.world.rigid_bodies_collide(states, self.robot.centers, float(self.robot.radii[0]) + margin)
        centers = self.robot.world_centers(self.space, states)
        hit = np.zeros(states.shape[0], dtype=bool)
        for radius, idx in self._groups:
            sub = centers[:, idx, :]
            grown = radius + margin
            hit |= self.world.spheres_collide(sub.reshape(-1, sub.shape[-1]), grown).reshape(sub.shape[:2]).any(axis=1)
        return ~hit

    def check_states(self, states: ArrayLike) -> BoolArray:
        """``True`` where a state is collision-free, inside the bounds, and (for
        conservative sweeps) at least ``sweep_margin`` from every obstacle."""
        x = np.asarray(states, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.space.dim:
            raise CprmInputError(f"states must be an array [N, {self.space.dim}], got shape {x.shape}")
        self.stats.states_checked += x.shape[0]
        return self._valid(x)

    def clearance(self, states: ArrayLike, cap: float) -> FloatArray:
        """How far each state's balls (grown by the sweep margin) are from touching an
        obstacle or a bound, ``min(clearance, cap)``: positive exactly where
        :meth:`check_states` passes, up to the world's distance bound (exact among
        walls, a lower bound on grids). Uncounted: it ranks states, it checks none."""
        x = np.asarray(states, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.space.dim:
            raise CprmInputError(f"states must be an array [N, {self.space.dim}], got shape {x.shape}")
        if self._planar:
            assert isinstance(self.world, WallWorld)
            return self.world.planar_bodies_clearance(x, self.robot.centers,
                                                      float(self.robot.radii[0]) + self.sweep_margin, cap)
        free_radius = getattr(self.world, "free_radius", None)
        if free_radius is None:
            raise CprmInputError(f"state clearance needs a world with a distance field (walls or a grid), "
                                 f"not a {type(self.world).__name__}")
        centers = self.robot.world_centers(self.space, x)
        free = free_radius(centers.reshape(-1, centers.shape[-1])).reshape(centers.shape[:2])
        return np.minimum((free - (self.robot.radii + self.sweep_margin)[None, :]).min(axis=1), cap)

    def is_valid(self, state: tuple[float, ...] | list[float] | FloatArray) -> bool:
        """One state, as fast as plain Python allows (for OMPL-style per-state callbacks).

        Same answer as ``check_states``; prefer the batched call wherever states come in
        batches.
        """
        self.stats.states_checked += 1
        if self.robot.is_point:
            return not self.world.ball_collides(tuple(state[: self.space.workspace_dim]), self.sweep_margin)
        return bool(self._valid(np.asarray(state, dtype=np.float64).reshape(1, -1))[0])

    def check_free(self, state: ArrayLike, what: str) -> FloatArray:
        """A user-given state (start, goal), normalised, or a clear error naming it."""
        x = self.space.check_state(state, what)[0]
        if not self.check_states(x[None])[0]:
            raise CprmInputError(self.describe_invalid(x, what))
        return x

    def describe_invalid(self, state: FloatArray, what: str) -> str:
        """Why a single state is invalid, for error messages."""
        where = format_state(state)
        if self.sweep_margin > 0 and self._valid(state[None], 0.0)[0]:
            return (
                f"{what} {where} is closer than {self.sweep_margin:.4g} (half the motion-check resolution) "
                f"to an obstacle; move it or use a finer resolution"
            )
        return f"{what} {where} is in collision"

    # -- motions -------------------------------------------------------------------
    def _rounds(self, width: int) -> list[NDArray[np.intp]]:
        return bisection_rounds(width, self.config.rake)

    def segment_counts(self, lengths: FloatArray) -> NDArray[np.intp]:
        """Number of equal segments motions of these lengths are split into."""
        return np.maximum(np.ceil(lengths / self.resolution).astype(np.intp), 1)

    def check_motions(
        self, a: ArrayLike, b: ArrayLike, endpoints_valid: bool = False, lengths: FloatArray | None = None
    ) -> BoolArray:
        """``True`` where the straight motion ``a[i] -> b[i]`` is collision-free.

        ``lengths`` may pass in ``space.distance(a, b)`` when the caller has it already.
        """
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        if a.shape != b.shape or a.ndim != 2 or a.shape[1] != self.space.dim:
            raise CprmInputError(f"motions need two arrays [M, {self.space.dim}] of equal shape, got {a.shape} and {b.shape}")
        m = a.shape[0]
        self.stats.motions_checked += m
        if endpoints_valid:
            alive = np.ones(m, dtype=bool)
        else:
            alive = self.check_states(a) & self.check_states(b)
        lengths = self.space.distance(a, b) if lengths is None else lengths
        if self.sweep == "exact":
            todo = np.flatnonzero(alive)
            self.stats.segment_tests += todo.size
            assert isinstance(self.world, BoxWorld)
            alive[todo] = ~self.world.segments_collide(a[todo], b[todo])
        elif self._traced:
            self._trace_motions(a, b, lengths, alive)
        else:
            if self._has_pretests:
                todo = np.flatnonzero(alive)
                self.stats.segment_tests += todo.size
                if todo.size == m:  # every motion: no copies (a build's links are many)
                    alive = ~self.surely_collide(a, b, lengths)
                else:
                    alive[todo] = ~self.surely_collide(a[todo], b[todo], lengths[todo])
            if self._planar_traced:
                self._trace_planar_motions(a, b, lengths, alive)
            else:
                self._raked_motions(a, b, lengths, alive)
        self.stats.motions_invalid += int(m - alive.sum())
        return alive

    def surely_collide(self, a: FloatArray, b: FloatArray, lengths: FloatArray) -> BoolArray:
        """``True`` where SE(2) motions among walls (of metric ``lengths``) are proved to
        collide by exact segment tests, before any pose is placed: the segment the
        reference point sweeps and, for motions of at least twice the body's reach, the
        chords of the arm tips' paths (``False`` everywhere for other checkers)."""
        if not isinstance(self.world, WallWorld) or not self._has_pretests:
            return np.zeros(len(a), dtype=bool)
        return self.world.planar_motions_surely_collide(a, b, lengths, self._reference_disc, self._chord_discs,
                                                        float(self.robot.radii[0]), self._chords_from)

    def motion_is_valid(self, a: tuple[float, ...], b: tuple[float, ...]) -> bool:
        """One motion between valid states, in plain Python where the sweep is ``exact``
        (for per-motion callers such as OMPL's motion validator)."""
        self.stats.motions_checked += 1
        if self.sweep == "exact":
            self.stats.segment_tests += 1
            assert isinstance(self.world, BoxWorld)
            ok = not self.world.segment_collides(a, b)
        else:
            ok = bool(self.check_motions(np.asarray([a]), np.asarray([b]), endpoints_valid=True)[0])
            self.stats.motions_checked -= 1  # counted once, above
            return ok
        self.stats.motions_invalid += not ok
        return ok

    def _trace_motions(self, a: FloatArray, b: FloatArray, lengths: FloatArray, alive: BoolArray) -> None:
        """Sphere tracing on a grid's distance field, all motions in lockstep.

        At each point the field gives a certified free radius ``s`` (the distance to the
        nearest blocked cell or bound, minus the robot's radius, never overestimated).
        With ``s >= resolution`` the motion advances by ``s``: the ball of radius ``s``
        around the point is free. Otherwise the point must pass the exact state test
        with the sweep margin and the motion advances by ``resolution``. Consecutive
        points are then always covered by their free balls, the same guarantee as the
        fixed-step conservative sweep, with far fewer steps away from obstacles.
        """
        assert isinstance(self.world, GridWorld)
        radius = float(self.robot.radii[0])
        idx = np.flatnonzero(alive & (lengths > 0))
        a_k, d_k, length = a[idx], (b[idx] - a[idx]), lengths[idx]
        direction = d_k / length[:, None]
        s = np.zeros(idx.size)  # arc length travelled
        while idx.size:
            p = a_k + direction * s[:, None]
            free = self.world.free_radius(p) - radius
            self.stats.motion_states_checked += idx.size
            near = free < self.resolution
            if near.any():
                ok = self._valid(p[near])
                bad = np.flatnonzero(near)[~ok]
                alive[idx[bad]] = False
            step = np.where(near, self.resolution, free)
            s = s + step
            keep = alive[idx] & (s < length)
            idx, a_k, direction, s, length = idx[keep], a_k[keep], direction[keep], s[keep], length[keep]

    def _trace_planar_motions(self, a: FloatArray, b: FloatArray, lengths: FloatArray, alive: BoolArray) -> None:
        """SE(2) motions among walls, stepped by clearance in one compiled pass (the
        grid tracing above, for a rotating body: see
        :func:`~cprm.worlds.wall_kernels.planar_motions_trace_walls`)."""
        assert isinstance(self.world, WallWorld)
        todo = np.flatnonzero(alive)
        if todo.size == 0:
            return
        hit, poses = self.world.planar_motions_trace(a[todo], b[todo], lengths[todo], self.robot.centers,
                                                     float(self.robot.radii[0]), self.sweep_margin,
                                                     self._levers)
        self.stats.motion_states_checked += poses
        alive[todo[hit]] = False

    def _raked_motions(self, a: FloatArray, b: FloatArray, lengths: FloatArray, alive: BoolArray) -> None:
        """Fixed steps of at most ``resolution``, in raked-bisection order (module docstring)."""
        segments = self.segment_counts(lengths)
        # Bucket motions by segment count: exactly up to 16 (all motions in a bucket then
        # share one t per slot), then by powers of two, padded at most 2x, with padded
        # slots clamped to t = 1, the endpoint, which is valid.
        todo = np.flatnonzero(alive & (segments > 1))
        width = segments[todo]
        long = width > 16
        width[long] = 1 << np.ceil(np.log2(width[long])).astype(np.intp)
        small = width.max(initial=0) < 2**15
        order = np.argsort(width.astype(np.int16) if small else width, kind="stable")  # int16 sorts by radix
        todo, width = todo[order], width[order]
        cuts = np.flatnonzero(np.diff(width)) + 1
        for idx, w in zip(np.split(todo, cuts), width[np.concatenate([[0], cuts])] if todo.size else []):
            w = int(w)
            a_k, b_k = a.take(idx, axis=0), b.take(idx, axis=0)
            inv = None if w <= 16 else 1.0 / segments.take(idx)
            for slots in self._rounds(w):
                t = slots[None, :] / w if inv is None else np.minimum(slots[None, :] * inv[:, None], 1.0)
                shape = (len(idx), len(slots))
                self.stats.motion_states_checked += shape[0] * shape[1]
                if self._rigid3:
                    assert isinstance(self.world, BoxWorld)
                    ok = ~self.world.rigid_motions_collide(a_k, b_k, np.broadcast_to(t, shape), self.robot.centers,
                                                           float(self.robot.radii[0]) + self.sweep_margin)
                elif self._planar:
                    assert isinstance(self.world, WallWorld)
                    ok = ~self.world.planar_motions_collide(a_k, b_k, t, self.robot.centers,
                                                            float(self.robot.radii[0]) + self.sweep_margin)
                else:
                    points = self.space.interpolate(a_k[:, None, :], b_k[:, None, :], t)
                    ok = np.asarray(self._valid(points.reshape(-1, points.shape[-1])).reshape(shape).all(axis=1))
                if not ok.all():
                    alive[idx[~ok]] = False
                    idx, a_k, b_k = idx[ok], a_k[ok], b_k[ok]
                    inv = None if inv is None else inv[ok]
                    if idx.size == 0:
                        break
