"""Criticality on PRM-RL roadmaps: plain betweenness matches networkx on the directed
graph, and smoothing asks the policy, by the edge rule, whether a shortcut holds."""

from __future__ import annotations

import networkx as nx
import numpy as np

from cprm.labels.criticality import CriticalityConfig
from cprm.labels.policy import policy_betweenness
from cprm.planners import prm_rl
from cprm.planners.prm_rl import PRMRL, PRMRLConfig
from nav.helpers import grid, room
from nav.test_prm_rl import straight_policy


def two_rooms():
    cells = room(100, 40)
    cells[50, :] = 100
    cells[50, 15:25] = 0  # a 1 m door at (5.0, 2.0)
    return grid(cells)


def planner(seed=0, n=40):
    return PRMRL(two_rooms(), straight_policy(), PRMRLConfig(n=n, seed=seed, max_edge_length=3.0, trials=2,
                                                            noise=False)).build()


def test_without_smoothing_it_is_directed_betweenness():
    p = planner()
    res = policy_betweenness(p, CriticalityConfig(smoothing=False))
    rm = p.roadmap_
    g = nx.DiGraph()
    g.add_nodes_from(range(rm.n_nodes))
    g.add_weighted_edges_from(zip(rm.src.tolist(), rm.dst.tolist(), rm.weight.tolist()))
    want = nx.betweenness_centrality(g, normalized=False, weight="weight")
    np.testing.assert_allclose(res.scores, [want[v] for v in range(rm.n_nodes)], atol=1e-9)
    assert res.motions_checked == 0


def test_smoothing_only_removes_credit_and_the_door_keeps_it():
    """A node's smoothed credit is its plain credit less the children the policy can reach
    from its parent directly, so it never grows; the door's node stays on top."""
    p = planner(seed=1, n=60)
    smooth = policy_betweenness(p, CriticalityConfig())
    plain = policy_betweenness(p, CriticalityConfig(smoothing=False))
    assert np.all(smooth.scores <= plain.scores + 1e-9) and smooth.scores.sum() < plain.scores.sum()
    to_door = np.linalg.norm(p.roadmap_.nodes - [5.0, 2.0], axis=1)
    assert to_door[np.argmax(smooth.scores)] < 1.0
    # each tested shortcut gets one screening trial, and its second only if that arrived
    assert smooth.motions_checked > 0
    assert smooth.motions_checked <= p.stats["label_rollouts"] < 2 * smooth.motions_checked


def test_fewer_valid_shortcuts_never_lower_a_score(monkeypatch):
    good = policy_betweenness(planner(seed=2), CriticalityConfig())
    real = prm_rl.rollout

    def nothing_arrives(*args, **kwargs):
        res = real(*args, **kwargs)
        res.reached[:] = False
        return res

    p = planner(seed=2)  # built with the real policy; only the shortcut tests fail now
    monkeypatch.setattr(prm_rl, "rollout", nothing_arrives)
    strict = policy_betweenness(p, CriticalityConfig())
    assert np.all(strict.scores >= good.scores - 1e-9) and strict.scores.sum() > good.scores.sum()
