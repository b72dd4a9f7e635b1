"""Critical PRM (Algorithm 1 of Ichter et al. 2020), its r_n-only ablation, and the
hand-placed oracle.

Given a budget of n samples, a learned model and the constants Γ and λ:

1. build the world's conditioning input y (e.g. its coarse occupancy grid);
2. choose k = round(λ·log n) critical states from the model's predictions: the paper
   draws them from Γ·n uniform candidates in proportion to the prediction
   (``selection="proportional"``); ``"field"`` draws them among the peaks of the
   smoothed prediction over the model's grid instead (:mod:`cprm.planners.selection`);
3. sample n − k fresh uniform free states;
4. connect all states within r_n, the PRM* radius of the n − k uniform states (the
   guarantees hold with n replaced by n − k);
5. connect the critical states to **all** states (``critical_connection="global"``; or
   within a large constant radius), or only within r_n for the paper's ablation
   (``"radius"``);
6. queries link start and goal to every visible state and run Dijkstra.

Steps 4 and 5 check one set of unique pairs (the r_n pairs among uniform states and
every pair with a critical state), so no motion is checked twice.

The roadmap is built once; :meth:`CriticalPRM.plan` answers any number of queries.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.learning.features import WorldInputs, check_world, state_width
from cprm.learning.preset import SELECTIONS, FieldConfig
from cprm.planners.base import BuildInfo, PRMConfig, RoadmapPlanner
from cprm.planners.selection import Selection, select_field, select_proportional
from cprm.roadmap import Roadmap, prm_star_radius
from cprm.samplers import UniformSampler
from cprm.worlds.box import BoxWorld

if TYPE_CHECKING:
    from cprm.learning.model import CriticalityModel

CRITICAL_CONNECTIONS = ("global", "radius")
#: The oracle places its states this fraction of a passage's width outside each mouth.
ORACLE_OFFSET = 0.25


def critical_count(n: int, lam: float) -> int:
    """k = round(λ·log n) critical states for a budget of n; refuses n <= k."""
    k = int(round(lam * math.log(n))) if n > 1 else 0
    if n <= k:
        raise CprmInputError(
            f"n={n} must exceed λ·log n = {lam:g}·log {n} = {lam * math.log(n):.1f} critical states", field="n"
        )
    return k


@dataclass
class CriticalConfig(PRMConfig):
    """A Critical PRM: :class:`PRMConfig` plus Algorithm 1's constants; ``None`` fields
    take the model's preset values."""

    n: int = 100
    #: Γ: candidates per sample whose criticality is predicted (``proportional``).
    gamma: float | None = None
    #: λ: round(λ·log n) critical states.
    lam: float | None = None
    #: ``"proportional"`` or ``"field"`` (see :mod:`cprm.planners.selection`).
    selection: str | None = None
    field: FieldConfig | None = None
    #: ``"global"``: critical states link to all states (Algorithm 1); ``"radius"``:
    #: only within r_n (the paper's ablation).
    critical_connection: Literal["global", "radius"] = "global"
    #: A large constant radius for the critical links instead of all states.
    critical_radius: float | None = None
    query_connection: Literal["radius", "global"] = "global"

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.field, dict):
            self.field = FieldConfig(**self.field)
        if self.n < 2:
            raise CprmInputError(f"n must be an integer >= 2, got {self.n!r}", field="n")
        if self.gamma is not None and not self.gamma >= 1:
            raise CprmInputError(f"gamma (Γ, candidates per sample) must be >= 1, got {self.gamma}", field="gamma")
        if self.lam is not None and not self.lam > 0:
            raise CprmInputError(f"lam (λ) must be positive, got {self.lam}", field="lam")
        if self.selection is not None and self.selection not in SELECTIONS:
            raise CprmInputError(f"selection must be one of {', '.join(SELECTIONS)}, got {self.selection!r}",
                                 field="selection")
        if self.critical_connection not in CRITICAL_CONNECTIONS:
            raise CprmInputError(
                f"critical_connection must be 'global' or 'radius', got {self.critical_connection!r}",
                field="critical_connection",
            )
        if self.critical_radius is not None and not self.critical_radius > 0:
            raise CprmInputError(f"critical_radius must be positive, got {self.critical_radius}", field="critical_radius")


class CriticalPRM(RoadmapPlanner):
    """A PRM whose few predicted-critical states are connected globally.

    :meth:`plan` (shared with the other roadmap planners) answers queries: Algorithm 1,
    lines 7–8, with start and goal linked globally by default.
    """

    name = "critical"
    config_class = CriticalConfig

    def __init__(self, checker: CollisionChecker, model: CriticalityModel, config: PRMConfig | None = None,
                 name: str | None = None):
        super().__init__(checker, config)
        self.model = model
        check_world(model.spec, checker.world)
        if checker.space.dim != checker.space.workspace_dim and model.spec.orientation == "none":
            raise CprmInputError(f"model {model.name} takes positions only, but the space is {checker.space.name}")
        if state_width(model.spec) != checker.space.dim:
            raise CprmInputError(f"model {model.name} takes {state_width(model.spec)}-number states, but the "
                                 f"{checker.space.name} space has {checker.space.dim}")
        trained_for = model.robot
        if trained_for != "point" and checker.robot.name != trained_for:
            raise CprmInputError(f"model {model.name} was trained for robot {trained_for!r}, not "
                                 f"{checker.robot.name!r}; pass --robot {trained_for}", field="robot")
        cfg: CriticalConfig = self.config
        preset = model.preset.planner
        self.gamma = cfg.gamma if cfg.gamma is not None else preset.gamma
        self.lam = cfg.lam if cfg.lam is not None else preset.lam
        self.selection = cfg.selection or preset.selection
        self.field = cfg.field or preset.field
        self.n_critical = critical_count(cfg.n, self.lam)
        self.critical_radius = cfg.critical_radius if cfg.critical_radius is not None else preset.critical_radius
        self.name = name or ("critical" if cfg.critical_connection == "global" else "critical-local")
        self._inputs: WorldInputs | None = None
        #: Indices (into the roadmap's nodes) of the critical states.
        self.critical_: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        #: Predicted criticality of the chosen critical states.
        self.critical_scores_: NDArray[np.float64] = np.zeros(0)
        #: How many states the model was asked about in the last build.
        self.predicted_ = 0

    def _prepare(self) -> None:
        super()._prepare()
        self._inputs = self.model.condition(self.checker.world)

    def _choose(self, rng: np.random.Generator) -> Selection:
        """Algorithm 1, lines 2–3: the critical states."""
        assert self._inputs is not None
        if self.selection == "field":
            return select_field(self.model, self.checker, self._inputs, self.n_critical, self.field, rng)
        n_candidates = max(int(math.ceil(self.gamma * self.config.n)), self.n_critical)
        return select_proportional(self.model, self.checker, self._inputs, self.n_critical, n_candidates, rng)

    def _build(self, rng: np.random.Generator) -> tuple[Roadmap, BuildInfo]:
        """Algorithm 1, lines 2–6: choose, sample, connect."""
        cfg, rcfg = self.config, self.config.roadmap
        space = self.checker.space
        t0 = time.perf_counter()
        chosen = self._choose(rng)
        t1 = time.perf_counter()
        k = len(chosen.states)
        uniform = UniformSampler(self.checker).sample(cfg.n - k, rng)
        t2 = time.perf_counter()
        nodes = np.vstack([chosen.states, uniform.states])
        acceptance = (chosen.accepted + uniform.accepted) / max(chosen.attempts + uniform.attempts, 1)
        free_volume = rcfg.free_volume or space.volume() * acceptance
        radius = rcfg.radius or prm_star_radius(max(cfg.n - k, 2), space.manifold_dim, free_volume, rcfg.gamma_multiplier)
        roadmap = Roadmap(self.checker, nodes)
        i, j = roadmap.index.pairs_within(radius)
        if cfg.critical_connection == "global":
            keep = i >= k  # pairs with a critical state come from the global links below
            ci, cj = self._critical_pairs(roadmap, k)
            i, j = np.concatenate([i[keep], ci]), np.concatenate([j[keep], cj])
        roadmap.connect_pairs(i, j)
        t3 = time.perf_counter()
        self.critical_ = np.arange(k, dtype=np.intp)
        self.critical_scores_ = chosen.scores
        self.predicted_ = chosen.predicted
        predict = chosen.timings.get("predict", 0.0)
        timings = {
            "sample": (t2 - t1) + (t1 - t0 - predict),  # choosing (but predicting) and the uniform states
            **chosen.timings,
            "connect": t3 - t2,
        }
        return roadmap, BuildInfo(radius, None, free_volume, rcfg.gamma_multiplier, timings)

    def _critical_pairs(self, roadmap: Roadmap, k: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Unique ``i < j`` pairs linking critical states ``0..k-1`` to all states (or to
        those within ``critical_radius``)."""
        n = roadmap.n_nodes
        if self.critical_radius is None:
            i = np.repeat(np.arange(k), n - 1 - np.arange(k))
            j = np.concatenate([np.arange(c + 1, n) for c in range(k)]) if k else np.zeros(0, dtype=np.intp)
            return i.astype(np.intp), j.astype(np.intp)
        qi, j = roadmap.index.within(roadmap.nodes[:k], self.critical_radius)
        keep = qi < j
        return qi[keep], j[keep]


class OraclePRM(CriticalPRM):
    """Critical PRM with critical states placed by hand, no network: two per passage,
    on its axis, ``ORACLE_OFFSET`` of its width outside each mouth.

    The benchmark's upper bound on what choosing critical states can gain: such a pair
    sees the whole of its side and each other through the passage. Needs a world whose
    generator recorded its passages (the narrow-passage families do).
    """

    name = "critical-oracle"

    def __init__(self, checker: CollisionChecker, config: PRMConfig | None = None, states: ArrayLike | None = None):
        """``states``: critical states placed by the caller instead (free ones are kept),
        for oracles that need more than a box world's passages."""
        RoadmapPlanner.__init__(self, checker, config)
        world = checker.world
        cfg: CriticalConfig = self.config
        if states is not None:
            given = np.asarray(states, dtype=np.float64).reshape(-1, checker.space.dim)
            self.states = given[checker.check_states(given)] if len(given) else given
        elif not isinstance(world, BoxWorld) or not world.passages:
            raise CprmInputError("planner critical-oracle needs a world that records its passages "
                                 "(a generated narrow2d or narrow3d world)")
        else:
            self.states = oracle_states(world, checker)
        if cfg.n <= len(self.states):
            raise CprmInputError(f"n={cfg.n} must exceed the oracle's {len(self.states)} critical states", field="n")
        self.n_critical = len(self.states)
        self.critical_radius = cfg.critical_radius
        self.critical_ = np.zeros(0, dtype=np.intp)
        self.critical_scores_ = np.zeros(0)
        self.predicted_ = 0

    def _prepare(self) -> None:
        self.checker.prepare()

    def _choose(self, rng: np.random.Generator) -> Selection:
        return Selection(self.states, np.ones(len(self.states)), 0, 0, 0, {"predict": 0.0})


def oracle_states(world: BoxWorld, checker: CollisionChecker) -> NDArray[np.float64]:
    """The oracle's critical states: on each passage's axis, just outside both mouths
    (free ones only; a mouth against the world's bound has none)."""
    out = []
    for p in world.passages:
        offset = ORACLE_OFFSET * p.width
        for face, sign in ((p.lo[p.axis], -1.0), (p.hi[p.axis], 1.0)):
            x = p.centre.copy()
            x[p.axis] = face + sign * offset
            out.append(x)
    states = np.zeros((len(out), checker.space.dim))
    if out:
        states[:, : world.dim] = np.array(out)
        if checker.space.dim > world.dim:  # rigid bodies: the identity rotation
            states = checker.space.normalize(states + _identity(checker.space.dim - world.dim, world.dim))
    return states[checker.check_states(states)] if len(states) else states


def _identity(extra: int, dim: int) -> NDArray[np.float64]:
    row = np.zeros(dim + extra)
    if extra == 4:
        row[dim] = 1.0
    return row

