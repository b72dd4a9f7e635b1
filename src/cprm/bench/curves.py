"""Success-against-time curves of the floor bench: the time a method needs to reach a
success rate, how sure a ratio of two such times is, which problems cap the curves,
and path costs compared on the problems two methods both solve.

A ratio read off one set of 50 problems and 3 roadmaps is a point estimate; near a
curve's plateau a single problem moves it a lot. :func:`bootstrap_ratios` resamples
the problems (shared by all methods, as every method answers the same ones) and, per
method and budget, the roadmap seeds (each method builds its own roadmaps), and
recomputes every curve and ratio from the resample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray


def time_to(rate: float, points: Sequence[tuple[float, float]]) -> float | None:
    """Computation time at which a success curve (time, success) first reaches ``rate``,
    interpolated linearly in log time between budgets."""
    pts = sorted(points)
    if not pts:
        return None
    if pts[0][1] >= rate:
        return pts[0][0]
    for (t0, s0), (t1, s1) in zip(pts, pts[1:]):
        if s0 < rate <= s1:
            f = (rate - s0) / (s1 - s0)
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
    return None


@dataclass
class Budget:
    """One method's runs at one budget n: per seed and problem, success and time."""

    n: int
    success: NDArray[np.bool_]  # [seeds, problems]
    build_s: NDArray[np.float64]  # [seeds]
    query_s: NDArray[np.float64]  # [seeds, problems]


def budgets(results: Sequence[dict[str, Any]], method: str) -> list[Budget]:
    """The bench runs of ``method`` (``run_one`` records) grouped by budget, seeds in order."""
    out = []
    for n in sorted({r["n"] for r in results if r["method"] == method}):
        runs = sorted((r for r in results if r["method"] == method and r["n"] == n), key=lambda r: r["seed"])
        out.append(Budget(n, np.array([[p["success"] for p in r["problems"]] for r in runs], dtype=bool),
                          np.array([r["build_s"] for r in runs], dtype=np.float64),
                          np.array([[p["query_s"] for p in r["problems"]] for r in runs], dtype=np.float64)))
    return out


@dataclass
class RatioInterval:
    """How much sooner ``method`` reaches ``level`` than ``base``, over bootstrap resamples.

    A resample where only ``method`` reaches the level counts as an infinite ratio, one
    where only ``base`` does as 0; where neither does it is left out (``neither``)."""

    method: str
    base: str
    level: float
    confidence: float
    low: float
    median: float
    high: float
    #: Share of the counted resamples in which ``method`` is sooner (ratio > 1).
    sooner: float
    #: Resamples counted, and those in which neither method reached the level.
    rounds: int
    neither: int


def bootstrap_ratios(results: Sequence[dict[str, Any]], pairs: Sequence[tuple[str, str]], levels: Sequence[float],
                     rounds: int = 2000, seed: int = 0, confidence: float = 0.95) -> list[RatioInterval]:
    """For every ``(method, base)`` pair and level: the ``confidence`` interval of
    (base's time to the level) / (method's), over ``rounds`` resamples."""
    rng = np.random.default_rng(seed)
    grids = {m: budgets(results, m) for m in dict.fromkeys(m for pair in pairs for m in pair)}
    problems = {b.success.shape[1] for grid in grids.values() for b in grid}
    if len(problems) != 1:
        raise ValueError(f"runs answer different numbers of problems: {sorted(problems)}")
    n_problems = problems.pop()
    picks = rng.integers(n_problems, size=(rounds, n_problems))
    curves: dict[str, list[list[tuple[float, float]]]] = {}
    for m, grid in grids.items():
        per_budget = []
        for b in grid:
            seeds = rng.integers(len(b.build_s), size=(rounds, len(b.build_s)))
            cells = (seeds[:, :, None], picks[:, None, :])
            success = b.success[cells].mean(axis=(1, 2))
            time = b.build_s[seeds].mean(axis=1) + b.query_s[cells].mean(axis=(1, 2))
            per_budget.append(np.column_stack([time, success]))
        stacked = np.stack(per_budget, axis=1)  # [round, budget, (time, success)]
        curves[m] = [[(float(t), float(s)) for t, s in r] for r in stacked]
    out = []
    tail = (1.0 - confidence) / 2
    for m, base in pairs:
        for level in levels:
            ratios = np.array([_ratio(time_to(level, cb), time_to(level, cm)) for cm, cb in zip(curves[m], curves[base])])
            counted = ratios[~np.isnan(ratios)]
            if counted.size == 0:
                lo = mid = hi = sooner = math.nan
            else:
                lo, mid, hi = np.quantile(counted, [tail, 0.5, 1.0 - tail], method="inverted_cdf")
                sooner = float(np.mean(counted > 1.0))
            out.append(RatioInterval(m, base, level, confidence, float(lo), float(mid), float(hi), sooner,
                                     int(counted.size), int(rounds - counted.size)))
    return out


def _ratio(base: float | None, method: float | None) -> float:
    if method is None:
        return math.nan if base is None else 0.0
    return math.inf if base is None else base / method


def hard_problems(results: Sequence[dict[str, Any]], methods: Sequence[str], below: float = 0.5) -> list[int]:
    """Problems that every method solves in fewer than ``below`` of its runs at its
    largest budget: whatever the method, they hold its curve's plateau down."""
    rates = []
    for m in methods:
        grid = budgets(results, m)
        if grid:
            rates.append(grid[-1].success.mean(axis=0))
    if not rates:
        return []
    return [int(k) for k in np.flatnonzero(np.all(np.stack(rates) < below, axis=0))]


def paired_cost_lines(results: Sequence[dict[str, Any]], pairs: Sequence[tuple[str, str]]) -> list[str]:
    """A Markdown table of path costs on the problems both methods of a pair solve, per
    budget they share (the same problem and roadmap seed on both sides). A mean over
    each method's own successes mixes in the hard problems only one of them solves;
    this compares like with like."""
    runs = {(r["method"], r["n"], r["seed"]): r["problems"] for r in results}
    rows = []
    for method, base in pairs:
        for n in sorted({n for m, n, _ in runs if m == method} & {n for m, n, _ in runs if m == base}):
            costs = [(p["cost"], q["cost"]) for (m, n_, seed), probs in runs.items() if m == method and n_ == n
                     and (base, n, seed) in runs for p, q in zip(probs, runs[base, n, seed])
                     if p["success"] and q["success"]]
            if costs:
                c = np.asarray(costs, dtype=float)
                rows.append(f"| {method} | {base} | {n} | {len(c)} | {c[:, 0].mean():.1f} | {c[:, 1].mean():.1f} | "
                            f"{np.median(c[:, 0] / c[:, 1]):.3f} |")
    if not rows:
        return []
    return ["", "Path cost on the problems both methods solve (same problem, budget and roadmap seed):", "",
            "| method | vs | n | both solved | mean cost (m) | vs's mean cost (m) | median cost ratio |",
            "|---|---|---|---|---|---|---|", *rows]


def interval_lines(intervals: Sequence[RatioInterval], rounds: int) -> list[str]:
    """A Markdown table of the intervals, one row per method and base."""
    levels = sorted({iv.level for iv in intervals})
    confidence = intervals[0].confidence if intervals else 0.95
    head = ["", f"Time ratios, baseline's time over the method's: median [{confidence:.0%} interval] over {rounds} "
            "bootstrap resamples (problems, and per budget the roadmap seeds); ∞: the baseline did not reach the "
            "rate in that resample; 'sooner': share of resamples in which the method was faster.", "",
            "| method | vs | " + " | ".join(f"time to {lv:.0%}" for lv in levels) + " |",
            "|---|---|" + "---|" * len(levels)]
    rows: dict[tuple[str, str], dict[float, RatioInterval]] = {}
    for iv in intervals:
        rows.setdefault((iv.method, iv.base), {})[iv.level] = iv
    for (m, base), by_level in rows.items():
        cells = [_interval_cell(by_level[lv]) if lv in by_level else "-" for lv in levels]
        head.append(f"| {m} | {base} | " + " | ".join(cells) + " |")
    return head


def _interval_cell(iv: RatioInterval) -> str:
    if iv.rounds == 0:
        return "neither reached"
    return (f"{_times(iv.median)} [{_times(iv.low)}, {_times(iv.high)}], sooner {iv.sooner:.0%}"
            + (f" ({iv.neither} resamples: neither)" if iv.neither else ""))


def _times(x: float) -> str:
    return "∞" if math.isinf(x) else f"{x:.1f}x"
