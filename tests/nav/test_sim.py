"""The navigation simulator: lidar and clearance against independent references,
dynamics, collisions, goals, and seeded noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from cprm.errors import CprmInputError
from cprm.nav.config import LidarConfig, NavConfig, NoiseConfig
from cprm.nav.floors import FloorSet
from cprm.nav.sim import NavSim
from nav.helpers import grid, room


def ray_cast(world, x, y, angle, max_range):
    """Where a ray first touches a blocked square or leaves the grid, by the slab test
    against every closed square: exact, however thin the corner a ray clips."""
    d = np.array([math.cos(angle), math.sin(angle)])
    p = np.array([x, y])
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = world.origin + world.resolution * np.argwhere(world.blocked)
        a, b = (lo - p) / d, (lo + world.resolution - p) / d
        enter = np.minimum(a, b).max(axis=1)
        leave = np.maximum(a, b).min(axis=1)
        bounds = world.bounds
        out = np.maximum((bounds[:, 0] - p) / d, (bounds[:, 1] - p) / d).min()
    hits = enter[(enter <= leave) & (leave >= 0.0)]
    return float(min(hits.min() if hits.size else np.inf, out, max_range))


def squares_distance(world, x, y):
    """Distance from a point to the nearest blocked square or to the outside of the grid."""
    lo = world.origin + world.resolution * np.argwhere(world.blocked)
    gap = np.maximum(np.maximum(lo - [x, y], [x, y] - (lo + world.resolution)), 0.0)
    d = np.sqrt((gap ** 2).sum(axis=1)).min() if len(lo) else np.inf
    b = world.bounds
    return min(d, x - b[0, 0], b[0, 1] - x, y - b[1, 0], b[1, 1] - y)


def test_lidar_hits_known_walls():
    cells = room(40, 30, 0.1)
    cells[30, :] = 100  # a wall whose near face is x = 3.0
    fs = FloorSet([grid(cells)], 0.3)
    angles = np.radians([-90.0, 0.0, 90.0, 180.0])
    r = fs.lidar(np.array([[1.05, 1.55, 0.0]]), 0, angles, 10.0)[0]
    # down to the border wall's top face (y = 0.1), ahead to the wall (x = 3.0),
    # up to y = 2.9, back to x = 0.1
    np.testing.assert_allclose(r, [1.45, 1.95, 1.35, 0.95], atol=1e-9)
    np.testing.assert_allclose(fs.lidar(np.array([[1.05, 1.55, 0.0]]), 0, angles, 1.0)[0], [1.0, 1.0, 1.0, 0.95])


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
@example(157)  # clips a corner by 1.4e-5 m, the case a fine march missed
def test_exact_lidar_matches_an_exact_ray_cast(seed):
    rng = np.random.default_rng(seed)
    cells = np.where(rng.random((25, 20)) < 0.15, 100, 0).astype(np.int8)
    world = grid(cells, 0.2)
    fs = FloorSet([world], 0.05, margin=0.0)
    free = np.argwhere(~world.blocked)
    cell = free[rng.integers(len(free))]
    x, y = world.origin + world.resolution * (cell + rng.random(2))
    angles = rng.uniform(-np.pi, np.pi, 6)
    got = fs.lidar(np.array([[x, y, 0.0]]), 0, angles, 3.0)[0]
    want = [ray_cast(world, x, y, a, 3.0) for a in angles]
    np.testing.assert_allclose(got, want, atol=1e-9)
    # sphere tracing never reads short, and is mostly within half a cell
    traced = fs.lidar(np.array([[x, y, 0.0]]), 0, angles, 3.0, exact=False)[0]
    assert np.all(traced >= got - 1e-9)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_clearance_is_exact_near_walls(seed):
    rng = np.random.default_rng(seed)
    cells = np.where(rng.random((30, 30)) < 0.05, 100, 0).astype(np.int8)
    world = grid(cells, 0.1)
    fs = FloorSet([world], 0.2, margin=0.0)
    pts = rng.uniform(0.0, 3.0, (40, 2))
    got = fs.clearance(pts, 0)
    for (x, y), c in zip(pts, got):
        idx, _ = world.cell_index(np.array([[x, y]]))
        if world.blocked[idx[0, 0], idx[0, 1]]:
            assert c == -1.0
            continue
        want = squares_distance(world, x, y)
        if want < fs.cap:
            assert c == pytest.approx(want, abs=1e-9)
        else:
            assert c >= fs.cap - 1e-9


def quiet(**robot):
    cfg = NavConfig(noise=NoiseConfig.none())
    for k, v in robot.items():
        setattr(cfg.robot, k, v)
    return cfg


def open_floor():
    return FloorSet([grid(room(60, 40))], 0.3)


def test_unicycle_steps():
    sim = NavSim(open_floor(), quiet(), 3, 0)
    sim.reset(np.arange(3), [[1.0, 1.0, 0.0], [3.0, 2.0, 0.5], [4.0, 2.0, 0.0]], [[5.0, 1.0]] * 3)
    sim.step(np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
    np.testing.assert_allclose(sim.pose[0], [1.2, 1.0, 0.0])
    np.testing.assert_allclose(sim.pose[1], [3.0, 2.0, 0.7])
    # an arc: the chord of a turn at rate 1 for 0.2 s, along the mid heading
    np.testing.assert_allclose(sim.pose[2], [4.0 + 0.2 * math.cos(0.1), 2.0 + 0.2 * math.sin(0.1), 0.2])
    sim.step(np.array([[5.0, -3.0], [-1.0, 0.0], [0.0, 0.0]]))  # clipped to the limits
    np.testing.assert_allclose(sim.last_action, [[1.0, -1.0], [0.0, 0.0], [0.0, 0.0]])


def test_collision_goal_and_timeout():
    sim = NavSim(open_floor(), quiet(), 3, 0)
    # robot 0 drives into the east wall (inner face x = 5.9), robot 1 reaches its goal,
    # robot 2 stands still until its time runs out
    sim.reset(np.arange(3), [[5.3, 2.0, 0.0], [2.0, 2.0, 0.0], [3.0, 3.0, 0.0]], [[1.0, 2.0], [2.35, 2.0], [1.0, 1.0]])
    r = sim.step(np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 0.0]]))
    assert not r.collided[0] and r.reached[1] and not r.done[2]
    r = sim.step(np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 0.0]]))
    assert r.collided[0] and r.reward[0] < -9
    steps = 1
    while not r.timed_out[2]:
        r = sim.step(np.zeros((3, 2)))
        steps += 1
    assert sim.steps[2] == sim.step_limit[2] == steps + 1


def test_observation_layout():
    sim = NavSim(open_floor(), quiet(), 1, 0)
    sim.reset([0], [[1.0, 1.0, math.pi / 2]], [[4.0, 1.0]])
    obs = sim.observe()[0]
    rays = sim.config.lidar.rays
    assert obs.shape == (rays + 5,)
    assert obs[rays] == pytest.approx(0.3)  # 3 m over the 10 m scale
    # the goal is east, the robot faces north: bearing -90 degrees
    assert obs[rays + 1] == pytest.approx(0.0, abs=1e-6) and obs[rays + 2] == pytest.approx(-1.0)
    centre = rays // 2  # straight ahead: the north wall's face at y = 3.9, 2.9 m away
    assert obs[centre] * sim.config.lidar.max_range == pytest.approx(2.9, abs=0.06)



def test_scan_history_is_one_scan_a_step_newest_first():
    cfg = quiet()
    cfg.lidar.history = 3
    sim = NavSim(open_floor(), cfg, 2, 0)
    rays = cfg.lidar.rays
    sim.reset(np.arange(2), [[1.0, 1.0, 0.0], [2.0, 2.0, 1.0]], [[4.0, 1.0], [3.0, 3.0]])
    first = sim.observe()
    assert first.shape == (2, 3 * rays + 5)
    np.testing.assert_array_equal(first[:, rays: 2 * rays], first[:, :rays])  # a fresh episode: one scan thrice
    np.testing.assert_array_equal(first[:, 2 * rays: 3 * rays], first[:, :rays])
    scans = [first[:, :rays]] * 3  # newest first
    for _ in range(3):
        obs = sim.step(np.array([[1.0, 0.3], [1.0, -0.3]])).observation
        scans.insert(0, obs[:, :rays])
        np.testing.assert_array_equal(obs[:, rays: 3 * rays], np.concatenate(scans[1:3], axis=1))
        assert not np.array_equal(scans[0], scans[1])  # it moved, so the scan changed
    # observing again rescans, and keeps the earlier scans; a new episode starts over
    np.testing.assert_array_equal(sim.observe()[:, rays:], obs[:, rays:])
    sim.reset([1], [[1.0, 3.0, 0.0]], [[4.0, 3.0]])
    again = sim.observe()
    np.testing.assert_array_equal(again[1, rays: 2 * rays], again[1, :rays])
    np.testing.assert_array_equal(again[0, rays:3 * rays], obs[0, rays:3 * rays])


def test_trail_says_where_the_robot_was_in_its_own_frame():
    cfg = quiet()
    cfg.trail_seconds = [0.4, 1.0]  # 2 and 5 steps
    sim = NavSim(open_floor(), cfg, 2, 0)
    rays = cfg.lidar.rays
    trail = slice(rays, rays + 4)
    assert cfg.observation_size == rays + 4 + 5
    sim.reset(np.arange(2), [[1.0, 1.0, 0.0], [2.0, 2.0, 0.0]], [[5.0, 1.0], [5.0, 3.0]])
    np.testing.assert_array_equal(sim.observe()[:, trail], 0.0)  # a fresh episode has stood still
    for _ in range(3):
        obs = sim.step(np.array([[0.5, 0.0], [0.5, 0.0]])).observation
    # 0.1 m a step due east: 2 steps ago 0.2 m behind, over the 0.4 m it could drive;
    # 5 steps ago it stood at its start, 0.3 m behind, over 1 m
    np.testing.assert_allclose(obs[:, trail], [[-0.5, 0.0, -0.3, 0.0]] * 2, atol=1e-6)
    for _ in range(2):
        obs = sim.step(np.array([[0.5, 0.0], [0.0, 1.0]])).observation  # the second turns on the spot
    heading = sim.pose[1, 2]
    assert heading == pytest.approx(0.4)
    behind = np.array([[0.0, 0.0], [-0.3, 0.0]])  # where it was 2 and 5 steps ago (its start), from here
    along, left = np.array([math.cos(heading), math.sin(heading)]), np.array([-math.sin(heading), math.cos(heading)])
    np.testing.assert_allclose(obs[1, trail], np.column_stack([behind @ along, behind @ left]).ravel()
                               / [0.4, 0.4, 1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(obs[0, trail], [-0.5, 0.0, -0.5, 0.0], atol=1e-6)
    # a new episode starts it over
    sim.reset([0], [[1.0, 3.0, 0.0]], [[4.0, 3.0]])
    np.testing.assert_array_equal(sim.observe()[0, trail], 0.0)


def test_trail_restarts_at_a_new_waypoint():
    """A leg of a path starts with the trail an edge test starts with: the robot
    standing where it is, whatever it drove before."""
    cfg = quiet()
    cfg.trail_seconds = [0.4]
    sim = NavSim(open_floor(), cfg, 1, 0)
    sim.reset([0], [[1.0, 1.0, 0.0]], [[5.0, 1.0]])
    for _ in range(4):
        obs = sim.step(np.array([[1.0, 0.0]])).observation
    rays = cfg.lidar.rays
    np.testing.assert_allclose(obs[0, rays: rays + 2], [-1.0, 0.0], atol=1e-6)
    sim.retarget(np.array([0]), [[1.5, 3.0]])
    np.testing.assert_array_equal(sim.observe()[0, rays: rays + 2], 0.0)
    np.testing.assert_allclose(sim.pose[0], [1.8, 1.0, 0.0])  # it did not move


def run(seed, noise):
    sim = NavSim(open_floor(), NavConfig(noise=noise), 8, seed)
    sim.reset(np.arange(8), np.tile([2.0, 2.0, 0.0], (8, 1)), np.tile([4.0, 2.5], (8, 1)))
    out = [sim.step(np.tile([0.5, 0.2], (8, 1))).observation for _ in range(5)]
    return np.array(out), sim.pose.copy()


def test_noise_is_seeded():
    a, pa = run(3, NoiseConfig())
    b, pb = run(3, NoiseConfig())
    c, pc = run(4, NoiseConfig())
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(pa, pb)
    assert not np.array_equal(pa, pc)
    # noise-free runs agree whatever the seed, and all robots agree with each other
    d, pd = run(3, NoiseConfig.none())
    e, pe = run(9, NoiseConfig.none())
    np.testing.assert_array_equal(d, e)
    assert np.ptp(pd, axis=0).max() == 0.0
    assert np.ptp(pa, axis=0).max() > 0.0


def test_noise_has_the_documented_spread():
    fs = open_floor()
    noise = NoiseConfig(lidar_std=0.05, v_std=0.0, w_std=0.0, position_std=0.0, heading_std=0.0, goal_std=0.0)
    sim = NavSim(fs, NavConfig(noise=noise), 4000, 0)
    sim.reset(np.arange(4000), np.tile([2.0, 2.0, 0.0], (4000, 1)), np.tile([4.0, 2.0], (4000, 1)))
    ranges = sim.observe()[:, 32] * sim.config.lidar.max_range
    assert ranges.std() == pytest.approx(0.05, rel=0.1)
    # the east wall's face is at x = 5.9, 3.9 m ahead, seen 1.7 degrees off the heading
    assert ranges.mean() == pytest.approx(3.9 / math.cos(sim.angles[32]), abs=0.005)


def test_sampled_episodes_are_free_and_reachable():
    cells = room(80, 40)
    cells[40, :] = 100  # two halves, joined by a door 1 m wide
    cells[40, 15:25] = 0
    fs = FloorSet([grid(cells)], 0.3)
    sim = NavSim(fs, quiet(), 500, 1)
    found = sim.sample_episodes(np.arange(500), 3.0, 5.0)
    assert found.mean() > 0.9
    d = np.linalg.norm(sim.goal - sim.pose[:, :2], axis=1)
    assert np.all((d[found] >= 3.0 - 0.08) & (d[found] <= 5.0 + 0.08))  # within the start's and goal's jitter
    assert not fs.collides(sim.pose[:, :2], 0).any() and not fs.collides(sim.goal, 0).any()
    # a door too narrow for the disc splits the floor in two regions
    cells[40, 15:25] = 100
    cells[40, 15:20] = 0
    fs2 = FloorSet([grid(cells)], 0.3)
    left, right = fs2.region(np.array([[2.0, 2.0], [6.0, 2.0]]), 0)
    assert left != right and left >= 0


def test_bad_inputs():
    with pytest.raises(CprmInputError, match="history must be an integer >= 1"):
        LidarConfig(history=0)
    for bad in ([0.05], [2.0, float("nan")], "2", [True]):
        with pytest.raises(CprmInputError, match="trail_seconds"):
            NavConfig(trail_seconds=bad)
    with pytest.raises(CprmInputError, match="radius"):
        NavSim(open_floor(), quiet(radius=0.2), 1)
    with pytest.raises(CprmInputError, match="batch"):
        NavSim(open_floor(), quiet(), 0)
    with pytest.raises(CprmInputError, match="rays"):
        LidarConfig(rays=0)
    with pytest.raises(CprmInputError, match="finite"):
        NavSim(open_floor(), quiet(), 1).step(np.array([[np.nan, 0.0]]))
    with pytest.raises(CprmInputError, match="fits"):
        FloorSet([grid(np.full((10, 10), 100, dtype=np.int8))], 0.3)


def test_goals_stay_in_the_start_region_when_none_is_far_enough():
    """A closet too small for any goal 3-5 m away: the fallback goal is still in the closet."""
    cells = room(200, 200)
    cells[20, :21] = 100  # a 1.9 m closet in the corner, closed off
    cells[:21, 20] = 100
    fs = FloorSet([grid(cells)], 0.3)
    sim = NavSim(fs, quiet(), 200, 0)
    xy, start_cells = fs.sample_starts(sim.rng, 0, 2000)
    inside = np.flatnonzero((xy < 2.0).all(axis=1))[:50]
    goals, found = fs.sample_goals(sim.rng, 0, start_cells[inside], 3.0, 5.0)
    assert not found.any()
    np.testing.assert_array_equal(fs.region(goals, 0), fs.region(xy[inside], 0))
