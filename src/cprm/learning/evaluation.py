"""How well a model ranks states in worlds it has not seen, against a trivial baseline.

Per held-out world, with the true labels s and the model's predictions p:

* **Spearman ρ** between p and s over all of the world's labelled states;
* **precision@k**: the fraction of the k top-predicted states that are truly critical
  (s > 0), with k the world's number of critical states (so a perfect ranking scores 1
  and a random one scores the critical fraction);
* **AUC**: the probability that a random critical state is ranked above a random
  non-critical one (ties count half).

Worlds without critical states are skipped for precision and AUC. The baseline ranks
states by closeness to the nearest obstacle (minus the distance to the nearest box):
narrow passages are near walls, so a model must beat it to have learned more than
"walls matter".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from cprm.errors import CprmInputError
from cprm.labels.store import LabelledWorld, iter_shards, world_from_shard
from cprm.learning.model import CriticalityModel
from cprm.worlds.base import World
from cprm.worlds.box import BoxWorld
from cprm.worlds.grid import GridWorld
from cprm.worlds.walls import WallWorld


def obstacle_distance(world: World, states: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euclidean distance from each state's position to the nearest obstacle (0 inside
    one): the nearest-obstacle baseline ranking."""
    points = np.asarray(states, dtype=np.float64)[:, : world.dim]
    if isinstance(world, WallWorld):
        return np.maximum(world.signed_distance(points), 0.0)
    if isinstance(world, GridWorld):  # floors: the distance between cell centres, to a cell's width
        from scipy import ndimage

        field = ndimage.distance_transform_edt(~world.blocked) * world.resolution
        cell, inside = world.cell_index(points)
        return np.where(inside, field[cell[:, 0], cell[:, 1]], 0.0)
    assert isinstance(world, BoxWorld)
    if world.n_boxes == 0:
        return np.full(len(points), np.inf)
    gap = np.maximum(np.maximum(world.mins[None] - points[:, None], points[:, None] - world.maxs[None]), 0.0)
    return np.linalg.norm(gap, axis=-1).min(axis=1)


def precision_at_k(pred: NDArray[np.float64], critical: NDArray[np.bool_], k: int) -> float:
    """Fraction of the k top-ranked states that are critical (ties broken by index)."""
    top = np.argsort(-pred, kind="stable")[:k]
    return float(critical[top].mean())


def auc(pred: NDArray[np.float64], critical: NDArray[np.bool_]) -> float:
    """Mann–Whitney AUC of critical over non-critical states, ties counted half."""
    ranks = stats.rankdata(pred)
    n_pos, n_neg = int(critical.sum()), int((~critical).sum())
    return float((ranks[critical].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


@dataclass
class RankingScores:
    """Mean ranking metrics over held-out worlds."""

    name: str
    spearman: float
    precision_at_k: float
    auc: float
    worlds: int
    worlds_with_critical: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: a metric no world could define (NaN) becomes ``None``."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(self).items()}


def _score(name: str, rankings: list[tuple[NDArray[np.float64], NDArray[np.float64]]]) -> RankingScores:
    rho, prec, areas = [], [], []
    for pred, scores in rankings:
        critical = scores > 0
        if np.ptp(pred) > 0 and np.ptp(scores) > 0:
            rho.append(stats.spearmanr(pred, scores).statistic)
        if 0 < critical.sum() < len(critical):
            prec.append(precision_at_k(pred, critical, int(critical.sum())))
            areas.append(auc(pred, critical))
    mean = lambda xs: float(np.mean(xs)) if xs else float("nan")  # noqa: E731
    return RankingScores(name, mean(rho), mean(prec), mean(areas), len(rankings), len(prec))


def held_out_worlds(data: str | Path, max_worlds: int | None = None) -> list[LabelledWorld]:
    """The labelled worlds of a (held-out) dataset, in order."""
    worlds: list[LabelledWorld] = []
    for arrays in iter_shards(data):
        for k in range(len(arrays["world_ids"])):
            worlds.append(world_from_shard(arrays, k))
            if max_worlds is not None and len(worlds) >= max_worlds:
                return worlds
    if not worlds:
        raise CprmInputError(f"{data}: the dataset has no worlds")
    return worlds


def evaluate(model: CriticalityModel, worlds: list[LabelledWorld],
             baselines: dict[str, Callable[[LabelledWorld], NDArray[np.float64]]] | None = None) -> list[RankingScores]:
    """The model's ranking scores, then each baseline's, then a random ranking's."""
    rng = np.random.default_rng(0)
    baselines = baselines if baselines is not None else {
        "nearest-obstacle": lambda lw: -obstacle_distance(lw.world, lw.states),
    }
    rows = [_score(model.name, [(model.predict(lw.world, lw.states, log=True), lw.scores) for lw in worlds])]
    for name, rank in baselines.items():
        rows.append(_score(name, [(rank(lw), lw.scores) for lw in worlds]))
    rows.append(_score("random", [(rng.random(len(lw.scores)), lw.scores) for lw in worlds]))
    return rows


def format_table(rows: list[RankingScores]) -> str:
    """A Markdown table of ranking scores."""
    lines = ["| ranking | Spearman ρ | precision@k | AUC | worlds (with critical) |", "|---|---|---|---|---|"]
    for r in rows:
        scores = f"{r.spearman:.3f} | {r.precision_at_k:.3f} | {r.auc:.3f}"
        lines.append(f"| {r.name} | {scores} | {r.worlds} ({r.worlds_with_critical}) |")
    return "\n".join(lines)
