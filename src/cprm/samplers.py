"""Valid-state samplers (OMPL's ``ValidStateSampler`` slot).

Samplers draw candidate states in batches and keep the collision-free ones, so the
cost is a few vectorized ``check_states`` calls rather than one call per sample. The
acceptance rate they report estimates the free fraction of the space, which the PRM*
radius needs. The obstacle-biased samplers (Gaussian, bridge test, randomized bridge
builder) are the Hybrid PRM's components; they report their cost in state checks.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cprm.collision import BoolArray, CollisionChecker
from cprm.errors import CprmInputError
from cprm.spaces import FloatArray, SE2Space, SE3Space, StateSpace, wrap_angle


@dataclass
class SampleBatch:
    """Free states and how many candidates it took to find them."""

    states: FloatArray
    attempts: int
    #: Free candidates among the attempts (may exceed ``len(states)``: extras are cut).
    accepted: int

    @property
    def acceptance(self) -> float:
        """Estimated free fraction of the space."""
        return self.accepted / max(self.attempts, 1)


class UniformSampler:
    """Uniform rejection sampling of free states."""

    #: Give up after this many candidates per requested state (a world with no
    #: reachable free space must not hang the planner).
    max_attempts_per_state = 10_000

    def __init__(self, checker: CollisionChecker):
        self.checker = checker

    def sample(self, n: int, rng: np.random.Generator) -> SampleBatch:
        """Exactly ``n`` free states, drawn uniformly from the free space."""
        if n < 0:
            raise CprmInputError(f"number of samples must be >= 0, got {n}")
        space = self.checker.space
        found: list[FloatArray] = []
        have = attempts = 0
        acceptance = 1.0
        limit = self.max_attempts_per_state * max(n, 1)
        while have < n:
            want = n - have
            batch = int(min(max(1.2 * want / max(acceptance, 1e-3), 64), 4 * want + 10_000))
            cand = space.sample_uniform(batch, rng)
            ok = self.checker.check_states(cand)
            attempts += batch
            found.append(cand[ok])
            have += int(ok.sum())
            acceptance = max(have, 1) / attempts
            if attempts > limit:
                margin = self.checker.sweep_margin
                why = (f"; every state needs a clearance of {margin:g} (half the motion-check resolution), "
                       "so a finer resolution frees more space" if margin > 0 else "")
                raise CprmInputError(
                    f"found only {have} of {n} free states in {attempts} samples: the world has (almost) no free space{why}"
                )
        states = np.concatenate(found)[:n] if found else np.zeros((0, space.dim))
        return SampleBatch(states, attempts, have)


# -- obstacle-biased samplers (the Hybrid PRM's components) ----------------------------


@dataclass
class CostedBatch:
    """Free states and what finding them cost; Hybrid PRM divides a sampler's
    probability by its cost per sample, so the cost is counted in state checks."""

    states: FloatArray
    #: Draws made (Gaussian pairs, bridge attempts, uniform candidates).
    candidates: int
    #: ``check_states`` rows spent.
    checks: int

    @property
    def checks_per_sample(self) -> float:
        """Mean state checks per kept state (``inf`` when none was kept)."""
        return self.checks / len(self.states) if len(self.states) else math.inf


def gaussian_partners(space: StateSpace, q: FloatArray, sigma: float, rng: np.random.Generator) -> FloatArray:
    """One partner per state, ``~ N(q, sigma^2)`` isotropic in the space's metric.

    Positions move by ``sigma`` per axis; rotations by ``sigma / rotation_weight``
    radians per axis (the weight converts radians to length), so no direction of the
    manifold is favoured. Partners are not clipped to the bounds.
    """
    n = len(q)
    pos = space.position(q) + sigma * rng.standard_normal((n, space.workspace_dim))
    if isinstance(space, SE2Space):
        theta = q[:, 2] + (sigma / space.rotation_weight) * rng.standard_normal(n)
        return np.column_stack([pos, wrap_angle(theta)])
    if isinstance(space, SE3Space):
        # Right-multiply by exp(omega / 2), omega a Gaussian rotation vector: the
        # rotation between q and its partner is then |omega| radians.
        omega = (sigma / space.rotation_weight) * rng.standard_normal((n, 3))
        angle = np.linalg.norm(omega, axis=1)
        axis = omega / np.where(angle > 0, angle, 1.0)[:, None]
        dw, dv = np.cos(angle / 2), np.sin(angle / 2)[:, None] * axis
        w, v = q[:, 3], q[:, 4:7]
        quat = np.column_stack([w * dw - np.einsum("ij,ij->i", v, dv), w[:, None] * dv + dw[:, None] * v + np.cross(v, dv)])
        return np.column_stack([pos, quat / np.linalg.norm(quat, axis=1, keepdims=True)])
    return pos


class CostedSampler(ABC):
    """A sampler whose rounds are vectorized and whose cost is counted in state checks."""

    #: Give up after this many state checks per requested state.
    max_checks_per_state = 100_000

    def __init__(self, checker: CollisionChecker, sigma: float | None = None):
        space = checker.space
        self.checker = checker
        self.sigma = 0.1 * space.extent() if sigma is None else sigma
        if not (self.sigma > 0 and math.isfinite(self.sigma)):
            raise CprmInputError(f"sampler sigma must be a positive number, got {sigma}")

    @abstractmethod
    def draw(self, m: int, rng: np.random.Generator) -> CostedBatch:
        """One vectorized round of ``m`` candidates; keeps those that pass the test."""

    def sample(self, n: int, rng: np.random.Generator) -> CostedBatch:
        """Exactly ``n`` states (extras of the last round are cut; their cost is kept)."""
        if n < 0:
            raise CprmInputError(f"number of samples must be >= 0, got {n}")
        found: list[FloatArray] = []
        have = candidates = checks = 0
        while have < n:
            rate = have / candidates if candidates else 0.1
            got = self.draw(int(min(max(1.5 * (n - have) / max(rate, 1e-3), 256), 1 << 16)), rng)
            found.append(got.states)
            have += len(got.states)
            candidates += got.candidates
            checks += got.checks
            if have < n and checks > self.max_checks_per_state * n:
                raise CprmInputError(
                    f"{type(self).__name__} found only {have} of {n} states in {checks} state checks: "
                    "the world has (almost) no obstacle boundary it can find"
                )
        states = np.concatenate(found)[:n] if found else np.zeros((0, self.checker.space.dim))
        return CostedBatch(states, candidates, checks)

    def _in_bounds(self, q: FloatArray) -> BoolArray:
        bounds = self.checker.space.bounds
        pos = self.checker.space.position(q)
        return np.all((pos >= bounds[:, 0]) & (pos <= bounds[:, 1]), axis=1)

    def _bridges(self, q1: FloatArray, rng: np.random.Generator) -> tuple[FloatArray, NDArray[np.intp], int]:
        """Bridge test on colliding ``q1``: the free midpoints, the rows of ``q1`` they
        came from, and the state checks spent."""
        q2 = gaussian_partners(self.checker.space, q1, self.sigma, rng)
        rows = np.flatnonzero(self._in_bounds(q2))
        hit = ~self.checker.check_states(q2[rows])
        rows = rows[hit]
        mid = self.checker.space.interpolate(q1[rows], q2[rows], 0.5)
        free = self.checker.check_states(mid)
        return mid[free], rows[free], len(hit) + len(mid)


class GaussianSampler(CostedSampler):
    """Gaussian sampling (Boor et al. 1999): free states close to obstacles.

    ``q1 ~ U``, ``q2 ~ N(q1, sigma^2)`` (default ``sigma = 0.1 * space.extent()``); the
    free one is kept when exactly one of the pair is free. Partners outside the bounds
    are rejected, not clipped: the bounds count as obstacles for the checker, so
    clipping would pile partners onto the boundary and bias samples towards it.
    Each in-bounds pair costs two state checks.

    >>> import numpy as np
    >>> from cprm.worlds import generate_world
    >>> checker = CollisionChecker.point_robot(generate_world("narrow2d", 0))
    >>> batch = GaussianSampler(checker).sample(50, np.random.default_rng(0))
    >>> bool(checker.check_states(batch.states).all()), batch.checks_per_sample > 2
    (True, True)
    """

    def draw(self, m: int, rng: np.random.Generator) -> CostedBatch:
        space = self.checker.space
        q1 = space.sample_uniform(m, rng)
        q2 = gaussian_partners(space, q1, self.sigma, rng)
        inside = self._in_bounds(q2)
        q1, q2 = q1[inside], q2[inside]
        ok1, ok2 = self.checker.check_states(q1), self.checker.check_states(q2)
        one = ok1 != ok2
        states = np.where(ok1[one, None], q1[one], q2[one])
        return CostedBatch(states, m, 2 * len(q1))


class BridgeSampler(CostedSampler):
    """The bridge test (Hsu et al. 2003): free midpoints of colliding pairs, i.e. narrow passages.

    ``q1 ~ U`` in collision, ``q2 ~ N(q1, sigma^2)`` in collision (out-of-bounds
    partners are rejected, as in :class:`GaussianSampler`), and their midpoint
    (``space.interpolate(q1, q2, 0.5)``, so angles take the short way) free. Checks
    are staged: ``q2`` is checked only for colliding ``q1`` and the midpoint only for
    colliding pairs.

    >>> import numpy as np
    >>> from cprm.worlds import generate_world
    >>> checker = CollisionChecker.point_robot(generate_world("narrow2d", 0))
    >>> batch = BridgeSampler(checker).sample(20, np.random.default_rng(0))
    >>> bool(checker.check_states(batch.states).all())
    True
    """

    def draw(self, m: int, rng: np.random.Generator) -> CostedBatch:
        q1 = self.checker.space.sample_uniform(m, rng)
        hit = ~self.checker.check_states(q1)
        states, _, checks = self._bridges(q1[hit], rng)
        return CostedBatch(states, m, m + checks)


class RandomizedBridgeSampler(CostedSampler):
    """The randomized bridge builder: each draw is a bridge test with probability
    ``bridge_probability`` (default 1/2) and a uniform sample otherwise.

    Both branches start from a checked uniform ``q1``: a uniform draw keeps it when
    free, a bridge draw continues from it when it collides. So one round costs one
    check per draw plus the bridge tests' partner and midpoint checks.

    >>> import numpy as np
    >>> from cprm.worlds import generate_world
    >>> checker = CollisionChecker.point_robot(generate_world("narrow2d", 0))
    >>> batch = RandomizedBridgeSampler(checker).sample(20, np.random.default_rng(0))
    >>> bool(checker.check_states(batch.states).all())
    True
    """

    def __init__(self, checker: CollisionChecker, sigma: float | None = None, bridge_probability: float = 0.5):
        super().__init__(checker, sigma)
        if not 0.0 <= bridge_probability <= 1.0:
            raise CprmInputError(f"bridge_probability must lie in [0, 1], got {bridge_probability}")
        self.bridge_probability = bridge_probability

    def draw(self, m: int, rng: np.random.Generator) -> CostedBatch:
        q1 = self.checker.space.sample_uniform(m, rng)
        bridge = rng.random(m) < self.bridge_probability
        free = self.checker.check_states(q1)
        keep = np.flatnonzero(free & ~bridge)
        start = np.flatnonzero(~free & bridge)
        mids, rows, checks = self._bridges(q1[start], rng)
        # In draw order, so a prefix of the round mixes both branches fairly.
        order = np.argsort(np.concatenate([keep, start[rows]]))
        return CostedBatch(np.concatenate([q1[keep], mids])[order], m, m + checks)
