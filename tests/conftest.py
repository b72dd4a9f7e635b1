"""Shared fixtures. Every test that draws random numbers gets a seeded generator."""

from __future__ import annotations

import os
import random

import numpy as np
import pytest
import torch
from hypothesis import settings

# Property tests draw the same examples on every run, so CI's verdict is reproducible;
# HYPOTHESIS_PROFILE=explore draws fresh ones to hunt for new failures.
settings.register_profile("repeatable", derandomize=True)
settings.register_profile("explore", max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


@pytest.fixture(autouse=True)
def _seed_everything() -> None:
    random.seed(0)
    np.random.seed(0)
    torch.manual_seed(0)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def assert_valid_result(checker, result, start=None, goal=None) -> None:
    """A successful plan's path runs from start to goal, its cost is its length, and the
    independent validator (no code shared with the checker) finds it collision-free at a
    tenth of the planner's resolution, for the checker's own robot."""
    from cprm.validation import validate_path

    path = np.asarray(result.path)
    if start is not None:
        np.testing.assert_allclose(path[0], checker.space.check_state(start)[0], atol=1e-9)
        np.testing.assert_allclose(path[-1], checker.space.check_state(goal)[0], atol=1e-9)
    report = validate_path(checker.world, checker.space, path, checker.resolution / 10, checker.robot)
    assert report.valid, f"{result.planner}: segment {report.bad_segment} hits an obstacle at {report.bad_state}"
    assert report.length == pytest.approx(result.cost, rel=1e-9)


@pytest.fixture(autouse=True)
def _every_returned_path_is_validated(monkeypatch: pytest.MonkeyPatch) -> None:
    """Structural: every plan() of every planner, in every test (CLI runs in-process
    included), has its path checked by the independent validator before the test sees it."""
    from cprm.planners.base import RoadmapPlanner
    from cprm.planners.ompl import OMPLPlanner

    for cls in (RoadmapPlanner, OMPLPlanner):
        original = cls.plan

        def plan(self, start, goal, _original=original):  # type: ignore[no-untyped-def]
            result = _original(self, start, goal)
            if result.success:
                assert_valid_result(self.checker, result, start, goal)
            return result

        monkeypatch.setattr(cls, "plan", plan)
