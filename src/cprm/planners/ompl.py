"""OMPL's PRM and PRM* as baselines, checking states with cprm's own checker.

The point is a like-for-like comparison: OMPL plans in the same space, with the same
validity test (``CollisionChecker.is_valid`` as its Python callback, sweep margin
included) and the same motion-check spacing, so differences in time and success come
from the planners, not from the collision model. Needs the ``ompl`` extra
(``pip install -e .[ompl]``); this module imports without it and raises
:class:`~cprm.errors.CprmInputError` with that hint when a planner is created.

Matching cprm
-------------
* Spaces: a box is ``RealVectorStateSpace``; SE(2) and SE(3) are OMPL's compound
  spaces with the rotation weighted so that OMPL's metric is ``|dp| + w * angle``
  (OMPL's SO(3) distance is half the rotation angle, hence weight ``2w``). That is an
  L1 combination where cprm's is L2 (see :mod:`cprm.spaces`): neighbour search and
  OMPL's own path length differ by at most sqrt(2); reported costs always use cprm's
  metric.
* Motions: where cprm's checker tests segments exactly (a point robot among boxes,
  ``sweep="exact"``), OMPL gets the same test as its motion validator, a Python
  ``MotionValidator`` calling :meth:`CollisionChecker.motion_is_valid`. Elsewhere
  OMPL's ``DiscreteMotionValidator`` splits a motion into ``ceil(d / s)`` segments per
  subspace, with ``s`` the validity-checking resolution times that subspace's extent.
  Setting the resolution to ``resolution / space.extent()`` keeps consecutive checked
  states at most ``resolution`` apart in cprm's metric (exactly cprm's split for a
  box), so cprm's conservative sweep margin covers every motion OMPL accepts. A
  ``resolution`` override coarser than the checker's voids that.
* Stopping: the path-length objective gets an infinite cost threshold, so PRM and PRM*
  return at their first exact solution instead of optimising until the time limit.
  Paths are not simplified; an approximate solution counts as a failure.

Seeding
-------
``ou.RNG.setSeed`` reseeds OMPL's process-wide seed generator, from which every new
sampler takes its seed. After the first call OMPL 2.0.1 logs "Random number generation
already started ... will not lead to deterministic sampling", yet planners created
afterwards do draw the same samples (checked for PRM and PRM*), so each
:meth:`OMPLPlanner.plan`, with its fresh planner, seeds first and silences that message.
This makes only the start of a query repeatable: PRM alternates growing its roadmap by
uniform sampling and expanding it by random-bounce walks in timed slices (0.4 s and
0.2 s in OMPL's sources) and looks for a solution in a second thread, so after the
first slice the samples, milestone counts, paths and times depend on the clock and on
machine load, seed or not. A build that ignored later ``setSeed`` calls would honour
only a process's first seed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from types import ModuleType
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.spaces import BoxSpace, FloatArray, SE2Space, SE3Space

#: The hint shown wherever OMPL is needed but missing.
OMPL_MISSING = "OMPL planners need the ompl extra: install with pip install -e .[ompl] (ompl==2.0.1)"

#: ``PlannerStatus`` names by value (OMPL 2.0.1's ``asString`` calls the last two "Unknown status").
STATUS_NAMES = (
    "Unknown status",
    "Invalid start",
    "Invalid goal",
    "Unrecognized goal type",
    "Timeout",
    "Approximate solution",
    "Exact solution",
    "Crash",
    "Abort",
    "Infeasible",
)
EXACT_SOLUTION = STATUS_NAMES.index("Exact solution")


@lru_cache(maxsize=1)
def _modules() -> tuple[ModuleType, ModuleType, ModuleType] | None:
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError:
        return None
    return ob, og, ou


def ompl_available() -> bool:
    """Whether the ``ompl`` Python bindings import."""
    return _modules() is not None


def require_ompl() -> tuple[ModuleType, ModuleType, ModuleType]:
    """``(ompl.base, ompl.geometric, ompl.util)``, or a :class:`CprmInputError` saying how to install them."""
    mods = _modules()
    if mods is None:
        raise CprmInputError(OMPL_MISSING)
    return mods


@dataclass
class OMPLConfig:
    """An OMPL roadmap planner run to its first exact solution or the time limit.

    >>> OMPLConfig("prmstar", time_limit=2.0).planner
    'prmstar'
    >>> OMPLConfig("rrt")
    Traceback (most recent call last):
    ...
    cprm.errors.CprmInputError: OMPL planner must be 'prm' or 'prmstar', got 'rrt'
    """

    planner: Literal["prm", "prmstar"] = "prmstar"
    #: Wall-clock budget of one ``solve`` in seconds.
    time_limit: float = 1.0
    #: Seed for OMPL's RNG before each query (>= 1: OMPL replaces 0 by 1); ``None``
    #: leaves OMPL's own per-process random seed.
    seed: int | None = 1
    #: Motion-check spacing in cprm's metric; ``None`` = the checker's resolution.
    resolution: float | None = None

    def __post_init__(self) -> None:
        if self.planner not in ("prm", "prmstar"):
            raise CprmInputError(f"OMPL planner must be 'prm' or 'prmstar', got {self.planner!r}")
        if isinstance(self.time_limit, bool) or not isinstance(self.time_limit, (int, float)) or not (
            self.time_limit > 0 and math.isfinite(self.time_limit)
        ):
            raise CprmInputError(f"OMPL time_limit must be a positive number of seconds, got {self.time_limit!r}")
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or not 1 <= self.seed < 2**32
        ):
            raise CprmInputError(f"OMPL seed must be an integer in [1, 2^32) or None, got {self.seed!r}")
        if self.resolution is not None and (
            isinstance(self.resolution, bool)
            or not isinstance(self.resolution, (int, float))
            or not (self.resolution > 0 and math.isfinite(self.resolution))
        ):
            raise CprmInputError(f"OMPL resolution must be a positive number, got {self.resolution!r}")


@dataclass
class OMPLResult:
    """OMPL's answer to one query, in cprm's terms."""

    planner: str
    success: bool
    #: Path length in cprm's metric (``inf`` on failure).
    cost: float
    #: States ``float[K, D]`` from start to goal (``K = 0`` on failure).
    path: FloatArray
    #: Wall time of ``solve``: until the first exact solution or the time limit.
    time_s: float
    #: ``setup`` (space, planner), ``solve`` (= ``time_s``), ``total`` (all of ``plan``).
    timings: dict[str, float]
    #: OMPL's ``PlannerStatus`` name.
    status: str
    #: Roadmap milestones (start and goal included) and undirected edges when ``solve`` returned.
    vertices: int
    edges: int
    #: This query's checks: ``states_checked`` (validity callbacks), ``motions_checked``
    #: and ``motions_invalid`` (OMPL's motion validator).
    collision_stats: dict[str, int]

    def to_json(self) -> dict[str, Any]:
        """JSON-ready data (``cost`` is ``null`` on failure)."""
        return {
            "planner": self.planner,
            "success": self.success,
            "cost": self.cost if math.isfinite(self.cost) else None,
            "path": self.path.tolist(),
            "time_s": self.time_s,
            "timings": self.timings,
            "status": self.status,
            "vertices": self.vertices,
            "edges": self.edges,
            "collision": self.collision_stats,
        }

    def to_run(self) -> dict[str, Any]:
        """One run for :func:`cprm.ompl_log.write_ompl_log`, under OMPL's property names."""
        return {
            "time": self.time_s,
            "solved": self.success,
            "status": STATUS_NAMES.index(self.status),
            "solution length": self.cost if self.success else None,
            "solution segments": len(self.path) - 1 if self.success else None,
            "milestone count": self.vertices,
            "edge count": self.edges,
        }


class OMPLPlanner:
    """OMPL ``PRM`` or ``PRMstar`` with ``checker`` as its validity test; a fresh planner per query."""

    def __init__(self, checker: CollisionChecker, config: OMPLConfig | None = None):
        self.ob, self.og, self.ou = require_ompl()
        if not isinstance(checker.space, (BoxSpace, SE2Space, SE3Space)):
            raise CprmInputError(f"OMPL planners support box, SE2 and SE3 spaces, not {checker.space.name}")
        self.checker = checker
        self.config = config or OMPLConfig()
        self.name = f"ompl-{self.config.planner}"
        self.resolution = float(self.config.resolution or checker.resolution)

    # -- state conversion ------------------------------------------------------------
    def _space(self) -> Any:
        """OMPL's version of ``checker.space``, bounds and rotation weight included."""
        ob, space = self.ob, self.checker.space
        lo, hi = space.bounds[:, 0], space.bounds[:, 1]
        bounds = ob.RealVectorBounds(len(lo))
        for i, (a, b) in enumerate(zip(lo, hi)):
            bounds.setLow(i, float(a))
            bounds.setHigh(i, float(b))
        if isinstance(space, BoxSpace):
            out = ob.RealVectorStateSpace(space.dim)
        elif isinstance(space, SE2Space):
            out = ob.SE2StateSpace()
            out.setSubspaceWeight(1, space.rotation_weight)
        else:
            assert isinstance(space, SE3Space)
            out = ob.SE3StateSpace()
            out.setSubspaceWeight(1, 2.0 * space.rotation_weight)
        out.setBounds(bounds)
        return out

    def _reader(self) -> Callable[[Any], tuple[float, ...]]:
        """OMPL state -> cprm state tuple (the hot path of every validity callback)."""
        space = self.checker.space
        if isinstance(space, SE2Space):
            return lambda s: (s.getX(), s.getY(), s.getYaw())
        if isinstance(space, SE3Space):

            def se3(s: Any) -> tuple[float, ...]:
                r = s.rotation()
                return (s.getX(), s.getY(), s.getZ(), r.w, r.x, r.y, r.z)

            return se3
        if space.dim == 2:
            return lambda s: (s[0], s[1])
        if space.dim == 3:
            return lambda s: (s[0], s[1], s[2])
        dims = range(space.dim)
        return lambda s: tuple(s[i] for i in dims)

    def _write(self, target: Any, x: FloatArray) -> None:
        space = self.checker.space
        if isinstance(space, SE2Space):
            target.setXY(float(x[0]), float(x[1]))
            target.setYaw(float(x[2]))
        elif isinstance(space, SE3Space):
            target.setXYZ(float(x[0]), float(x[1]), float(x[2]))
            r = target.rotation()
            r.w, r.x, r.y, r.z = (float(v) for v in x[3:7])
        else:
            for i, v in enumerate(x):
                target[i] = float(v)

    def _exact_motions(self, si: Any, read: Callable[[Any], tuple[float, ...]]) -> Any:
        """Install cprm's exact segment test as OMPL's motion validator; returns it (OMPL
        holds a reference, and so must we, for as long as the planner runs)."""
        motion_is_valid = self.checker.motion_is_valid

        class ExactMotionValidator(self.ob.MotionValidator):  # type: ignore[name-defined]
            def checkMotion(self, s1: Any, s2: Any, *last_valid: Any) -> bool:  # noqa: N802 - OMPL's name
                return motion_is_valid(read(s1), read(s2))

        validator = ExactMotionValidator(si)
        si.setMotionValidator(validator)
        return validator

    # -- planning --------------------------------------------------------------------
    @contextmanager
    def _quiet(self, minimum: Any) -> Iterator[None]:
        """Raise OMPL's process-wide log level to at least ``minimum`` for a while."""
        ou = self.ou
        level = ou.getLogLevel()
        if level.value < minimum.value:
            ou.setLogLevel(minimum)
        try:
            yield
        finally:
            ou.setLogLevel(level)

    def plan(self, start: ArrayLike, goal: ArrayLike) -> OMPLResult:
        """Answer one query with a fresh OMPL planner."""
        ob, og = self.ob, self.og
        t0 = time.perf_counter()
        start = self.checker.check_free(start, "start")
        goal = self.checker.check_free(goal, "goal")
        if self.config.seed is not None:
            with self._quiet(self.ou.LOG_NONE):  # the spurious "already started" error (module docs)
                self.ou.RNG.setSeed(int(self.config.seed))
        space = self._space()
        ss = og.SimpleSetup(space)
        read, is_valid = self._reader(), self.checker.is_valid
        ss.setStateValidityChecker(lambda s: is_valid(read(s)))
        s, g = space.allocState(), space.allocState()
        self._write(s, start)
        self._write(g, goal)
        ss.setStartAndGoalStates(s, g)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(self.resolution / self.checker.space.extent())
        exact = self._exact_motions(si, read) if self.checker.sweep == "exact" else None
        objective = ob.PathLengthOptimizationObjective(si)
        objective.setCostThreshold(objective.infiniteCost())
        ss.setOptimizationObjective(objective)
        planner = (og.PRMstar if self.config.planner == "prmstar" else og.PRM)(si)
        ss.setPlanner(planner)
        ss.setup()
        checked0 = self.checker.stats.states_checked
        motions0, invalid0 = self.checker.stats.motions_checked, self.checker.stats.motions_invalid
        with self._quiet(self.ou.LOG_WARN):  # no per-query "Info: PRM: Created n states"
            t1 = time.perf_counter()
            status = ss.solve(float(self.config.time_limit))
            t2 = time.perf_counter()
        code = status.getStatus().value
        success = code == EXACT_SOLUTION and ss.haveExactSolutionPath()
        path = np.zeros((0, self.checker.space.dim))
        cost = math.inf
        if success:
            sol = ss.getSolutionPath()
            path = self.checker.space.normalize(np.array([read(sol.getState(i)) for i in range(sol.getStateCount())]))
            cost = float(self.checker.space.distance(path[:-1], path[1:]).sum())
        if exact is not None:
            motions = self.checker.stats.motions_checked - motions0
            invalid = self.checker.stats.motions_invalid - invalid0
        else:
            mv = si.getMotionValidator()
            motions, invalid = mv.getCheckedMotionCount(), mv.getInvalidMotionCount()
        stats = {"states_checked": self.checker.stats.states_checked - checked0, "motions_checked": motions,
                 "motions_invalid": invalid}
        timings = {"setup": t1 - t0, "solve": t2 - t1, "total": time.perf_counter() - t0}
        return OMPLResult(
            self.name, success, cost, path, t2 - t1, timings, STATUS_NAMES[code],
            planner.milestoneCount(), planner.edgeCount(), stats,
        )
