"""Critical PRM-RL: k = λ·log n critical nodes drawn by prediction, linked both ways to
every node the policy can reach, the others within r_n; start and goal as far as the
policy reaches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.learning.model import CriticalityModel
from cprm.learning.preset import Preset, load_preset
from cprm.planners.critical_prm_rl import CriticalPRMRL, CriticalPRMRLConfig, floor_radius
from cprm.planners.registry import make
from nav.helpers import grid, room
from nav.test_prm_rl import straight_policy


def two_rooms():
    cells = room(100, 40)
    cells[50, :] = 100
    cells[50, 15:25] = 0  # a 1 m door at (5.0, 2.0)
    return grid(cells)


def floor_model(**planner) -> CriticalityModel:
    preset = Preset.from_dict({
        "name": "floor-test", "family": "office",
        "features": {"kind": "local", "dim": 2, "cell_size": 0.1, "patch": 10},
        "network": {"type": "mlp", "hidden": [8], "dropout": 0.0},
        "planner": {"gamma": 5.0, "lam": 2.0, **planner},
    })
    return CriticalityModel.untrained(preset)


def near_door(model: CriticalityModel, monkeypatch) -> None:
    """Make the model predict criticality only within 0.6 m of the door."""
    def predict(world, states, inputs=None, timings=None, log=False):
        return (np.linalg.norm(np.asarray(states)[:, :2] - [5.0, 2.0], axis=1) < 0.6).astype(float)
    monkeypatch.setattr(model, "predict", predict)


def expected_pairs(planner: CriticalPRMRL, global_links: bool) -> set[tuple[int, int]]:
    """The candidate pairs, by brute force over distances and regions."""
    rm, c, k = planner.roadmap_, planner.config, planner.n_critical
    d = np.linalg.norm(rm.nodes[:, None] - rm.nodes[None], axis=-1)
    region = planner.floors.region(rm.nodes, 0)
    same = (region[:, None] == region[None, :]) & (region[:, None] >= 0) & ~np.eye(rm.n_nodes, dtype=bool)
    ok = same & (d <= planner.link_radius)
    if global_links:
        crit = np.zeros(rm.n_nodes, dtype=bool)
        crit[:k] = True
        ok = (ok & ~crit[:, None] & ~crit[None, :]) | (same & (d <= c.max_edge_length) & (crit[:, None] | crit[None, :]))
    return set(zip(*np.nonzero(ok)))


@pytest.mark.parametrize("connection", ["global", "radius"])
def test_critical_nodes_come_from_the_prediction_and_link_as_far_as_the_policy_reaches(connection, monkeypatch):
    model = floor_model()
    near_door(model, monkeypatch)
    cfg = CriticalPRMRLConfig(n=40, seed=3, gamma=40.0, max_edge_length=4.0, radius=1.5, trials=2, noise=False,
                              critical_connection=connection)
    planner = CriticalPRMRL(two_rooms(), straight_policy(), model, cfg).build()
    k = round(2.0 * math.log(40))
    assert planner.n_critical == k and np.array_equal(planner.critical_, np.arange(k))
    rm = planner.roadmap_
    assert np.all(np.linalg.norm(rm.nodes[:k] - [5.0, 2.0], axis=1) < 0.6)
    assert rm.candidates == len(expected_pairs(planner, connection == "global"))
    edges = set(zip(rm.src.tolist(), rm.dst.tolist()))
    assert edges <= expected_pairs(planner, connection == "global")
    # the straight-line policy passes the door: a query across it succeeds
    result = planner.plan([1.0, 1.0], [9.0, 3.0])
    assert result.success
    assert planner.name == ("critical-prm-rl" if connection == "global" else "critical-local-prm-rl")


def test_default_radius_is_the_prm_star_radius_of_the_uniform_nodes():
    model = floor_model()
    planner = CriticalPRMRL(two_rooms(), straight_policy(), model, CriticalPRMRLConfig(n=60, max_edge_length=4.0))
    fs = planner.floors
    area = fs.free_count[0] * 0.01
    gamma = 2 * math.sqrt(1.5) * math.sqrt(area / math.pi)
    want = min(1.1 * gamma * math.sqrt(math.log(60 - planner.n_critical) / (60 - planner.n_critical)), 4.0)
    assert planner.link_radius == pytest.approx(want)
    assert floor_radius(fs, 10**6, 4.0) < planner.link_radius <= 4.0


def test_the_registry_builds_both_variants_and_refuses_models_that_do_not_describe_floors():
    world = two_rooms()
    checker = CollisionChecker.point_robot(world)
    cfg = CriticalPRMRLConfig(n=20, max_edge_length=3.0, trials=2)
    for name in ("critical-prm-rl", "critical-local-prm-rl"):
        p = make(name, checker, cfg, floor_model(), policy=straight_policy())
        assert p.name == name and p.config.max_edge_length == 3.0
    with pytest.raises(CprmInputError, match="model missing"):
        make("critical-prm-rl", checker, cfg, None, policy=straight_policy())
    box_model = CriticalityModel.untrained(load_preset("narrow2d-local"))
    with pytest.raises(CprmInputError, match="does not describe floor plans"):
        CriticalPRMRL(world, straight_policy(), box_model, cfg)
    with pytest.raises(CprmInputError, match="must exceed"):
        CriticalPRMRL(world, straight_policy(), floor_model(lam=15.0), CriticalPRMRLConfig(n=20))


def test_separation_spaces_the_critical_nodes(monkeypatch):
    model = floor_model()
    near_door(model, monkeypatch)
    base = dict(n=40, seed=3, gamma=40.0, max_edge_length=4.0, radius=1.5, trials=2, noise=False)
    k = round(2.0 * math.log(40))
    plain = CriticalPRMRL(two_rooms(), straight_policy(), model, CriticalPRMRLConfig(**base, separation=0.0)).build()
    spaced = CriticalPRMRL(two_rooms(), straight_policy(), model, CriticalPRMRLConfig(**base, separation=0.2)).build()

    def closest(nodes):
        return (np.linalg.norm(nodes[:, None] - nodes[None], axis=-1) + 1e9 * np.eye(len(nodes))).min()

    assert closest(spaced.roadmap_.nodes[:k]) > 0.2 > closest(plain.roadmap_.nodes[:k])
    assert np.all(np.linalg.norm(spaced.roadmap_.nodes[:k] - [5.0, 2.0], axis=1) < 0.6)  # still at the door
    with pytest.raises(CprmInputError, match="separation"):
        CriticalPRMRLConfig(separation=-1.0)


def test_a_label_oracle_of_the_door_draws_the_critical_nodes_there():
    """The oracle bench's stand-in for the network: labels only at the door make every
    critical node a door node (the spaced draw takes no state predicted at 0 while
    others remain)."""
    from cprm.bench.oracle import LabelOracle

    labelled = np.array([[5.0, 2.0], [5.0, 1.6], [5.0, 2.4], [2.0, 2.0], [8.0, 2.0], [2.0, 0.8], [8.0, 3.2]])
    scores = np.array([40.0, 20.0, 20.0, 0.0, 0.0, 0.0, 0.0])
    oracle = LabelOracle(floor_model(), labelled, scores, neighbours=1)
    cfg = CriticalPRMRLConfig(n=20, seed=3, gamma=20.0, trials=2, noise=False, separation=0.2)
    planner = CriticalPRMRL(two_rooms(), straight_policy(), oracle, cfg).build()
    crit = planner.roadmap_.nodes[planner.critical_]
    assert len(crit) == round(2.0 * math.log(20))
    nearest = np.linalg.norm(crit[:, None] - labelled[None], axis=-1).argmin(axis=1)
    assert np.all(scores[nearest] > 0) and np.all(planner.critical_scores_ > 0)
