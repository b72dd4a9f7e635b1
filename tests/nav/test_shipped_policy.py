"""The shipped navigation policies: they load without pickle, drive to goals they can
see on floors never trained on, and the PRM-RL edges they keep hold up when tried
again; the one trained for the shortest way reaches more goals behind walls, and the
one that sees the goal's distance on a finer scale stops circling near goals."""

from __future__ import annotations

import numpy as np
import pytest

from cprm.maps import load_map
from cprm.nav.evaluation import evaluate_policy
from cprm.nav.floors import FloorSet
from cprm.nav.policy import load_policy
from cprm.planners.prm_rl import PRMRL, PRMRLConfig, verify_edges
from cprm.policies import shipped_policies
from cprm.worlds import generate_world

SHIPPED = ["office-ppo", "office-ppo-geodesic", "office-ppo-geodesic-near"]


@pytest.fixture(scope="module", params=SHIPPED)
def policy(request):
    return load_policy(request.param)


def test_the_policy_ships_with_its_config(policy):
    assert shipped_policies() == SHIPPED
    assert policy.config.lidar.rays == 64 and policy.config.lidar.fov_deg == 220
    assert policy.config.robot.radius == pytest.approx(0.3)
    assert policy.info["preset"]["name"] == policy.name


def test_it_reaches_goals_in_sight_on_a_held_out_floor(policy):
    # office seed 2000 is one of the preset's test floors (never trained on)
    floors = FloorSet([generate_world("office", 2000)], policy.config.robot.radius)
    (res,) = evaluate_policy(policy, floors, [3.0], episodes=150, seed=1)
    assert res.in_sight >= 50
    assert res.in_sight_success >= 0.85
    assert res.collision <= 0.15


def test_kept_edges_hold_up_on_fresh_trials(policy):
    """An edge kept by 20 of 20 noisy rollouts should almost always succeed again: on the
    real office map, fresh trials of every kept edge succeed at least 95% of the time."""
    world = load_map("tb3_office_raw")
    planner = PRMRL(world, policy, PRMRLConfig(n=50, seed=0, max_edge_length=4.0)).build()
    rm = planner.roadmap_
    assert rm is not None and rm.n_edges >= 10
    again = verify_edges(policy, planner.floors, 0, rm.nodes[rm.src], rm.nodes[rm.dst], 20,
                         np.random.default_rng(99), policy.config, stop_early=False)
    assert again.successes.sum() / (20 * rm.n_edges) >= 0.95


def test_geodesic_shaping_reaches_more_goals_behind_walls():
    """On held-out floors, at 5 m, the policy trained for progress along the shortest way
    reaches goals behind a wall more often than the one trained for straight progress."""
    floors = FloorSet([generate_world("office", s) for s in (2000, 2001)], 0.3)
    (straight,) = evaluate_policy(load_policy("office-ppo"), floors, [5.0], episodes=200, seed=7)
    (shaped,) = evaluate_policy(load_policy("office-ppo-geodesic"), floors, [5.0], episodes=200, seed=7)
    assert shaped.in_sight == straight.in_sight  # the same episodes
    assert shaped.behind_success > straight.behind_success + 0.1


def test_a_finer_goal_distance_stops_the_circling_near_goals():
    """Goals 1 m away in the open: the policy that observes the goal's distance over
    2.5 m reaches them more often than the same training observing it over 10 m, which
    circles some of them until its time runs out."""
    floors = FloorSet([generate_world("office", s) for s in (2000, 2001)], 0.3)
    (coarse,) = evaluate_policy(load_policy("office-ppo-geodesic"), floors, [1.0], episodes=200, seed=7)
    (fine,) = evaluate_policy(load_policy("office-ppo-geodesic-near"), floors, [1.0], episodes=200, seed=7)
    assert fine.in_sight == coarse.in_sight  # the same episodes
    assert fine.timeout < coarse.timeout - 0.05
    assert fine.success > coarse.success + 0.05
