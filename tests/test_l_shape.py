"""The L-shaped robot (cprm.robots.RigidBody.l_shape) and its planning among oriented
walls, checked against shapely: the covering discs against the exact L polygon, and a
planned path against the walls' exact polygons, pose by pose (no cprm collision code)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.planners.base import PRMConfig
from cprm.planners.registry import make
from cprm.robots import L_ARM, L_COVER, L_WIDTH, RigidBody, robot_setup
from cprm.spaces import BoxSpace, SE2Space
from cprm.worlds import generate_world
from cprm.worlds.walls import WallWorld

UNIT = np.array([[0.0, 1.0], [0.0, 1.0]])
QUAD = 256  # buffer resolution: a disc's polygon is within r * (1 - cos(pi / 1024)) of it


def disc_union(body: RigidBody) -> shapely.Geometry:
    return shapely.union_all(shapely.buffer(shapely.points(body.centers), body.radii, quad_segs=QUAD))


def end_overreach(width: float, cover: float) -> float:
    """How far the discs reach past the L: r - sqrt(r^2 - h^2) past an arm's end (the
    end disc passes through the arm's corners), r - h past its long sides; the larger."""
    h = width / 2
    r = cover * h
    return max(r - math.sqrt(r * r - h * h), r - h)


# -- the body ------------------------------------------------------------------------
def test_default_l_shape() -> None:
    body = RigidBody.l_shape()
    assert body.name == "l-shape" and body.dim == 2
    np.testing.assert_allclose(body.radii, L_COVER * L_WIDTH / 2)
    outline = shapely.Polygon(body.outline)
    assert outline.is_valid and shapely.is_ccw(outline.exterior)
    assert outline.area == pytest.approx(2 * L_ARM * L_WIDTH - L_WIDTH**2, rel=1e-12)
    h = L_WIDTH / 2
    # The reference point is the centre of the corner square; the arms run along +x and +y.
    assert outline.bounds == pytest.approx((-h, -h, L_ARM - h, L_ARM - h))
    assert outline.contains(shapely.Point(L_ARM - 2 * h, 0)) and outline.contains(shapely.Point(0, L_ARM - 2 * h))
    assert not outline.intersects(shapely.Point(2 * h, 2 * h))  # the notch of the L
    # Disc centres lie on the arms' centre lines.
    assert np.all((body.centers[:, 0] == 0) | (body.centers[:, 1] == 0))
    assert body.to_dict()["outline"] == body.outline.tolist()


def check_cover(arm: float, width: float, cover: float) -> None:
    """Outline minus discs: no area (a free set of discs means a free L); the discs reach
    no further from the L than the overreach, and they do reach that far."""
    body = RigidBody.l_shape(arm, width, cover)
    outline = shapely.Polygon(body.outline)
    assert outline.is_valid
    assert outline.area == pytest.approx(2 * arm * width - width**2, rel=1e-12)
    discs = disc_union(body)
    r = cover * width / 2
    sagitta = r * (1 - math.cos(math.pi / (4 * QUAD)))
    assert outline.difference(discs).area < 1e-9 * max(1.0, outline.area / 1e-3)
    # every point of the L's boundary lies in some (true, round) disc
    boundary = shapely.segmentize(outline.exterior, width / 20)
    d = np.min(np.linalg.norm(shapely.get_coordinates(boundary)[:, None] - body.centers[None], axis=2), axis=1)
    assert np.all(d <= r + 3e-9 * width)  # (disc counts are rounded with a 1e-9 slack)
    # The Hausdorff distance between the two sets is the discs' farthest reach from the L
    # (the L lies inside the discs), attained on the discs' boundary. (shapely's own
    # hausdorff_distance compares boundaries, not sets.)
    reach = end_overreach(width, cover)
    edge = shapely.segmentize(shapely.boundary(discs), width / 50)
    far = shapely.distance(outline, shapely.points(shapely.get_coordinates(edge))).max()
    assert far <= reach + 1e-6
    assert far == pytest.approx(reach, abs=1e-6)
    assert discs.difference(outline.buffer(reach + sagitta + 1e-9, quad_segs=QUAD)).area < 1e-12


@settings(max_examples=25, deadline=None)
@given(width=st.floats(0.005, 0.1), cover=st.floats(1.05, 2.5), extra=st.floats(0.0, 12.0))
def test_discs_cover_the_l_and_stay_close_to_it(width: float, cover: float, extra: float) -> None:
    """Arms at least one disc's reach (2 sqrt(r^2 - h^2)) longer than their width, so
    each arm beyond the corner square takes a disc or more."""
    arm = width * (1 + math.sqrt(cover**2 - 1) * (1 + 1e-6) + extra)
    check_cover(arm, width, cover)


def test_default_l_is_covered_closely() -> None:
    check_cover(L_ARM, L_WIDTH, L_COVER)


@pytest.mark.parametrize("arm,width,cover", [(0.125, 0.0625, 2.0), (0.05, 0.02, 2.0), (0.03, 0.02, 1.15)])
def test_short_arms_are_covered_closely(arm: float, width: float, cover: float) -> None:
    """A +y arm shorter past the corner square than one disc's reach (2 sqrt(r^2 - h^2))
    gets one disc. Centred at the far end less sqrt(r^2 - h^2) it would pass through the
    arm's end corners and overlap the corner square, reaching no further than a long arm's
    discs; centred at the near end plus that (as ``strip`` places it) it sticks out past
    the arm's end by up to a whole reach."""
    check_cover(arm, width, cover)


def test_long_sides_overreach_is_cover_minus_one_half_widths() -> None:
    """Along the arms' long sides the discs reach (cover - 1) * width / 2 past them."""
    body = RigidBody.l_shape()
    h, r = L_WIDTH / 2, L_COVER * L_WIDTH / 2
    discs = disc_union(body)
    # the x arm's outer long side, y = -h, away from the ends
    strip = shapely.box(0.2 * L_ARM, -1.0, 0.8 * L_ARM, 1.0)
    lo = discs.intersection(strip).bounds[1]
    assert lo == pytest.approx(-h - (L_COVER - 1) * h, abs=1e-7)
    assert -lo == pytest.approx(r, abs=1e-7)


@pytest.mark.parametrize("arm,width,cover", [
    (0.02, 0.02, 1.15), (0.01, 0.02, 1.15), (0.1, 0.0, 1.15), (0.1, -0.01, 1.15), (math.inf, 0.02, 1.15),
    (math.nan, 0.02, 1.15), (0.1, math.nan, 1.15), (0.1, 0.02, 1.0), (0.1, 0.02, 0.5), (0.1, 0.02, math.nan),
])
def test_l_shape_argument_errors(arm: float, width: float, cover: float) -> None:
    with pytest.raises(CprmInputError, match="l-shape"):
        RigidBody.l_shape(arm, width, cover)


def test_world_outlines_rotate_and_translate() -> None:
    body = RigidBody.l_shape()
    space = SE2Space(UNIT, 0.1)
    h = L_WIDTH / 2
    placed = body.world_outlines(space, np.array([[0.5, 0.4, math.pi / 2]]))[0]
    assert placed.shape == body.outline.shape
    # theta = pi/2 turns the body's +x arm to the world's +y: its tip (arm - h, 0) goes to (0.5, 0.4 + arm - h)
    tip = (placed[1] + placed[2]) / 2
    np.testing.assert_allclose(tip, [0.5, 0.4 + L_ARM - h], atol=1e-12)
    np.testing.assert_allclose(placed[0], [0.5 + h, 0.4 - h], atol=1e-12)
    poly = shapely.Polygon(placed)
    assert poly.bounds == pytest.approx((0.5 - (L_ARM - h), 0.4 - h, 0.5 + h, 0.4 + L_ARM - h))
    # a pure translation in a box space
    moved = body.world_outlines(BoxSpace(UNIT), np.array([[0.3, 0.2]]))[0]
    np.testing.assert_allclose(moved, body.outline + [0.3, 0.2])
    # any pose: the same rigid motion as the discs, which still cover the placed L
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(0.2, 0.8, (50, 2)), rng.uniform(-7, 7, 50)])
    outlines = body.world_outlines(space, poses)
    centres = body.world_centers(space, poses)
    for x, o, c in zip(poses, outlines, centres):
        rot = np.array([[math.cos(x[2]), -math.sin(x[2])], [math.sin(x[2]), math.cos(x[2])]])
        np.testing.assert_allclose(o, x[:2] + body.outline @ rot.T, atol=1e-12)
        np.testing.assert_allclose(c, x[:2] + body.centers @ rot.T, atol=1e-12)
        discs = shapely.union_all(shapely.buffer(shapely.points(c), body.radii[0], quad_segs=64))
        assert shapely.Polygon(o).difference(discs).area < 1e-8


def test_world_outlines_needs_an_outline() -> None:
    with pytest.raises(CprmInputError, match="outline"):
        RigidBody.ball(0.1, 2).world_outlines(SE2Space(UNIT), np.array([[0.5, 0.5, 0.0]]))


def test_robot_setup() -> None:
    space, body = robot_setup("l-shape", UNIT)
    assert isinstance(space, SE2Space) and body is not None and body.name == "l-shape"
    assert space.rotation_weight == pytest.approx(round(body.bounding_radius, 3))
    assert body.bounding_radius == pytest.approx(np.linalg.norm(body.centers, axis=1).max())
    space, body = robot_setup("point", UNIT)
    assert isinstance(space, BoxSpace) and body is None
    with pytest.raises(CprmInputError, match="plane"):
        robot_setup("l-shape", np.array([[0.0, 1.0]] * 3))
    with pytest.raises(CprmInputError, match="unknown robot"):
        robot_setup("tee", UNIT)


# -- the checker against exact polygons ------------------------------------------------
def l_hits(world: WallWorld, body: RigidBody, space, poses: np.ndarray, tree=None) -> np.ndarray:
    """Exact: the L polygon at each pose meets a wall polygon or pokes out of the bounds."""
    tree = tree or shapely.STRtree(shapely.polygons(world.corners()))
    outlines = body.world_outlines(space, poses)
    polys = shapely.polygons(outlines)
    hit = np.zeros(len(poses), dtype=bool)
    pairs = tree.query(polys, predicate="intersects")
    hit[pairs[0]] = True
    lo, hi = world.bounds[:, 0], world.bounds[:, 1]
    hit |= np.any((outlines < lo) | (outlines > hi), axis=(1, 2))
    return hit


def test_checker_rejects_every_pose_whose_l_meets_a_wall() -> None:
    """Negative controls: random poses, and poses with only an arm's tip inside a wall."""
    world = generate_world("voronoi2d", 4)
    checker = CollisionChecker.for_robot(world, "l-shape")
    assert checker._planar
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(0, 1, (20000, 2)), rng.uniform(-math.pi, math.pi, 20000)])
    exact = l_hits(world, checker.robot, checker.space, poses)
    ok = checker.check_states(poses)
    assert exact.any() and (~exact).any()
    assert not np.any(ok & exact), "a pose whose L meets a wall was accepted"
    # The compiled SE(2) pass answers as the generic disc-by-disc path and the per-state call.
    generic = CollisionChecker.for_robot(world, "l-shape")
    generic._planar = False
    np.testing.assert_array_equal(generic.check_states(poses), ok)
    assert [checker.is_valid(x) for x in poses[:200]] == ok[:200].tolist()
    # Poses clear of the walls by more than the discs' overreach plus the sweep margin are accepted.
    outlines = shapely.polygons(checker.robot.world_outlines(checker.space, poses))
    walls = shapely.union_all(shapely.polygons(world.corners()))
    clear = shapely.distance(walls, outlines)
    lo, hi = world.bounds[:, 0], world.bounds[:, 1]
    out = checker.robot.world_outlines(checker.space, poses)
    to_bounds = np.minimum(out - lo, hi - out).min(axis=(1, 2))
    slack = end_overreach(L_WIDTH, L_COVER) + checker.sweep_margin + 1e-9
    roomy = (clear > slack) & (to_bounds > slack)
    assert roomy.sum() > 100
    assert np.all(ok[roomy])

    # Only the tip of the +x arm inside a wall's long side: find a wall and a side where
    # the L pulled back by 2e-3 is exactly free, then push the tip 1e-4 into the wall.
    h = L_WIDTH / 2
    found = 0
    for k in range(world.n_walls):
        c, u, b = world.centers[k], world.dirs[k], world.half[k, 1]
        n = np.array([-u[1], u[0]])
        for side in (1, -1):
            for off in (-0.5, 0.0, 0.5):
                foot = c + off * world.half[k, 0] * u + side * b * n  # on the long side
                head = math.atan2(-side * n[1], -side * n[0])  # the +x arm points into the wall
                back = np.array([[*(foot + side * n * (L_ARM - h + 2e-3)), head]])
                tip_in = np.array([[*(foot + side * n * (L_ARM - h - 1e-4)), head]])
                if l_hits(world, checker.robot, checker.space, back)[0]:
                    continue
                assert l_hits(world, checker.robot, checker.space, tip_in)[0]
                assert not checker.check_states(tip_in)[0]
                assert not checker._valid(tip_in, 0.0)[0]  # even the bare discs, without the sweep margin
                found += 1
    assert found >= 5


def dense_poses(space, path: np.ndarray, step: float) -> np.ndarray:
    """Every edge of ``path`` walked at ``step`` (metric), both ends included."""
    dense = []
    for a, b in zip(path[:-1], path[1:]):
        k = max(int(math.ceil(float(space.distance(a[None], b[None])[0]) / step)), 1)
        t = np.linspace(0.0, 1.0, k + 1)
        dense.append(space.interpolate(np.repeat(a[None], k + 1, 0), np.repeat(b[None], k + 1, 0), t))
    return np.vstack(dense)


def _pick_pair(world: WallWorld, checker: CollisionChecker, rng: np.random.Generator):
    """A free start and goal either side of one passage (adjacent regions)."""
    for q, (i, j) in zip(world.passages, world.links):
        n = np.array([-q.along[1], q.along[0]])
        picks = []
        for side in (1, -1):
            cand = q.centre + side * n * rng.uniform(0.06, 0.15, (400, 1)) + q.along * rng.uniform(-0.05, 0.05, (400, 1))
            poses = np.column_stack([cand, rng.uniform(-math.pi, math.pi, 400)])
            ok = np.flatnonzero(checker.check_states(poses) & np.isin(world.region_of(cand), [i, j]))
            if ok.size == 0:
                break
            picks.append(poses[ok[0]])
        if len(picks) == 2 and world.region_of(np.array([picks[0][:2], picks[1][:2]])).tolist() in ([i, j], [j, i]):
            return picks[0], picks[1]
    return None


def assert_free_by_polygons(world: WallWorld, checker: CollisionChecker, path: np.ndarray, start: np.ndarray,
                            goal: np.ndarray, label: str) -> None:
    """The path joins start and goal in different regions, every edge walked at a tenth
    of the checker's resolution keeps the exact L polygon off the exact wall polygons,
    and some pose has the L in a slot (shapely only)."""
    space = checker.space
    np.testing.assert_allclose(path[0], start, atol=1e-9)
    np.testing.assert_allclose(path[-1], goal, atol=1e-9)
    ends = world.region_of(path[[0, -1], :2])
    assert ends[0] != ends[1], "start and goal lie in different regions: the path crosses a wall"
    step = checker.resolution / 10
    tree = shapely.STRtree(shapely.polygons(world.corners()))
    poses = dense_poses(space, path, step)
    # consecutive dense poses are close in the workspace too: no L point jumps far
    outlines = checker.robot.world_outlines(space, poses)
    assert np.linalg.norm(np.diff(outlines, axis=0), axis=2).max() <= 3 * step
    hit = l_hits(world, checker.robot, space, poses, tree)
    assert not hit.any(), f"{label}: the L meets a wall at pose {poses[np.argmax(hit)]}"
    # and the path really went through a passage: some pose has the L inside a slot
    near_slot = np.zeros(len(poses), dtype=bool)
    for q in world.passages:
        near_slot |= q.distance(poses[:, :2]) < L_ARM
    assert near_slot.any()


@pytest.mark.parametrize("label,seed,params", [
    ("wide gaps", 0, {"gap": 0.09}),
    ("wide varied", 1, {"gap": 0.085, "gap_max": 0.1, "wall": 0.02, "wall_max": 0.03}),
    ("defaults", 3, None),
])
def test_planned_l_paths_are_free_by_exact_polygons(label: str, seed: int, params) -> None:
    """The independent oracle: plan between adjacent regions, then walk every edge of the
    path at a tenth of the checker's resolution and test the exact L polygon against the
    exact wall polygons and the bounds (shapely only)."""
    world = generate_world("voronoi2d", seed, params)
    checker = CollisionChecker.for_robot(world, "l-shape")
    rng = np.random.default_rng(seed)
    pair = _pick_pair(world, checker, rng)
    assert pair is not None, "no free poses either side of any passage"
    start, goal = pair
    result = make("uniform", checker, PRMConfig(n=2500, seed=seed), None).plan(start, goal)
    if not result.success:
        assert params is None, f"{label}: no path through a {params['gap']} gap with n=2500"
        pytest.skip(f"{label}: the uniform PRM found no path (narrow default gaps)")
    assert_free_by_polygons(world, checker, np.asarray(result.path), start, goal, label)


@pytest.mark.parametrize(("planner", "model", "n"), [("hybrid", None, 2500),
                                                   ("critical", "voronoi2d-se2-compact", 1000),
                                                   ("critical-local", "voronoi2d-se2-compact", 2000),
                                                   ("critical", "voronoi2d-se2", 500)])
def test_learned_and_hybrid_l_paths_are_free_by_exact_polygons(planner: str, model: str | None, n: int) -> None:
    """The bench's other roadmap planners, with the shipped SE(2) models (the paper's
    network with fewer states: it costs about 0.65 ms a candidate): what they return
    between adjacent regions of a wide-gap world passes the same polygon oracle."""
    from cprm.learning.model import load_model

    world = generate_world("voronoi2d", 0, {"gap": 0.09})
    checker = CollisionChecker.for_robot(world, "l-shape")
    start, goal = _pick_pair(world, checker, np.random.default_rng(0))
    config = PRMConfig(n=n, seed=0, query_connection="global")
    result = make(planner, checker, config, load_model(model) if model else None).plan(start, goal)
    assert result.success, planner
    assert_free_by_polygons(world, checker, np.asarray(result.path), start, goal, f"{planner} {model}")


def test_the_oracle_catches_a_checker_that_forgets_an_arm() -> None:
    """The oracle has teeth: plan with a checker whose robot lacks the +y arm's discs
    (the validator the planners' fixture runs uses that same robot, so it passes) and the
    exact L polygon along the path meets walls."""
    world = generate_world("voronoi2d", 0, {"gap": 0.09})
    good = CollisionChecker.for_robot(world, "l-shape")
    keep = good.robot.centers[:, 1] == 0
    one_arm = RigidBody(good.robot.centers[keep], good.robot.radii[keep], "one-arm", good.robot.outline)
    broken = CollisionChecker(world, good.space, one_arm)
    start, goal = _pick_pair(world, good, np.random.default_rng(0))
    result = make("uniform", broken, PRMConfig(n=2500, seed=0), None).plan(start, goal)
    assert result.success
    poses = dense_poses(broken.space, np.asarray(result.path), broken.resolution / 10)
    assert l_hits(world, good.robot, broken.space, poses).any()


def test_motions_stepped_by_clearance_are_free_by_exact_polygons() -> None:
    """Motions the default checker accepts among walls (stepped by the clearance field)
    keep the exact L off the exact walls at every pose a quarter of the resolution
    apart (shapely only); the same kernel told lever arms of 0 (as if the body only
    translated) steps too far and accepts motions the oracle rejects, so the walk can
    fail."""
    world = generate_world("voronoi2d", 6)
    checker = CollisionChecker.for_robot(world, "l-shape")
    assert checker._planar_traced
    space, body = checker.space, checker.robot
    rng = np.random.default_rng(6)
    x = space.sample_uniform(6000, rng)
    x = x[checker.check_states(x)]
    i, j = rng.integers(0, len(x), (2, 4000))
    close = space.distance(x[i], x[j]) < 0.3
    a, b = x[i[close]][:1500], x[j[close]][:1500]
    ok = checker.check_motions(a, b, endpoints_valid=True)
    assert 100 < ok.sum() < len(a)
    tree = shapely.STRtree(shapely.polygons(world.corners()))
    step = checker.resolution / 4

    def first_hit(pairs: np.ndarray) -> int | None:
        for m in pairs:
            if l_hits(world, body, space, dense_poses(space, np.array([a[m], b[m]]), step), tree).any():
                return int(m)
        return None

    accepted = np.flatnonzero(ok)
    assert first_hit(accepted) is None, "an accepted motion moves the L into a wall"
    lengths = space.distance(a, b)
    hit, _ = world.planar_motions_trace(a, b, lengths, body.centers, float(body.radii[0]), checker.sweep_margin,
                                        np.zeros(len(body.centers)))
    too_far = np.flatnonzero(~hit & ~ok)
    assert too_far.size and first_hit(too_far) is not None


def test_clearance_steps_use_each_motion_s_own_rate() -> None:
    """On motions that mostly translate, the clearance steps bound each disc's speed by
    the motion's own rate, so they place fewer poses than the same kernel told lever
    arms that make its rates the metric's worst case over directions (the bound they
    used to take), and every motion either accepts keeps the exact L off the exact walls
    at poses a quarter of the resolution apart (shapely)."""
    world = generate_world("voronoi2d", 6)
    checker = CollisionChecker.for_robot(world, "l-shape")
    space, body = checker.space, checker.robot
    rng = np.random.default_rng(1)
    a = space.sample_uniform(3000, rng)
    a = a[checker.check_states(a)][:1000]
    b = np.column_stack([a[:, :2] + rng.normal(0.0, 0.15, (len(a), 2)), a[:, 2] + rng.normal(0.0, 0.05, len(a))])
    b[:, 2] = (b[:, 2] + math.pi) % (2 * math.pi) - math.pi
    keep = checker.check_states(b)
    a, b = a[keep], b[keep]
    lengths = space.distance(a, b)
    move = np.linalg.norm(b[:, :2] - a[:, :2], axis=1)
    turn = np.abs((b[:, 2] - a[:, 2] + math.pi) % (2 * math.pi) - math.pi)
    levers = np.linalg.norm(body.centers, axis=1)
    metric = np.array([space.workspace_lipschitz(r) for r in levers])
    radius, margin = float(body.radii[0]), checker.sweep_margin
    tree = shapely.STRtree(shapely.polygons(world.corners()))
    ours = theirs = accepted = 0
    for m in range(len(a)):
        one = (a[m : m + 1], b[m : m + 1], lengths[m : m + 1], body.centers, radius, margin)
        hit, poses = world.planar_motions_trace(*one, levers)
        worst_hit, worst_poses = world.planar_motions_trace(*one, (metric * lengths[m] - move[m]) / turn[m])
        ours += poses
        theirs += worst_poses
        if not (hit[0] and worst_hit[0]):
            accepted += 1
            dense = dense_poses(space, np.array([a[m], b[m]]), checker.resolution / 4)
            assert not l_hits(world, body, space, dense, tree).any(), "an accepted motion moves the L into a wall"
    assert accepted > 40
    assert ours < 0.9 * theirs
