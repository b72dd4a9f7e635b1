"""Floor-plan figures: the roadmap, the path and executed traces are drawn."""

from __future__ import annotations

import numpy as np
from PIL import Image

from cprm.nav.evaluation import DistanceResult
from cprm.nav.plots import plot_evaluation, plot_floor_plan
from nav.helpers import grid, room


def colour_share(path, rgb, tol=40):
    im = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return float((np.abs(im - np.array(rgb)).sum(axis=2) < tol).mean())


# tab:orange (failed runs) and tab:green (runs that arrived) at the traces' alpha of 0.7 on white
ORANGE = (255, 165, 86)
GREEN = (107, 189, 107)


def test_traces_are_coloured_by_outcome(tmp_path):
    world = grid(room(60, 40))
    path = np.array([[1.0, 1.0], [5.0, 3.0]])
    good = np.column_stack([np.linspace(1, 5, 30), np.linspace(2, 3.5, 30), np.zeros(30)])  # off the path line
    bad = np.column_stack([np.linspace(1, 3, 30), np.linspace(1, 3.5, 30), np.zeros(30)])
    plot_floor_plan(tmp_path / "ok.png", world, np.zeros((0, 2)), np.zeros((0, 2)), path, path[0], path[-1],
                    traces=[good, good], reached=np.array([True, True]))
    plot_floor_plan(tmp_path / "mixed.png", world, np.zeros((0, 2)), np.zeros((0, 2)), path, path[0], path[-1],
                    traces=[good, bad], reached=np.array([True, False]))
    assert colour_share(tmp_path / "ok.png", ORANGE) == 0.0
    assert colour_share(tmp_path / "mixed.png", ORANGE) > 1e-4
    assert colour_share(tmp_path / "mixed.png", GREEN) > 1e-4


def test_roadmap_and_evaluation_figures(tmp_path):
    world = grid(room(60, 40))
    nodes = np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 3.0]])
    plot_floor_plan(tmp_path / "rm.png", world, nodes, np.array([[0, 1], [1, 2]]), nodes, nodes[0], nodes[-1], "t")
    assert (tmp_path / "rm.png").stat().st_size > 0
    rows = [DistanceResult(d, 10, 0.9, 0.05, 0.05, 0.0, 3.0, 1.1, 8, 1.0, 0.5) for d in (1.0, 5.0)]
    plot_evaluation(tmp_path / "ev.png", rows, "t")
    assert (tmp_path / "ev.png").stat().st_size > 0
