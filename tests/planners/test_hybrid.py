"""Hybrid PRM: the Exp3 arithmetic by hand, the obstacle-biased samplers, and the planner end to end."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.planners.hybrid import SAMPLERS, HybridConfig, HybridPRM, exp3_update, sampler_probabilities
from cprm.roadmap import Roadmap, RoadmapConfig
from cprm.samplers import (
    BridgeSampler,
    GaussianSampler,
    RandomizedBridgeSampler,
    UniformSampler,
    gaussian_partners,
)
from cprm.spaces import BoxSpace, SE2Space, SE3Space
from cprm.validation import validate_path
from cprm.worlds import BoxWorld, generate_world


@pytest.fixture(scope="module")
def checker() -> CollisionChecker:
    return CollisionChecker.point_robot(generate_world("narrow2d", 0))


def _clearance(world: BoxWorld, x: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest box or bound (0 inside a box)."""
    to_bounds = np.minimum(x - world.bounds[:, 0], world.bounds[:, 1] - x).min(axis=1)
    to_boxes = np.linalg.norm(x[:, None, :] - np.clip(x[:, None, :], world.mins, world.maxs), axis=2).min(axis=1)
    return np.minimum(to_bounds, to_boxes)


def _in_gap(world: BoxWorld, x: np.ndarray) -> np.ndarray:
    """Points whose x lies within some wall's thickness (so, being free, in its gap)."""
    return ((x[:, None, 0] >= world.mins[:, 0]) & (x[:, None, 0] <= world.maxs[:, 0])).any(axis=1)


# -- the bandit's arithmetic -----------------------------------------------------------


def test_exp3_step_by_hand() -> None:
    # K = 3, lambda_h = 0.5, w = (1, 1, 1): p0 = 0.5 * 1/3 + 0.5/3 = 1/3 each.
    p0, p = sampler_probabilities([1.0, 1.0, 1.0], [1.0, 1.0, 1.0], 0.5)
    assert p0 == pytest.approx([1 / 3, 1 / 3, 1 / 3]) and p == pytest.approx(p0)
    # Sampler 2 earns r = 0.5: r_hat = 0.5 / (1/3) = 1.5, factor exp(0.5 * 1.5 / 3) = exp(0.25) = 1.2840254.
    w = exp3_update([1.0, 1.0, 1.0], p0, 2, 0.5, 0.5)
    assert w == pytest.approx([1.0, 1.0, 1.2840254])
    # sum(w) = 3.2840254: p0 = 0.5 * (0.3045043, 0.3045043, 0.3909914) + 1/6 = (0.3189188, 0.3189188, 0.3621624).
    # Costs (1, 2, 4): p0 / c = (0.3189188, 0.1594594, 0.0905406), sum 0.5689188,
    # so p = (0.5605700, 0.2802850, 0.1591451).
    p0, p = sampler_probabilities(w, [1.0, 2.0, 4.0], 0.5)
    assert p0 == pytest.approx([0.3189188, 0.3189188, 0.3621624], abs=1e-6)
    assert p == pytest.approx([0.5605700, 0.2802850, 0.1591451], abs=1e-6)


def test_a_batch_update_equals_the_updates_one_by_one() -> None:
    p0 = np.array([0.5, 0.3, 0.2])
    chosen, rewards = [0, 2, 2, 1, 0], [1.0, 0.2, 0.7, 0.0, 0.05]
    one_by_one = np.ones(3)
    for c, r in zip(chosen, rewards):
        one_by_one = exp3_update(one_by_one, p0, c, r, 0.3)
    assert exp3_update(np.ones(3), p0, chosen, rewards, 0.3) == pytest.approx(one_by_one)


def test_huge_weights_are_rescaled_without_changing_probabilities() -> None:
    w = np.array([9e99, 1.0, 1.0])
    p0 = np.array([0.8, 0.1, 0.1])
    out = exp3_update(w, p0, 0, 1.0, 1.0)
    assert np.all(np.isfinite(out)) and out.max() == 1.0
    # Unscaled, w_0 = 9e99 * exp(1 * (1 / 0.8) / 3) = 1.37e100 would pass 1e100.
    unscaled = np.array([9e99 * math.exp(1.25 / 3), 1.0, 1.0])
    for a, b in zip(sampler_probabilities(out, [1, 2, 3], 0.4), sampler_probabilities(unscaled, [1, 2, 3], 0.4)):
        assert a == pytest.approx(b, rel=1e-12)


@settings(max_examples=100, deadline=None)
@given(
    weights=st.lists(st.floats(1e-30, 1e30), min_size=3, max_size=3),
    costs=st.lists(st.floats(1e-3, 1e6), min_size=3, max_size=3),
    lam=st.floats(1e-3, 1.0),
)
def test_probabilities_sum_to_one_and_keep_the_exploration_floor(weights: list[float], costs: list[float], lam: float) -> None:
    p0, p = sampler_probabilities(weights, costs, lam)
    assert p0.sum() == pytest.approx(1.0) and p.sum() == pytest.approx(1.0)
    assert np.all(p0 >= lam / 3 * (1 - 1e-12)) and np.all(p >= 0)


# -- samplers ------------------------------------------------------------------------


@pytest.mark.parametrize("space", [BoxSpace.unit(2), SE2Space(), SE3Space()], ids=lambda s: s.name)
def test_gaussian_partners_are_isotropic_in_the_metric(space, rng: np.random.Generator) -> None:
    q = space.sample_uniform(20_000, rng)
    d = space.distance(q, gaussian_partners(space, q, 0.01, rng))
    # |q2 - q1|^2 / sigma^2 is chi-squared with one degree of freedom per manifold dimension.
    assert np.mean(d**2) / 0.01**2 == pytest.approx(space.manifold_dim, rel=0.05)
    assert np.allclose(space.normalize(q), q)


def test_gaussian_samples_are_free_and_hug_obstacles(checker: CollisionChecker, rng: np.random.Generator) -> None:
    sigma = 0.01
    batch = GaussianSampler(checker, sigma).sample(300, rng)
    assert len(batch.states) == 300 and checker.check_states(batch.states).all()
    # Each kept state had a colliding partner a Rayleigh(sigma) distance away: P(> 5 sigma) = 4e-6.
    assert np.all(_clearance(checker.world, batch.states) <= 5 * sigma)
    assert batch.checks_per_sample >= 2


def test_gaussian_samples_are_closer_to_walls_than_uniform(checker: CollisionChecker, rng: np.random.Generator) -> None:
    gauss = GaussianSampler(checker).sample(500, rng).states
    uniform = UniformSampler(checker).sample(500, rng).states
    assert np.median(_clearance(checker.world, gauss)) < 0.7 * np.median(_clearance(checker.world, uniform))


def test_bridge_midpoints_are_free_and_find_the_gaps(checker: CollisionChecker, rng: np.random.Generator) -> None:
    sigma = 0.02
    batch = BridgeSampler(checker, sigma).sample(200, rng)
    assert len(batch.states) == 200 and checker.check_states(batch.states).all()
    # A midpoint lies within half its pair's (Rayleigh) separation of a colliding state.
    assert np.all(_clearance(checker.world, batch.states) <= 2.5 * sigma)
    assert _in_gap(checker.world, batch.states).mean() > 0.5
    assert _in_gap(checker.world, UniformSampler(checker).sample(200, rng).states).mean() < 0.05


def test_bridge_midpoints_in_se2_are_free_with_wrapped_angles(rng: np.random.Generator) -> None:
    world = generate_world("narrow2d", 3, {"gap": 0.1})
    se2 = CollisionChecker(world, SE2Space(world.bounds))
    states = BridgeSampler(se2, 0.05).sample(50, rng).states
    assert se2.check_states(states).all()
    assert np.all((states[:, 2] >= -math.pi) & (states[:, 2] < math.pi))


def test_rbb_mixes_bridge_tests_with_uniform_draws(checker: CollisionChecker, rng: np.random.Generator) -> None:
    m = 4000
    uniform = RandomizedBridgeSampler(checker, 0.02, bridge_probability=0.0).draw(m, rng)
    assert uniform.checks == m and checker.check_states(uniform.states).all()
    free = len(uniform.states) / m
    bridges = RandomizedBridgeSampler(checker, 0.02, bridge_probability=1.0).sample(100, rng).states
    assert checker.check_states(bridges).all() and _in_gap(checker.world, bridges).mean() > 0.5
    half = RandomizedBridgeSampler(checker, 0.02).draw(m, rng)
    # Half the draws are uniform (bridges are rare at this sigma): about half the free share is kept.
    assert 0.4 * free < len(half.states) / m < 0.6 * free
    assert checker.check_states(half.states).all() and half.checks > m


@pytest.mark.parametrize("make", [lambda c: GaussianSampler(c, 0.0), lambda c: BridgeSampler(c, -1.0),
                                  lambda c: GaussianSampler(c, math.nan),
                                  lambda c: RandomizedBridgeSampler(c, bridge_probability=1.5)])
def test_bad_sampler_settings_raise(checker: CollisionChecker, make) -> None:
    with pytest.raises(CprmInputError):
        make(checker)


# -- the planner ---------------------------------------------------------------------


def test_hybrid_prm_finds_valid_paths_on_easy_worlds() -> None:
    successes = 0
    for seed in range(4):
        world = generate_world("narrow2d", seed, {"gap": 0.05})
        checker = CollisionChecker.point_robot(world)
        q = world.queries[0]
        result = HybridPRM(checker, HybridConfig(n=2000, seed=seed)).plan(q.start, q.goal)
        assert result.planner == "hybrid" and set(result.timings) == {
            "prepare", "sample", "connect", "build", "link", "search", "query", "total"}
        if result.success:
            successes += 1
            report = validate_path(world, checker.space, result.path, resolution=5e-4)
            assert report.valid, f"segment {report.bad_segment} hits at {report.bad_state}"
            assert report.length == pytest.approx(result.cost)
    assert successes >= 3


def test_roadmap_is_the_radius_graph_of_its_nodes_and_stats_add_up() -> None:
    world = generate_world("narrow2d", 1)
    checker = CollisionChecker.point_robot(world)
    cfg = HybridConfig(n=800, seed=5, batch=16, lambda_h=0.3)
    planner = HybridPRM(checker, cfg).build()
    rm, info = planner.roadmap_, planner.build_
    assert rm.n_nodes == 800 and checker.check_states(rm.nodes).all()
    ref = Roadmap(checker, rm.nodes)
    ref.connect_radius(info.radius)
    mine = {(int(i), int(j)) for i, j in zip(*rm.edges()[:2])}
    assert mine == {(int(i), int(j)) for i, j in zip(*ref.edges()[:2])}
    stats = planner.sampler_stats_
    assert set(stats) == set(SAMPLERS) and sum(s["nodes"] for s in stats.values()) == 800
    assert sum(s["p"] for s in stats.values()) == pytest.approx(1.0)
    assert all(s["p0"] >= 0.3 / 3 - 1e-12 for s in stats.values())
    assert stats["gaussian"]["nodes"] > 0 and stats["rbb"]["nodes"] > 0


def test_same_seed_same_roadmap_other_seed_another() -> None:
    world = generate_world("narrow2d", 2)

    def build(seed: int) -> Roadmap:
        return HybridPRM(CollisionChecker.point_robot(world), HybridConfig(n=300, seed=seed)).build().roadmap_

    a, b, c = build(7), build(7), build(8)
    assert np.array_equal(a.nodes, b.nodes)
    for x, y in zip(a.edges(), b.edges()):
        assert np.array_equal(x, y)
    assert not np.array_equal(a.nodes, c.nodes)


def test_knearest_roadmap_and_an_obstacle_free_world() -> None:
    world = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.zeros((0, 2)), np.zeros((0, 2)))
    checker = CollisionChecker.point_robot(world)
    # No obstacles: the bridge test barely finds anything, and the build must not stall.
    planner = HybridPRM(checker, HybridConfig(n=200, roadmap=RoadmapConfig(connection="knearest"))).build()
    assert planner.roadmap_.n_nodes == 200 and planner.build_.k is not None
    assert planner.plan([0.1, 0.1], [0.9, 0.9]).success


@pytest.mark.parametrize(
    "bad",
    [
        {"lambda_h": 0.0},
        {"lambda_h": -0.1},
        {"lambda_h": 1.5},
        {"lambda_h": math.nan},
        {"sigma": 0.0},
        {"sigma": math.inf},
        {"batch": 0},
        {"batch": 2.5},
        {"batch": True},
        {"rbb_bridge_probability": 1.1},
        {"n": 0},
        {"query_connection": "nearest"},
    ],
)
def test_bad_config_values_raise(bad: dict) -> None:
    with pytest.raises(CprmInputError):
        HybridConfig(**bad)
