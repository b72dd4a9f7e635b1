"""Planners: sample a roadmap, connect it, answer queries, and time every phase.

Each planner is a triple in cuRobo's style: ``XConfig`` (a dataclass of documented
fields), ``X`` (``build`` a roadmap once, ``plan`` many queries) and ``PlanResult``
(the answer with its timings). Timings are ``time.perf_counter`` seconds for the
phases ``sample``, ``connect`` (roadmap edges plus start/goal links), ``search`` and
``total``, measured in-process.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.roadmap import Roadmap, RoadmapConfig, prm_star_k, prm_star_radius
from cprm.samplers import UniformSampler
from cprm.spaces import FloatArray


@dataclass
class PRMConfig:
    """A uniform PRM (PRM* radius or k-nearest)."""

    #: Number of roadmap samples.
    n: int = 1000
    #: Seed of the planner's ``numpy.random.Generator``.
    seed: int = 0
    roadmap: RoadmapConfig = field(default_factory=RoadmapConfig)
    #: How start and goal join the roadmap: within r_n, or to every visible node.
    query_connection: Literal["radius", "global"] = "radius"

    def __post_init__(self) -> None:
        if isinstance(self.roadmap, dict):
            self.roadmap = RoadmapConfig(**self.roadmap)
        if not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise CprmInputError(f"n must be an integer >= 1, got {self.n!r}")
        if self.query_connection not in ("radius", "global"):
            raise CprmInputError(f"query_connection must be 'radius' or 'global', got {self.query_connection!r}")


@dataclass
class BuildInfo:
    """What building a roadmap measured and chose."""

    radius: float
    k: int | None
    free_volume: float
    gamma_multiplier: float
    timings: dict[str, float]


@dataclass
class PlanResult:
    """A planner's answer to one query, with the roadmap it used."""

    planner: str
    success: bool
    cost: float
    path: FloatArray
    timings: dict[str, float]
    roadmap: Roadmap
    build: BuildInfo
    collision_stats: dict[str, int]

    def to_json(self) -> dict[str, Any]:
        """The result as JSON-ready data (``cost`` is ``null`` on failure)."""
        i, j, _ = self.roadmap.edges()
        return {
            "planner": self.planner,
            "success": self.success,
            "cost": self.cost if math.isfinite(self.cost) else None,
            "path": self.path.tolist(),
            "timings": self.timings,
            "radius": self.build.radius,
            "k": self.build.k,
            "gamma_multiplier": self.build.gamma_multiplier,
            "free_volume": self.build.free_volume,
            "collision": self.collision_stats,
            "roadmap": {
                "nodes": self.roadmap.nodes.tolist(),
                "edges": np.column_stack([i, j]).tolist(),
            },
        }


class RoadmapPlanner:
    """What every roadmap planner shares: ``build()`` once, then ``plan()`` any query.

    Subclasses set ``checker``, ``config`` (with ``query_connection``), ``name`` and
    implement :meth:`build`, which fills ``roadmap_`` and ``build_`` (whose timings
    must include ``connect``).
    """

    name: str
    checker: CollisionChecker
    config: PRMConfig | Any
    roadmap_: Roadmap | None = None
    build_: BuildInfo | None = None

    def build(self) -> "RoadmapPlanner":
        raise NotImplementedError

    def plan(self, start: ArrayLike, goal: ArrayLike) -> PlanResult:
        """Answer one query, building the roadmap first if needed.

        The timings are the build's, with the query's start/goal links added to
        ``connect``, then ``search`` and ``total`` (all of this call).
        """
        t0 = time.perf_counter()
        # Bad endpoints fail before the (possibly long) roadmap build.
        start = self.checker.require_valid(start, "start")
        goal = self.checker.require_valid(goal, "goal")
        if self.roadmap_ is None:
            self.build()
        assert self.roadmap_ is not None and self.build_ is not None
        q = self.roadmap_.query(start, goal, connect=self.config.query_connection, radius=self.build_.radius)
        total = time.perf_counter() - t0
        b = self.build_.timings
        timings = {**b, "connect": b["connect"] + q.timings["connect"], "search": q.timings["search"], "total": total}
        return PlanResult(
            self.name, q.success, q.cost, q.path, timings, self.roadmap_, self.build_, self.checker.stats.as_dict()
        )


class UniformPRM(RoadmapPlanner):
    """PRM with uniform samples, connected within PRM*'s r_n or to k nearest."""

    name = "uniform"

    def __init__(self, checker: CollisionChecker, config: PRMConfig | None = None):
        self.checker = checker
        self.config = config or PRMConfig()
        self.roadmap_ = None
        self.build_ = None

    def build(self) -> "UniformPRM":
        """Sample and connect the roadmap (once; queries reuse it)."""
        cfg, rcfg = self.config, self.config.roadmap
        space = self.checker.space
        rng = np.random.default_rng(cfg.seed)
        t0 = time.perf_counter()
        batch = UniformSampler(self.checker).sample(cfg.n, rng)
        t1 = time.perf_counter()
        free_volume = rcfg.free_volume or space.volume() * batch.acceptance
        radius = rcfg.radius or prm_star_radius(cfg.n, space.manifold_dim, free_volume, rcfg.gamma_multiplier)
        roadmap = Roadmap(self.checker, batch.states)
        k = None
        if rcfg.connection == "knearest":
            k = rcfg.k or prm_star_k(cfg.n, space.manifold_dim)
            roadmap.connect_k_nearest(k)
        else:
            roadmap.connect_radius(radius)
        t2 = time.perf_counter()
        self.roadmap_ = roadmap
        self.build_ = BuildInfo(radius, k, free_volume, rcfg.gamma_multiplier, {"sample": t1 - t0, "connect": t2 - t1})
        return self


PLANNERS = {"uniform": UniformPRM}


def config_dict(config: PRMConfig) -> dict[str, Any]:
    """A planner config as JSON-ready data."""
    return asdict(config)
