"""PRM-RL: the edge rule (kept exactly when every rollout succeeds), directed edges,
queries, and path execution, with a scripted straight-line policy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig, NoiseConfig, RobotConfig
from cprm.nav.floors import FloorSet
from cprm.nav.policy import NavPolicy
from cprm.nav.rollout import RolloutResult, execute_path
from cprm.planners import prm_rl
from cprm.planners.prm_rl import PRMRL, PRMRLConfig, verify_edges
from nav.helpers import GoToGoal, grid, room, scripted_policy


def pillar_room():
    cells = room(80, 50)
    cells[35:45, 20:30] = 100  # a 1 m pillar in the middle
    return grid(cells)


#: Tests use a tight goal tolerance, so that trial starts (within it of a node) and
#: arrivals (within it of the goal) stay close to the straight segment.
TOLERANCE = 0.1


def straight_policy():
    return scripted_policy(NavConfig(robot=RobotConfig(goal_tolerance=TOLERANCE), noise=NoiseConfig.none()))


def segment_clear(world, radius, a, b):
    """Whether a disc of ``radius`` swept straight from each a[k] to b[k] stays off blocked cells."""
    fs = FloorSet([world], radius, margin=0.0)
    return fs.segment_free(np.atleast_2d(a), np.atleast_2d(b), 0)


def test_edge_is_kept_exactly_when_every_trial_succeeds(monkeypatch):
    outcomes = np.array([[True] * 20, [True] * 19 + [False], [False] * 20, [True] * 20])

    def fake_rollout(policy, floors, floor, start, goal, rng, config, group=None):
        n = len(start)
        assert n == outcomes.size
        return RolloutResult(outcomes.ravel(), ~outcomes.ravel(), np.ones(n, dtype=np.int64), np.full(n, 2.0))

    monkeypatch.setattr(prm_rl, "rollout", fake_rollout)
    pol = scripted_policy()
    fs = FloorSet([grid(room())], 0.3)
    t = verify_edges(pol, fs, 0, np.zeros((4, 2)), np.ones((4, 2)), 20, np.random.default_rng(0), pol.config,
                     stop_early=False)
    np.testing.assert_array_equal(t.successes, [20, 19, 0, 20])
    np.testing.assert_array_equal(t.kept(20), [True, False, False, True])
    np.testing.assert_allclose(t.mean_length[[0, 1, 3]], 2.0)
    np.testing.assert_array_equal(t.collisions, [0, 1, 20, 0])  # every failure here collided


def test_straight_line_policy_keeps_the_edges_that_miss_the_pillar():
    world = pillar_room()
    pol = straight_policy()
    planner = PRMRL(world, pol, PRMRLConfig(n=40, seed=1, max_edge_length=4.0, trials=3, noise=False)).build()
    rm = planner.roadmap_
    assert rm is not None and rm.n_edges > 0
    kept = np.zeros((rm.n_nodes, rm.n_nodes), dtype=bool)
    kept[rm.src, rm.dst] = True
    nodes = rm.nodes
    d = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    i, j = np.nonzero((d <= 4.0 - 0.05) & ~np.eye(rm.n_nodes, dtype=bool))
    # every trial's line lies within the tolerance of the segment (plus slack for the
    # heading error it drives with), and stops within the tolerance of j
    clear = segment_clear(world, 0.3 + TOLERANCE + 0.05, nodes[i], nodes[j])
    u = (nodes[j] - nodes[i]) / d[i, j][:, None]
    blocked = ~segment_clear(world, 0.3 - TOLERANCE - 0.05, nodes[i], nodes[j] - (TOLERANCE + 0.05) * u)
    assert clear.any() and blocked.any()
    assert kept[i[clear], j[clear]].all()
    assert not kept[i[blocked], j[blocked]].any()
    # edges weigh their straight-line length; the policy drove it less the goal tolerance
    # (within one 0.2 m step), turning in place first
    length = np.linalg.norm(nodes[rm.dst] - nodes[rm.src], axis=1)
    np.testing.assert_allclose(rm.weight, length)
    far = length > 0.5
    assert np.all(np.abs(rm.driven[far] - (length[far] - TOLERANCE)) <= TOLERANCE + 0.21)




def test_edges_are_directed(monkeypatch):
    world = grid(room())
    pol = scripted_policy()
    real = prm_rl.rollout

    def east_only(policy, floors, floor, start, goal, rng, config, group=None):
        res = real(policy, floors, floor, start, goal, rng, config)
        res.reached[goal[:, 0] < start[:, 0] + 0.5] = False  # starts lie within 0.3 of their node
        return res

    monkeypatch.setattr(prm_rl, "rollout", east_only)
    planner = PRMRL(world, pol, PRMRLConfig(n=30, seed=2, max_edge_length=3.0, trials=2, noise=False)).build()
    rm = planner.roadmap_
    assert rm.n_edges > 0
    assert np.all(rm.nodes[rm.dst, 0] > rm.nodes[rm.src, 0])
    # so a query west -> east succeeds and east -> west fails
    assert planner.plan([0.8, 2.0], [5.2, 2.0]).success
    assert not planner.plan([5.2, 2.0], [0.8, 2.0]).success


def test_query_path_is_a_chain_of_kept_edges():
    world = pillar_room()
    pol = straight_policy()
    planner = PRMRL(world, pol, PRMRLConfig(n=60, seed=3, max_edge_length=3.0, trials=10, noise=False))
    res = planner.plan([1.0, 2.5], [7.0, 2.5])
    assert res.success
    np.testing.assert_allclose(res.path[0], [1.0, 2.5])
    np.testing.assert_allclose(res.path[-1], [7.0, 2.5])
    steps = np.diff(res.path, axis=0)
    assert np.all(np.linalg.norm(steps, axis=1) <= 3.0 + 1e-9)
    assert res.cost == pytest.approx(np.linalg.norm(steps, axis=1).sum())
    assert segment_clear(world, 0.28, res.path[:-1], res.path[1:]).all()  # the straight-line policy drove every leg
    # the same roadmap serves a second query without rebuilding
    build = res.timings["build"]
    again = planner.plan([7.0, 2.5], [1.0, 2.5])
    assert again.timings["build"] == build and again.success
    # and execution of the path succeeds for the straight-line policy, noise-free
    fs = planner.floors
    ex = execute_path(pol, fs, 0, res.path, 5, np.random.default_rng(0))
    assert ex.success_rate == 1.0 and np.all(ex.waypoint == len(res.path))


def test_bad_endpoints_and_configs():
    planner = PRMRL(pillar_room(), straight_policy(), PRMRLConfig(n=10, trials=1))
    with pytest.raises(CprmInputError, match="start .* collision"):
        planner.plan([4.0, 2.5], [7.0, 2.5])  # inside the pillar
    with pytest.raises(CprmInputError, match="goal must be 2 finite"):
        planner.plan([1.0, 2.5], [7.0])
    with pytest.raises(CprmInputError, match="max_edge_length"):
        PRMRLConfig(max_edge_length=0)
    with pytest.raises(CprmInputError, match="trials"):
        PRMRLConfig(trials=0)


def test_endpoints_near_a_wall_are_linked():
    """A start the robot fits at but too near a wall to be a node (0.35 m from it, nodes
    keep 0.4 m) still links into the roadmap."""
    planner = PRMRL(grid(room()), straight_policy(), PRMRLConfig(n=30, seed=4, max_edge_length=3.0, trials=2,
                                                                 noise=False))
    start = [0.45, 2.0]  # the west wall's face is at x = 0.1
    assert planner.floors.clearance(np.array([start]), 0)[0] == pytest.approx(0.35)
    res = planner.plan(start, [3.0, 2.0])
    assert res.success and planner.stats["query_rollouts"] > 0


def test_query_time_excludes_the_build():
    planner = PRMRL(grid(room()), straight_policy(), PRMRLConfig(n=20, seed=5, max_edge_length=3.0, trials=2,
                                                                 noise=False))
    res = planner.plan([1.0, 2.0], [4.0, 2.0])  # builds first
    t = res.timings
    assert t["query"] == pytest.approx(t["link"] + t["search"])
    assert t["total"] == pytest.approx(t["build"] + t["query"])
    assert t["query"] < t["build"]  # the build's 20 x hundreds of rollouts against the query's few


def test_stopping_early_keeps_the_same_edges_for_fewer_robot_steps():
    """Screening one trial per pair, then the rest with each pair stopping at its first
    failure, decides every pair as running all trials does (a deterministic policy
    without noise or jitter repeats each trial exactly)."""
    world = pillar_room()
    pol = straight_policy()
    fs = FloorSet([world], 0.3, 0.1)
    rng = np.random.default_rng(4)
    a, _ = fs.sample_starts(rng, 0, 60)
    b, _ = fs.sample_starts(rng, 0, 60)
    heading = np.zeros(60)
    full = verify_edges(pol, fs, 0, a, b, 5, np.random.default_rng(0), pol.config, heading, jitter=False,
                        stop_early=False)
    early = verify_edges(pol, fs, 0, a, b, 5, np.random.default_rng(0), pol.config, heading, jitter=False)
    assert 0 < full.kept(5).sum() < 60
    np.testing.assert_array_equal(early.kept(5), full.kept(5))
    np.testing.assert_array_equal(full.successes % 5, 0)  # each pair's trials agree
    assert np.all(full.successes + full.collisions <= 5) and full.collisions.sum() > 0
    assert early.robot_steps < full.robot_steps


def test_a_failed_group_stops_its_other_robots():
    from cprm.nav.rollout import rollout

    world = pillar_room()
    pol = straight_policy()
    fs = FloorSet([world], 0.3, 0.0)
    # group 0: robot 0 drives into the pillar from close by; robot 1 has a long clear run
    # group 1: the same long clear run
    start = np.array([[3.0, 2.5, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    goal = np.array([[5.0, 2.5], [7.0, 1.0], [7.0, 1.0]])
    res = rollout(pol, fs, 0, start, goal, np.random.default_rng(0), pol.config, group=np.array([0, 0, 1]))
    assert res.collided[0] and res.aborted is not None
    np.testing.assert_array_equal(res.aborted, [False, True, False])
    assert res.reached[2] and not res.reached[1] and not res.timed_out[1]
    assert res.steps[1] == res.steps[0] < res.steps[2]


class BlindBehind(nn.Module):
    """Go to the goal, unless it starts more than 150 degrees off the heading: then drive
    straight on, away from it, for good (a policy with a band of hopeless headings)."""

    def __init__(self, rays: int):
        super().__init__()
        self.rays = rays
        self.go = GoToGoal(rays)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        behind = obs[:, self.rays + 1] < math.cos(math.radians(150))
        return torch.where(behind[:, None], torch.tensor([[1.0, 0.0]]), self.go(obs))


def test_spread_headings_catch_a_band_that_uniform_draws_miss():
    cfg = NavConfig(robot=RobotConfig(goal_tolerance=TOLERANCE), noise=NoiseConfig.none())
    pol = NavPolicy(nn.Sequential(BlindBehind(cfg.lidar.rays)), cfg, [], "tanh", name="blind-behind")
    fs = FloorSet([grid(room(80, 50))], 0.3)
    rng = np.random.default_rng(0)
    a = np.column_stack([rng.uniform(2.0, 3.0, 300), rng.uniform(1.5, 3.5, 300)])
    b = a + [2.0, 0.0]
    uniform = verify_edges(pol, fs, 0, a, b, 20, np.random.default_rng(1), cfg)
    spread = verify_edges(pol, fs, 0, a, b, 20, np.random.default_rng(1), cfg, spread=True)
    # a band of 1/6 of the circle: 20 independent draws miss it (5/6)^20 = 2.6% of the time
    assert 1 <= uniform.kept(20).sum() <= 25
    assert spread.kept(20).sum() == 0


def test_spread_headings_cover_the_circle(monkeypatch):
    seen = []

    def record(policy, floors, floor, start, goal, rng, config, group=None):
        seen.append(start[:, 2].copy())
        n = len(start)
        return RolloutResult(np.ones(n, dtype=bool), np.zeros(n, dtype=bool), np.ones(n, dtype=np.int64), np.ones(n))

    monkeypatch.setattr(prm_rl, "rollout", record)
    pol = scripted_policy()
    fs = FloorSet([grid(room())], 0.3)
    verify_edges(pol, fs, 0, np.full((50, 2), 1.0), np.full((50, 2), 2.0), 20, np.random.default_rng(0), pol.config,
                 spread=True)
    heads = np.column_stack([seen[0].reshape(50, 1), seen[1].reshape(50, 19)])  # the screening trial, then the rest
    assert np.all((heads >= -np.pi) & (heads < np.pi))
    gaps = np.diff(np.sort(heads, axis=1), axis=1, append=np.sort(heads, axis=1)[:, :1] + 2 * np.pi)
    assert gaps.max() < 2 * (2 * np.pi / 20)  # no two slices in a row go untried
    with pytest.raises(CprmInputError, match="headings must be one of uniform, spread"):
        PRMRLConfig(headings="random")
