"""Criticality labels on PRM-RL roadmaps, smoothed by the policy (Ichter et al. 2020, Sec. V-C).

The same betweenness with smoothing as :mod:`cprm.labels.criticality`, on the directed
roadmap of :class:`~cprm.planners.prm_rl.PRMRL`: on a shortest path ``x_i, x_{i+1},
x_{i+2}``, ``x_{i+1}`` gets no credit when the policy can go ``x_i -> x_{i+2}`` directly.
That shortcut test is the roadmap's own edge rule: a shortcut that is already an edge
passed it; one longer than ``max_edge_length`` or between regions fails it; any other is
rolled out ``trials`` times (all distinct shortcuts of a batch of roots at once, each
once per labelling) and holds only if every rollout arrives.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from cprm.arrays import unique_ints
from cprm.labels.criticality import CriticalityConfig, CriticalityResult, choose_roots, tree_betweenness
from cprm.planners.prm_rl import FloorPRM


class _PolicyShortcuts:
    """Shortcut validity by the 20/20 rollout rule, cached by pair key ``a * n + b``."""

    def __init__(self, planner: FloorPRM):
        rm = planner.roadmap_
        assert rm is not None
        self.planner, self.n = planner, rm.n_nodes
        self.known = dict.fromkeys((rm.src.astype(np.int64) * self.n + rm.dst).tolist(), True)
        self.region = planner.floors.region(rm.nodes, 0)
        self.rolled_out = 0

    def __call__(self, keys: NDArray[np.int64]) -> NDArray[np.bool_]:
        fresh = np.array([k for k in unique_ints(keys).tolist() if k not in self.known], dtype=np.int64)
        if fresh.size:
            nodes = self.planner.roadmap_.nodes  # type: ignore[union-attr]
            a, b = fresh // self.n, fresh % self.n
            near = (np.linalg.norm(nodes[b] - nodes[a], axis=1) <= self.planner.config.max_edge_length) & (
                self.region[a] == self.region[b]) & (self.region[a] >= 0)
            ok = np.zeros(fresh.size, dtype=bool)
            if near.any():
                test = self.planner.try_pairs("label", nodes[a[near]], nodes[b[near]])
                ok[near] = test.kept(self.planner.config.trials)
                self.rolled_out += int(near.sum())
            self.known.update(zip(fresh.tolist(), ok.tolist()))
        return np.fromiter((self.known[k] for k in keys.tolist()), dtype=bool, count=keys.size)


def policy_betweenness(planner: FloorPRM, config: CriticalityConfig | None = None,
                       rng: np.random.Generator | None = None) -> CriticalityResult:
    """Betweenness of every node of ``planner``'s roadmap (built if needed), smoothed by
    its own edge rule (the policy's rollouts for :class:`PRMRL`, the straight line for
    :class:`StraightLinePRM`); ``motions_checked`` counts the shortcuts it tested."""
    cfg = config or CriticalityConfig()
    if planner.roadmap_ is None:
        planner.build()
    rm = planner.roadmap_
    assert rm is not None
    roots = choose_roots(rm.n_nodes, cfg.roots, rng if rng is not None else np.random.default_rng(0))
    shortcuts = _PolicyShortcuts(planner) if cfg.smoothing else None
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    scores = tree_betweenness(rm.graph(), roots, shortcuts, timings)
    timings["total"] = time.perf_counter() - t0
    return CriticalityResult(scores, roots, cfg.smoothing, shortcuts.rolled_out if shortcuts else 0, timings)
