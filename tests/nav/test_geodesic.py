"""Geodesic reward shaping: shortest ways against hand-computed detours, the field
lookup's properties, and the shaped environment's episodes and rewards."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig, NoiseConfig
from cprm.nav.env import NavVecEnv
from cprm.nav.evaluation import by_way, format_table, format_way_table, run_episodes, summarise
from cprm.nav.floors import FloorSet
from cprm.nav.geodesic import GoalFields, grid_graph
from cprm.nav.sim import NavSim
from cprm.nav.training import PolicyPreset, load_policy_preset
from nav.helpers import grid, room, scripted_policy, spinning_policy


def walled_floor() -> FloorSet:
    """A 6 m x 4 m room split at x = 3 m by a wall with a 1 m gap at its top end."""
    cells = room(60, 40)
    cells[30, :] = 100
    cells[30, 29:39] = 0  # the gap: y from 2.9 to 3.9 m
    return FloorSet([grid(cells)], 0.3)


def test_grid_graph_steps_and_corners():
    passable = np.ones((3, 3), dtype=bool)
    g = grid_graph(passable, 0.5).tocsr()
    assert g[0, 1] == 0.5 and g[0, 3] == 0.5 and g[0, 4] == pytest.approx(0.5 * np.sqrt(2))
    assert g.nnz == 2 * (6 + 6 + 4 + 4)  # 12 straight and 8 diagonal edges, both ways
    passable[0, 1] = False  # a diagonal may not cut past a blocked cell
    g = grid_graph(passable, 0.5).tocsr()
    assert g[0, 4] == 0 and g[3, 1] == 0 and g[1, 3] == 0
    d = dijkstra(g, indices=0)
    # round the blocked cell in four straight steps: both diagonals past it are barred
    assert d[2] == pytest.approx(2.0) and d[4] == pytest.approx(1.0)


def test_geodesic_goes_through_the_gap():
    fs = walled_floor()
    goal_xy = np.array([4.55, 1.05])
    cell = int(np.flatnonzero(np.all(np.isclose(fs.free_xy, goal_xy), axis=1))[0])
    fields = GoalFields(fs, np.array([cell]))
    got = fields.distance(np.array([0]), np.array([[1.55, 1.05]]))[0]
    # round the wall's end: the disc's centre passes the gap (y 2.9 to 3.9 m) in the
    # band y in [3.2, 3.6], so no way is shorter than bending at (3.0, 3.2). The grid
    # is longer by at most 8.3% (8-connected) and a few cells where the corner rule
    # keeps diagonals off the wall's end.
    detour = np.hypot(3.0 - 1.55, 3.2 - 1.05) + np.hypot(4.55 - 3.0, 3.2 - 1.05)
    assert detour - 0.1 < got < detour * 1.083 + 0.4
    assert fields.distance(np.array([0]), np.array([[4.55, 2.05]]))[0] == pytest.approx(1.0, abs=1e-9)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000))
def test_field_lookup_properties(seed):
    fs = walled_floor()
    rng = np.random.default_rng(seed)
    fields = GoalFields.random(fs, 4, rng, limit=20.0)
    goals = fields.sample(rng, 200)
    goal_xy = fs.free_xy[fields.cell[goals]]
    np.testing.assert_allclose(fields.distance(goals, goal_xy), 0.0, atol=1e-9)
    xy, _ = fs.sample_starts(rng, np.zeros(200, dtype=np.int64), 200)
    d = fields.distance(goals, xy)
    straight = np.linalg.norm(xy - goal_xy, axis=1)
    assert np.all(d >= straight - 0.005)  # no way is shorter than the straight line (cm rounding)
    assert np.all(d <= 20.0)
    # moving a little changes it by about as much: 1-Lipschitz up to the grid's own
    # unevenness near walls, under half a cell (the shaped reward has no large jumps)
    step = xy + rng.uniform(-0.05, 0.05, xy.shape)
    inside = fs.clearance(step, np.zeros(200, dtype=np.int64)) > 0.3
    assert np.all(np.abs(fields.distance(goals, step) - d)[inside] <= np.linalg.norm(step - xy, axis=1)[inside] + 0.05)


def test_limit_caps_far_cells():
    fs = walled_floor()
    fields = GoalFields.random(fs, 4, np.random.default_rng(1), limit=1.0)
    xy, _ = fs.sample_starts(np.random.default_rng(2), np.zeros(100, dtype=np.int64), 100)
    d = fields.distance(np.zeros(100, dtype=np.intp), xy)
    assert np.all(d <= 1.0) and np.any(d == 1.0)


def test_shaped_env_draws_pool_goals_and_pays_progress_along_the_way():
    fs = walled_floor()
    fields = GoalFields.random(fs, 16, np.random.default_rng(0))
    cfg = NavConfig(noise=NoiseConfig.none())
    env = NavVecEnv(fs, cfg, 64, goal_range=(2.0, 3.0), seed=4, goal_fields=fields)
    env.reset()
    sim = env.sim
    assert np.all(sim.goal_field >= 0)
    np.testing.assert_allclose(sim.goal, fs.free_xy[fields.cell[sim.goal_field]])
    straight = np.linalg.norm(sim.goal - sim.pose[:, :2], axis=1)
    assert np.all((straight > 1.8) & (straight < 3.2))  # cell centres, then jitter
    before = fields.distance(sim.goal_field, sim.pose[:, :2])
    pose = sim.pose.copy()
    _, reward, done, _ = env.step(np.tile([0.0, 0.0], (64, 1)))  # half speed ahead, no turn
    live = ~done
    after = fields.distance(sim.goal_field, sim.pose[:, :2])
    rw = cfg.reward
    clear = fs.clearance(sim.pose[:, :2], sim.floor)
    want = rw.progress * (before - after) - rw.clearance * np.clip(rw.clearance_margin - (clear - 0.3), 0,
                                                                   rw.clearance_margin) - rw.step
    np.testing.assert_allclose(reward[live], want[live], atol=1e-5)
    assert np.any(np.abs(np.linalg.norm(sim.goal - pose[:, :2], axis=1) - np.linalg.norm(sim.goal - sim.pose[:, :2],
                                                                                          axis=1) - (before - after))
                  [live] > 1e-3)  # somewhere the shaped progress is not the straight one
    # seeded like the unshaped env
    again = NavVecEnv(fs, cfg, 64, goal_range=(2.0, 3.0), seed=4, goal_fields=fields)
    again.reset()
    np.testing.assert_array_equal(again.sim.pose, pose)


def test_retarget_and_plain_reset_drop_the_field():
    fs = walled_floor()
    fields = GoalFields.random(fs, 4, np.random.default_rng(0))
    sim = NavSim(fs, NavConfig(noise=NoiseConfig.none()), 2, 0)
    sim.goal_fields = fields
    sim.sample_pool_episodes(np.arange(2), 1.0, 2.0)
    sim.retarget(np.array([0]), np.array([[1.0, 1.0]]))
    assert list(sim.goal_field) == [-1, sim.goal_field[1]] and sim.goal_field[1] >= 0
    sim.reset(np.arange(2), np.array([[1.0, 1.0, 0.0]] * 2), np.array([[2.0, 1.0]] * 2))
    assert np.all(sim.goal_field == -1)


def test_bad_shaping_inputs():
    fs = walled_floor()
    with pytest.raises(CprmInputError, match="goals_per_floor"):
        GoalFields.random(fs, 0, np.random.default_rng(0))
    with pytest.raises(CprmInputError, match="limit"):
        GoalFields.random(fs, 2, np.random.default_rng(0), limit=0.0)
    with pytest.raises(CprmInputError, match="free cells"):
        GoalFields(fs, np.array([len(fs.free_xy)]))
    sim = NavSim(fs, NavConfig(), 1, 0)
    with pytest.raises(CprmInputError, match="holds none"):
        sim.reset(np.arange(1), np.array([[1.0, 1.0, 0.0]]), np.array([[2.0, 1.0]]), goal_field=np.array([0]))
    with pytest.raises(CprmInputError, match="no goal pool"):
        sim.sample_pool_episodes(np.arange(1), 1.0, 2.0)
    other = walled_floor()
    with pytest.raises(CprmInputError, match="another floor set"):
        NavVecEnv(other, NavConfig(), 2, goal_fields=GoalFields.random(fs, 2, np.random.default_rng(0)))
    with pytest.raises(CprmInputError, match="goals_per_floor"):
        PolicyPreset.from_dict({"name": "x", "shaping": {"goals_per_floor": -1}}, "preset x")
    with pytest.raises(CprmInputError, match="limit must be"):
        PolicyPreset.from_dict({"name": "x", "shaping": {"limit": "far"}}, "preset x")
    with pytest.raises(CprmInputError, match="geodesic must be"):
        PolicyPreset.from_dict({"name": "x", "shaping": {"geodesic": "yes"}}, "preset x")


def test_geodesic_presets_differ_from_office_ppo_only_where_they_say():
    base, shaped = load_policy_preset("office-ppo").to_dict(), load_policy_preset("office-ppo-geodesic").to_dict()
    history = load_policy_preset("office-ppo-geodesic-history").to_dict()
    assert shaped.pop("shaping")["geodesic"] and not base.pop("shaping")["geodesic"]
    assert (shaped["ppo"].pop("total_timesteps"), base["ppo"].pop("total_timesteps")) == (50_000_000, 30_000_000)
    assert {k: v for k, v in shaped.items() if k != "name"} == {k: v for k, v in base.items() if k != "name"}
    assert history.pop("shaping")["geodesic"] and history["sim"]["lidar"]["history"] == 3
    history["sim"]["lidar"]["history"] = 1
    history["ppo"].pop("total_timesteps")
    assert {k: v for k, v in history.items() if k != "name"} == {k: v for k, v in base.items() if k != "name"}
    near = load_policy_preset("office-ppo-geodesic-near").to_dict()
    assert near.pop("shaping")["geodesic"] and near["sim"]["goal_scale"] == 2.5
    near["sim"]["goal_scale"] = base["sim"]["goal_scale"]
    near["ppo"].pop("total_timesteps")
    assert {k: v for k, v in near.items() if k != "name"} == {k: v for k, v in base.items() if k != "name"}


def test_trail_and_range_presets_differ_from_near_only_where_they_say():
    near = load_policy_preset("office-ppo-geodesic-near").to_dict()
    trail = load_policy_preset("office-ppo-trail").to_dict()
    far = load_policy_preset("office-ppo-range10").to_dict()
    assert trail["sim"]["trail_seconds"] == [2.0, 4.0, 8.0, 16.0] and near["sim"]["trail_seconds"] == []
    assert far["sim"]["lidar"]["max_range"] == 10.0 and near["sim"]["lidar"]["max_range"] == 5.0
    trail["sim"]["trail_seconds"] = []
    far["sim"]["lidar"]["max_range"] = 5.0
    for d in (near, trail, far):
        d.pop("name")
        d["ppo"].pop("total_timesteps")
    assert trail == near and far == near


def test_free_cell_names_the_cells_episodes_draw_from():
    fs = walled_floor()
    rng = np.random.default_rng(0)
    xy, cells = fs.sample_starts(rng, np.zeros(300, dtype=np.int64), 300)
    np.testing.assert_array_equal(fs.free_cell(xy, 0), cells)
    assert list(fs.free_cell(np.array([[3.05, 1.0], [0.05, 0.05], [-1.0, 1.0]]), 0)) == [-1, -1, -1]  # wall, border, off


def test_by_way_splits_a_straight_line_policy_by_its_detours():
    """A go-to-goal policy reaches every goal whose way is straight and none that needs
    the way round the wall; by_way shows exactly that split."""
    fs = walled_floor()
    policy = scripted_policy()
    ep = run_episodes(policy, fs, [2.5], episodes=120, seed=3, ways=True)
    straight = np.linalg.norm(ep.goal - ep.start[:, :2], axis=1)
    assert ep.way is not None and np.all(ep.way >= straight - 0.01)
    rows = {(r.low, r.high): r for r in by_way(ep)}
    assert sum(r.episodes for r in rows.values()) == len(ep.which)
    near, far = rows[(0.0, 1.1)], rows[(1.5, 2.0)]
    assert near.episodes >= 20 and near.success >= 0.9
    assert far.episodes >= 5 and far.success == 0.0
    assert "way < 1.1×" in format_way_table(by_way(ep))
    with pytest.raises(CprmInputError, match="ways=True"):
        by_way(run_episodes(policy, fs, [2.5], episodes=5, seed=3))


def test_stayed_put_counts_timeouts_that_never_left_the_start():
    fs = walled_floor()
    (spin,) = summarise(run_episodes(spinning_policy(), fs, [2.5], episodes=30, seed=3))
    assert spin.timeout == 1.0 and spin.stayed_put == 1.0 and spin.success == 0.0
    # a go-to-goal policy arrives or drives into the wall: nothing stays put
    (drive,) = summarise(run_episodes(scripted_policy(), fs, [2.5], episodes=60, seed=3))
    assert drive.stayed_put == 0.0 and drive.success > 0.3
    assert "| stayed put |" in format_table([spin]) and "| 100.0% | 100.0% |" in format_table([spin])


def test_recorded_episodes_trace_each_run_from_start_to_its_end():
    fs = walled_floor()
    ep = run_episodes(scripted_policy(), fs, [2.5], episodes=40, seed=3, record=True)
    plain = run_episodes(scripted_policy(), fs, [2.5], episodes=40, seed=3)
    res = ep.result
    assert res.traces is not None and len(res.traces) == len(ep.which)
    np.testing.assert_array_equal(res.reached, plain.result.reached)  # recording changes no outcome
    for trace, start, goal, steps, reached in zip(res.traces, ep.start, ep.goal, res.steps, res.reached, strict=True):
        assert len(trace) == steps + 1
        np.testing.assert_allclose(trace[0], start)
        if reached:
            assert np.linalg.norm(trace[-1, :2] - goal) <= 0.3
    assert plain.result.traces is None
