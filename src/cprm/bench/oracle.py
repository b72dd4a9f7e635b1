"""Perfect criticality for Critical PRM-RL: labels of the held-out floor itself in place
of the network's prediction.

The bound on what a better network could gain on a floor: the floor is labelled as
the training floors were (PRM-RL roadmaps of the training n, policy betweenness with
smoothing, every node a root), and a candidate's criticality is estimated from the
labels of its nearest labelled nodes. That labelling is not a planner and is not timed
(``benchmarks/bench_critical_prm_rl_oracle.py``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from cprm.errors import CprmInputError

#: Nodes of each labelled roadmap: the training floors' n.
LABEL_NODES = 200


class LabelOracle:
    """A stand-in for a :class:`~cprm.learning.model.CriticalityModel` whose prediction at
    a state is expm1 of the mean log(1 + label) of its ``neighbours`` nearest labelled
    nodes: the best prediction under the network's own loss (squared error on
    log(1 + label)), estimated locally. It takes ``model``'s spec and preset, so the
    planner's checks, Γ and λ are the model's."""

    name = "label-oracle"

    def __init__(self, model: Any, states: NDArray[np.float64], scores: NDArray[np.float64], neighbours: int = 8):
        states = np.asarray(states, dtype=np.float64)
        scores = np.asarray(scores, dtype=np.float64)
        if states.ndim != 2 or len(states) != len(scores) or not len(states):
            raise CprmInputError(f"oracle labels need one score per labelled state, got {len(scores)} scores for "
                                 f"{len(states)} states", field="labels")
        if neighbours < 1:
            raise CprmInputError(f"neighbours must be at least 1, got {neighbours}", field="neighbours")
        self.spec, self.preset = model.spec, model.preset
        self._tree = cKDTree(states)
        self._log = np.log1p(np.maximum(scores, 0.0))
        self._k = min(int(neighbours), len(states))

    def condition(self, world: Any) -> None:
        """No world input: the labels are the floor's."""
        return None

    def predict(self, world: Any, states: NDArray[np.float64], inputs: Any = None,
                timings: dict[str, float] | None = None) -> NDArray[np.float64]:
        t0 = time.perf_counter()
        _, idx = self._tree.query(np.asarray(states, dtype=np.float64), k=self._k)
        out = np.expm1(self._log[np.asarray(idx).reshape(len(states), -1)].mean(axis=1))
        if timings is not None:
            timings["network"] = time.perf_counter() - t0
        return out


def label_roadmap(world: Any, policy: Any, seed: int, n: int = LABEL_NODES
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The nodes and smoothed policy betweenness of one ``n``-node PRM-RL roadmap of
    ``world`` (the labeller's rule, :func:`cprm.labels.job.label_floor`)."""
    from cprm.labels.criticality import CriticalityConfig
    from cprm.labels.policy import policy_betweenness
    from cprm.planners.prm_rl import PRMRL, PRMRLConfig

    planner = PRMRL(world, policy, PRMRLConfig(n=n, seed=seed))
    labels = policy_betweenness(planner, CriticalityConfig(None, True), np.random.default_rng(seed))
    assert planner.roadmap_ is not None
    return planner.roadmap_.nodes, labels.scores
