"""Policy evaluation: success, collision and time to goal against goal distance.

Episodes are drawn like training episodes (a floor, a free start with a random heading,
a goal in the same connected region at the given straight-line distance, within
``tolerance``) but on floors the policy never trained on, under the noise model. A goal
around a corner counts: straight-line distance is what the roadmap's edge rule uses.
Results are also split by whether the straight segment from start to goal is free for
the disc ("in sight"): a reactive policy without a map reaches a goal behind a wall
only when the way around is short, so that split says what the rates are made of.
:func:`by_way` goes further and splits them by how much longer than the straight line
the shortest way the disc can drive is (Dijkstra on the floor's grid).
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
    #: Episodes that ran out of time having driven less than :data:`STAYED_PUT` metres:
    #: a policy turning on the spot, not one lost on the way.
    stayed_put: float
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
    #: Length of the shortest way from start to goal, capped at what the episode's
    #: time allows at full speed (``ways=True`` in :func:`run_episodes`; else ``None``).
    way: NDArray[np.float64] | None = None


def run_episodes(policy: NavPolicy, floors: FloorSet, distances: list[float], episodes: int = 200,
                 seed: int = 0, config: NavConfig | None = None, tolerance: float = 0.25,
                 ways: bool = False, record: bool = False) -> Episodes:
    """Draw ``episodes`` per distance on random floors and roll them all out at once;
    ``ways`` also measures each episode's shortest way (a Dijkstra per goal), and
    ``record`` keeps every robot's trace (``result.traces``)."""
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
    res = rollout(policy, floors, f_all, s_all, g_all, rng, cfg, record=record)
    way = shortest_ways(floors, f_all, s_all[:, :2], g_all, cfg) if ways else None
    return Episodes(list(distances), np.concatenate(which), f_all, s_all, g_all, sight, res, cfg.robot.dt, way)


def shortest_ways(floors: FloorSet, floor: NDArray[np.int64], start: NDArray[np.float64], goal: NDArray[np.float64],
                  config: NavConfig) -> NDArray[np.float64]:
    """Length of the shortest way the disc can drive from each start to its goal (on
    free cells' grid), capped at the longest drive an episode's time limit allows."""
    from cprm.nav.geodesic import GoalFields

    cells = floors.free_cell(goal, floor)
    if (cells < 0).any():
        raise CprmInputError("a goal lies outside the free cells episodes are drawn from", field="goal")
    longest = np.linalg.norm(goal - start, axis=1).max(initial=0.0)
    limit = float(config.robot.v_max * config.time_limit_seconds(longest))
    return GoalFields(floors, cells, limit).distance(np.arange(len(cells)), start)


#: Driven length (m) under which a timed-out episode counts as having stayed put.
STAYED_PUT = 1.0

#: Bounds of the shortest way's length over the straight distance, for :func:`by_way`
#: (the first starts at 0: grid rounding can put a straight way a hair under 1).
WAY_BINS = (0.0, 1.1, 1.5, 2.0, 3.0, math.inf)


@dataclass
class WayResult:
    distance: float
    #: Shortest way over straight distance, from ``low`` up to ``high``.
    low: float
    high: float
    episodes: int
    success: float
    collision: float
    timeout: float


def by_way(ep: Episodes) -> list[WayResult]:
    """Rates per distance and per how much longer than straight the shortest way is."""
    if ep.way is None:
        raise CprmInputError("these episodes were run without ways=True")
    res = ep.result
    ratio = ep.way / np.maximum(np.linalg.norm(ep.goal - ep.start[:, :2], axis=1), 1e-9)
    out = []
    for k, d in enumerate(ep.distances):
        for lo, hi in zip(WAY_BINS[:-1], WAY_BINS[1:], strict=True):
            sel = (ep.which == k) & (ratio >= lo) & (ratio < hi)
            out.append(WayResult(float(d), lo, hi, int(sel.sum()), _rate(res.reached, sel), _rate(res.collided, sel),
                                 _rate(res.timed_out, sel)))
    return out


def format_way_table(rows: list[WayResult]) -> str:
    """A markdown table of :func:`by_way`: one row per distance, a column per way bin."""
    bins = sorted({(r.low, r.high) for r in rows})
    head = " | ".join(f"way ≥ {lo:g}×" if not math.isfinite(hi) else f"way < {hi:g}×" if lo == 0 else
                      f"way {lo:g}–{hi:g}×" for lo, hi in bins)
    lines = [f"| distance (m) | {head} |", "|---|" + "---|" * len(bins)]
    by_key = {(r.distance, r.low, r.high): r for r in rows}
    for d in sorted({r.distance for r in rows}):
        cells = [by_key[d, lo, hi] for lo, hi in bins]
        lines.append(f"| {d:g} | " + " | ".join(f"{r.episodes}: {r.success:.0%} ({r.collision:.0%} hit)"
                                                if r.episodes else "-" for r in cells) + " |")
    return "\n".join(lines)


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
        stayed = res.timed_out & (res.length < STAYED_PUT)
        out.append(DistanceResult(float(d), int(sel.sum()), _rate(res.reached, sel), _rate(res.collided, sel),
                                  _rate(res.timed_out, sel), _rate(stayed, sel), t, ratio,
                                  int((sel & ep.in_sight).sum()),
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
    lines = ["| distance (m) | episodes | success | collision | timeout | stayed put | time to goal (s) "
             "| driven / straight | goal in sight | success in sight | success behind a wall |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.distance:g} | {r.episodes} | {r.success:.1%} | {r.collision:.1%} | {r.timeout:.1%} | "
                     f"{r.stayed_put:.1%} | {r.time_to_goal:.1f} | {r.path_ratio:.2f} | {r.in_sight / max(r.episodes, 1):.0%} | "
                     f"{r.in_sight_success:.1%} | {r.behind_success:.1%} |")
    return "\n".join(lines)


def to_json(results: list[DistanceResult] | list[WayResult]) -> list[dict[str, float | None]]:
    """The results as JSON-ready rows (a rate with no episodes behind it, or an open
    bound, is ``null``)."""
    return [{k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(r).items()}
            for r in results]
