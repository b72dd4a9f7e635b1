"""Uniform PRM: uniform free samples connected within PRM*'s r_n or to the k nearest."""

from __future__ import annotations

import time

import numpy as np

from cprm.planners.base import BuildInfo, PRMConfig, RoadmapPlanner
from cprm.roadmap import Roadmap, prm_star_k, prm_star_radius
from cprm.samplers import UniformSampler


class UniformPRM(RoadmapPlanner):
    """PRM with uniform samples, connected within PRM*'s r_n or to k nearest."""

    name = "uniform"
    config_class = PRMConfig

    def _build(self, rng: np.random.Generator) -> tuple[Roadmap, BuildInfo]:
        cfg, rcfg = self.config, self.config.roadmap
        space = self.checker.space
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
        return roadmap, BuildInfo(radius, k, free_volume, rcfg.gamma_multiplier, {"sample": t1 - t0, "connect": t2 - t1})
