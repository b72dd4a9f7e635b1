"""Rigid bodies that rotate: the Lipschitz bound that sizes the conservative sweep's
margin must include the lever arm, or a rod's far end sweeps through thin obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cprm.collision import CollisionChecker, CollisionConfig
from cprm.robots import RigidBody
from cprm.spaces import BoxSpace, SE2Space, SE3Space
from cprm.validation import validate_path
from cprm.worlds import BoxWorld

#: Rotation weight (metric length per radian) and motion-check resolution of the scenario.
WEIGHT, RESOLUTION = 0.05, 0.01


def _rod() -> RigidBody:
    """Five discs of radius 0.005 along the body x axis, centres -0.2..0.2: lever arm 0.2."""
    return RigidBody(np.column_stack([np.linspace(-0.2, 0.2, 5), np.zeros(5)]), np.full(5, 0.005), "rod")


def _scenario() -> tuple[BoxWorld, np.ndarray, np.ndarray]:
    """A rod turning in place at (0.5, 0.5) from -0.45 to 0.45 rad, and a sliver of a box
    (0.001 thick) lying where its tip passes at heading 0, the middle of the arc.

    The motion's length is w * 0.9 = 0.045, so it is split into 5 segments: checked
    headings -0.27, -0.09, 0.09, 0.27 (and the ends), never 0. At -0.09 and 0.09 the tip
    disc is 0.2 sin(0.09) - 0.0005 - 0.005 = 0.01248 from the sliver: clear of a margin
    of 0.5 * 0.01 * 1 = 0.005 (a Lipschitz bound of 1), not of the true bound's
    0.5 * 0.01 * sqrt(1 + (0.2 / 0.05)^2) = 0.5 * 0.01 * sqrt(17) = 0.02062.
    """
    world = BoxWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), np.array([[0.69, 0.4995]]), np.array([[0.72, 0.5005]]))
    return world, np.array([[0.5, 0.5, -0.45]]), np.array([[0.5, 0.5, 0.45]])


def test_the_rod_sweeps_through_the_sliver() -> None:
    """The ground truth: the motion collides (independent validator, fine steps), while
    both of its ends, and the rod at every checked heading, are clear of the sliver."""
    world, a, b = _scenario()
    report = validate_path(world, SE2Space(world.bounds, WEIGHT), np.vstack([a, b]), 1e-4, _rod())
    assert not report.valid and abs(report.bad_state[2]) < 0.09
    checked = np.column_stack([np.full(6, 0.5), np.full(6, 0.5), np.linspace(-0.45, 0.45, 6)])
    bare = CollisionChecker(world, SE2Space(world.bounds, WEIGHT), _rod(), CollisionConfig(sweep="discrete"))
    assert bare.check_states(checked).all()


def test_conservative_sweep_rejects_the_motion() -> None:
    world, a, b = _scenario()
    space = SE2Space(world.bounds, WEIGHT)
    checker = CollisionChecker(world, space, _rod(), CollisionConfig(sweep="conservative", resolution=RESOLUTION))
    assert checker.check_states(np.vstack([a, b])).all()  # the ends are far from the sliver
    assert not checker.check_motions(a, b)[0]
    assert checker.segment_counts(space.distance(a, b)).tolist() == [5]
    assert checker.sweep_margin == pytest.approx(0.5 * RESOLUTION * math.sqrt(17.0), rel=1e-12)


def test_a_lipschitz_bound_of_one_would_accept_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """Forgetting the lever arm (bound 1) shrinks the margin to 0.005 and the same check
    accepts a motion that collides: why the bound must grow with the lever arm."""
    world, a, b = _scenario()
    space = SE2Space(world.bounds, WEIGHT)
    monkeypatch.setattr(space, "workspace_lipschitz", lambda lever_arm: 1.0)
    checker = CollisionChecker(world, space, _rod(), CollisionConfig(sweep="conservative", resolution=RESOLUTION))
    assert checker.sweep_margin == pytest.approx(0.5 * RESOLUTION)
    assert checker.check_motions(a, b)[0]


@pytest.mark.parametrize("rho, w", [(0.0, 0.1), (0.1, 0.1), (0.2, 0.05), (0.03, 0.1), (1.5, 0.25)])
def test_se2_lipschitz_bound_formula(rho: float, w: float) -> None:
    # rho = w gives sqrt(2); rho = 4 w gives sqrt(17); a point on the axis of rotation moves one-for-one.
    assert SE2Space(rotation_weight=w).workspace_lipschitz(rho) == pytest.approx(math.sqrt(1 + (rho / w) ** 2), rel=1e-12)
    assert SE3Space(rotation_weight=w).workspace_lipschitz(rho) == pytest.approx(math.sqrt(1 + (rho / w) ** 2), rel=1e-12)


def test_se2_lipschitz_bound_known_values() -> None:
    assert SE2Space(rotation_weight=0.1).workspace_lipschitz(0.1) == pytest.approx(math.sqrt(2.0))
    assert SE2Space(rotation_weight=0.05).workspace_lipschitz(0.2) == pytest.approx(math.sqrt(17.0))
    assert BoxSpace.unit(2).workspace_lipschitz(0.3) == 1.0  # no rotation: translation moves every point alike


def test_the_bound_covers_real_rotations(rng: np.random.Generator) -> None:
    """Body points never move farther in the workspace than the bound times the metric
    distance, on random SE(2) motions of a body with points up to 0.2 from its origin."""
    space = SE2Space(rotation_weight=0.05)
    body = RigidBody(rng.uniform(-0.14, 0.14, (20, 2)), np.zeros(20))
    a, b = space.sample_uniform(500, rng), space.sample_uniform(500, rng)
    moved = np.linalg.norm(body.world_centers(space, a) - body.world_centers(space, b), axis=2).max(axis=1)
    assert np.all(moved <= space.workspace_lipschitz(body.bounding_radius) * space.distance(a, b) + 1e-12)
