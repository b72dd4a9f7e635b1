"""Figures of wall worlds and of the L robot's SE(2) poses (paths, labels, predictions)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from cli_runner import run
from cprm.collision import CollisionChecker
from cprm.labels.job import LabelJob
from cprm.labels.run import run_label_job
from cprm.plots import draw_world, path_poses, plot_labels, plot_plan, plot_pose_criticality
from cprm.spaces import SE2Space
from cprm.worlds import generate_world
from cprm.worlds.walls import WallWorld

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def world() -> WallWorld:
    w = generate_world("voronoi2d", 0)
    assert isinstance(w, WallWorld)
    return w


@pytest.fixture(scope="module")
def checker(world: WallWorld) -> CollisionChecker:
    return CollisionChecker.for_robot(world, "l-shape")


@pytest.fixture(scope="module")
def free_poses(checker: CollisionChecker) -> np.ndarray:
    x = checker.space.sample_uniform(600, np.random.default_rng(1))
    return x[checker.check_states(x)]


def _is_png(path: Path) -> bool:
    return path.stat().st_size > 1000 and path.read_bytes()[:8] == PNG


def test_draw_world_draws_each_wall(world: WallWorld) -> None:
    fig, ax = plt.subplots()
    draw_world(ax, world)
    walls = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(walls) == 1 and len(walls[0].get_paths()) == world.n_walls
    np.testing.assert_allclose(np.asarray(walls[0].get_paths()[0].vertices)[:4], world.corners()[0])
    plt.close(fig)


def test_path_poses_are_evenly_spaced() -> None:
    space = SE2Space(rotation_weight=0.1)
    # Segments 0.1 and 0.3 long (the second turns by 1.8 rad), so 9 poses 0.05 apart
    # put one on the corner and every step along one segment.
    path = np.array([[0.1, 0.1, 0.0], [0.2, 0.1, 0.0], [0.2, 0.34, 1.8]])
    poses = path_poses(space, path, 9)
    np.testing.assert_allclose(poses[[0, 2, -1]], path, atol=1e-12)
    np.testing.assert_allclose(space.distance(poses[:-1], poses[1:]), 0.05, rtol=1e-9)
    assert len(path_poses(space, path[:1])) == 1


def test_plot_plan_draws_the_l_along_the_path(tmp_path: Path, world: WallWorld, checker: CollisionChecker,
                                              free_poses: np.ndarray) -> None:
    path = free_poses[:4]
    nodes = free_poses[:50]
    edges = np.array([[0, 1], [1, 2], [2, 3]])
    out = tmp_path / "plan.png"
    plot_plan(out, world, checker.space, nodes, edges, path, path[0], path[-1], "se2", robot=checker.robot)
    assert _is_png(out)


def test_plot_labels_and_pose_criticality(tmp_path: Path, world: WallWorld, checker: CollisionChecker,
                                          free_poses: np.ndarray) -> None:
    scores = np.where(np.arange(len(free_poses)) % 3 == 0, 0.0, np.linspace(0, 50, len(free_poses)))
    out = tmp_path / "labels.png"
    plot_labels(out, world, free_poses, scores, "labels", robot=checker.robot)
    assert _is_png(out)

    def predict(x: np.ndarray) -> np.ndarray:
        return 10 * np.abs(np.cos(x[:, 2]))  # depends on the heading, as SE(2) criticality does

    out = tmp_path / "model.png"
    plot_pose_criticality(out, world, checker, predict, free_poses, scores, "model", samples=300)
    assert _is_png(out)


def test_plot_labels_command_on_an_se2_dataset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = tmp_path / "d"
    run_label_job(LabelJob(family="voronoi2d", worlds=1, n=150, robot="l-shape", shard_size=1), data,
                  workers=1, progress=False)
    png = tmp_path / "labels.png"
    code, _, err = run(["plot-labels", "--data", str(data), "--world", "0", "--out", str(png)], capsys)
    assert code == 0, err
    assert _is_png(png)
