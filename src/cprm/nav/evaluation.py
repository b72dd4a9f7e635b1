"""Policy evaluation: success, collision and time to goal against goal distance.

Episodes are drawn like training episodes (a floor, a free start with a random heading,
a goal in the same connected region at the given straight-line distance, within
``tolerance``) but on floors the policy never trained on, under the noise model. A goal
around a corner counts: straight-line distance is what the roadmap's edge rule uses.
Results are also split by whether the straight segment from start to goal is free for
the disc ("in sight"): a reactive policy without a map reaches a goal behind a wall
only when the way around is short, so that split says what the rates are made of.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig
from cprm.nav.floors import FloorSet
from cprm.nav.policy import NavPolicy
from cprm.nav.rollout import RolloutResult, rollout


@dataclass
class DistanceResult:
    distance: float
    episodes: int
    success: float
    collision: float
    timeout: float
    #: Mean time (s) of the successful episodes (NaN if none).
    time_to_goal: float
    #: Mean driven length over straight-line distance, successful episodes.
    path_ratio: float
    #: Episodes whose straight segment is free for the disc, and their success rate.
    in_sight: int
    in_sight_success: float
    #: The rest (a wall between start and goal), and theirs.
    behind_success: float


@dataclass
class Episodes:
    """Every evaluation episode: its distance index, floor, start, goal and outcome."""

    distances: list[float]
    which: NDArray[np.int64]
    floor: NDArray[np.int64]
    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    in_sight: NDArray[np.bool_]
    result: RolloutResult
    dt: float


def run_episodes(policy: NavPolicy, floors: FloorSet, distances: list[float], episodes: int = 200,
                 seed: int = 0, config: NavConfig | None = None, tolerance: float = 0.25) -> Episodes:
    """Draw ``episodes`` per distance on random floors and roll them all out at once."""
    if episodes < 1:
        raise CprmInputError(f"episodes must be >= 1, got {episodes}", field="episodes")
    if not distances or min(distances) <= tolerance:
        raise CprmInputError(f"distances must be more than the tolerance {tolerance}, got {distances}", field="distances")
    cfg = config or policy.config
    rng = np.random.default_rng(seed)
    starts, goals, floor_ids, which = [], [], [], []
    for k, d in enumerate(distances):
        f = rng.integers(0, floors.n_floors, episodes)
        xy, cells = floors.sample_starts(rng, f, episodes)
        g, found = floors.sample_goals(rng, f, cells, d - tolerance, d + tolerance)
        heading = rng.uniform(-np.pi, np.pi, episodes)
        starts.append(np.column_stack([xy, heading])[found])
        goals.append(g[found])
        floor_ids.append(f[found])
        which.append(np.full(found.sum(), k))
    s_all, g_all, f_all = np.concatenate(starts), np.concatenate(goals), np.concatenate(floor_ids)
    sight = floors.segment_free(s_all[:, :2], g_all, f_all)
    res = rollout(policy, floors, f_all, s_all, g_all, rng, cfg)
    return Episodes(list(distances), np.concatenate(which), f_all, s_all, g_all, sight, res, cfg.robot.dt)


def summarise(ep: Episodes, floors: NDArray[np.intp] | None = None) -> list[DistanceResult]:
    """Rates per distance over the episodes on ``floors`` (all by default)."""
    res, on = ep.result, np.ones(len(ep.which), dtype=bool) if floors is None else np.isin(ep.floor, floors)
    out = []
    for k, d in enumerate(ep.distances):
        sel = (ep.which == k) & on
        ok = sel & res.reached
        t = float(np.mean(res.steps[ok]) * ep.dt) if ok.any() else float("nan")
        straight = np.linalg.norm(ep.goal[ok] - ep.start[ok, :2], axis=1)
        ratio = float(np.mean(res.length[ok] / straight)) if ok.any() else float("nan")
        out.append(DistanceResult(float(d), int(sel.sum()), _rate(res.reached, sel), _rate(res.collided, sel),
                                  _rate(res.timed_out, sel), t, ratio, int((sel & ep.in_sight).sum()),
                                  _rate(res.reached, sel & ep.in_sight), _rate(res.reached, sel & ~ep.in_sight)))
    return out


def evaluate_policy(policy: NavPolicy, floors: FloorSet, distances: list[float], episodes: int = 200,
                    seed: int = 0, config: NavConfig | None = None, tolerance: float = 0.25) -> list[DistanceResult]:
    """Success, collision and timeout rates of ``policy`` for each goal distance."""
    return summarise(run_episodes(policy, floors, distances, episodes, seed, config, tolerance))


def _rate(flags: np.ndarray, mask: np.ndarray) -> float:
    return float(flags[mask].mean()) if mask.any() else float("nan")


def format_table(results: list[DistanceResult]) -> str:
    """A markdown table of an evaluation."""
    lines = ["| distance (m) | episodes | success | collision | timeout | time to goal (s) | driven / straight "
             "| goal in sight | success in sight | success behind a wall |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.distance:g} | {r.episodes} | {r.success:.1%} | {r.collision:.1%} | {r.timeout:.1%} | "
                     f"{r.time_to_goal:.1f} | {r.path_ratio:.2f} | {r.in_sight / max(r.episodes, 1):.0%} | "
                     f"{r.in_sight_success:.1%} | {r.behind_success:.1%} |")
    return "\n".join(lines)


def to_json(results: list[DistanceResult]) -> list[dict[str, float | None]]:
    """The results as JSON-ready rows (a rate with no episodes behind it is ``null``)."""
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(r).items()} for r in results]
