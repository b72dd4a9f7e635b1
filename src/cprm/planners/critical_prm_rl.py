"""Critical PRM-RL (Ichter et al. 2020, Sec. V-C): Algorithm 1 with the policy as the
local planner, on floor plans.

A build with budget n, a criticality model and the constants Γ and λ:

1. the model's input y: the floor's occupancy at the model's cell size;
2. k = round(λ·log n) critical states drawn from Γ·n uniform free candidates with
   probability proportional to the predicted criticality, each at least
   ``separation`` (1.5 m) from those drawn before it (0: the paper's plain draw,
   which piles states onto the same corridor);
3. n − k uniform free states;
4. ordinary pairs within r_n (``radius``; default the PRM* radius of the n − k uniform
   states over the floor's free area, at most the policy's range);
5. critical states paired, both ways, with **every** node the policy can reach: within
   ``max_edge_length`` and in the same region (``critical_connection="global"``), or
   only within r_n (``"radius"``, the paper's critical-local ablation);
6. every candidate kept only if all ``trials`` noisy rollouts arrive (the batched
   edge rule of :class:`~cprm.planners.prm_rl.PRMRL`, which also links start and goal
   as far as the policy reaches).

A model trained on straight-line labels (the SL ablation, preset ``office-prmrl-sl``)
plugs in the same way: only its labels differ.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from cprm.errors import CprmInputError
from cprm.nav.floors import FloorSet
from cprm.nav.policy import NavPolicy
from cprm.planners.base import BuildInfo
from cprm.planners.critical import CRITICAL_CONNECTIONS, critical_count
from cprm.planners.prm_rl import PRMRL, FloorPRM, PRMRLConfig
from cprm.planners.selection import draw_separated
from cprm.roadmap import prm_star_radius
from cprm.worlds.grid import GridWorld

if TYPE_CHECKING:
    from cprm.learning.model import CriticalityModel


@dataclass
class CriticalPRMRLConfig(PRMRLConfig):
    """:class:`PRMRLConfig` plus Algorithm 1's constants (``None``: the model's preset)."""

    #: Γ: candidates per node whose criticality is predicted.
    gamma: float | None = None
    #: λ: round(λ·log n) critical states.
    lam: float | None = None
    #: ``"global"``: critical states link as far as the policy reaches; ``"radius"``:
    #: only within r_n (critical-local).
    critical_connection: Literal["global", "radius"] = "global"
    #: Multiplier of the PRM* radius when ``radius`` is not given.
    gamma_multiplier: float = 1.1
    #: Metres: a critical state is drawn only at least this far from those drawn before
    #: it (:func:`~cprm.planners.selection.draw_separated`); 0 is Algorithm 1's plain
    #: proportional draw. 1.5 m is from a sweep of 1, 1.5 and 2 m on the held-out bench
    #: floor, all of which beat plain draws there; on a second floor swept afterwards
    #: (0–3 m) every spacing beat plain draws too, 2 m slightly more (docs/critical-prm-rl.md, "Spacing
    #: the critical nodes").
    separation: float = 1.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.gamma is not None and not self.gamma >= 1:
            raise CprmInputError(f"gamma (Γ, candidates per node) must be >= 1, got {self.gamma}", field="gamma")
        if self.lam is not None and not self.lam > 0:
            raise CprmInputError(f"lam (λ) must be positive, got {self.lam}", field="lam")
        if self.critical_connection not in CRITICAL_CONNECTIONS:
            raise CprmInputError(f"critical_connection must be 'global' or 'radius', got {self.critical_connection!r}",
                                 field="critical_connection")
        if not self.gamma_multiplier > 0:
            raise CprmInputError(f"gamma_multiplier must be positive, got {self.gamma_multiplier}",
                                 field="gamma_multiplier")
        if not self.separation >= 0:
            raise CprmInputError(f"separation (metres between critical states) must be >= 0, got {self.separation}",
                                 field="separation")


def floor_radius(floors: FloorSet, n: int, max_edge_length: float, gamma_multiplier: float = 1.1) -> float:
    """r_n for ``n`` uniform nodes on floor 0: the PRM* radius over the area where the
    robot's centre fits (its free cells), capped at the policy's range."""
    return min(prm_star_radius(max(n, 2), 2, floors.free_area(0), gamma_multiplier), max_edge_length)


class CriticalPRMRL(PRMRL):
    """A PRM-RL whose few predicted-critical nodes link as far as the policy reaches."""

    name = "critical-prm-rl"

    def __init__(self, world: GridWorld, policy: NavPolicy, model: CriticalityModel,
                 config: PRMRLConfig | None = None, floors: FloorSet | None = None, name: str | None = None):
        cfg = CriticalPRMRLConfig.from_config(config)
        super().__init__(world, policy, cfg, floors)
        spec = model.spec
        if spec.kind != "local" or spec.cell_size is None or spec.dim != 2 or spec.orientation != "none":
            raise CprmInputError(f"model {model.name} does not describe floor plans (it needs metric local features "
                                 "of positions, such as office-prmrl-compact)", field="model")
        self.model = model
        preset = model.preset.planner
        self.gamma = cfg.gamma if cfg.gamma is not None else preset.gamma
        self.lam = cfg.lam if cfg.lam is not None else preset.lam
        self.n_critical = critical_count(cfg.n, self.lam)
        self.name = name or ("critical-prm-rl" if cfg.critical_connection == "global" else "critical-local-prm-rl")
        #: Indices (into the roadmap's nodes) and predicted criticality of the critical states.
        self.critical_ = np.zeros(0, dtype=np.intp)
        self.critical_scores_ = np.zeros(0)

    @property
    def link_radius(self) -> float:
        """The ordinary nodes' r_n: the config's ``radius``, else the PRM* radius of the
        n − k uniform nodes (at most the policy's range)."""
        cfg: CriticalPRMRLConfig = self.config  # type: ignore[assignment]
        if cfg.radius is not None:
            return cfg.radius
        return floor_radius(self.floors, cfg.n - self.n_critical, cfg.max_edge_length, cfg.gamma_multiplier)

    def build(self) -> FloorPRM:
        """Algorithm 1, lines 1–6: predict, choose, sample, connect by rollouts."""
        cfg: CriticalPRMRLConfig = self.config  # type: ignore[assignment]
        k, n = self.n_critical, cfg.n
        t0 = time.perf_counter()
        inputs = self.model.condition(self.world)
        candidates, _ = self.floors.sample_starts(self.rng, 0, max(int(math.ceil(self.gamma * n)), k))
        t1 = time.perf_counter()
        model_t: dict[str, float] = {}
        scores = self.model.predict(self.world, candidates, inputs=inputs, timings=model_t)
        t2 = time.perf_counter()
        chosen = draw_separated(scores, candidates, k, cfg.separation, self.rng)
        uniform, _ = self.floors.sample_starts(self.rng, 0, n - k)
        nodes = np.vstack([candidates[chosen], uniform])
        t3 = time.perf_counter()
        radius = self.link_radius
        i, j = self._candidates(nodes, nodes, radius=radius)
        if cfg.critical_connection == "global":
            ordinary = (i >= k) & (j >= k)
            ci, cj = self._candidates(nodes[:k], nodes)  # as far as the policy reaches
            i = np.concatenate([i[ordinary], ci, cj])
            j = np.concatenate([j[ordinary], cj, ci])
            key = np.unique(i.astype(np.int64) * n + j)
            i, j = (key // n).astype(np.intp), (key % n).astype(np.intp)
        self._connect(nodes, i, j)
        t4 = time.perf_counter()
        self.critical_ = np.arange(k, dtype=np.intp)
        self.critical_scores_ = scores[chosen]
        timings = {"prepare": 0.0, "sample": (t1 - t0) + (t3 - t2), "predict": t2 - t1, **model_t,
                   "connect": t4 - t3, "build": t4 - t0}
        self.build_ = BuildInfo(radius, None, self.floors.free_area(0), cfg.gamma_multiplier, timings)
        return self
