"""Betweenness with smoothing: networkx oracle, canonical graphs, sampling, smoothing geometry."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import sparse

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.labels.criticality import CriticalityConfig, betweenness, choose_roots, tree_betweenness
from cprm.planners.base import PRMConfig
from cprm.planners.uniform import UniformPRM
from cprm.roadmap import Roadmap
from cprm.worlds import BoxWorld, generate_world


def _csr(g: nx.Graph) -> sparse.csr_array:
    n = g.number_of_nodes()
    rows, cols, vals = [], [], []
    for u, v, w in g.edges(data="weight", default=1.0):
        rows += [u, v]
        cols += [v, u]
        vals += [w, w]
    return sparse.csr_array((vals, (rows, cols)), shape=(n, n))


def _nx_exact(g: nx.Graph) -> np.ndarray:
    b = nx.betweenness_centrality(g, normalized=False, weight="weight")
    return np.array([b[k] for k in range(g.number_of_nodes())])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(2, 60), p=st.floats(0.05, 0.5))
def test_exact_unsmoothed_equals_twice_networkx_on_random_weighted_graphs(seed: int, n: int, p: float) -> None:
    g = nx.gnp_random_graph(n, p, seed=seed)
    rng = np.random.default_rng(seed)
    for u, v in g.edges:
        g[u][v]["weight"] = float(rng.uniform(0.1, 2.0))  # continuous weights: unique shortest paths
    ours = tree_betweenness(_csr(g), np.arange(n))
    np.testing.assert_allclose(ours, 2 * _nx_exact(g), atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_unsmoothed_equals_twice_networkx_on_prm_graphs(seed: int) -> None:
    world = generate_world("narrow2d", seed, {"gap": 0.05})
    roadmap = UniformPRM(CollisionChecker.point_robot(world), PRMConfig(n=400, seed=seed)).build().roadmap_
    i, j, w = roadmap.edges()
    g = nx.Graph()
    g.add_nodes_from(range(roadmap.n_nodes))
    g.add_weighted_edges_from(zip(i.tolist(), j.tolist(), w.tolist()))
    result = betweenness(roadmap, CriticalityConfig(roots=None, smoothing=False))
    np.testing.assert_allclose(result.scores, 2 * _nx_exact(g), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("n", [2, 5, 9])
def test_path_graph_known_answer(n: int) -> None:
    g = nx.path_graph(n)
    k = np.arange(n)
    np.testing.assert_allclose(tree_betweenness(_csr(g), np.arange(n)), 2 * k * (n - 1 - k))


def test_star_and_kite_known_answers() -> None:
    star = nx.star_graph(6)  # centre 0 and 6 leaves
    scores = tree_betweenness(_csr(star), np.arange(7))
    np.testing.assert_allclose(scores, [6 * 5, 0, 0, 0, 0, 0, 0])
    kite = nx.krackhardt_kite_graph()
    rng = np.random.default_rng(0)
    for u, v in kite.edges:
        kite[u][v]["weight"] = float(rng.uniform(1.0, 1.5))
    np.testing.assert_allclose(tree_betweenness(_csr(kite), np.arange(10)), 2 * _nx_exact(kite), atol=1e-9)


def test_disconnected_graph_counts_only_reachable_pairs() -> None:
    g = nx.disjoint_union(nx.path_graph(3), nx.path_graph(4))
    np.testing.assert_allclose(tree_betweenness(_csr(g), np.arange(7)), [0, 2, 0, 0, 4, 4, 0])


def test_sampled_roots_are_unbiased_up_to_m_over_n() -> None:
    g = nx.random_geometric_graph(60, 0.3, seed=3)
    pos = nx.get_node_attributes(g, "pos")
    for u, v in g.edges:
        g[u][v]["weight"] = float(np.hypot(*np.subtract(pos[u], pos[v])))
    graph = _csr(g)
    n, m, draws = 60, 15, 600
    exact = tree_betweenness(graph, np.arange(n))
    rng = np.random.default_rng(1)
    mean = np.mean([tree_betweenness(graph, choose_roots(n, m, rng)) for _ in range(draws)], axis=0)
    expected = exact * m / n
    # Aggregate relative error of the Monte Carlo mean; a biased estimator (e.g. the
    # wrong scale, or roots drawn with replacement) is far outside this.
    assert np.abs(mean - expected).sum() / expected.sum() < 0.05
    assert np.corrcoef(mean, exact)[0, 1] > 0.99


def test_smoothing_hand_built_corner() -> None:
    """A - A' - B - C around the corner of a box: only the corner node B bends paths."""
    world = BoxWorld(np.array([[0.0, 1], [0, 1]]), [[0.2, 0.0]], [[1.0, 0.8]])
    checker = CollisionChecker.point_robot(world)
    nodes = np.array([[0.1, 0.1], [0.1, 0.5], [0.1, 0.9], [0.9, 0.9]])
    rm = Roadmap(checker, nodes)
    rm.add_checked_edges([0, 1, 2], [1, 2, 3])
    assert rm.n_edges == 3
    smooth = betweenness(rm, CriticalityConfig(smoothing=True))
    np.testing.assert_allclose(smooth.scores, [0, 0, 4, 0])
    plain = betweenness(rm, CriticalityConfig(smoothing=False))
    np.testing.assert_allclose(plain.scores, [0, 4, 4, 0])


def test_smoothing_in_open_space_gives_nothing() -> None:
    empty = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.zeros((0, 2)), np.zeros((0, 2)))
    rm = UniformPRM(CollisionChecker.point_robot(empty), PRMConfig(n=300, seed=0)).build().roadmap_
    assert betweenness(rm, CriticalityConfig(smoothing=True)).scores.sum() == 0
    assert betweenness(rm, CriticalityConfig(smoothing=False)).scores.sum() > 0


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_smoothed_criticality_concentrates_at_the_gap_mouths(seed: int) -> None:
    world = generate_world("narrow2d", seed, {"walls": 1, "gap": 0.04})
    planner = UniformPRM(CollisionChecker.point_robot(world), PRMConfig(n=2000, seed=seed)).build()
    rm = planner.roadmap_
    result = betweenness(rm, CriticalityConfig(roots=None, smoothing=True))
    critical = result.scores > 0
    assert critical.sum() >= 2, "the roadmap must cross the gap for this test to mean anything"
    gap = world.exact[:2]
    dist = np.linalg.norm(rm.nodes - gap, axis=1)
    radius = planner.build_.radius
    # The top-scored states sit at the mouths, within about one connection radius.
    top = np.argsort(result.scores)[-5:]
    assert np.all(dist[top] < 1.5 * radius)
    # Almost none lie in open space, far from the gap.
    far = dist > 3 * radius
    assert critical[far].mean() < 0.01
    assert (critical & far).sum() <= 0.1 * critical.sum()
    # Without smoothing, open space is full of positive scores.
    plain = betweenness(rm, CriticalityConfig(smoothing=False))
    assert (plain.scores[far] > 0).mean() > 0.5


def test_roots_validation_and_determinism() -> None:
    rng = np.random.default_rng(0)
    assert len(set(choose_roots(50, 20, rng).tolist())) == 20
    with pytest.raises(CprmInputError, match="exceeds"):
        choose_roots(10, 11, rng)
    with pytest.raises(CprmInputError, match="empty roadmap"):
        choose_roots(0, None, rng)
    with pytest.raises(CprmInputError, match="positive integer"):
        CriticalityConfig(roots=0)
    world = generate_world("narrow2d", 4, {"gap": 0.05})
    rm = UniformPRM(CollisionChecker.point_robot(world), PRMConfig(n=500, seed=0)).build().roadmap_
    a = betweenness(rm, CriticalityConfig(roots=100), np.random.default_rng(7))
    b = betweenness(rm, CriticalityConfig(roots=100), np.random.default_rng(7))
    np.testing.assert_array_equal(a.scores, b.scores)
    np.testing.assert_array_equal(a.roots, b.roots)


def test_cache_layouts_and_root_batches_give_identical_scores(monkeypatch: pytest.MonkeyPatch) -> None:
    import cprm.labels.criticality as crit

    world = generate_world("narrow2d", 8, {"gap": 0.04})
    rm = UniformPRM(CollisionChecker.point_robot(world), PRMConfig(n=600, seed=2)).build().roadmap_
    reference = betweenness(rm, CriticalityConfig(smoothing=True))
    assert (reference.scores > 0).any()
    monkeypatch.setattr(crit, "DENSE_SHORTCUT_TABLE", 0)  # sorted-key cache
    monkeypatch.setattr(crit, "BATCH_ENTRIES", 600 * 37)  # many Dijkstra batches share the cache
    other = betweenness(rm, CriticalityConfig(smoothing=True))
    np.testing.assert_array_equal(other.scores, reference.scores)
    assert other.motions_checked == reference.motions_checked
