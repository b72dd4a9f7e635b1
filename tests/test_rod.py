"""The SE(3) rod (cprm.robots.RigidBody.rod) among boxes, checked against python-fcl:
the covering spheres against the exact capsule, the compiled SE(3) pass against the
generic ball-by-ball path, and planned paths against an fcl capsule at dense poses
along every edge (no cprm collision code in the oracle)."""

from __future__ import annotations

import math

import fcl
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.collision import CollisionChecker, CollisionConfig
from cprm.errors import CprmInputError
from cprm.learning.features import axis_features
from cprm.planners.base import PRMConfig
from cprm.planners.registry import make
from cprm.robots import ROD_COVER, ROD_LENGTH, ROD_RADIUS, RigidBody, robot_setup
from cprm.spaces import SE3Space
from cprm.worlds import BoxWorld, generate_world, load_world, save_world

CUBE = np.array([[0.0, 1.0]] * 3)
#: Rotates fcl's capsule axis (z) onto the rod's body axis (x): a quarter turn about y.
Z_TO_X = np.array([math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


class CapsuleOracle:
    """Exact capsule-versus-boxes tests by fcl, and the bounds by the capsule's segment."""

    def __init__(self, world: BoxWorld, half_length: float, radius: float):
        self.world, self.half, self.radius = world, half_length, radius
        self.boxes = [fcl.CollisionObject(fcl.Box(*(hi - lo)), fcl.Transform((lo + hi) / 2))
                      for lo, hi in zip(world.mins, world.maxs)]
        self.rod = fcl.CollisionObject(fcl.Capsule(radius, 2 * half_length), fcl.Transform())

    def hits(self, poses: np.ndarray) -> np.ndarray:
        out = np.zeros(len(poses), dtype=bool)
        lo, hi = self.world.bounds[:, 0], self.world.bounds[:, 1]
        for k, x in enumerate(poses):
            q = x[3:7] / np.linalg.norm(x[3:7])
            rot = fcl.Transform(quat_mul(q, Z_TO_X), x[:3])
            self.rod.setTransform(rot)
            axis = SE3Space(CUBE).rotation_matrices(x[None])[0][:, 0]
            ends = np.stack([x[:3] - self.half * axis, x[:3] + self.half * axis])
            if np.any(ends - self.radius < lo) or np.any(ends + self.radius > hi):
                out[k] = True
                continue
            for box in self.boxes:
                if fcl.collide(self.rod, box, fcl.CollisionRequest(), fcl.CollisionResult()):
                    out[k] = True
                    break
        return out


def random_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# -- the body ------------------------------------------------------------------------
def test_default_rod() -> None:
    rod = RigidBody.rod()
    assert rod.name == "rod" and rod.dim == 3
    assert rod.axis_half_length == pytest.approx(ROD_LENGTH / 2 - ROD_RADIUS)
    assert rod.capsule_radius == ROD_RADIUS
    np.testing.assert_allclose(rod.radii, ROD_COVER * ROD_RADIUS)
    # on the x axis, symmetric end for end, the end spheres centred on the segment's ends
    assert not np.any(rod.centers[:, 1:])
    np.testing.assert_allclose(rod.centers[:, 0], -rod.centers[::-1, 0], atol=1e-15)
    assert rod.centers[0, 0] == pytest.approx(-rod.axis_half_length)
    assert rod.bounding_radius == pytest.approx(rod.axis_half_length)
    assert rod.to_dict()["capsule"] == {"half_length": rod.axis_half_length, "radius": ROD_RADIUS}


@settings(max_examples=25, deadline=None)
@given(length=st.floats(0.05, 0.5), radius=st.floats(0.002, 0.04), cover=st.floats(1.05, 2.0))
def test_spheres_cover_the_capsule_and_stay_close_to_it(length: float, radius: float, cover: float) -> None:
    """Every point of the capsule lies in a sphere; no sphere point lies farther from the
    capsule's segment than the sphere radius (the overreach is ``(cover - 1) radius``)."""
    if length <= 2 * radius * 1.01:
        length = 2 * radius * 1.5
    rod = RigidBody.rod(length, radius, cover)
    half = length / 2 - radius
    rng = np.random.default_rng(0)
    # points of the capsule's surface, where covering is hardest: the cylinder and the caps
    s = rng.uniform(-half, half, 4000)
    phi = rng.uniform(0, 2 * math.pi, 4000)
    side = np.column_stack([s, radius * np.cos(phi), radius * np.sin(phi)])
    cap = rng.standard_normal((2000, 3))
    cap = radius * cap / np.linalg.norm(cap, axis=1, keepdims=True)
    cap[:, 0] = np.abs(cap[:, 0]) * np.where(np.arange(2000) % 2, 1, -1)
    cap[:, 0] += np.where(np.arange(2000) % 2, half, -half)
    pts = np.vstack([side, cap])
    d = np.linalg.norm(pts[:, None] - rod.centers[None], axis=2).min(axis=1)
    assert np.all(d <= rod.radii[0] * (1 + 1e-9))
    # sphere centres lie on the segment, so the spheres reach at most R from it
    assert np.all(np.abs(rod.centers[:, 0]) <= half + 1e-12) and rod.radii[0] == pytest.approx(cover * radius)


@pytest.mark.parametrize("length,radius,cover", [
    (0.02, 0.01, 1.3), (0.1, 0.0, 1.3), (0.1, -0.01, 1.3), (math.inf, 0.01, 1.3), (math.nan, 0.01, 1.3),
    (0.1, 0.01, 1.0), (0.1, 0.01, math.nan),
])
def test_rod_argument_errors(length: float, radius: float, cover: float) -> None:
    with pytest.raises(CprmInputError, match="rod"):
        RigidBody.rod(length, radius, cover)


def test_robot_setup_rod() -> None:
    space, body = robot_setup("rod", CUBE)
    assert isinstance(space, SE3Space) and body is not None and body.name == "rod"
    assert space.rotation_weight == pytest.approx(round(body.bounding_radius, 3))
    with pytest.raises(CprmInputError, match="rod moves in 3D"):
        robot_setup("rod", CUBE[:2])


def test_world_axes_follow_the_rotation() -> None:
    rod = RigidBody.rod()
    space = SE3Space(CUBE, 0.1)
    # a quarter turn about z turns the body x axis to world y
    pose = np.array([[0.5, 0.5, 0.5, math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]])
    a, b = rod.world_axes(space, pose)
    np.testing.assert_allclose(a[0], [0.5, 0.5 - rod.axis_half_length, 0.5], atol=1e-12)
    np.testing.assert_allclose(b[0], [0.5, 0.5 + rod.axis_half_length, 0.5], atol=1e-12)
    with pytest.raises(CprmInputError, match="capsule"):
        RigidBody.ball(0.1, 3).world_axes(space, pose)


# -- the checker ---------------------------------------------------------------------
def rod_world(seed: int = 1, gap: float | None = None) -> BoxWorld:
    world = generate_world("narrow3d-rod", seed, {} if gap is None else {"gap": gap})
    assert isinstance(world, BoxWorld)
    return world


def near_wall_poses(world: BoxWorld, rng: np.random.Generator, n: int) -> np.ndarray:
    """Poses whose centre is within a rod length of a slab face: the hard cases."""
    x0 = world.mins[0, 0]
    pos = np.column_stack([x0 + rng.uniform(-0.12, 0.18, n), rng.uniform(0.05, 0.95, (n, 2))])
    return np.hstack([pos, random_quaternions(rng, n)])


def test_checker_never_accepts_a_colliding_capsule() -> None:
    world = rod_world()
    checker = CollisionChecker.for_robot(world, "rod", CollisionConfig(sweep="discrete"))
    assert checker._rigid3 and checker.sweep_margin == 0.0
    rod = checker.robot
    oracle = CapsuleOracle(world, rod.axis_half_length or 0.0, rod.capsule_radius or 0.0)
    poses = near_wall_poses(world, np.random.default_rng(0), 3000)
    exact = oracle.hits(poses)
    ok = checker.check_states(poses)
    assert exact.any() and (~exact).any() and ok.any()
    assert not np.any(ok & exact), "a pose whose capsule meets a box was accepted"
    # the spheres overreach the capsule by (cover - 1) radius only: a capsule that much
    # fatter rejects every pose the checker rejects
    fat = CapsuleOracle(world, rod.axis_half_length or 0.0, float(rod.radii[0]) + 1e-9)
    assert not np.any(~ok & ~fat.hits(poses))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10**6))
def test_compiled_pass_answers_as_the_generic_path(seed: int) -> None:
    """The compiled SE(3) pass (states, and motions with their slerp inside) gives the
    answers of placing every sphere in numpy and testing it against the boxes."""
    world = rod_world(seed % 7)
    fast = CollisionChecker.for_robot(world, "rod")
    slow = CollisionChecker.for_robot(world, "rod")
    slow._rigid3 = False
    rng = np.random.default_rng(seed)
    poses = near_wall_poses(world, rng, 400)
    np.testing.assert_array_equal(fast.check_states(poses), slow.check_states(poses))
    a = poses[fast.check_states(poses)]
    b = np.hstack([a[:, :3] + rng.normal(0, 0.1, (len(a), 3)).clip(-0.3, 0.3), random_quaternions(rng, len(a))])
    b[:, :3] = b[:, :3].clip(0.0, 1.0)
    np.testing.assert_array_equal(fast.check_motions(a, b), slow.check_motions(a, b))
    assert fast.stats.motion_states_checked == slow.stats.motion_states_checked


# -- planned paths against fcl ---------------------------------------------------------
def dense_poses(space: SE3Space, path: np.ndarray, step: float) -> np.ndarray:
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        k = max(2, int(math.ceil(float(space.distance(a, b)) / step)) + 1)
        out.append(space.interpolate(np.repeat(a[None], k, 0), np.repeat(b[None], k, 0), np.linspace(0, 1, k)))
    return np.vstack(out)


@pytest.fixture(scope="module")
def wide_world() -> BoxWorld:
    """Holes of 0.16, where a uniform roadmap of 1,000 rods finds the way."""
    return rod_world(3, gap=0.16)


def test_planned_rod_path_is_free_by_fcl(wide_world: BoxWorld) -> None:
    checker = CollisionChecker.for_robot(wide_world, "rod")
    q = wide_world.queries[0]
    result = make("uniform", checker, PRMConfig(n=1000, seed=0, query_connection="global")).plan(q.start, q.goal)
    assert result.success
    path = result.path
    assert np.allclose(path[0], q.start) and np.allclose(path[-1], q.goal)
    # the path goes through the slabs: its x runs from the start strip to the goal strip
    assert path[:, 0].min() < wide_world.mins[:, 0].min() < wide_world.maxs[:, 0].max() < path[:, 0].max()
    poses = dense_poses(checker.space, path, checker.resolution / 10)
    rod = checker.robot
    oracle = CapsuleOracle(wide_world, rod.axis_half_length or 0.0, rod.capsule_radius or 0.0)
    assert not oracle.hits(poses).any()


@pytest.mark.parametrize(("planner", "model"), [("hybrid", None), ("critical", "narrow3d-se3-local-compact"),
                                              ("critical-local", "narrow3d-se3-local-compact"),
                                              ("critical-exact", "narrow3d-se3-exact")])
def test_learned_and_hybrid_rod_paths_are_free_by_fcl(wide_world: BoxWorld, planner: str, model: str | None) -> None:
    """The bench's other roadmap planners, with the shipped SE(3) models: what they return
    passes the same capsule oracle."""
    from cprm.learning.model import load_model

    checker = CollisionChecker.for_robot(wide_world, "rod")
    q = wide_world.queries[0]
    config = PRMConfig(n=1000 if planner == "hybrid" else 400, seed=0, query_connection="global")
    result = make(planner, checker, config, load_model(model) if model else None).plan(q.start, q.goal)
    assert result.success, planner
    assert np.allclose(result.path[0], q.start) and np.allclose(result.path[-1], q.goal)
    rod = checker.robot
    oracle = CapsuleOracle(wide_world, rod.axis_half_length or 0.0, rod.capsule_radius or 0.0)
    assert not oracle.hits(dense_poses(checker.space, result.path, checker.resolution / 10)).any()


def test_oracle_catches_a_path_planned_for_a_thinner_rod(wide_world: BoxWorld) -> None:
    """Control: a rod planned with a checker that ignores its thickness (a bare segment
    of points) cuts corners the fcl capsule does not fit through."""
    space, _ = robot_setup("rod", wide_world.bounds)
    rod = RigidBody.rod()
    thin = RigidBody(rod.centers, np.zeros(len(rod.radii)), "rod-axis")
    checker = CollisionChecker(wide_world, space, thin, CollisionConfig(sweep="discrete"))
    rng = np.random.default_rng(5)
    poses = near_wall_poses(wide_world, rng, 4000)
    accepted = poses[checker.check_states(poses)]
    oracle = CapsuleOracle(wide_world, rod.axis_half_length or 0.0, rod.capsule_radius or 0.0)
    assert oracle.hits(accepted).any()


# -- the family ------------------------------------------------------------------------
def test_rod_family_sizes_and_queries() -> None:
    rod = RigidBody.rod()
    for seed in range(6):
        world = rod_world(seed)
        assert world.family == "narrow3d-rod" and 1 <= len(world.passages) <= 2
        for p in world.passages:
            # a hole narrower than the rod is long, even across its diagonal: the rod must turn
            assert p.width == pytest.approx(0.14) and math.sqrt(2) * p.width < ROD_LENGTH
            assert p.hi[0] - p.lo[0] == pytest.approx(0.06)
        # slabs leave room for the whole rod between them
        xs = sorted(p.lo[0] for p in world.passages)
        assert all(b - a - 0.06 > ROD_LENGTH for a, b in zip(xs, xs[1:]))
        checker = CollisionChecker.for_robot(world, "rod")
        q = world.queries[0]
        assert q.start.shape == (7,) and checker.check_states(np.stack([q.start, q.goal])).all()
        assert float(rod.bounding_radius) < q.start[0] < world.mins[:, 0].min()
    assert np.array_equal(rod_world(4).mins, rod_world(4).mins)


def test_rod_query_survives_the_world_file(tmp_path) -> None:
    world = rod_world(2)
    path = tmp_path / "w.json"
    save_world(world, path)
    back = load_world(path)
    assert isinstance(back, BoxWorld)
    np.testing.assert_array_equal(back.queries[0].start, world.queries[0].start)
    np.testing.assert_array_equal(back.queries[0].goal, world.queries[0].goal)
    assert back.family == "narrow3d-rod"


# -- orientation features ----------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), roll=st.floats(-math.pi, math.pi))
def test_axis_features_ignore_sign_roll_and_end(seed: int, roll: float) -> None:
    rng = np.random.default_rng(seed)
    q = random_quaternions(rng, 1)[0]
    base = axis_features(q[None])[0]
    assert np.allclose(axis_features(-q[None])[0], base)  # q and -q: one rotation
    roll_q = np.array([math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0])  # about the body x axis
    assert np.allclose(axis_features(quat_mul(q, roll_q)[None])[0], base, atol=1e-12)
    flip = np.array([0.0, 0.0, 0.0, 1.0])  # half a turn about body z: the ends swap
    assert np.allclose(axis_features(quat_mul(q, flip)[None])[0], base, atol=1e-12)
    # a distance-keeping map of the axis's line: |f(u) - f(v)|^2 = 2 (1 - (u.v)^2)
    p = random_quaternions(rng, 1)[0]
    space = SE3Space(CUBE)
    u = space.rotation_matrices(np.concatenate([[0, 0, 0], q])[None])[0][:, 0]
    v = space.rotation_matrices(np.concatenate([[0, 0, 0], p])[None])[0][:, 0]
    gap = np.sum((axis_features(p[None])[0] - base) ** 2)
    assert gap == pytest.approx(2 * (1 - float(u @ v) ** 2), abs=1e-12)


def test_se3_user_states_must_hold_unit_quaternions() -> None:
    space = SE3Space(CUBE)
    assert space.check_state([0.5, 0.5, 0.5, 0.7071, 0.0, 0.0, 0.7071]).shape == (1, 7)
    with pytest.raises(CprmInputError, match="norm 2"):
        space.check_state([0.5, 0.5, 0.5, 2.0, 0.0, 0.0, 0.0], "start")
    with pytest.raises(CprmInputError, match="NaN"):
        space.check_state([0.5, 0.5, 0.5, math.nan, 0.0, 0.0, 1.0], "goal")


def test_the_rod_passes_a_hole_only_turned_towards_its_axis() -> None:
    """Along the hole's axis, through its centre, the rod's motion is free (the hole is
    passable); lying in the slab's plane, or tilted 60° from x, no pose in the hole fits
    (it must turn). Checked by fcl as well as by the checker."""
    world = rod_world(1)
    checker = CollisionChecker.for_robot(world, "rod")
    rod = checker.robot
    oracle = CapsuleOracle(world, rod.axis_half_length or 0.0, rod.capsule_radius or 0.0)
    hole = world.passages[0]
    centre = (hole.lo + hole.hi) / 2
    reach = 0.06 / 2 + ROD_LENGTH / 2 + 0.01
    along = np.array([1.0, 0.0, 0.0, 0.0])
    a, b = np.concatenate([centre - [reach, 0, 0], along]), np.concatenate([centre + [reach, 0, 0], along])
    assert checker.check_motions(a[None], b[None])[0]
    poses = checker.space.interpolate(np.repeat(a[None], 200, 0), np.repeat(b[None], 200, 0), np.linspace(0, 1, 200))
    assert not oracle.hits(poses).any()
    for tilt in (math.pi / 2, math.pi / 3):  # about z: the axis leaves x by ``tilt``
        q = np.array([math.cos(tilt / 2), 0.0, 0.0, math.sin(tilt / 2)])
        inside = np.concatenate([centre, q])[None]
        assert not checker.check_states(inside)[0] and oracle.hits(inside)[0]
