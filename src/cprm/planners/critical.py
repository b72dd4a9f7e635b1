"""Critical PRM (Algorithm 1 of Ichter et al. 2020), and its ablation with r_n links only.

Given a budget of n samples, a learned model and the constants Γ and λ:

1. build the world's conditioning input y (e.g. its coarse occupancy grid);
2. sample Γ·n free candidates and predict their criticality;
3. draw k = round(λ·log n) of them without replacement, with probability
   proportional to the prediction;
4. sample n − k fresh uniform free states;
5. connect all states within r_n, the PRM* radius of the n − k uniform states (the
   guarantees hold with n replaced by n − k);
6. connect the critical states to **all** states (``critical_connection="global"``; or
   within a large constant radius), or only within r_n for the paper's ablation
   (``"radius"``);
7. queries link start and goal to every visible state and run Dijkstra.

The roadmap is built once; :meth:`CriticalPRM.plan` answers any number of queries.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.learning.features import WorldInputs, check_world
from cprm.planners.base import BuildInfo, PRMConfig, RoadmapPlanner
from cprm.roadmap import Roadmap, prm_star_radius
from cprm.samplers import UniformSampler

if TYPE_CHECKING:
    from cprm.learning.model import CriticalityModel

CRITICAL_CONNECTIONS = ("global", "radius")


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
    #: Γ: candidates per sample whose criticality is predicted.
    gamma: float | None = None
    #: λ: round(λ·log n) critical states.
    lam: float | None = None
    #: ``"global"``: critical states link to all states (Algorithm 1); ``"radius"``:
    #: only within r_n (the paper's ablation).
    critical_connection: Literal["global", "radius"] = "global"
    #: A large constant radius for the critical links instead of all states.
    critical_radius: float | None = None
    query_connection: Literal["radius", "global"] = "global"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n < 2:
            raise CprmInputError(f"n must be an integer >= 2, got {self.n!r}", field="n")
        if self.gamma is not None and not self.gamma >= 1:
            raise CprmInputError(f"gamma (Γ, candidates per sample) must be >= 1, got {self.gamma}", field="gamma")
        if self.lam is not None and not self.lam > 0:
            raise CprmInputError(f"lam (λ) must be positive, got {self.lam}", field="lam")
        if self.critical_connection not in CRITICAL_CONNECTIONS:
            raise CprmInputError(
                f"critical_connection must be 'global' or 'radius', got {self.critical_connection!r}",
                field="critical_connection",
            )
        if self.critical_radius is not None and not self.critical_radius > 0:
            raise CprmInputError(f"critical_radius must be positive, got {self.critical_radius}", field="critical_radius")


def draw_proportional(weights: NDArray[np.float64], k: int, rng: np.random.Generator) -> NDArray[np.intp]:
    """k distinct indices drawn with probability proportional to ``weights`` (>= 0).

    Sequential sampling without replacement (numpy's ``choice``). States predicted at
    exactly 0 keep a vanishing weight so that k draws always exist.
    """
    w = np.asarray(weights, dtype=np.float64)
    if k > len(w):
        raise CprmInputError(f"cannot draw {k} critical states from {len(w)} candidates")
    if k == 0:
        return np.zeros(0, dtype=np.intp)
    floor = 1e-12 * max(float(w.max(initial=0.0)), 1.0)
    p = np.maximum(w, 0.0) + floor
    return np.sort(rng.choice(len(w), size=k, replace=False, p=p / p.sum()))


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
        cfg: CriticalConfig = self.config
        preset = model.preset.planner
        self.gamma = cfg.gamma if cfg.gamma is not None else preset.gamma
        self.lam = cfg.lam if cfg.lam is not None else preset.lam
        self.n_critical = critical_count(cfg.n, self.lam)
        self.critical_radius = cfg.critical_radius if cfg.critical_radius is not None else preset.critical_radius
        self.name = name or ("critical" if cfg.critical_connection == "global" else "critical-local")
        self._inputs: WorldInputs | None = None
        #: Indices (into the roadmap's nodes) of the critical states.
        self.critical_: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        #: Predicted criticality of the chosen critical states.
        self.critical_scores_: NDArray[np.float64] = np.zeros(0)

    def _prepare(self) -> None:
        super()._prepare()
        self._inputs = self.model.condition(self.checker.world)

    def _build(self, rng: np.random.Generator) -> tuple[Roadmap, BuildInfo]:
        """Algorithm 1, lines 2–6: sample, predict, draw, connect."""
        cfg, rcfg = self.config, self.config.roadmap
        space = self.checker.space
        sampler = UniformSampler(self.checker)
        t0 = time.perf_counter()
        n_candidates = max(int(math.ceil(self.gamma * cfg.n)), self.n_critical)
        candidates = sampler.sample(n_candidates, rng)
        t1 = time.perf_counter()
        predict_timings: dict[str, float] = {}
        scores = self.model.predict(self.checker.world, candidates.states, inputs=self._inputs, timings=predict_timings)
        t2 = time.perf_counter()
        chosen = draw_proportional(scores, self.n_critical, rng)
        uniform = sampler.sample(cfg.n - self.n_critical, rng)
        t3 = time.perf_counter()
        nodes = np.vstack([candidates.states[chosen], uniform.states])
        acceptance = (candidates.accepted + uniform.accepted) / max(candidates.attempts + uniform.attempts, 1)
        free_volume = rcfg.free_volume or space.volume() * acceptance
        n_uniform = cfg.n - self.n_critical
        radius = rcfg.radius or prm_star_radius(max(n_uniform, 2), space.manifold_dim, free_volume, rcfg.gamma_multiplier)
        roadmap = Roadmap(self.checker, nodes)
        roadmap.connect_radius(radius)
        critical = np.arange(self.n_critical, dtype=np.intp)
        if cfg.critical_connection == "global":
            roadmap.connect_subset(critical, radius=self.critical_radius)
        t4 = time.perf_counter()
        self.critical_, self.critical_scores_ = critical, scores[chosen]
        timings = {
            "sample": (t1 - t0) + (t3 - t2),
            "predict": t2 - t1,
            "features": predict_timings["features"],
            "network": predict_timings["network"],
            "connect": t4 - t3,
        }
        return roadmap, BuildInfo(radius, None, free_volume, rcfg.gamma_multiplier, timings)
