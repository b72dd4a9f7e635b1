"""Critical PRM (Algorithm 1 of Ichter et al. 2020), and its ablation with local links.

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
   (``"local"``);
7. queries link start and goal to every visible state and run Dijkstra.

The roadmap is built once; :meth:`CriticalPRM.plan` answers any number of queries.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.features import check_world
from cprm.model import CriticalityModel
from cprm.planners import BuildInfo, RoadmapPlanner
from cprm.roadmap import Roadmap, RoadmapConfig, prm_star_radius
from cprm.samplers import UniformSampler


def critical_count(n: int, lam: float) -> int:
    """k = round(λ·log n) critical states for a budget of n; refuses n <= k."""
    k = int(round(lam * math.log(n))) if n > 1 else 0
    if n <= k:
        raise CprmInputError(f"n={n} must exceed λ·log n = {lam:g}·log {n} = {lam * math.log(n):.1f} critical states")
    return k


@dataclass
class CriticalConfig:
    """A Critical PRM; ``None`` fields take the model's preset values."""

    #: Sample budget n (critical plus uniform states).
    n: int = 100
    seed: int = 0
    #: Γ: candidates per sample whose criticality is predicted.
    gamma: float | None = None
    #: λ: round(λ·log n) critical states.
    lam: float | None = None
    #: ``"global"``: critical states link to all states (Algorithm 1); ``"local"``:
    #: only within r_n (the paper's ablation).
    critical_connection: Literal["global", "local"] = "global"
    #: A large constant radius for the critical links instead of all states.
    critical_radius: float | None = None
    #: ``None`` = PRM* with the preset's ``gamma_multiplier``.
    roadmap: RoadmapConfig | None = None
    query_connection: Literal["radius", "global"] = "global"

    def __post_init__(self) -> None:
        if isinstance(self.roadmap, dict):
            self.roadmap = RoadmapConfig(**self.roadmap)
        if not isinstance(self.n, (int, np.integer)) or self.n < 2:
            raise CprmInputError(f"n must be an integer >= 2, got {self.n!r}")
        if self.gamma is not None and not self.gamma >= 1:
            raise CprmInputError(f"Γ (gamma) must be >= 1, got {self.gamma}")
        if self.lam is not None and not self.lam > 0:
            raise CprmInputError(f"λ (lam) must be positive, got {self.lam}")
        if self.critical_connection not in ("global", "local"):
            raise CprmInputError(f"critical_connection must be 'global' or 'local', got {self.critical_connection!r}")
        if self.critical_radius is not None and not self.critical_radius > 0:
            raise CprmInputError(f"critical_radius must be positive, got {self.critical_radius}")
        if self.query_connection not in ("radius", "global"):
            raise CprmInputError(f"query_connection must be 'radius' or 'global', got {self.query_connection!r}")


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

    def __init__(self, checker: CollisionChecker, model: CriticalityModel, config: CriticalConfig | None = None,
                 name: str | None = None):
        self.checker = checker
        self.model = model
        self.config = config or CriticalConfig()
        check_world(model.spec, checker.world)
        if checker.space.dim != checker.space.workspace_dim and model.spec.orientation == "none":
            raise CprmInputError(f"model {model.name} takes positions only, but the space is {checker.space.name}")
        preset = model.preset.planner
        self.gamma = self.config.gamma if self.config.gamma is not None else preset.gamma
        self.lam = self.config.lam if self.config.lam is not None else preset.lam
        self.n_critical = critical_count(self.config.n, self.lam)
        self.roadmap_config = self.config.roadmap or RoadmapConfig(gamma_multiplier=preset.gamma_multiplier)
        self.critical_radius = self.config.critical_radius if self.config.critical_radius is not None else preset.critical_radius
        self.name = name or ("critical" if self.config.critical_connection == "global" else "critical-local")
        self.roadmap_: Roadmap | None = None
        self.build_: BuildInfo | None = None
        #: Indices (into the roadmap's nodes) of the critical states.
        self.critical_: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        #: Predicted criticality of the chosen critical states.
        self.critical_scores_: NDArray[np.float64] = np.zeros(0)

    def build(self) -> "CriticalPRM":
        """Algorithm 1, lines 1–6: sample, predict, draw, connect."""
        cfg, rcfg = self.config, self.roadmap_config
        space = self.checker.space
        rng = np.random.default_rng(cfg.seed)
        sampler = UniformSampler(self.checker)
        t0 = time.perf_counter()
        n_candidates = max(int(math.ceil(self.gamma * cfg.n)), self.n_critical)
        candidates = sampler.sample(n_candidates, rng)
        t1 = time.perf_counter()
        predict_timings: dict[str, float] = {}
        inputs = self.model.condition(self.checker.world)
        scores = self.model.predict(self.checker.world, candidates.states, inputs=inputs, timings=predict_timings)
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
        self.roadmap_, self.critical_, self.critical_scores_ = roadmap, critical, scores[chosen]
        timings = {
            "sample": (t1 - t0) + (t3 - t2),
            "predict": t2 - t1,
            "features": predict_timings["features"],
            "network": predict_timings["network"],
            "connect": t4 - t3,
        }
        self.build_ = BuildInfo(radius, None, free_volume, rcfg.gamma_multiplier, timings)
        return self
