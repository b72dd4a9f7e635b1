"""Roadmaps: PRM* constants, connection strategies against brute force, components, queries."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.arrays import symmetric_csr_arrays
from cprm.collision import CollisionChecker, CollisionConfig
from cprm.errors import CprmInputError
from cprm.roadmap import Roadmap, prm_star_gamma, prm_star_k, prm_star_radius, unit_ball_volume
from cprm.samplers import UniformSampler
from cprm.worlds import BoxWorld, generate_world
from reference import reference_motion_free


def test_unit_ball_volumes() -> None:
    assert unit_ball_volume(2) == pytest.approx(math.pi)
    assert unit_ball_volume(3) == pytest.approx(4 * math.pi / 3)
    assert unit_ball_volume(6) == pytest.approx(math.pi**3 / 6)


def test_prm_star_radius_known_answers() -> None:
    # gamma* = 2 (1 + 1/d)^(1/d) (mu / zeta_d)^(1/d), worked by hand for mu = 1.
    assert prm_star_gamma(2, 1.0) == pytest.approx(2 * math.sqrt(1.5 / math.pi))
    assert prm_star_gamma(3, 1.0) == pytest.approx(2 * (4 / 3) ** (1 / 3) * (3 / (4 * math.pi)) ** (1 / 3))
    r = prm_star_radius(1000, 2, 1.0, gamma_multiplier=1.0)
    assert r == pytest.approx(2 * math.sqrt(1.5 / math.pi) * math.sqrt(math.log(1000) / 1000))
    assert r == pytest.approx(0.11486, abs=1e-4)
    assert prm_star_radius(1000, 2, 1.0, gamma_multiplier=2.0) == pytest.approx(2 * r)
    # Halving the free volume shrinks r_n by sqrt(2) in 2D.
    assert prm_star_radius(1000, 2, 0.5, 1.0) == pytest.approx(r / math.sqrt(2))
    assert prm_star_k(1000, 2) == 29  # ceil(e * 1.5 * ln 1000) = ceil(28.17)
    with pytest.raises(CprmInputError):
        prm_star_radius(0, 2, 1.0)


def _sampled_roadmap(seed: int, n: int, world: BoxWorld | None = None) -> Roadmap:
    world = world or generate_world("narrow2d", seed, {"gap": 0.05})
    checker = CollisionChecker.point_robot(world, CollisionConfig(resolution=0.01))
    states = UniformSampler(checker).sample(n, np.random.default_rng(seed)).states
    return Roadmap(checker, states)


def _pairwise_valid(rm: Roadmap, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Reference motion validity, one motion at a time through the dense discretisation."""
    return np.array([reference_motion_free(rm.checker, a, b) for a, b in zip(rm.nodes[i], rm.nodes[j])], dtype=bool)


def _edge_set(rm: Roadmap) -> set[tuple[int, int]]:
    i, j, _ = rm.edges()
    return set(zip(i.tolist(), j.tolist()))


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), radius=st.floats(0.05, 0.25))
def test_connect_radius_equals_brute_force(seed: int, radius: float) -> None:
    rm = _sampled_roadmap(seed, 120)
    rm.connect_radius(radius)
    d = np.linalg.norm(rm.nodes[:, None] - rm.nodes[None], axis=2)
    ci, cj = np.nonzero(np.triu(d <= radius, 1))
    ok = _pairwise_valid(rm, ci, cj)
    assert _edge_set(rm) == set(zip(ci[ok].tolist(), cj[ok].tolist()))
    i, j, w = rm.edges()
    np.testing.assert_allclose(w, np.linalg.norm(rm.nodes[i] - rm.nodes[j], axis=1))
    g = rm.graph
    assert (g != g.T).nnz == 0  # symmetric


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), k=st.integers(1, 15))
def test_connect_k_nearest_links_each_node_to_its_visible_k_nearest(seed: int, k: int) -> None:
    rm = _sampled_roadmap(seed, 100)
    rm.connect_k_nearest(k)
    d = np.linalg.norm(rm.nodes[:, None] - rm.nodes[None], axis=2)
    np.fill_diagonal(d, np.inf)
    nearest = np.argsort(d, axis=1)[:, :k]
    ii = np.repeat(np.arange(100), k)
    jj = nearest.ravel()
    ok = _pairwise_valid(rm, ii, jj)
    expected = {(min(a, b), max(a, b)) for a, b, v in zip(ii.tolist(), jj.tolist(), ok) if v}
    assert _edge_set(rm) == expected


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), use_radius=st.booleans())
def test_connect_subset_links_to_all_or_within_radius(seed: int, use_radius: bool) -> None:
    rm = _sampled_roadmap(seed, 80)
    rm.connect_radius(0.1)
    before = _edge_set(rm)
    subset = np.array([3, 17, 42])
    radius = 0.5 if use_radius else None
    rm.connect_subset(subset, radius)
    ii = np.repeat(subset, 80)
    jj = np.tile(np.arange(80), 3)
    keep = ii != jj
    if radius is not None:
        keep &= np.linalg.norm(rm.nodes[ii] - rm.nodes[jj], axis=1) <= radius
    ii, jj = ii[keep], jj[keep]
    ok = _pairwise_valid(rm, ii, jj)
    expected = before | {(min(a, b), max(a, b)) for a, b, v in zip(ii.tolist(), jj.tolist(), ok) if v}
    assert _edge_set(rm) == expected
    n_edges = rm.n_edges
    rm.connect_subset(subset, radius)  # idempotent: no duplicate edges
    assert rm.n_edges == n_edges
    with pytest.raises(CprmInputError, match="subset indices"):
        rm.connect_subset([80])


def test_global_connection_reaches_across_the_space() -> None:
    empty = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.zeros((0, 2)), np.zeros((0, 2)))
    rm = _sampled_roadmap(0, 50, empty)
    rm.connect_subset([0])
    i, j, _ = rm.edges()
    assert rm.n_edges == 49 and set(i.tolist()) == {0}


def test_components_of_a_split_world() -> None:
    wall = BoxWorld(np.array([[0.0, 1], [0, 1]]), [[0.45, 0.0]], [[0.55, 1.0]])
    checker = CollisionChecker.point_robot(wall)
    left = np.column_stack([np.linspace(0.05, 0.4, 8), np.linspace(0.1, 0.9, 8)])
    right = left + [0.55, 0.0]
    rm = Roadmap(checker, np.vstack([left, right]))
    rm.connect_subset(np.arange(16))
    count, labels = rm.components()
    assert count == 2
    assert len(set(labels[:8])) == 1 and len(set(labels[8:])) == 1 and labels[0] != labels[8]
    assert not rm.query([0.1, 0.5], [0.9, 0.5], connect="global").success


def test_query_finds_the_shortest_roadmap_path_and_leaves_the_roadmap_alone() -> None:
    rm = _sampled_roadmap(4, 400)
    rm.connect_radius(0.12)
    edges_before = rm.n_edges
    world = rm.checker.world
    q = world.queries[0]
    res = rm.query(q.start, q.goal, connect="radius", radius=0.12)
    assert rm.n_edges == edges_before
    assert res.success
    np.testing.assert_array_equal(res.path[0], q.start)
    np.testing.assert_array_equal(res.path[-1], q.goal)
    assert res.cost == pytest.approx(np.linalg.norm(np.diff(res.path, axis=0), axis=1).sum())
    # Dijkstra's answer is a true shortest path: networkx on the roadmap plus the start
    # and goal links, built here from the reference motion check, agrees.
    g = nx.Graph()
    i, j, w = rm.edges()
    g.add_weighted_edges_from(zip(i.tolist(), j.tolist(), w.tolist()))
    for name, end in (("s", q.start), ("g", q.goal)):
        near = np.flatnonzero(np.linalg.norm(rm.nodes - end, axis=1) <= 0.12)
        for k in near:
            if reference_motion_free(rm.checker, end, rm.nodes[k]):
                g.add_edge(name, int(k), weight=float(np.linalg.norm(rm.nodes[k] - end)))
    assert res.cost == pytest.approx(nx.shortest_path_length(g, "s", "g", weight="weight"))
    glob = rm.query(q.start, q.goal, connect="global")
    assert glob.success and glob.cost <= res.cost + 1e-12


def test_query_rejects_bad_endpoints() -> None:
    rm = _sampled_roadmap(1, 50)
    rm.connect_radius(0.2)
    wall_x = rm.checker.world.mins[0, 0] + 0.01
    with pytest.raises(CprmInputError, match=r"goal \(.*\) is in collision"):
        rm.query([0.05, 0.5], [wall_x, 0.01], connect="global")
    with pytest.raises(CprmInputError, match="start .* out of bounds"):
        rm.query([-0.1, 0.5], [0.9, 0.5], connect="global")
    with pytest.raises(CprmInputError, match="needs the connection radius"):
        rm.query([0.05, 0.5], [0.95, 0.5])


def test_start_equal_to_goal() -> None:
    rm = _sampled_roadmap(2, 30)
    res = rm.query([0.05, 0.5], [0.05, 0.5], connect="radius", radius=0.1)
    assert res.success and res.cost == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 30), st.lists(st.tuples(st.integers(0, 29), st.integers(0, 29)), max_size=80), st.integers(0, 9))
def test_symmetric_csr_holds_both_directions_in_stable_row_order(n: int, pairs: list[tuple[int, int]],
                                                                 seed: int) -> None:
    """The counting sort gives the matrix of both edge directions, each row in the order
    a stable sort by row gives (Dijkstra's tie-breaking depends on it)."""
    edges = np.array([(a % n, b % n) for a, b in pairs if a % n != b % n], dtype=np.intp).reshape(-1, 2)
    i, j = edges[:, 0], edges[:, 1]
    w = np.random.default_rng(seed).uniform(0.1, 1.0, len(i))
    indptr, indices, data = symmetric_csr_arrays(n, i, j, w)
    rows, cols, vals = np.concatenate([i, j]), np.concatenate([j, i]), np.concatenate([w, w])
    order = np.argsort(rows, kind="stable")
    assert indptr.tolist() == np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))]).tolist()
    assert indices.tolist() == cols[order].tolist()
    assert data.tolist() == vals[order].tolist()
