"""Batched collision checking against brute-force references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.collision import CollisionChecker, CollisionConfig, rake_levels
from cprm.errors import CprmInputError
from cprm.robots import RigidBody
from cprm.spaces import BoxSpace, SE2Space, SE3Space
from cprm.worlds import BoxWorld, GridWorld, generate_world
from reference import brute_force_ball_hits, exact_motion_is_free, segment_meets_box


def random_box_world(seed: int, d: int, n_boxes: int) -> BoxWorld:
    rng = np.random.default_rng(seed)
    lo = rng.random((n_boxes, d)) * 0.9
    size = rng.random((n_boxes, d)) * 0.25
    return BoxWorld(np.array([[0.0, 1.0]] * d), lo, np.minimum(lo + size, 1.0))


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    d=st.sampled_from([2, 3]),
    n_boxes=st.integers(0, 40),
    radius=st.sampled_from([0.0, 0.01, 0.05]),
    direct=st.booleans(),
)
def test_ball_queries_match_brute_force(seed: int, d: int, n_boxes: int, radius: float, direct: bool) -> None:
    world = random_box_world(seed, d, n_boxes)
    world.direct_test_max_boxes = 10**6 if direct else 0  # both code paths
    pts = np.random.default_rng(seed + 1).random((400, d))
    np.testing.assert_array_equal(world.spheres_collide(pts, radius), brute_force_ball_hits(world, pts, radius))


def test_points_on_box_faces_collide() -> None:
    world = BoxWorld(np.array([[0.0, 1], [0, 1]]), [[0.25, 0.25]], [[0.5, 0.5]])
    for direct in (True, False):
        world.direct_test_max_boxes = 10**6 if direct else 0
        world._accel.clear()
        faces = np.array([[0.25, 0.3], [0.5, 0.5], [0.3, 0.25], [0.2499999999, 0.3], [0.5000000001, 0.3]])
        np.testing.assert_array_equal(world.points_collide(faces), [True, True, True, False, False])


def test_check_states_counts_and_shape_errors() -> None:
    world = generate_world("narrow2d", 1)
    x = BoxSpace.unit(2).sample_uniform(300, np.random.default_rng(0))
    checker = CollisionChecker.point_robot(world, CollisionConfig(sweep="conservative"))
    assert checker.sweep_margin == pytest.approx(0.5 * checker.resolution)
    np.testing.assert_array_equal(checker.check_states(x), ~brute_force_ball_hits(world, x, checker.sweep_margin))
    assert checker.stats.states_checked == 300
    discrete = CollisionChecker.point_robot(world, CollisionConfig(sweep="discrete"))
    assert discrete.sweep_margin == 0.0
    np.testing.assert_array_equal(discrete.check_states(x), ~brute_force_ball_hits(world, x, 0.0))
    with pytest.raises(CprmInputError, match="states must be an array"):
        checker.check_states(np.zeros((3, 3)))


def dense_reference(checker: CollisionChecker, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Every interior state at the checker's documented discretisation, and both endpoints."""
    space, world = checker.space, checker.world
    out = np.zeros(len(a), dtype=bool)
    for m in range(len(a)):
        n = max(math.ceil(space.distance(a[m], b[m]) / checker.resolution), 1)
        t = np.arange(n + 1) / n
        pts = space.interpolate(np.repeat(a[m : m + 1], n + 1, 0), np.repeat(b[m : m + 1], n + 1, 0), t)
        out[m] = not brute_force_ball_hits(world, space.position(pts), checker.sweep_margin).any()
    return out


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    d=st.sampled_from([2, 3]),
    rake=st.sampled_from([1, 2, 8]),
    sweep=st.sampled_from(["conservative", "discrete"]),
)
def test_check_motions_matches_dense_reference(seed: int, d: int, rake: int, sweep: str) -> None:
    world = random_box_world(seed, d, 12)
    checker = CollisionChecker.point_robot(world, CollisionConfig(resolution=0.01, rake=rake, sweep=sweep))
    rng = np.random.default_rng(seed)
    a = rng.random((150, d))
    # Short, medium and long motions, so every bucket width is exercised.
    b = np.clip(a + rng.normal(size=(150, d)) * rng.choice([0.01, 0.05, 0.4], size=(150, 1)), 0, 1)
    np.testing.assert_array_equal(checker.check_motions(a, b), dense_reference(checker, a, b))


def test_endpoints_are_checked_unless_vouched_for() -> None:
    world = BoxWorld(np.array([[0.0, 1], [0, 1]]), [[0.4, 0.4]], [[0.6, 0.6]])
    checker = CollisionChecker.point_robot(world)
    a = np.array([[0.1, 0.1]])
    inside = np.array([[0.5, 0.5]])
    assert not checker.check_motions(a, inside)[0]
    free = np.array([[0.1, 0.9]])
    assert checker.check_motions(a, free)[0]
    assert not checker.check_motions(np.array([[0.1, 0.5]]), np.array([[0.9, 0.5]]))[0]
    assert checker.stats.motions_checked == 3
    assert checker.stats.motions_invalid == 2


def test_motion_through_thin_wall_is_caught_at_resolution() -> None:
    # A wall thinner than the rake spacing but thicker than the resolution.
    world = BoxWorld(np.array([[0.0, 1], [0, 1]]), [[0.5, 0.0]], [[0.507, 1.0]])
    checker = CollisionChecker.point_robot(world, CollisionConfig(resolution=0.005, rake=8))
    a, b = np.array([[0.05, 0.5]]), np.array([[0.95, 0.5]])
    assert not checker.check_motions(a, b)[0]


def test_rake_levels_bisect() -> None:
    np.testing.assert_array_equal(rake_levels(8), [0, 3, 2, 3, 1, 3, 2, 3])
    np.testing.assert_array_equal(rake_levels(1), [0])


@given(width=st.integers(2, 300), rake=st.sampled_from([1, 2, 4, 8, 16]))
def test_rounds_cover_each_slot_once(width: int, rake: int) -> None:
    checker = CollisionChecker.point_robot(generate_world("narrow2d", 0), CollisionConfig(rake=rake))
    slots = np.concatenate(checker._rounds(width))
    np.testing.assert_array_equal(np.sort(slots), np.arange(1, width))
    assert width // 2 in checker._rounds(width)[0]  # the midpoint goes first


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), radius=st.sampled_from([0.0, 0.02, 0.05, 0.1]))
def test_grid_ball_queries_are_exact_for_small_balls_and_never_miss(seed: int, radius: float) -> None:
    rng = np.random.default_rng(seed)
    cells = np.where(rng.random((12, 9)) < 0.15, 100, 0)
    grid = GridWorld(cells, 0.05, origin=[0.2, -0.1])
    pts = grid.origin + rng.random((500, 2)) * (grid.bounds[:, 1] - grid.bounds[:, 0])
    # Reference: distance from each point to every blocking cell's square.
    lo = grid.origin + 0.05 * np.argwhere(grid.blocked)
    gap = np.maximum(np.maximum(lo[None] - pts[:, None], pts[:, None] - (lo[None] + 0.05)), 0.0)
    dist = np.sqrt((gap**2).sum(-1)).min(axis=1) if len(lo) else np.full(500, np.inf)
    out = np.any((pts - radius < grid.bounds[:, 0]) | (pts + radius > grid.bounds[:, 1]), axis=1)
    truth = (dist <= radius) | out
    got = grid.spheres_collide(pts, radius)
    if radius <= grid.resolution:
        np.testing.assert_array_equal(got, truth)
    else:
        assert np.all(got[truth])  # conservative: never misses a collision


def l_shape() -> RigidBody:
    arm = np.linspace(0.0, 0.06, 4)
    centers = np.vstack([np.column_stack([arm, np.zeros(4)]), np.column_stack([np.zeros(3), arm[1:]])])
    return RigidBody(centers, np.full(len(centers), 0.01), "L")


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_rigid_se2_body_matches_per_disc_reference(seed: int) -> None:
    world = random_box_world(seed, 2, 8)
    space = SE2Space(rotation_weight=0.06)
    body = l_shape()
    checker = CollisionChecker(world, space, body, CollisionConfig(sweep="discrete"))
    x = space.sample_uniform(200, np.random.default_rng(seed))
    expected = np.ones(200, dtype=bool)
    for n, (px, py, th) in enumerate(x):
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        centers = np.array([px, py]) + body.centers @ rot.T
        expected[n] = not brute_force_ball_hits(world, centers, 0.01).any()
    np.testing.assert_array_equal(checker.check_states(x), expected)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_segment_pretests_change_no_se2_motion_answer(seed: int) -> None:
    """Among walls, SE(2) motions are first rejected by the segment their reference point
    sweeps and, when long, by the chords of their arm tips' paths; the answers equal the
    raked sweep's alone, over short and long motions, and the chords reject motions the
    reference segment lets through."""
    rng = np.random.default_rng(seed)
    world = generate_world("voronoi2d", int(rng.integers(0, 1000)))
    fixed = CollisionConfig(trace=False)
    checker = CollisionChecker.for_robot(world, "l-shape", fixed)
    assert checker._reference_disc > 0 and len(checker._chord_discs) == 2
    raked_only = CollisionChecker.for_robot(world, "l-shape", fixed)
    raked_only._reference_disc = 0.0
    raked_only._chord_discs = np.zeros((0, 2))
    segment_only = CollisionChecker.for_robot(world, "l-shape", fixed)
    segment_only._chord_discs = np.zeros((0, 2))
    x = checker.space.sample_uniform(4000, rng)
    x = x[checker.check_states(x)][:400]
    i, j = rng.integers(0, len(x), (2, 3000))
    near = x[i] + rng.normal(0, 0.02, (len(i), 3)) * [1, 1, 10]  # short motions, some turning a lot
    a, b = np.vstack([x[i], x[i]]), np.vstack([x[j], near])
    got = checker.check_motions(a, b)
    np.testing.assert_array_equal(got, raked_only.check_motions(a, b))
    np.testing.assert_array_equal(got, segment_only.check_motions(a, b))
    assert checker.stats.segment_tests > 0 and got.any() and not got.all()
    assert (checker.stats.motion_states_checked < segment_only.stats.motion_states_checked
            < raked_only.stats.motion_states_checked)
    # the motions probe the radius: twice a disc's radius (the L's width) rejects free ones
    too_large = CollisionChecker.for_robot(world, "l-shape", fixed)
    too_large._reference_disc = 2 * float(too_large.robot.radii[0])
    assert (got & ~too_large.check_motions(a, b)).any()


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_se2_clearance_steps_answer_as_fixed_steps_with_fewer_poses(seed: int) -> None:
    """Stepping SE(2) motions by the clearance field (the default among walls) gives the
    fixed steps' answers, except where a motion passes within a sweep margin of a wall
    (two step placements may then differ), and places far fewer poses."""
    rng = np.random.default_rng(seed)
    world = generate_world("voronoi2d", int(rng.integers(0, 1000)))
    traced = CollisionChecker.for_robot(world, "l-shape")
    fixed = CollisionChecker.for_robot(world, "l-shape", CollisionConfig(trace=False))
    x = traced.space.sample_uniform(4000, rng)
    x = x[traced.check_states(x)][:400]
    i, j = rng.integers(0, len(x), (2, 3000))
    near = x[i] + rng.normal(0, 0.02, (len(i), 3)) * [1, 1, 10]
    a, b = np.vstack([x[i], x[i]]), np.vstack([x[j], near])
    got, want = traced.check_motions(a, b), fixed.check_motions(a, b)
    assert got.any() and not got.all()
    differ = np.flatnonzero(got != want)
    assert differ.size <= 0.01 * len(a)
    step = traced.resolution / 8
    for m in differ:  # every disagreement is a close call: some pose is within the margin
        k = max(math.ceil(float(traced.space.distance(a[m], b[m])) / step), 1)
        poses = traced.space.interpolate(a[m][None, None], b[m][None, None], (np.arange(k + 1) / k)[None])[0]
        assert not traced._valid(poses).all()
    assert traced.stats.motion_states_checked < 0.5 * fixed.stats.motion_states_checked


def test_se3_body_rotates_with_quaternion() -> None:
    world = BoxWorld(np.array([[0.0, 1]] * 3), [[0.6, 0.0, 0.0]], [[0.7, 1.0, 1.0]])
    rod = RigidBody(np.array([[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]]), np.zeros(3), "rod")
    checker = CollisionChecker(world, SE3Space(), rod, CollisionConfig(sweep="discrete"))
    half = math.pi / 4
    along_x = [0.45, 0.5, 0.5, 1.0, 0, 0, 0]  # reaches x = 0.65, inside the slab
    along_y = [0.45, 0.5, 0.5, math.cos(half), 0, 0, math.sin(half)]  # turned to +y
    np.testing.assert_array_equal(checker.check_states(np.array([along_x, along_y])), [False, True])


def test_grid_world_point_and_ball_checks() -> None:
    cells = np.zeros((20, 10), dtype=np.int8)
    cells[10, :] = 100
    cells[3, 3] = -1
    grid = GridWorld(cells, 0.1, origin=[-1.0, 0.0])
    checker = CollisionChecker.point_robot(grid, CollisionConfig(sweep="discrete"))
    pts = np.array([[0.05, 0.5], [-0.65, 0.35], [-0.95, 0.05], [0.5, 0.5], [1.5, 0.5]])
    np.testing.assert_array_equal(checker.check_states(pts), [False, False, True, True, False])
    # A disc robot is kept at least its radius from blocking cells (conservatively).
    disc = CollisionChecker(grid, BoxSpace(grid.bounds), RigidBody.ball(0.15, 2), CollisionConfig(sweep="discrete"))
    assert not disc.check_states(np.array([[0.25, 0.5]]))[0]
    assert disc.check_states(np.array([[0.65, 0.5]]))[0]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31), d=st.sampled_from([2, 3]), sweep=st.sampled_from(["exact", "conservative", "discrete"]))
def test_scalar_is_valid_agrees_with_batched_check(seed: int, d: int, sweep: str) -> None:
    world = random_box_world(seed, d, 15)
    checker = CollisionChecker.point_robot(world, CollisionConfig(sweep=sweep))
    x = np.random.default_rng(seed).random((300, d))
    batched = checker.check_states(x)
    assert [checker.is_valid(tuple(s)) for s in x.tolist()] == batched.tolist()
    grid = world.rasterize(50)
    grid_checker = CollisionChecker.point_robot(grid, CollisionConfig(sweep="discrete" if sweep == "discrete" else "auto"))
    assert [grid_checker.is_valid(s) for s in x] == grid_checker.check_states(x).tolist()


# -- exact segments (slab method) and sphere tracing ----------------------------------------


def test_auto_sweep_is_exact_only_for_a_point_among_boxes() -> None:
    boxes = generate_world("narrow2d", 0)
    assert CollisionChecker.point_robot(boxes).sweep == "exact"
    assert CollisionChecker.point_robot(boxes).sweep_margin == 0.0
    assert CollisionChecker.point_robot(boxes.rasterize(100)).sweep == "conservative"
    disc = CollisionChecker(boxes, BoxSpace(boxes.bounds), RigidBody.ball(0.01, 2))
    assert disc.sweep == "conservative"
    with pytest.raises(CprmInputError, match="^sweep 'exact' needs a point robot among boxes") as exc:
        CollisionChecker(boxes, SE2Space(), l_shape(), CollisionConfig(sweep="exact"))
    assert exc.value.field == "sweep"


def _segments(rng: np.random.Generator, m: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Short, long and axis-aligned segments (an axis the segment does not move along)."""
    a = rng.random((m, d))
    b = np.clip(a + rng.normal(size=(m, d)) * rng.choice([0.02, 0.2, 1.0], size=(m, 1)), 0, 1)
    flat = rng.random(m) < 0.3
    b[flat, 0] = a[flat, 0]
    return a, b


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), d=st.sampled_from([2, 3]), n_boxes=st.integers(0, 20))
def test_exact_segments_match_the_separating_axis_reference(seed: int, d: int, n_boxes: int) -> None:
    world = random_box_world(seed, d, n_boxes)
    rng = np.random.default_rng(seed)
    a, b = _segments(rng, 120, d)
    got = world.segments_collide(a, b)
    want = np.array([any(segment_meets_box(p, q, lo, hi) for lo, hi in zip(world.mins, world.maxs))
                     for p, q in zip(a, b)], dtype=bool)
    np.testing.assert_array_equal(got, want)
    assert [world.segment_collides(tuple(p), tuple(q)) for p, q in zip(a.tolist(), b.tolist())] == want.tolist()
    checker = CollisionChecker.point_robot(world)
    ok = checker.check_motions(a, b)
    valid_ends = checker.check_states(a) & checker.check_states(b)
    np.testing.assert_array_equal(ok, valid_ends & ~want)
    assert all(checker.motion_is_valid(tuple(p), tuple(q)) == (not w)
               for p, q, w in zip(a[valid_ends].tolist(), b[valid_ends].tolist(), want[valid_ends]))


def test_exact_segments_known_answers() -> None:
    box = BoxWorld(np.array([[0.0, 1], [0, 1]]), [[0.4, 0.4]], [[0.6, 0.6]])
    a = np.array([[0.1, 0.5], [0.1, 0.1], [0.1, 0.39], [0.4, 0.1], [0.2, 0.2], [0.1, 0.7]])
    b = np.array([[0.9, 0.5], [0.9, 0.1], [0.9, 0.39], [0.4, 0.9], [0.4, 0.4], [0.5, 0.61]])
    #      crosses   passes below  just below  along the face  ends on the corner  misses the corner
    np.testing.assert_array_equal(box.segments_collide(a, b), [True, False, False, True, True, False])
    assert exact_motion_is_free(box, a[1], b[1]) and not exact_motion_is_free(box, a[0], b[0])


def _grid_with_walls(seed: int) -> GridWorld:
    rng = np.random.default_rng(seed)
    cells = np.zeros((60, 40), dtype=np.int8)
    for _ in range(6):
        x, y = rng.integers(0, 55), rng.integers(0, 35)
        cells[x : x + rng.integers(1, 6), y : y + rng.integers(1, 6)] = 100
    return GridWorld(cells, 0.05, origin=[-1.0, 0.5])


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31), radius=st.sampled_from([0.0, 0.03, 0.12]))
def test_sphere_tracing_on_grids_is_sound_and_takes_fewer_steps(seed: int, radius: float) -> None:
    grid = _grid_with_walls(seed)
    robot = None if radius == 0 else RigidBody.ball(radius, 2)
    traced = CollisionChecker(grid, BoxSpace(grid.bounds), robot)
    assert traced.sweep == "conservative" and traced._traced
    rng = np.random.default_rng(seed)
    states = grid.origin + rng.random((600, 2)) * (grid.bounds[:, 1] - grid.bounds[:, 0])
    states = states[traced.check_states(states)]
    i, j = rng.integers(0, len(states), (2, 300))
    a, b = states[i], states[j]
    ok = traced.check_motions(a, b, endpoints_valid=True)
    # Sound: every accepted motion is free for the robot at 100 points per cell.
    for p, q in zip(a[ok], b[ok]):
        n = max(int(np.linalg.norm(q - p) / (grid.resolution / 100)), 1)
        pts = p + np.linspace(0, 1, n + 1)[:, None] * (q - p)
        assert not grid.spheres_collide(pts, radius).any() if radius <= grid.resolution else True
        lo = grid.origin + grid.resolution * np.argwhere(grid.blocked)
        gap = np.maximum(np.maximum(lo[None] - pts[:, None], pts[:, None] - (lo[None] + grid.resolution)), 0.0)
        assert np.sqrt((gap**2).sum(-1)).min() > radius
    # The same guarantee as fixed steps, which reject as much: only near misses differ.
    fixed = CollisionChecker(grid, BoxSpace(grid.bounds), robot)
    fixed._traced = False
    ok_fixed = fixed.check_motions(a, b, endpoints_valid=True)
    assert (ok != ok_fixed).mean() < 0.05
    assert traced.stats.motion_states_checked < fixed.stats.motion_states_checked


# -- clearance ---------------------------------------------------------------------------
def test_clearance_of_l_poses_is_positive_exactly_where_they_are_free() -> None:
    world = generate_world("voronoi2d", 3)
    checker = CollisionChecker.for_robot(world, "l-shape")
    rng = np.random.default_rng(4)
    states = np.column_stack([rng.uniform(0, 1, (4000, 2)), rng.uniform(-np.pi, np.pi, 4000)])
    clearance = checker.clearance(states, 0.05)
    free = checker.check_states(states)
    assert free.any() and not free.all() and clearance.max() == 0.05
    np.testing.assert_array_equal(clearance > 0, free)


def test_clearance_of_a_disc_on_a_grid_is_its_free_radius_less_radius_and_margin() -> None:
    cells = np.zeros((40, 40), dtype=bool)
    cells[10:30, 18:22] = True
    grid = GridWorld(cells, 0.05)
    body = RigidBody.ball(0.1, 2)
    checker = CollisionChecker(grid, BoxSpace(grid.bounds), body)
    states = np.random.default_rng(1).uniform(0, 2, (500, 2))
    want = np.minimum(grid.free_radius(states) - 0.1 - checker.sweep_margin, 0.3)
    np.testing.assert_allclose(checker.clearance(states, 0.3), want)


def test_clearance_needs_a_distance_field_and_states_of_the_space() -> None:
    world = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.array([[0.4, 0.4]]), np.array([[0.6, 0.6]]))
    with pytest.raises(CprmInputError, match="state clearance needs a world with a distance field"):
        CollisionChecker.point_robot(world).clearance(np.array([[0.1, 0.1]]), 0.1)
    checker = CollisionChecker.for_robot(generate_world("voronoi2d", 3), "l-shape")
    with pytest.raises(CprmInputError, match=r"states must be an array \[N, 3\]"):
        checker.clearance(np.zeros((4, 2)), 0.1)
