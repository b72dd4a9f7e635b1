"""The independent path validator, and the guard that runs it on every planner's result."""

from __future__ import annotations

import numpy as np
import pytest

from cprm.collision import CollisionChecker
from cprm.planners.base import BuildInfo
from cprm.planners.uniform import UniformPRM
from cprm.roadmap import Roadmap
from cprm.spaces import BoxSpace
from cprm.validation import validate_path
from cprm.worlds import BoxWorld

WALL = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.array([[0.45, 0.0]]), np.array([[0.55, 0.9]]))


class CheatingPRM(UniformPRM):
    """A 'planner' that trusts an edge straight through the wall."""

    def _build(self, rng: np.random.Generator) -> tuple[Roadmap, BuildInfo]:
        roadmap = Roadmap(self.checker, np.array([[0.2, 0.5], [0.8, 0.5]]))
        roadmap.set_trusted_edges(np.array([0]), np.array([1]), np.array([0.6]))
        return roadmap, BuildInfo(0.1, None, 1.0, 1.1, {"sample": 0.0, "connect": 0.0})


def test_validator_finds_the_hit_and_accepts_the_detour() -> None:
    space = BoxSpace(WALL.bounds)
    through = validate_path(WALL, space, np.array([[0.2, 0.5], [0.8, 0.5]]), 1e-3)
    assert not through.valid and through.bad_segment == 0 and 0.45 <= through.bad_state[0] <= 0.55
    around = validate_path(WALL, space, np.array([[0.2, 0.5], [0.45, 0.95], [0.55, 0.95], [0.8, 0.5]]), 1e-3)
    assert around.valid and around.length == pytest.approx(2 * np.hypot(0.25, 0.45) + 0.1)


def test_every_plan_in_the_tests_passes_the_validator() -> None:
    """conftest's guard wraps every planner's plan(): a path through a wall fails the test."""
    checker = CollisionChecker.point_robot(WALL)
    with pytest.raises(AssertionError, match="hits an obstacle"):
        CheatingPRM(checker).plan([0.2, 0.5], [0.8, 0.5])
