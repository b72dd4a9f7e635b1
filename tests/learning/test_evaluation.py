"""Ranking metrics with known answers, and the baselines a model must beat."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cprm.learning.evaluation import auc, evaluate, held_out_worlds, obstacle_distance, precision_at_k
from cprm.worlds import BoxWorld
from cprm.worlds.walls import WallWorld

#: One wall x in [0.45, 0.55] with a gap y in (0.4, 0.6), in the unit square.
WALL = BoxWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), np.array([[0.45, 0.0], [0.45, 0.6]]), np.array([[0.55, 0.4], [0.55, 1.0]]))



# -- evaluation ---------------------------------------------------------------------------
def test_ranking_metrics_known_answers() -> None:
    pred = np.array([0.9, 0.8, 0.1, 0.7, 0.0])
    crit = np.array([True, False, False, True, False])
    assert precision_at_k(pred, crit, 2) == 0.5
    # Critical ranks (1-based among 5): 5 and 3; AUC = (5 + 3 - 3) / (2 * 3) = 5/6.
    assert auc(pred, crit) == pytest.approx(5 / 6)
    d = obstacle_distance(WALL, np.array([[0.5, 0.5], [0.3, 0.2], [0.5, 0.1]]))
    np.testing.assert_allclose(d, [0.1, 0.15, 0.0])
    # Wall worlds, from SE(2) states (the heading is ignored): a wall [0.3, 0.7] x [0.45, 0.55].
    walls = WallWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), centers=[[0.5, 0.5]], angles=[0.0], half=[[0.2, 0.05]])
    d = obstacle_distance(walls, np.array([[0.5, 0.7, 1.0], [0.9, 0.5, -2.0], [0.5, 0.5, 0.0]]))
    np.testing.assert_allclose(d, [0.15, 0.2, 0.0])

def test_undefined_metrics_become_null_in_json() -> None:
    from cprm.learning.evaluation import RankingScores

    row = RankingScores("m", float("nan"), 0.5, float("nan"), 3, 0).to_dict()
    assert row["spearman"] is None and row["auc"] is None and row["precision_at_k"] == 0.5

def test_evaluate_reports_model_baseline_and_random(toy_data: Path, toy_model: tuple) -> None:
    worlds = held_out_worlds(toy_data)
    rows = evaluate(toy_model[0], worlds)
    assert [r.name for r in rows] == ["toy", "nearest-obstacle", "random"]
    for r in rows:
        assert -1 <= r.spearman <= 1 and 0 <= r.precision_at_k <= 1 and 0 <= r.auc <= 1
    # Critical states sit at gap mouths, next to walls: the baseline beats random.
    assert rows[1].auc > rows[2].auc
