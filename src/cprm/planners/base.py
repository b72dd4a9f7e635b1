"""What every roadmap planner shares: its config, its result, and build-once / plan-many.

Each planner is a triple in cuRobo's style: ``XConfig`` (a dataclass of documented
fields that extends :class:`PRMConfig`), ``X`` (``build`` a roadmap once, ``plan`` many
queries) and :class:`PlanResult` (the answer with its timings).

Timings
-------
``time.perf_counter`` seconds, measured in-process, in two phases that add up:

* ``build``: the whole of :meth:`RoadmapPlanner.build`, split into ``prepare`` (world
  preparation: lazily built collision structures such as a grid's distance field, and
  a learned model's conditioning input), ``sample``, ``predict`` (Critical PRM only,
  itself split into ``features`` and ``network``) and ``connect`` (roadmap edges);
* ``query``: one :meth:`RoadmapPlanner.plan` call on the built roadmap, split into
  ``link`` (checking the endpoints and linking them into the roadmap) and ``search``;
* ``total = build + query``, the computation one query on a fresh roadmap costs.

A planner whose roadmap was built once reports the same ``build`` for every query.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.roadmap import QUERY_CONNECTIONS, Roadmap, RoadmapConfig
from cprm.spaces import FloatArray

ConfigT = TypeVar("ConfigT", bound="PRMConfig")


@dataclass
class PRMConfig:
    """What every roadmap planner is given: a budget, a seed, how to connect."""

    #: Number of roadmap samples.
    n: int = 1000
    #: Seed of the planner's ``numpy.random.Generator``.
    seed: int = 0
    roadmap: RoadmapConfig = field(default_factory=RoadmapConfig)
    #: How start and goal join the roadmap: ``"radius"`` (within the roadmap's r_n) or
    #: ``"global"`` (to every node they can see).
    query_connection: Literal["radius", "global"] = "radius"

    def __post_init__(self) -> None:
        if isinstance(self.roadmap, dict):
            self.roadmap = RoadmapConfig(**self.roadmap)
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise CprmInputError(f"n must be an integer >= 1, got {self.n!r}", field="n")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise CprmInputError(f"seed must be a non-negative integer, got {self.seed!r}", field="seed")
        if self.query_connection not in QUERY_CONNECTIONS:
            raise CprmInputError(
                f"query_connection must be one of {', '.join(QUERY_CONNECTIONS)}, got {self.query_connection!r}",
                field="query_connection",
            )

    @classmethod
    def from_config(cls: type[ConfigT], config: PRMConfig | None) -> ConfigT:
        """``config`` as this class: a subclass config passes through; another keeps the
        fields both classes have and gets this class's defaults for the rest."""
        if config is None:
            return cls()
        if isinstance(config, cls):
            return config
        if not isinstance(config, PRMConfig):
            raise CprmInputError(f"a {cls.__name__} needs a PRMConfig, got {type(config).__name__}")
        # every field the two classes share (a PRM-RL config keeps its range and trials)
        base = {f: getattr(config, f) for f in type(config).__dataclass_fields__ if f in cls.__dataclass_fields__}
        if base["query_connection"] == PRMConfig.query_connection and "query_connection" in cls.__dataclass_fields__:
            # A plain config's query connection is the base default; keep this class's own.
            base["query_connection"] = cls.__dataclass_fields__["query_connection"].default
        return cls(**base)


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

    def to_json(self, roadmap: bool = False) -> dict[str, Any]:
        """The result as JSON-ready data (``cost`` is ``null`` on failure). The roadmap
        is summarised by its counts; ``roadmap=True`` adds its nodes and edges."""
        graph: dict[str, Any] = {"nodes": self.roadmap.n_nodes, "edges": self.roadmap.n_edges}
        if roadmap:
            i, j, _ = self.roadmap.edges()
            graph.update(states=self.roadmap.nodes.tolist(), edge_list=np.column_stack([i, j]).tolist())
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
            "roadmap": graph,
        }


class RoadmapPlanner:
    """Build a roadmap once (:meth:`build`), then answer any number of queries (:meth:`plan`).

    Subclasses set ``name`` and ``config_class`` and implement :meth:`_build`, which
    samples and connects the roadmap and returns its :class:`BuildInfo` with the
    phases it timed; :meth:`build` adds ``prepare`` and ``build`` around them.
    """

    name: str = "roadmap"
    config_class: ClassVar[type[PRMConfig]] = PRMConfig

    def __init__(self, checker: CollisionChecker, config: PRMConfig | None = None):
        self.checker = checker
        self.config: Any = self.config_class.from_config(config)
        self.roadmap_: Roadmap | None = None
        self.build_: BuildInfo | None = None

    def _prepare(self) -> None:
        """World preparation that later phases need (timed as ``prepare``)."""
        self.checker.prepare()

    def _build(self, rng: np.random.Generator) -> tuple[Roadmap, BuildInfo]:
        raise NotImplementedError

    def build(self) -> RoadmapPlanner:
        """Prepare the world, sample and connect the roadmap (once; queries reuse it)."""
        t0 = time.perf_counter()
        self._prepare()
        t1 = time.perf_counter()
        roadmap, info = self._build(np.random.default_rng(self.config.seed))
        t2 = time.perf_counter()
        info.timings = {"prepare": t1 - t0, **info.timings, "build": t2 - t0}
        self.roadmap_, self.build_ = roadmap, info
        return self

    def plan(self, start: ArrayLike, goal: ArrayLike) -> PlanResult:
        """Answer one query, building the roadmap first if needed (see the module's timings)."""
        # Bad endpoints fail before the (possibly long) roadmap build; the check is part
        # of the query's ``link`` phase.
        t0 = time.perf_counter()
        s = self.checker.check_free(start, "start")
        g = self.checker.check_free(goal, "goal")
        t_check = time.perf_counter() - t0
        if self.roadmap_ is None:
            self.build()
        assert self.roadmap_ is not None and self.build_ is not None
        q = self.roadmap_.query(s, g, connect=self.config.query_connection, radius=self.build_.radius, checked=True)
        q.timings["link"] += t_check
        b = self.build_.timings
        query = q.timings["link"] + q.timings["search"]
        timings = {**b, **q.timings, "query": query, "total": b["build"] + query}
        return PlanResult(
            self.name, q.success, q.cost, q.path, timings, self.roadmap_, self.build_, self.checker.stats.as_dict()
        )


def config_dict(config: Any) -> dict[str, Any]:
    """A planner config as JSON-ready data."""
    return asdict(config)
