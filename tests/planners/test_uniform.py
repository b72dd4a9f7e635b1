"""Uniform PRM end to end: statistical success, validated paths, determinism, results."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.collision import CollisionChecker, CollisionConfig
from cprm.planners.base import PRMConfig
from cprm.planners.uniform import UniformPRM
from cprm.roadmap import RoadmapConfig
from cprm.validation import validate_path
from cprm.worlds import BoxWorld, generate_world


def _plan(world: BoxWorld, n: int, seed: int, **cfg: object):
    checker = CollisionChecker.point_robot(world)
    q = world.queries[0]
    return checker, UniformPRM(checker, PRMConfig(n=n, seed=seed, **cfg)).plan(q.start, q.goal)  # type: ignore[arg-type]


def _assert_valid(checker: CollisionChecker, result) -> None:
    report = validate_path(checker.world, checker.space, result.path, checker.resolution / 10)
    assert report.valid, f"segment {report.bad_segment} hits at {report.bad_state}"
    assert report.length == pytest.approx(result.cost)


def test_success_on_100_easy_worlds_and_every_path_validates() -> None:
    successes = 0
    for seed in range(100):
        world = generate_world("narrow2d", seed, {"gap": 0.05})
        checker, result = _plan(world, 2000, seed)
        if result.success:
            successes += 1
            _assert_valid(checker, result)
    assert successes >= 95


def test_success_on_3d_easy_worlds() -> None:
    successes = 0
    for seed in range(20):
        world = generate_world("narrow3d", seed, {"gap": 0.15, "walls": 1})
        checker, result = _plan(world, 2000, seed)
        if result.success:
            successes += 1
            _assert_valid(checker, result)
    assert successes >= 18


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10**6),
    gap=st.floats(0.01, 0.1),
    walls=st.integers(0, 3),
    n=st.integers(50, 1500),
    connection=st.sampled_from(["radius", "knearest"]),
    query=st.sampled_from(["radius", "global"]),
)
def test_every_returned_path_is_collision_free(seed: int, gap: float, walls: int, n: int, connection: str, query: str) -> None:
    world = generate_world("narrow2d", seed, {"gap": gap, "walls": walls})
    checker, result = _plan(world, n, seed, roadmap=RoadmapConfig(connection=connection), query_connection=query)  # type: ignore[arg-type]
    if result.success:
        _assert_valid(checker, result)
    else:
        assert math.isinf(result.cost) and len(result.path) == 0


def test_validator_catches_a_path_through_a_wall() -> None:
    world = generate_world("narrow2d", 0, {"walls": 1})
    checker = CollisionChecker.point_robot(world)
    through = np.array([[0.05, 0.5], [0.95, 0.5]])
    gap_y = world.exact[1]
    if abs(gap_y - 0.5) < 0.05:
        through[:, 1] = 0.95
    report = validate_path(world, checker.space, through, 0.0005)
    assert not report.valid and report.bad_segment == 0


def test_same_seed_same_result_and_different_seed_differs() -> None:
    world = generate_world("narrow2d", 7)
    _, a = _plan(world, 800, 3)
    _, b = _plan(world, 800, 3)
    _, c = _plan(world, 800, 4)
    np.testing.assert_array_equal(a.roadmap.nodes, b.roadmap.nodes)
    np.testing.assert_array_equal(a.path, b.path)
    assert not np.array_equal(a.roadmap.nodes, c.roadmap.nodes)


def test_result_json_has_the_documented_fields() -> None:
    world = generate_world("narrow2d", 2, {"gap": 0.05})
    _, result = _plan(world, 500, 0)
    data = json.loads(json.dumps(result.to_json(roadmap=True)))
    assert {"success", "cost", "path", "timings", "roadmap"} <= set(data)
    t = data["timings"]
    assert {"prepare", "sample", "connect", "build", "link", "search", "query", "total"} == set(t)
    assert all(v >= 0 for v in t.values())
    assert t["total"] == pytest.approx(t["build"] + t["query"], rel=1e-12)
    assert data["roadmap"]["nodes"] == 500 and len(data["roadmap"]["states"]) == 500
    assert data["roadmap"]["edges"] == len(data["roadmap"]["edge_list"]) == result.roadmap.n_edges
    assert "states" not in result.to_json()["roadmap"]
    assert data["radius"] == pytest.approx(result.build.radius)


def test_radius_uses_estimated_free_volume() -> None:
    world = generate_world("narrow2d", 5)
    checker = CollisionChecker.point_robot(world, CollisionConfig(sweep="discrete"))
    planner = UniformPRM(checker, PRMConfig(n=3000, seed=1)).build()
    # Free fraction from rejection sampling is close to the exact one.
    assert planner.build_.free_volume == pytest.approx(world.free_fraction(), abs=0.02)


def test_roadmap_serves_many_queries() -> None:
    world = generate_world("narrow2d", 11, {"gap": 0.05})
    checker = CollisionChecker.point_robot(world, CollisionConfig())
    planner = UniformPRM(checker, PRMConfig(n=1500, seed=0)).build()
    roadmap = planner.roadmap_
    rng = np.random.default_rng(0)
    for _ in range(5):
        start = np.array([0.03, rng.uniform(0.1, 0.9)])
        goal = np.array([0.97, rng.uniform(0.1, 0.9)])
        result = planner.plan(start, goal)
        assert result.roadmap is roadmap
        if result.success:
            _assert_valid(checker, result)
