"""Tests for cprm.worlds.walls (WallWorld, WallPassage, wall_from_segment) and its numba
kernels, checked against shapely, which shares no code with them."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from cprm.errors import CprmInputError
from cprm.robots import RigidBody
from cprm.spaces import SE2Space
from cprm.worlds import GridWorld, generate_world
from cprm.worlds.wall_segments import _segment_near_walls
from cprm.worlds.walls import WallPassage, WallWorld, wall_from_segment

UNIT = np.array([[0.0, 1.0], [0.0, 1.0]])


def random_walls(rng: np.random.Generator, n: int, bounds: np.ndarray = UNIT, **kw) -> WallWorld:
    """``n`` walls at any angle, of lengths 0.02-0.4 and thicknesses 0.004-0.06, centred
    anywhere inside ``bounds`` (so they overlap each other and may cross the bounds)."""
    lo, hi = bounds[:, 0], bounds[:, 1]
    centers = rng.uniform(lo, hi, (n, 2))
    angles = rng.uniform(-math.pi, math.pi, n)
    half = np.column_stack([rng.uniform(0.01, 0.2, n), rng.uniform(0.002, 0.03, n)])
    return WallWorld(bounds, centers, angles, half, **kw)


def wall_polygons(world: WallWorld) -> np.ndarray:
    return shapely.polygons(world.corners())


def wall_union(world: WallWorld) -> shapely.Geometry:
    return shapely.union_all(wall_polygons(world))


def oracle_free_radius(world: WallWorld, points: np.ndarray) -> np.ndarray:
    """Signed distance from each point to the union of the walls (shapely; inside, minus
    the distance to the union's boundary), capped by the distance to the bounds
    (negative outside them)."""
    if world.n_walls:
        union, pts = wall_union(world), shapely.points(points)
        d = np.where(shapely.intersects(union, pts), -shapely.distance(union.boundary, pts), shapely.distance(union, pts))
    else:
        d = np.full(len(points), np.inf)
    lo, hi = world.bounds[:, 0], world.bounds[:, 1]
    return np.minimum(d, np.minimum(points - lo, hi - points).min(axis=1))


def near_wall_points(rng: np.random.Generator, world: WallWorld, n: int, spread: float) -> np.ndarray:
    """Points on the walls' boundaries, moved up to ``spread`` in a random direction:
    the points where wall tests are close calls."""
    boundary = shapely.boundary(wall_polygons(world))
    k = rng.integers(0, world.n_walls, n)
    on = shapely.line_interpolate_point(boundary[k], rng.uniform(0, 1, n), normalized=True)
    xy = shapely.get_coordinates(on)
    phi = rng.uniform(0, 2 * math.pi, n)
    return xy + rng.uniform(0, spread, n)[:, None] * np.column_stack([np.cos(phi), np.sin(phi)])


# -- geometry ------------------------------------------------------------------------
def test_corners_are_the_wall_rectangle_counter_clockwise() -> None:
    world = WallWorld(UNIT, [[0.5, 0.4]], [math.pi / 6], [[0.2, 0.05]])
    poly = wall_polygons(world)[0]
    assert shapely.is_valid(poly) and shapely.is_ccw(poly.exterior)
    assert poly.area == pytest.approx(4 * 0.2 * 0.05, rel=1e-12)
    np.testing.assert_allclose(shapely.get_coordinates(poly.centroid)[0], [0.5, 0.4], atol=1e-12)
    # The long edge points along the angle.
    c = world.corners()[0]  # (+a, +b), (-a, +b), (-a, -b), (+a, -b) in the wall's frame
    np.testing.assert_allclose(c[0] - c[1], 0.4 * np.array([math.cos(math.pi / 6), math.sin(math.pi / 6)]), atol=1e-12)
    np.testing.assert_allclose(c[0] - c[3], 0.1 * np.array([-math.sin(math.pi / 6), math.cos(math.pi / 6)]), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    cx=st.floats(0.2, 0.8), cy=st.floats(0.2, 0.8), angle=st.floats(-4.0, 4.0),
    a=st.floats(0.005, 0.3), b=st.floats(0.001, 0.1), seed=st.integers(0, 2**32 - 1),
)
def test_signed_distance_of_one_wall_matches_shapely(cx: float, cy: float, angle: float, a: float, b: float,
                                                     seed: int) -> None:
    """Outside: the distance to the rectangle; inside: minus the distance to its edge."""
    world = WallWorld(UNIT, [[cx, cy]], [angle], [[a, b]])
    poly = wall_polygons(world)[0]
    rng = np.random.default_rng(seed)
    p = np.vstack([rng.uniform(-0.2, 1.2, (200, 2)), near_wall_points(rng, world, 200, 0.02)])
    pts = shapely.points(p)
    inside = shapely.intersects(poly, pts)
    expected = np.where(inside, -shapely.distance(poly.exterior, pts), shapely.distance(poly, pts))
    np.testing.assert_allclose(world.signed_distance(p), expected, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_signed_distance_of_many_walls_matches_shapely(seed: int) -> None:
    """Outside every wall: the distance to their union. Inside: minus the depth in the
    deepest wall containing the point (each wall's exact signed distance, minimised), a
    value between 0 and minus the distance to the union's boundary."""
    rng = np.random.default_rng(seed)
    world = random_walls(rng, 25)
    polys, union = wall_polygons(world), wall_union(world)
    p = np.vstack([rng.uniform(-0.1, 1.1, (3000, 2)), near_wall_points(rng, world, 2000, 0.03)])
    pts = shapely.points(p)
    got = world.signed_distance(p)

    per_wall = np.stack([np.where(shapely.intersects(poly, pts), -shapely.distance(poly.exterior, pts),
                                  shapely.distance(poly, pts)) for poly in polys])
    np.testing.assert_allclose(got, per_wall.min(axis=0), atol=1e-12)

    inside = shapely.intersects(union, pts)
    assert inside.sum() > 100 and (~inside).sum() > 100
    np.testing.assert_allclose(got[~inside], shapely.distance(union, pts[~inside]), atol=1e-12)
    assert np.all(got[inside] <= 1e-12)
    assert np.all(got[inside] >= -shapely.distance(union.boundary, pts[inside]) - 1e-12)


def test_signed_distance_ignores_the_bounds_and_free_radius_does_not() -> None:
    world = WallWorld(UNIT, [[0.5, 0.5]], [0.0], [[0.1, 0.01]])
    p = np.array([[0.5, 0.9], [0.05, 0.5], [-0.1, 0.5]])
    np.testing.assert_allclose(world.signed_distance(p), [0.39, np.hypot(0.35, 0.0), np.hypot(0.5, 0.0)], atol=1e-12)
    np.testing.assert_allclose(world.free_radius(p), [0.1, 0.05, -0.1], atol=1e-12)


def test_a_world_without_walls() -> None:
    world = WallWorld(UNIT, np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))
    p = np.array([[0.5, 0.5], [0.01, 0.5], [1.5, 0.5]])
    assert np.all(np.isinf(world.signed_distance(p)))
    np.testing.assert_array_equal(world.spheres_collide(p, 0.1), [False, True, True])
    assert not world.occupancy(8).any()
    poses = np.array([[0.5, 0.5, 0.3], [0.01, 0.5, 0.0]])
    body = RigidBody.l_shape()
    np.testing.assert_array_equal(world.planar_bodies_collide(poses, body.centers, 0.0115), [False, True])


# -- discs -----------------------------------------------------------------------------
@pytest.mark.parametrize("radius", [0.0, 0.004, 0.0115, 0.05, 0.12, 0.3])
@pytest.mark.parametrize("seed", range(2))
def test_spheres_collide_is_free_radius_and_shapely(seed: int, radius: float) -> None:
    """A disc collides iff the distance to the walls is at most its radius or it leaves
    the bounds, for radii below and well above a bucket cell (1/32 here), at points
    anywhere, near the bounds, and where the disc just touches or just misses a wall."""
    rng = np.random.default_rng(100 + seed)
    world = random_walls(rng, 30)
    p = np.vstack([rng.uniform(-0.05, 1.05, (4000, 2)), near_wall_points(rng, world, 4000, radius + 0.02)])
    # Close calls both ways: from a point on a wall's boundary, bisect along a random
    # direction to where the distance to the walls crosses the radius, and step 1e-7 to
    # either side of it.
    q = near_wall_points(rng, world, 4000, 0.0)
    d_q = world.signed_distance(q)
    phi = rng.uniform(0, 2 * math.pi, len(q))
    u = np.column_stack([np.cos(phi), np.sin(phi)])
    lo, hi = np.zeros(len(q)), np.full(len(q), radius + 0.5)
    for _ in range(60):
        mid = (lo + hi) / 2
        below = world.signed_distance(q + mid[:, None] * u) <= radius
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    assert np.all(d_q <= 1e-12)
    edge = q + lo[:, None] * u
    near = np.vstack([edge + 1e-7 * u, edge - 1e-7 * u])
    p = np.vstack([p, near])

    got = world.spheres_collide(p, radius)
    fr = world.free_radius(p)
    oracle = oracle_free_radius(world, p)
    close = np.abs(oracle - radius) < 1e-9  # ties: floating point decides
    assert close.mean() < 0.01
    outside = oracle >= 0  # inside overlapping walls free_radius is only bounded by the oracle
    np.testing.assert_allclose(fr[outside], oracle[outside], atol=1e-12)
    assert np.all(fr[~outside] <= 1e-12) and np.all(fr[~outside] >= oracle[~outside] - 1e-12)
    np.testing.assert_array_equal(got[~close], (fr <= radius)[~close])
    # shapely: the disc (distance <= radius) meets a wall polygon, or the disc leaves the box.
    pts = shapely.points(p)
    meets = shapely.dwithin(wall_union(world), pts, radius) if radius > 0 else shapely.intersects(wall_union(world), pts)
    lo_b, hi_b = world.bounds[:, 0], world.bounds[:, 1]
    leaves = np.any((p - radius < lo_b) | (p + radius > hi_b), axis=1)
    np.testing.assert_array_equal(got[~close], (meets | leaves)[~close])
    assert got.any() and (radius > 0.2 or not got.all())


def test_spheres_collide_keeps_the_leading_shape() -> None:
    world = random_walls(np.random.default_rng(3), 10)
    p = np.random.default_rng(4).uniform(0, 1, (5, 7, 2))
    got = world.spheres_collide(p, 0.02)
    assert got.shape == (5, 7)
    np.testing.assert_array_equal(got.ravel(), world.spheres_collide(p.reshape(-1, 2), 0.02))


def test_discs_touching_a_wall_collide_and_touching_the_bounds_do_not() -> None:
    """Walls are closed; the bounds follow the box worlds' rule (a disc may touch them)."""
    world = WallWorld(UNIT, [[0.5, 0.5]], [0.0], [[0.125, 0.125]])
    # exactly 0.125 from the wall's side (binary fractions: no rounding)
    np.testing.assert_array_equal(world.spheres_collide(np.array([[0.75, 0.5], [0.75 + 2**-20, 0.5]]), 0.125),
                                  [True, False])
    np.testing.assert_array_equal(world.spheres_collide(np.array([[0.25, 0.125], [0.25, 0.125 - 2**-20]]), 0.125),
                                  [False, True])


@pytest.mark.parametrize("cells", [1, 3, 32, 100])
def test_bucket_grid_size_does_not_change_answers(cells: int) -> None:
    rng = np.random.default_rng(7)
    ref = random_walls(rng, 20)
    world = WallWorld(ref.bounds, ref.centers, ref.angles, ref.half, bucket_cells=cells)
    p = np.vstack([rng.uniform(0, 1, (3000, 2)), near_wall_points(rng, ref, 3000, 0.06)])
    for r in (0.001, 0.02, 0.07):
        np.testing.assert_array_equal(world.spheres_collide(p, r), ref.free_radius(p) <= r)


def test_non_square_bounds() -> None:
    bounds = np.array([[-1.0, 3.0], [2.0, 3.0]])
    rng = np.random.default_rng(11)
    world = random_walls(rng, 25, bounds)
    p = np.column_stack([rng.uniform(-1.1, 3.1, 8000), rng.uniform(1.9, 3.1, 8000)])
    for r in (0.0, 0.01, 0.2):
        got = world.spheres_collide(p, r)
        oracle = oracle_free_radius(world, p)
        ok = np.abs(oracle - r) > 1e-9
        np.testing.assert_array_equal(got[ok], (oracle <= r)[ok])


# -- rigid bodies in SE(2) ------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_planar_bodies_collide_equals_placed_discs(seed: int) -> None:
    """The compiled SE(2) pass against placing the discs with ``world_centers`` and
    calling ``spheres_collide``: any pose, near walls and bounds, several radii."""
    rng = np.random.default_rng(200 + seed)
    world = generate_world("voronoi2d", seed) if seed else random_walls(rng, 30)
    space = SE2Space(world.bounds, 0.1)
    body = RigidBody.l_shape()
    poses = np.column_stack([rng.uniform(-0.05, 1.05, (2500, 2)), rng.uniform(-7, 7, 2500)])
    for radius in (0.0115, 0.0115 + 0.0035, 0.05):
        got = world.planar_bodies_collide(poses, body.centers, radius)
        centers = body.world_centers(space, poses)
        ref = world.spheres_collide(centers.reshape(-1, 2), radius).reshape(centers.shape[:2]).any(axis=1)
        np.testing.assert_array_equal(got, ref)
        assert got.any() and not got.all()
        # and shapely, for poses away from ties
        pts = shapely.points(centers.reshape(-1, 2))
        d = shapely.distance(wall_union(world), pts).reshape(centers.shape[:2])
        lo, hi = world.bounds[:, 0], world.bounds[:, 1]
        out = np.any((centers - radius < lo) | (centers + radius > hi), axis=2)
        tie = np.any(np.abs(d - radius) < 1e-9, axis=1)
        np.testing.assert_array_equal(got[~tie], ((d <= radius) | out).any(axis=1)[~tie])


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("cap", [0.004, 0.03, 1.0])
def test_planar_bodies_clearance_is_the_capped_least_disc_free_radius(seed: int, cap: float) -> None:
    """The compiled clearance against placing the discs and taking each centre's exact
    free radius: equal up to the cap (walls past the cap are not in its buckets), and
    positive exactly where the pose is collision-free (away from ties)."""
    rng = np.random.default_rng(300 + seed)
    world = generate_world("voronoi2d", seed) if seed else random_walls(rng, 30)
    space = SE2Space(world.bounds, 0.1)
    body = RigidBody.l_shape()
    poses = np.column_stack([rng.uniform(-0.05, 1.05, (2500, 2)), rng.uniform(-7, 7, 2500)])
    radius = 0.0115 + 0.0035
    got = world.planar_bodies_clearance(poses, body.centers, radius, cap)
    centers = body.world_centers(space, poses)
    ref = world.free_radius(centers.reshape(-1, 2)).reshape(centers.shape[:2]).min(axis=1) - radius
    np.testing.assert_allclose(got, np.minimum(ref, cap), rtol=0, atol=1e-12)
    assert (got < 0).any() and (got > 0).any() and (got == cap).any() == (cap < 0.5)
    hit = world.planar_bodies_collide(poses, body.centers, radius)
    clear = np.abs(got) > 1e-9
    np.testing.assert_array_equal(hit[clear], got[clear] < 0)


def test_planar_bodies_collide_for_a_body_of_one_disc_at_the_origin() -> None:
    rng = np.random.default_rng(5)
    world = random_walls(rng, 20)
    poses = np.column_stack([rng.uniform(0, 1, (2000, 2)), rng.uniform(-3, 3, 2000)])
    got = world.planar_bodies_collide(poses, np.zeros((1, 2)), 0.02)
    np.testing.assert_array_equal(got, world.spheres_collide(poses[:, :2], 0.02))


@pytest.mark.parametrize("shared", [True, False])
def test_planar_motions_collide_equals_interpolated_poses(shared: bool) -> None:
    """The compiled motion pass against ``SE2Space.interpolate`` and the pose test, with
    headings that cross the ±π seam and fractions shared by all motions or per motion."""
    rng = np.random.default_rng(31 + shared)
    world = generate_world("voronoi2d", 4)
    space = SE2Space(world.bounds, 0.1)
    body = RigidBody.l_shape()
    a = np.column_stack([rng.uniform(0, 1, (800, 2)), rng.uniform(-math.pi, math.pi, 800)])
    b = np.column_stack([a[:, :2] + rng.normal(0, 0.05, (800, 2)), rng.uniform(-math.pi, math.pi, 800)])
    t = np.sort(rng.uniform(0, 1, (1 if shared else 800, 7)), axis=1)
    got = world.planar_motions_collide(a, b, t, body.centers, 0.0115)
    poses = space.interpolate(a[:, None, :], b[:, None, :], np.broadcast_to(t, (800, 7)))
    ref = world.planar_bodies_collide(poses.reshape(-1, 3), body.centers, 0.0115).reshape(800, 7).any(axis=1)
    np.testing.assert_array_equal(got, ref)
    assert got.any() and not got.all()


# -- swept segments ------------------------------------------------------------------
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31), radius=st.sampled_from([0.0, 0.004, 0.0072, 0.03]))
def test_segments_near_equals_shapely_distance(seed: int, radius: float) -> None:
    """A disc swept along a segment meets a wall iff the segment's distance to the wall
    union is at most the radius (shapely), for segments of any length and direction,
    degenerate ones included."""
    rng = np.random.default_rng(seed)
    tilted, straight = random_walls(rng, 15), random_walls(rng, 10)
    world = WallWorld(UNIT, np.vstack([tilted.centers, straight.centers]),  # some walls along the axes
                      np.concatenate([tilted.angles, rng.choice([0.0, math.pi / 2], 10)]),
                      np.vstack([tilted.half, straight.half]))
    a = rng.uniform(-0.1, 1.1, (600, 2))
    b = a + rng.normal(0.0, rng.choice([0.01, 0.1, 0.5]), (600, 2))
    b[:20] = a[:20]  # points
    b[20:40, 0] = a[20:40, 0]  # segments parallel to the axes, so to some walls
    b[40:60, 1] = a[40:60, 1]
    got = world.segments_near(a, b, radius)
    d = shapely.distance(wall_union(world), shapely.linestrings(np.stack([a, b], axis=1)))
    d[:20] = shapely.distance(wall_union(world), shapely.points(a[:20]))
    tie = (np.abs(d - radius) < 1e-9) & (d > 0)  # shapely's 0 is exact: the segment meets a wall
    np.testing.assert_array_equal(got[~tie], (d <= radius)[~tie])
    assert got.any() and not got.all()


def _star_targets(world: WallWorld, origin: np.ndarray, radius: float, rng: np.random.Generator) -> np.ndarray:
    """Ends ``[K, 2]`` of segments from ``origin``: anywhere (some outside the bounds),
    ``radius`` off each wall's sides and beyond its corners (grazing it), on its corners,
    the origin itself and points within rounding of it."""
    u = world.dirs
    v = np.column_stack([-u[:, 1], u[:, 0]])
    s = rng.uniform(-1.0, 1.0, (len(u), 1)) * world.half[:, :1]
    sides = world.centers + s * u + np.sign(rng.normal(size=(len(u), 1))) * (world.half[:, 1:] + radius) * v
    corners = world.corners().reshape(-1, 2)
    out = corners - world.centers.repeat(4, axis=0)
    grazing = corners + radius * out / np.linalg.norm(out, axis=1, keepdims=True)
    return np.vstack([rng.uniform(-0.2, 1.2, (120, 2)), sides, grazing, corners, origin[None],
                      origin + rng.normal(0.0, 1e-12, (3, 2)), origin + rng.normal(0.0, 1e-6, (3, 2))])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), radius=st.sampled_from([0.0, 0.004, 0.0115, 0.03]))
def test_segments_from_one_point_get_the_answers_of_every_wall_tested(seed: int, radius: float) -> None:
    """Runs of segments from one point, which test per-point candidate lists, give the
    exact answers of testing every wall, segment by segment: from points anywhere, on a
    wall's side, within ``radius`` of one or inside one, and outside the bounds, to ends
    grazing walls, on their corners, at or next to the origin; short runs (which test
    every wall) interleaved."""
    rng = np.random.default_rng(seed)
    world = random_walls(rng, int(rng.integers(1, 30)))
    k = int(rng.integers(len(world.centers)))
    u, half = world.dirs[k], world.half[k]
    normal = np.array([-u[1], u[0]])
    origins = [rng.uniform(0.0, 1.0, 2), rng.uniform(-0.3, 1.3, 2), world.centers[k],
               world.centers[k] + (half[1] + radius) * normal, world.centers[k] + half[0] * u + half[1] * normal,
               world.centers[k] + (half[1] + radius * rng.uniform(0.5, 1.5)) * normal]
    a, b = [], []
    for o in origins:
        ends = _star_targets(world, o, radius, rng)
        a.append(np.repeat(o[None], len(ends), axis=0))
        b.append(ends)
        few = rng.uniform(0.0, 1.0, (5, 2))  # a run too short for lists
        a.append(np.repeat(few[:1], 5, axis=0))
        b.append(few)
    a, b = np.vstack(a), np.vstack(b)
    got = world.segments_near(a, b, radius)
    ref = np.array([_segment_near_walls(*p, *q, radius, world.table) for p, q in zip(a, b)])
    np.testing.assert_array_equal(got, ref)
    assert got.any() and not got.all()
    poses_a = np.column_stack([a, rng.uniform(-math.pi, math.pi, len(a))])
    poses_b = np.column_stack([b, rng.uniform(-math.pi, math.pi, len(b))])
    lengths = SE2Space(UNIT).distance(poses_a, poses_b)
    if radius > 0:  # the SE(2) pretest's reference segments, runs and field skips included
        sure = world.planar_motions_surely_collide(poses_a, poses_b, lengths, radius, np.zeros((0, 2)), radius, 1e9)
        np.testing.assert_array_equal(sure, ref)


def _tip_paths(a: np.ndarray, b: np.ndarray, tip: np.ndarray, samples: int) -> np.ndarray:
    """Centres ``[M, samples, 2]`` of a disc at body offset ``tip`` along SE(2) motions
    ``a -> b`` (x, y linear, heading along the short arc)."""
    t = np.linspace(0.0, 1.0, samples)[None, :, None]
    dth = (b[:, 2] - a[:, 2] + math.pi) % (2 * math.pi) - math.pi
    th = a[:, None, 2] + t[..., 0] * dth[:, None]
    p = a[:, None, :2] + t * (b[:, None, :2] - a[:, None, :2])
    return p + np.stack([np.cos(th) * tip[0] - np.sin(th) * tip[1], np.sin(th) * tip[0] + np.cos(th) * tip[1]], -1)


@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 2**31))
def test_chord_tests_flag_only_motions_whose_discs_meet_a_wall(seed: int) -> None:
    """The chord tests of SE(2) motions flag a motion only where an arm-tip disc, placed
    densely along it, comes within its radius of a wall (shapely); they flag most of
    those; and the plain chord of a turning motion, without the bound on the arc's
    departure from it, would flag free ones, so the dense check can tell."""
    rng = np.random.default_rng(seed)
    world = random_walls(rng, 12)
    tips = RigidBody.l_shape().centers[[10, 19]]
    radius = 0.0115
    a = np.column_stack([rng.uniform(0.05, 0.95, (500, 2)), rng.uniform(-math.pi, math.pi, 500)])
    b = np.column_stack([a[:, :2] + rng.normal(0.0, 0.15, (500, 2)), rng.uniform(-math.pi, math.pi, 500)])
    lengths = SE2Space(UNIT).distance(a, b)
    got = world.planar_motions_surely_collide(a, b, lengths, 0.0, tips, radius, 0.0)
    union = wall_union(world)
    samples = 600
    least = np.full(len(a), np.inf)
    for k, tip in enumerate(tips):
        path = _tip_paths(a, b, tip, samples)
        gap = np.linalg.norm(np.diff(path, axis=1), axis=-1).max(axis=1)
        d = shapely.distance(union, shapely.points(path.reshape(-1, 2))).reshape(len(a), samples).min(axis=1)
        least = np.minimum(least, d - gap / 2)  # a disc between two samples lies within half a gap of one
        if k == 0:
            naive = world.segments_near(path[:, 0], path[:, -1], radius) & (d > radius + gap / 2)
    assert not (got & (least > radius)).any()
    touching = least <= 0.5 * radius
    assert got.any() and got[touching].mean() >= 0.5
    assert naive.any()


def test_segments_near_without_walls_is_false() -> None:
    empty = WallWorld(UNIT, np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))
    assert not empty.segments_near(np.zeros((3, 2)), np.ones((3, 2)), 0.1).any()


# -- grids -------------------------------------------------------------------------
@pytest.mark.parametrize("shape,bounds", [(64, UNIT), ((80, 40), np.array([[0.0, 2.0], [1.0, 2.0]]))])
def test_occupancy_and_rasterize_test_cell_centres(shape, bounds) -> None:
    rng = np.random.default_rng(13)
    world = random_walls(rng, 20, bounds)
    occ = world.occupancy(shape)
    n = (shape, shape) if isinstance(shape, int) else shape
    assert occ.shape == n
    res = (bounds[0, 1] - bounds[0, 0]) / n[0]
    xs = bounds[0, 0] + res * (np.arange(n[0]) + 0.5)
    ys = bounds[1, 0] + res * (np.arange(n[1]) + 0.5)
    centres = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    expected = shapely.intersects(wall_union(world), shapely.points(centres)).reshape(n)
    np.testing.assert_array_equal(occ, expected)
    assert 0.02 < occ.mean() < 0.9

    grid = world.rasterize(shape)
    assert isinstance(grid, GridWorld)
    assert grid.resolution == pytest.approx(res)
    np.testing.assert_allclose(grid.bounds, bounds, atol=1e-12)
    np.testing.assert_array_equal(grid.blocked, occ)
    # A cell's centre looks itself up in the grid.
    idx, inside = grid.cell_index(centres)
    assert inside.all()
    np.testing.assert_array_equal(grid.blocked[tuple(idx.T)], expected.ravel())


def test_occupancy_of_a_cell_centre_on_a_wall_edge_is_blocked() -> None:
    # cell centres of an 8x8 grid are at 1/16 + k/8; this wall's ends lie at x = 5/16 and 11/16
    world = WallWorld(UNIT, [[0.5, 9 / 16]], [0.0], [[3 / 16, 1 / 64]])
    occ = world.occupancy(8)
    expected = np.zeros((8, 8), dtype=bool)
    expected[2:6, 4] = True  # x = 5/16 and 11/16 on the edges, 7/16 and 9/16 inside
    np.testing.assert_array_equal(occ, expected)


@pytest.mark.parametrize("cells", [(4, 4, 4), (0, 4), (4, 8), 0])
def test_occupancy_rejects_bad_cell_counts(cells) -> None:
    world = WallWorld(UNIT, [[0.5, 0.5]], [0.0], [[0.1, 0.1]])
    with pytest.raises(CprmInputError):
        world.occupancy(cells)


# -- regions ----------------------------------------------------------------------------
def test_region_of_is_the_nearest_site() -> None:
    rng = np.random.default_rng(17)
    sites = rng.uniform(0, 1, (15, 2))
    world = WallWorld(UNIT, [[0.5, 0.5]], [0.0], [[0.1, 0.01]], sites=sites, links=[[0, 1]])
    p = rng.uniform(-0.2, 1.2, (5000, 2))
    np.testing.assert_array_equal(world.region_of(p), cKDTree(sites).query(p)[1])
    np.testing.assert_array_equal(world.region_of(sites), np.arange(15))
    # a single point may be given flat
    assert world.region_of(sites[3]).tolist() == [3]


def test_region_hops_on_a_hand_made_world() -> None:
    """Sites 0-1-2 in a chain (one link given twice, one reversed), 3-4 joined, 5 alone."""
    sites = np.array([[0.1, 0.1], [0.5, 0.1], [0.9, 0.1], [0.1, 0.9], [0.5, 0.9], [0.9, 0.9]])
    links = np.array([[0, 1], [2, 1], [1, 0], [4, 3]])
    world = WallWorld(UNIT, [[0.5, 0.5]], [0.0], [[0.4, 0.01]], sites=sites, links=links)
    hops = world.region_hops()
    x = -1
    expected = np.array([
        [0, 1, 2, x, x, x],
        [1, 0, 1, x, x, x],
        [2, 1, 0, x, x, x],
        [x, x, x, 0, 1, x],
        [x, x, x, 1, 0, x],
        [x, x, x, x, x, 0],
    ])
    np.testing.assert_array_equal(hops, expected)
    assert hops.dtype == np.int64


@pytest.mark.parametrize("sites,links,expected", [
    (2, [[0, 1]], [[0, 1], [1, 0]]),
    (3, [[0, 1], [1, 2], [2, 0]], [[0, 1, 1], [1, 0, 1], [1, 1, 0]]),
    (4, [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]], [[0, 1, 1, 1], [1, 0, 1, 2], [1, 1, 0, 1], [1, 2, 1, 0]]),
])
def test_region_hops_of_densely_linked_regions(sites: int, links, expected) -> None:
    """Few regions with many links (scipy's shortest_path picks Floyd-Warshall for a
    dense graph, which does not take a COO matrix)."""
    xy = np.random.default_rng(sites).uniform(0, 1, (sites, 2))
    world = WallWorld(UNIT, [[0.5, 0.5]], [0.0], [[0.4, 0.01]], sites=xy, links=links)
    np.testing.assert_array_equal(world.region_hops(), expected)


def test_region_hops_without_links_and_without_regions() -> None:
    sites = np.array([[0.2, 0.2], [0.8, 0.8]])
    world = WallWorld(UNIT, [[0.5, 0.5]], [0.0], [[0.4, 0.01]], sites=sites, links=np.zeros((0, 2), dtype=int))
    np.testing.assert_array_equal(world.region_hops(), [[0, -1], [-1, 0]])
    bare = WallWorld(UNIT, [[0.5, 0.5]], [0.0], [[0.4, 0.01]])
    with pytest.raises(CprmInputError):
        bare.region_hops()
    with pytest.raises(CprmInputError):
        bare.region_of(np.array([[0.5, 0.5]]))
    with pytest.raises(CprmInputError):
        WallWorld(UNIT, [[0.5, 0.5]], [0.0], [[0.4, 0.01]], sites=sites).region_hops()


# -- construction -------------------------------------------------------------------
def _three_walls() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (np.array([[0.2, 0.2], [0.5, 0.5], [0.8, 0.8]]), np.array([0.0, 1.0, 2.0]),
            np.array([[0.1, 0.01], [0.1, 0.01], [0.1, 0.01]]))


@pytest.mark.parametrize("k", [0, 2])
@pytest.mark.parametrize("what,bad", [
    ("center", [np.nan, 0.5]), ("center", [0.5, np.inf]), ("angle", np.nan), ("angle", -np.inf),
    ("half", [0.0, 0.01]), ("half", [0.1, -0.01]), ("half", [np.nan, 0.01]), ("half", [0.1, np.inf]),
])
def test_bad_walls_are_named_by_index(k: int, what: str, bad) -> None:
    centers, angles, half = _three_walls()
    {"center": centers, "angle": angles, "half": half}[what][k] = bad
    with pytest.raises(CprmInputError, match=rf"^wall {k} "):
        WallWorld(UNIT, centers, angles, half)


@pytest.mark.parametrize("centers,angles,half", [
    ([[0.5, 0.5], [0.2, 0.2]], [0.0], [[0.1, 0.1], [0.1, 0.1]]),
    ([[0.5, 0.5]], [0.0, 1.0], [[0.1, 0.1]]),
    ([[0.5, 0.5]], [0.0], [[0.1, 0.1], [0.1, 0.1]]),
    ([[0.5, 0.5]], [0.0], [0.1]),
    ([0.5, 0.5, 0.5], [0.0], [[0.1, 0.1]]),
    # 2 centres of 3 numbers are not 3 centres of 2
    ([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]], [0.0, 1.0, 2.0], [[0.1, 0.1]] * 3),
    # half-sizes as 2 rows of 4 numbers are not 4 walls
    ([[0.5, 0.5]] * 4, [0.0] * 4, [[0.1, 0.1, 0.1, 0.1]] * 2),
])
def test_mismatched_wall_arrays_are_rejected(centers, angles, half) -> None:
    with pytest.raises(CprmInputError):
        WallWorld(UNIT, centers, angles, half)


def test_bad_bounds_are_rejected() -> None:
    with pytest.raises(CprmInputError, match="2D"):
        WallWorld(np.array([[0.0, 1.0]] * 3), [[0.5, 0.5]], [0.0], [[0.1, 0.1]])
    with pytest.raises(CprmInputError):
        WallWorld(np.array([[0.0, 1.0], [1.0, 0.0]]), [[0.5, 0.5]], [0.0], [[0.1, 0.1]])


def test_wall_from_segment() -> None:
    p, q = np.array([0.1, 0.2]), np.array([0.4, 0.6])
    centre, angle, half = wall_from_segment(p, q, 0.02, extend=0.01)
    np.testing.assert_allclose(centre, [0.25, 0.4])
    assert angle == pytest.approx(math.atan2(0.4, 0.3))
    np.testing.assert_allclose(half, [0.25 + 0.01, 0.01])
    world = WallWorld(UNIT, [centre], [angle], [half])
    u = (q - p) / 0.5
    # Both ends, pushed out by `extend`, lie on the wall's boundary.
    np.testing.assert_allclose(world.signed_distance(np.array([p - 0.01 * u, q + 0.01 * u])), 0.0, atol=1e-12)
    with pytest.raises(CprmInputError):
        wall_from_segment(p, p.copy(), 0.02)


def test_wall_passage_geometry() -> None:
    along = np.array([0.6, 0.8])
    passage = WallPassage([0.5, 0.5], along, 0.06, 0.02)
    assert passage.width == 0.06 and passage.depth == 0.02
    normal = np.array([-0.8, 0.6])
    pts = np.array([[0.5, 0.5], 0.5 + 0.03 * along, 0.5 + 0.05 * along, 0.5 + 0.01 * normal + 0.02 * along,
                    0.5 + 0.04 * along + 0.03 * normal])
    s, t = passage.local(pts)
    np.testing.assert_allclose(s, [0, 0.03, 0.05, 0.02, 0.04], atol=1e-12)
    np.testing.assert_allclose(t, [0, 0, 0, 0.01, 0.03], atol=1e-12)
    np.testing.assert_allclose(passage.distance(pts), [0, 0, 0.02, 0, np.hypot(0.01, 0.02)], atol=1e-12)


# -- the wall-world file format (cprm.worlds.wall_io, dispatched by cprm.worlds.files) ------
def assert_same_walls(a: WallWorld, b: WallWorld) -> None:
    for name in ("bounds", "centers", "angles", "half", "sites", "links"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None:
            assert y is None, name
            continue
        assert y is not None, name
        assert x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert (a.family, a.seed, a.params) == (b.family, b.seed, b.params)
    assert len(a.passages) == len(b.passages)
    for p, q in zip(a.passages, b.passages):
        np.testing.assert_array_equal(p.centre, q.centre)
        np.testing.assert_array_equal(p.along, q.along)
        assert (p.gap, p.thickness) == (q.gap, q.thickness)
    assert len(a.queries) == len(b.queries)
    for p, q in zip(a.queries, b.queries):
        np.testing.assert_array_equal(p.start, q.start)
        np.testing.assert_array_equal(p.goal, q.goal)


@pytest.mark.parametrize("seed,params", [(0, None), (5, {"gap_max": 0.07, "wall_max": 0.03, "closed_fraction": 0.3})])
def test_voronoi_world_round_trip(tmp_path, seed: int, params) -> None:
    from cprm.worlds import load_world, save_world
    from cprm.worlds.box import Query

    world = generate_world("voronoi2d", seed, params)
    world.queries = [Query(np.array([0.1, 0.2, 0.3]), np.array([0.8, 0.9, -3.0])),
                     Query(np.array([0.15, 0.25, 1.0]), np.array([0.85, 0.75, 2.0]))]
    path = tmp_path / "w.json"
    save_world(world, path)
    assert not list(tmp_path.glob("*.tmp")), "atomic save must not leave its temp file"
    doc = json.loads(path.read_text())
    assert doc["format"] == "cprm-wall-world" and doc["version"] == 1
    assert len(doc["walls"]) == world.n_walls
    loaded = load_world(path)
    assert isinstance(loaded, WallWorld)
    assert_same_walls(world, loaded)
    p = np.random.default_rng(0).uniform(0, 1, (500, 2))
    np.testing.assert_array_equal(loaded.signed_distance(p), world.signed_distance(p))
    np.testing.assert_array_equal(loaded.region_hops(), world.region_hops())
    # and once more through the file: byte-identical
    save_world(loaded, tmp_path / "again.json")
    assert (tmp_path / "again.json").read_text() == path.read_text()


def test_minimal_wall_document_and_position_queries() -> None:
    from cprm.worlds.wall_io import wall_world_from_dict, wall_world_to_dict

    doc = {"format": "cprm-wall-world", "version": 1, "bounds": [[0, 2], [0, 1]],
           "walls": [{"center": [1, 0.5], "angle": 0.5, "length": 0.4, "thickness": 0.02}],
           "queries": [{"start": [0.1, 0.1], "goal": [1.9, 0.9]}]}
    world = wall_world_from_dict(doc)
    np.testing.assert_array_equal(world.half, [[0.2, 0.01]])
    assert world.sites is None and world.links is None and world.passages == [] and world.params == {}
    assert world.queries[0].start.tolist() == [0.1, 0.1]
    out = wall_world_to_dict(world)
    assert set(out) == {"format", "version", "bounds", "walls", "queries"}
    assert out["walls"] == [{"center": [1.0, 0.5], "angle": 0.5, "length": 0.4, "thickness": 0.02}]
    # a world with no walls at all is fine
    empty = wall_world_from_dict({**doc, "walls": []})
    assert empty.n_walls == 0


def _valid_wall_doc() -> dict:
    return {
        "format": "cprm-wall-world", "version": 1, "bounds": [[0, 1], [0, 1]],
        "walls": [{"center": [0.3, 0.5], "angle": 1.5707963, "length": 0.4, "thickness": 0.025},
                  {"center": [0.7, 0.5], "angle": 0.0, "length": 0.3, "thickness": 0.025}],
        "family": "hand", "seed": 1, "params": {"gap": 0.06},
        "queries": [{"start": [0.1, 0.1, 0.0], "goal": [0.9, 0.9, 1.0]}],
        "passages": [{"center": [0.3, 0.5], "along": [0.0, 1.0], "gap": 0.06, "thickness": 0.025}],
        "sites": [[0.2, 0.5], [0.8, 0.5]],
        "links": [[0, 1]],
    }


def _break(doc: dict, case: str) -> None:
    w, p = doc["walls"], doc["passages"]
    edits = {
        "format": lambda: doc.update(format="cprm-wall-wrld"),
        "format-missing": lambda: doc.pop("format"),
        "version": lambda: doc.update(version=2),
        "version-str": lambda: doc.update(version="1"),
        "unknown-key": lambda: doc.update(wals=[]),
        "bounds-3d": lambda: doc.update(bounds=[[0, 1]] * 3),
        "walls-not-list": lambda: doc.update(walls={"center": [0, 0]}),
        "length-negative": lambda: w[1].update(length=-0.3),
        "thickness-zero": lambda: w[0].update(thickness=0),
        "angle-nan": lambda: w[1].update(angle=float("nan")),
        "angle-str": lambda: w[0].update(angle="0.5"),
        "center-short": lambda: w[1].update(center=[0.5]),
        "center-inf": lambda: w[0].update(center=[float("inf"), 0.5]),
        "wall-missing-key": lambda: w[1].pop("thickness"),
        "wall-extra-key": lambda: w[0].update(colour="red"),
        "along-not-unit": lambda: p[0].update(along=[0.0, 0.9]),
        "gap-negative": lambda: p[0].update(gap=-0.06),
        "passage-missing-key": lambda: p[0].pop("gap"),
        "link-out-of-range": lambda: doc.update(links=[[0, 1], [1, 2]]),
        "link-negative": lambda: doc.update(links=[[-1, 0]]),
        "link-float": lambda: doc.update(links=[[0.0, 1]]),
        "link-bool": lambda: doc.update(links=[[True, 0]]),
        "link-triple": lambda: doc.update(links=[[0, 1, 1]]),
        "site-short": lambda: doc.update(sites=[[0.2, 0.5], [0.8]]),
        "query-long": lambda: doc.update(queries=[{"start": [0.1, 0.1, 0.0, 1.0], "goal": [0.9, 0.9, 1.0, 1.0]}]),
        "query-mixed": lambda: doc.update(queries=[{"start": [0.1, 0.1, 0.0], "goal": [0.9, 0.9]}]),
        "query-short": lambda: doc.update(queries=[{"start": [0.1], "goal": [0.9]}]),
        "query-key": lambda: doc.update(queries=[{"start": [0.1, 0.1], "end": [0.9, 0.9]}]),
        "queries-not-list": lambda: doc.update(queries={"start": [0.1, 0.1]}),
        "seed-negative": lambda: doc.update(seed=-1),
        "params-nan": lambda: doc.update(params={"gap": float("nan")}),
    }
    edits[case]()


WALL_CASES = {
    "format": "'format'", "format-missing": "'format'", "version": "'version'", "version-str": "'version'",
    "unknown-key": "'wals'", "bounds-3d": "'bounds'", "walls-not-list": "'walls'",
    "length-negative": "'walls[1].length'", "thickness-zero": "'walls[0].thickness'",
    "angle-nan": "'walls[1].angle'", "angle-str": "'walls[0].angle'", "center-short": "'walls[1].center'",
    "center-inf": "'walls[0].center'", "wall-missing-key": "'walls[1]'", "wall-extra-key": "'walls[0]'",
    "along-not-unit": "'passages[0].along'", "gap-negative": "'passages[0].gap'",
    "passage-missing-key": "'passages[0]'", "link-out-of-range": "'links[1]'", "link-negative": "'links[0]'",
    "link-float": "'links[0]'", "link-bool": "'links[0]'", "link-triple": "'links[0]'",
    "site-short": "'sites[1]'", "query-long": "'queries[0]", "query-mixed": "'queries[0]",
    "query-short": "'queries[0]", "query-key": "'queries[0]'", "queries-not-list": "'queries'",
    "seed-negative": "'seed'", "params-nan": "'params.gap'",
}


def test_valid_wall_document_loads(tmp_path) -> None:
    from cprm.worlds import load_world

    path = tmp_path / "ok.json"
    path.write_text(json.dumps(_valid_wall_doc()))
    world = load_world(path)
    assert isinstance(world, WallWorld) and world.n_walls == 2 and len(world.passages) == 1
    assert world.links.tolist() == [[0, 1]] and world.sites.shape == (2, 2)
    assert world.queries[0].goal.tolist() == [0.9, 0.9, 1.0]


@pytest.mark.parametrize("case", sorted(WALL_CASES))
def test_bad_wall_document_names_file_and_field(tmp_path, case: str) -> None:
    from cprm.worlds import load_world

    doc = _valid_wall_doc()
    _break(doc, case)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))  # NaN and Infinity are written as JSON's NaN / Infinity
    with pytest.raises(CprmInputError) as info:
        load_world(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: "), msg
    assert WALL_CASES[case] in msg, msg


def test_box_world_files_still_load_through_load_world(tmp_path) -> None:
    from cprm.worlds import BoxWorld, load_world, save_world
    from cprm.worlds.box_io import load_box_world

    world = generate_world("narrow2d", 4)
    path = tmp_path / "box.json"
    save_world(world, path)
    assert json.loads(path.read_text())["format"] == "cprm-box-world"
    for loaded in (load_world(path), load_box_world(path)):
        assert isinstance(loaded, BoxWorld)
        np.testing.assert_array_equal(loaded.mins, world.mins)
        np.testing.assert_array_equal(loaded.maxs, world.maxs)
        np.testing.assert_array_equal(loaded.exact, world.exact)
        assert (loaded.family, loaded.seed, loaded.params) == (world.family, world.seed, world.params)
    # A box document with a wall-world key is still a bad box document, named as such.
    doc = json.loads(path.read_text())
    doc["walls"] = []
    path.write_text(json.dumps(doc))
    with pytest.raises(CprmInputError, match=r"unknown field 'walls'"):
        load_world(path)
    # A wall document labelled as a box world is read (and rejected) as a box world.
    wall = _valid_wall_doc()
    wall["format"] = "cprm-box-world"
    path.write_text(json.dumps(wall))
    with pytest.raises(CprmInputError, match=str(path)):
        load_world(path)


def test_wall_world_cannot_be_saved_as_a_grid(tmp_path) -> None:
    from cprm.worlds import save_world

    world = generate_world("voronoi2d", 0)
    for name in ("w.yaml", "w.npz", "w"):
        with pytest.raises(CprmInputError, match="WallWorld"):
            save_world(world, tmp_path / name)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31), cells=st.sampled_from([16, 64, 256]))
def test_clearance_field_bounds_free_radius_both_ways(seed: int, cells: int) -> None:
    """The field a motion check steps by: at any point clear of the walls, inside the
    bounds or a little outside, the field's cell value minus (plus) the point's offset
    from the cell centre is at most (at least) the shapely free radius; at a point in a
    wall the lower bound is not positive. At cell centres clear of the walls the field
    is the free radius itself. (Inside overlapping walls the field, like
    ``free_radius``, holds the deepest single wall's depth, not the union's.)"""
    from cprm.worlds.wall_kernels import _field_clearance

    rng = np.random.default_rng(seed)
    world = random_walls(rng, 12)
    world.field_cells = cells
    field = world.clearance_field()
    assert field.shape == (cells, cells)
    points = np.vstack([rng.uniform(-0.05, 1.05, (300, 2)), near_wall_points(rng, world, 100, 0.01)])
    truth = oracle_free_radius(world, points)
    one_disc = np.zeros((1, 2))
    assert (truth > 0).sum() > 100 and (truth <= 0).sum() > 10
    for p, d in zip(points, truth):
        low, high, step = _field_clearance(p[0], p[1], 1.0, 0.0, one_disc, np.array([0.5]), 0.01, field,
                                           world.bounds)
        assert low <= max(d, 0.0) + 1e-9
        assert step == pytest.approx((low - 0.01) * 0.5)  # the metric the disc's clearance allows
        if d > 0:
            assert d <= high + 1e-9
    centres = (np.arange(cells) + 0.5) / cells
    k = rng.integers(0, cells, (200, 2))
    at = oracle_free_radius(world, np.column_stack([centres[k[:, 0]], centres[k[:, 1]]]))
    got = field[k[:, 0], k[:, 1]]
    np.testing.assert_allclose(got[at > 0], at[at > 0], atol=1e-9)
    assert np.all(got[at <= 0] <= 1e-9)
