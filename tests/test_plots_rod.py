"""Figures of the SE(3) rod (cprm.robots.RigidBody.rod): plans drawn in the x-y and x-z
projections with rod miniatures whose segments are the placed capsule axes, and
criticality drawn as rods scaled and coloured by log-criticality (the paper's Fig. 6)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import LineCollection

from cprm.collision import CollisionChecker
from cprm.plots import (
    MAX_SCALE,
    MIN_SCALE,
    XY,
    XZ,
    draw_path,
    draw_pose_scores,
    draw_world,
    path_poses,
    plot_labels,
    plot_plan,
    plot_pose_criticality,
)
from cprm.worlds import BoxWorld, generate_world

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def world() -> BoxWorld:
    w = generate_world("narrow3d-rod", 1)
    assert isinstance(w, BoxWorld)
    return w


@pytest.fixture(scope="module")
def checker(world: BoxWorld) -> CollisionChecker:
    return CollisionChecker.for_robot(world, "rod")


@pytest.fixture(scope="module")
def path(world: BoxWorld, checker: CollisionChecker) -> np.ndarray:
    """The stored query's start and goal with the pose halfway between (no planning)."""
    q = world.queries[0]
    mid = checker.space.interpolate(q.start[None], q.goal[None], np.array([0.5]))
    return np.vstack([q.start, mid, q.goal])


@pytest.fixture(scope="module")
def poses(checker: CollisionChecker) -> np.ndarray:
    x = checker.space.sample_uniform(400, np.random.default_rng(1))
    return x[checker.check_states(x)]


def _is_png(path: Path) -> bool:
    return path.stat().st_size > 1000 and path.read_bytes()[:8] == PNG


def _segments(ax: plt.Axes) -> np.ndarray:
    """The segments of every line collection drawn on ``ax``, in drawing order."""
    return np.array([s for c in ax.collections if isinstance(c, LineCollection) for s in c.get_segments()])


def test_plot_plan_draws_the_rod(tmp_path: Path, world: BoxWorld, checker: CollisionChecker,
                                 path: np.ndarray) -> None:
    out = tmp_path / "plan.png"
    plot_plan(out, world, checker.space, path, np.array([[0, 1], [1, 2]]), path, path[0], path[-1], "rod",
              robot=checker.robot)
    assert _is_png(out)


@pytest.mark.parametrize("plane", [XY, XZ])
def test_path_rods_are_the_projected_capsule_axes(world: BoxWorld, checker: CollisionChecker, path: np.ndarray,
                                                  plane: tuple[int, int]) -> None:
    fig, ax = plt.subplots()
    draw_world(ax, world, plane)
    draw_path(ax, checker.space, path, path[0], path[-1], checker.robot, plane)
    drawn = np.vstack([path_poses(checker.space, path), path[:1], path[-1:]])
    a, b = checker.robot.world_axes(checker.space, drawn)
    np.testing.assert_allclose(_segments(ax), np.stack([a, b], axis=1)[:, :, list(plane)], atol=1e-12)
    plt.close(fig)


def test_pose_scores_scale_rods_about_their_centres(world: BoxWorld, checker: CollisionChecker,
                                                    poses: np.ndarray) -> None:
    scores = np.random.default_rng(2).exponential(5.0, len(poses))
    fig, ax = plt.subplots()
    draw_world(ax, world)
    draw_pose_scores(fig, ax, checker.space, checker.robot, poses, scores, "", top=40)
    segments = _segments(ax)
    shown = np.argsort(scores)[-40:]  # drawn least critical first
    np.testing.assert_allclose(segments.mean(axis=1), poses[shown, :2], atol=1e-12)
    a, b = checker.robot.world_axes(checker.space, poses[shown])
    scale = np.linalg.norm(np.diff(segments, axis=1)[:, 0], axis=1) / np.linalg.norm((b - a)[:, :2], axis=1)
    assert scale.min() >= MIN_SCALE - 1e-9 and scale[-1] == pytest.approx(MAX_SCALE)
    assert np.all(np.diff(scale) >= -1e-9)
    plt.close(fig)


def test_plot_labels_and_pose_criticality(tmp_path: Path, world: BoxWorld, checker: CollisionChecker,
                                          poses: np.ndarray) -> None:
    rng = np.random.default_rng(3)
    scores = np.where(rng.random(len(poses)) < 0.3, 0.0, rng.exponential(10.0, len(poses)))
    out = tmp_path / "labels.png"
    plot_labels(out, world, poses, scores, "labels", robot=checker.robot)
    assert _is_png(out)

    def predict(x: np.ndarray) -> np.ndarray:
        return 10 * np.abs(x[:, 3])  # depends on the orientation, as the rod's criticality does

    out = tmp_path / "model.png"
    plot_pose_criticality(out, world, checker, predict, poses, scores, "model", samples=200)
    assert _is_png(out)
