"""The shipped navigation policy: it loads without pickle, drives to goals it can see on
floors it never trained on, and the PRM-RL edges it keeps hold up when tried again."""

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


@pytest.fixture(scope="module")
def policy():
    return load_policy("office-ppo")


def test_the_policy_ships_with_its_config(policy):
    assert "office-ppo" in shipped_policies()
    assert policy.config.lidar.rays == 64 and policy.config.lidar.fov_deg == 220
    assert policy.config.robot.radius == pytest.approx(0.3)
    assert policy.info["preset"]["name"] == "office-ppo"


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
    planner = PRMRL(world, policy, PRMRLConfig(n=30, seed=0, max_edge_length=4.0)).build()
    rm = planner.roadmap_
    assert rm is not None and rm.n_edges >= 10
    again = verify_edges(policy, planner.floors, 0, rm.nodes[rm.src], rm.nodes[rm.dst], 20,
                         np.random.default_rng(99), policy.config, stop_early=False)
    assert again.successes.sum() / (20 * rm.n_edges) >= 0.95
