"""Statistics of a planner benchmark: from per-run records to ``results.json`` and
``summary.json``, their schema checks, and a Markdown headline table.

Pure functions, no planning: the benchmark runner produces :class:`RunRecord` rows,
:func:`aggregate` turns them into per-method sweep points (the data behind the paper's
Fig. 4), :func:`summarize` reads off time-to-success levels and speedups over the
uniform PRM, and ``cprm plot-bench`` reads both files back through :func:`load_run`.
Both files hold only JSON numbers, strings, booleans and null (never NaN or inf), so
any JSON reader can load them.
"""

from __future__ import annotations

import json
import math
import os
import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cprm.errors import CprmInputError

#: Two-sided 95% normal quantile, for the Wilson score interval.
Z95 = statistics.NormalDist().inv_cdf(0.975)

#: Success levels reported in ``summary.json``, keyed by these strings.
LEVELS: tuple[float, ...] = (0.5, 0.75, 0.9)
LEVEL_KEYS: tuple[str, ...] = tuple(repr(level) for level in LEVELS)

#: The method that speedups are measured against.
BASELINE = "uniform"

POINT_KEYS = (
    "n", "success_rate", "success_ci95", "successes", "runs",
    "mean_time_s", "median_time_s", "mean_cost", "mean_normalized_cost",
    "mean_phases_s", "coverage", "bridging",
)
RESULTS_KEYS = ("problems", "methods", "provenance")
SUMMARY_KEYS = ("time_basis", "uniform_missing", "time_to_success", "speedup_vs_uniform", "provenance")
#: The phases of a run's time reported per sweep point (the planners' timings).
PHASES = ("prepare", "sample", "predict", "connect", "query")

#: Relative tolerance of the consistency checks (rates vs counts, speedup ratios).
_RTOL = 1e-9


@dataclass(frozen=True)
class RunRecord:
    """One planning run: a method at one sweep point on one problem.

    ``sweep`` is the sample count n for PRM methods, or the time budget in seconds
    for OMPL methods. ``time_s`` is the whole computation (sampling, prediction,
    connection, search). ``cost`` is ignored on failure (it is usually inf or NaN).
    """

    method: str
    sweep: float
    problem: int
    success: bool
    time_s: float
    cost: float
    #: Seconds per phase (those of ``PHASES`` the planner reports).
    phases: Mapping[str, float] | None = None
    #: Fraction of the world's passages with a critical state at them (critical methods).
    coverage: float | None = None
    #: Fraction of the world's passages that a roadmap edge crosses.
    bridging: float | None = None


def wilson_interval(successes: int, runs: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Used instead of the normal interval because it stays inside [0, 1] and is not
    degenerate at 0 or ``runs`` successes, which benchmark sweeps hit often.

    >>> wilson_interval(0, 10)[0], round(wilson_interval(0, 10)[1], 4)
    (0.0, 0.2775)
    >>> [round(v, 4) for v in wilson_interval(5, 10)]
    [0.2366, 0.7634]
    """
    if runs < 1 or not 0 <= successes <= runs:
        raise CprmInputError(f"wilson_interval: need 0 <= successes <= runs and runs >= 1, got {successes}/{runs}")
    p = successes / runs
    z2 = z * z
    denom = 1.0 + z2 / runs
    center = (p + z2 / (2 * runs)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / runs + z2 / (4 * runs * runs))
    lo = 0.0 if successes == 0 else max(0.0, center - half)
    hi = 1.0 if successes == runs else min(1.0, center + half)
    return lo, hi


def _is_number(value: Any) -> bool:
    """A finite JSON-style number (bools are not numbers here)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _json_number(value: float) -> int | float:
    """Integral sweep values as ints, so ``n`` reads 1000 rather than 1000.0."""
    return int(value) if float(value).is_integer() else float(value)


def _where(method: str, sweep: float, problem: int | None = None) -> str:
    text = f"method {method!r}, n={_json_number(sweep)}"
    return text if problem is None else f"{text}, problem {problem}"


def _check_record(rec: RunRecord, problems: int) -> None:
    if not isinstance(rec.method, str) or not rec.method:
        raise CprmInputError(f"run record {rec!r}: method must be a non-empty string")
    if not _is_number(rec.sweep) or rec.sweep <= 0:
        raise CprmInputError(f"run record of method {rec.method!r}: sweep {rec.sweep!r} must be a positive finite number")
    if not isinstance(rec.problem, int) or isinstance(rec.problem, bool) or not 0 <= rec.problem < problems:
        raise CprmInputError(f"{_where(rec.method, rec.sweep)}: problem {rec.problem!r} must be an integer in 0..{problems - 1}")
    where = _where(rec.method, rec.sweep, rec.problem)
    if not _is_number(rec.time_s) or rec.time_s <= 0:
        raise CprmInputError(f"{where}: time_s {rec.time_s!r} must be a positive finite number of seconds")
    if rec.success and (not _is_number(rec.cost) or rec.cost <= 0):
        raise CprmInputError(f"{where}: a successful run needs a positive finite cost, got {rec.cost!r}")


def _group(records: Iterable[RunRecord], problems: int) -> dict[str, dict[float, dict[int, RunRecord]]]:
    """Records by method (first-seen order), sweep and problem, after the input checks."""
    if not isinstance(problems, int) or isinstance(problems, bool) or problems < 1:
        raise CprmInputError(f"problems must be a positive integer, got {problems!r}")
    grouped: dict[str, dict[float, dict[int, RunRecord]]] = {}
    for rec in records:
        _check_record(rec, problems)
        by_problem = grouped.setdefault(rec.method, {}).setdefault(float(rec.sweep), {})
        if rec.problem in by_problem:
            raise CprmInputError(f"{_where(rec.method, rec.sweep, rec.problem)}: duplicate run record")
        by_problem[rec.problem] = rec
    if not grouped:
        raise CprmInputError("no run records to aggregate")
    for method, sweeps in grouped.items():
        for sweep, by_problem in sweeps.items():
            missing = sorted(set(range(problems)) - by_problem.keys())
            if missing:
                shown = ", ".join(map(str, missing[:10])) + (", ..." if len(missing) > 10 else "")
                raise CprmInputError(f"{_where(method, sweep)}: no run record for problem(s) {shown} of 0..{problems - 1}")
    return grouped


def _mean_or_none(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return statistics.fmean(known) if known else None


def _mean_phases(runs: list[RunRecord]) -> dict[str, float]:
    keys = [k for k in PHASES if all(r.phases is not None and k in r.phases for r in runs)]
    return {k: statistics.fmean(float(r.phases[k]) for r in runs if r.phases is not None) for k in keys}


def aggregate(records: Iterable[RunRecord], problems: int, provenance: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ``results.json`` content: one point per method and sweep value, sorted by n.

    Times are over all runs (failures included), so a method that fails slowly pays for
    it. Costs are over successes only; the normalized cost divides each by the best cost
    any method found on that problem at any sweep point, so 1.0 means "as good as the
    best seen" and methods are comparable across problems of different scale.
    """
    grouped = _group(records, problems)
    best: dict[int, float] = {}
    for sweeps in grouped.values():
        for by_problem in sweeps.values():
            for rec in by_problem.values():
                if rec.success:
                    best[rec.problem] = min(best.get(rec.problem, math.inf), float(rec.cost))
    methods: dict[str, list[dict[str, Any]]] = {}
    for method, sweeps in grouped.items():
        points = []
        for sweep in sorted(sweeps):
            runs = list(sweeps[sweep].values())
            wins = [r for r in runs if r.success]
            times = [float(r.time_s) for r in runs]
            lo, hi = wilson_interval(len(wins), len(runs))
            points.append({
                "n": _json_number(sweep),
                "success_rate": len(wins) / len(runs),
                "success_ci95": [lo, hi],
                "successes": len(wins),
                "runs": len(runs),
                "mean_time_s": statistics.fmean(times),
                "median_time_s": statistics.median(times),
                "mean_cost": statistics.fmean(float(r.cost) for r in wins) if wins else None,
                "mean_normalized_cost": statistics.fmean(float(r.cost) / best[r.problem] for r in wins) if wins else None,
                "mean_phases_s": _mean_phases(runs),
                "coverage": _mean_or_none([r.coverage for r in runs]),
                "bridging": _mean_or_none([r.bridging for r in runs]),
            })
        methods[method] = points
    return {"problems": problems, "methods": methods, "provenance": dict(provenance or {})}


def time_to_success(points: Sequence[tuple[float, float]], level: float) -> float | None:
    """Time at which a method's success rate first reaches ``level``.

    ``points`` are one method's ``(mean_time_s, success_rate)`` pairs sorted by n. Mean
    time is used (not median) because it is the x axis of the success-vs-time plot, so
    the summary reads straight off that curve. Between the two consecutive points that
    bracket the first crossing, time is interpolated linearly in log(time), matching the
    log time axis. If the first point already reaches ``level`` its time is returned;
    None if no point does. The result lies between the bracketing times, and it is
    non-decreasing in ``level`` when times increase with n.

    >>> time_to_success([(1.0, 0.0), (100.0, 1.0)], 0.5)
    10.0
    >>> time_to_success([(1.0, 0.2), (100.0, 0.4)], 0.5) is None
    True
    """
    if not _is_number(level) or not 0 < level <= 1:
        raise CprmInputError(f"time_to_success: level {level!r} must be in (0, 1]")
    for i, (t, rate) in enumerate(points):
        if not _is_number(t) or t <= 0 or not _is_number(rate) or not 0 <= rate <= 1:
            raise CprmInputError(f"time_to_success: point {i} {(t, rate)!r} needs a positive time and a rate in [0, 1]")
    for i, (t, rate) in enumerate(points):
        if rate < level:
            continue
        if i == 0:
            return float(t)
        t0, r0 = points[i - 1]
        frac = (level - r0) / (rate - r0)
        value = t0 * (t / t0) ** frac  # linear in log(time)
        return min(max(value, min(t0, t)), max(t0, t))
    return None


def _ratio(base: float | None, time: float | None) -> float | None:
    """``base / time``, or ``None`` when either is missing."""
    return None if base is None or time is None else base / time


def summarize(results: Mapping[str, Any]) -> dict[str, Any]:
    """The ``summary.json`` content: time to each success level, and speedup over uniform.

    A speedup is the uniform PRM's time to a level divided by the method's (above 1 means
    faster than uniform); null where either never reaches the level. Without a
    ``uniform`` method, ``speedup_vs_uniform`` is empty and ``uniform_missing`` is true.
    """
    validate_results(results)
    tts: dict[str, dict[str, float | None]] = {}
    for method, points in results["methods"].items():
        curve = [(p["mean_time_s"], p["success_rate"]) for p in points]
        tts[method] = {key: time_to_success(curve, level) for key, level in zip(LEVEL_KEYS, LEVELS, strict=True)}
    speedup: dict[str, dict[str, float | None]] = {}
    if BASELINE in tts:
        base = tts[BASELINE]
        for method, times in tts.items():
            speedup[method] = {key: _ratio(base[key], times[key]) for key in LEVEL_KEYS}
    return {
        "provenance": results.get("provenance", {}),
        "time_basis": "mean_time_s",
        "uniform_missing": BASELINE not in tts,
        "time_to_success": tts,
        "speedup_vs_uniform": speedup,
    }


def _cell(value: float | None, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def headline_table(results: Mapping[str, Any], summary: Mapping[str, Any]) -> str:
    """A Markdown table of the headline numbers, one row per method (results order);
    coverage and bridging are those at the method's first sweep point reaching 90%
    success (its last point if none does)."""
    head = ["method", "time to 50% (s)", "time to 75% (s)", "time to 90% (s)",
            "speedup vs uniform at 90%", "best success rate", "mean normalized cost at max n",
            "passage coverage at 90%", "bridging at 90%"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join([":---"] + ["---:"] * (len(head) - 1)) + "|"]
    for method, points in results["methods"].items():
        times = summary["time_to_success"][method]
        ratio = summary["speedup_vs_uniform"].get(method, {}).get("0.9")
        best_rate = max(p["success_rate"] for p in points)
        at = _level_point(points)
        row = [method, *(_cell(times[k], ".3g") for k in LEVEL_KEYS), _cell(ratio, ".2f"),
               f"{100 * best_rate:.1f}%", _cell(points[-1]["mean_normalized_cost"], ".3f"),
               _cell(at["coverage"], ".2f"), _cell(at["bridging"], ".2f")]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def _level_point(points: Sequence[Mapping[str, Any]], level: float = 0.9) -> Mapping[str, Any]:
    """The first sweep point whose success reaches ``level`` (the last one if none does)."""
    return next((p for p in points if p["success_rate"] >= level), points[-1])


def phase_table(results: Mapping[str, Any], level: float = 0.9) -> str:
    """Where each method's time goes, at its first sweep point reaching ``level``:
    mean milliseconds per phase (``prepare``, ``sample``, ``predict``, ``connect``,
    ``query``), with coverage and bridging of the passages where the world has them."""
    head = ["method", "n", "success", "mean ms", *(f"{k} ms" for k in PHASES), "coverage", "bridging"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join([":---"] + ["---:"] * (len(head) - 1)) + "|"]
    for method, points in results["methods"].items():
        p = _level_point(points, level)
        phases = p["mean_phases_s"]
        row = [method, f"{p['n']:g}", f"{100 * p['success_rate']:.0f}%", f"{1e3 * p['mean_time_s']:.3g}",
               *("-" if k not in phases else f"{1e3 * phases[k]:.3g}" for k in PHASES),
               _cell(p["coverage"], ".2f"), _cell(p["bridging"], ".2f")]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def _require(ok: bool, source: str, path: str, what: str) -> None:
    if not ok:
        raise CprmInputError(f"{source}: {path} {what}")


def _check_keys(obj: Any, keys: Sequence[str], source: str, path: str) -> None:
    _require(isinstance(obj, dict), source, path or "the top level", "must be a JSON object")
    missing = [k for k in keys if k not in obj]
    extra = sorted(set(obj) - set(keys))
    prefix = f"{path}." if path else ""
    _require(not missing, source, prefix + (missing[0] if missing else ""), "is missing")
    _require(not extra, source, prefix + (extra[0] if extra else ""), f"is not a known field (expected {', '.join(keys)})")


def _check_point(p: Any, problems: int, source: str, path: str) -> None:
    _check_keys(p, POINT_KEYS, source, path)
    _require(_is_number(p["n"]) and p["n"] > 0, source, f"{path}.n", "must be a positive number")
    runs, wins, rate = p["runs"], p["successes"], p["success_rate"]
    _require(isinstance(runs, int) and not isinstance(runs, bool) and runs == problems, source, f"{path}.runs",
             f"must be an integer equal to problems ({problems})")
    _require(isinstance(wins, int) and not isinstance(wins, bool) and 0 <= wins <= runs, source, f"{path}.successes",
             f"must be an integer in [0, runs={runs}]")
    _require(_is_number(rate) and 0 <= rate <= 1, source, f"{path}.success_rate", "must be a number in [0, 1]")
    _require(math.isclose(rate, wins / runs, rel_tol=_RTOL, abs_tol=_RTOL), source, f"{path}.success_rate",
             f"must equal successes / runs = {wins}/{runs}")
    ci = p["success_ci95"]
    _require(isinstance(ci, list) and len(ci) == 2 and all(_is_number(v) for v in ci)
             and 0 <= ci[0] <= rate + _RTOL and rate - _RTOL <= ci[1] <= 1, source, f"{path}.success_ci95",
             "must be [lo, hi] with 0 <= lo <= success_rate <= hi <= 1")
    for key in ("mean_time_s", "median_time_s"):
        _require(_is_number(p[key]) and p[key] > 0, source, f"{path}.{key}", "must be a positive number of seconds")
    for key, low in (("mean_cost", 0.0), ("mean_normalized_cost", 1.0 - _RTOL)):
        if wins == 0:
            _require(p[key] is None, source, f"{path}.{key}", "must be null when there are no successes")
        else:
            bound = "positive" if low == 0 else ">= 1 (best cost is the minimum over all runs)"
            _require(_is_number(p[key]) and p[key] > low, source, f"{path}.{key}", f"must be a {bound} number")
    phases = p["mean_phases_s"]
    _require(isinstance(phases, dict) and set(phases) <= set(PHASES)
             and all(_is_number(v) and v >= 0 for v in phases.values()), source, f"{path}.mean_phases_s",
             f"must map phases among {', '.join(PHASES)} to seconds >= 0")
    for key in ("coverage", "bridging"):
        _require(p[key] is None or (_is_number(p[key]) and 0 <= p[key] <= 1), source, f"{path}.{key}",
                 "must be a fraction in [0, 1] or null")


def validate_results(obj: Any, source: str = "results.json") -> None:
    """Check a ``results.json`` object field by field; the error names the bad field."""
    _check_keys(obj, RESULTS_KEYS, source, "")
    _require(isinstance(obj["provenance"], dict), source, "provenance", "must be an object")
    problems, methods = obj["problems"], obj["methods"]
    _require(isinstance(problems, int) and not isinstance(problems, bool) and problems >= 1, source, "problems",
             "must be a positive integer")
    _require(isinstance(methods, dict) and len(methods) > 0, source, "methods", "must be a non-empty object")
    for name, points in methods.items():
        path = f"methods.{name}"
        _require(bool(name), source, path, "needs a non-empty method name")
        _require(isinstance(points, list) and len(points) > 0, source, path, "must be a non-empty list of sweep points")
        for i, point in enumerate(points):
            _check_point(point, problems, source, f"{path}[{i}]")
            if i:
                _require(point["n"] > points[i - 1]["n"], source, f"{path}[{i}].n", "must be larger than the previous point's n")


def _check_level_map(obj: Any, source: str, path: str) -> None:
    _check_keys(obj, LEVEL_KEYS, source, path)
    for key in LEVEL_KEYS:
        value = obj[key]
        _require(value is None or (_is_number(value) and value > 0), source, f"{path}.{key}", "must be a positive number or null")


def validate_summary(obj: Any, source: str = "summary.json") -> None:
    """Check a ``summary.json`` object field by field, including that each speedup is
    the uniform time over the method's time; the error names the bad field."""
    _check_keys(obj, SUMMARY_KEYS, source, "")
    _require(isinstance(obj["provenance"], dict), source, "provenance", "must be an object")
    _require(obj["time_basis"] == "mean_time_s", source, "time_basis", "must be \"mean_time_s\"")
    _require(isinstance(obj["uniform_missing"], bool), source, "uniform_missing", "must be true or false")
    tts, speedup = obj["time_to_success"], obj["speedup_vs_uniform"]
    _require(isinstance(tts, dict) and len(tts) > 0, source, "time_to_success", "must be a non-empty object")
    for name, levels in tts.items():
        _check_level_map(levels, source, f"time_to_success.{name}")
    _require(isinstance(speedup, dict), source, "speedup_vs_uniform", "must be an object")
    if obj["uniform_missing"]:
        _require(BASELINE not in tts, source, "uniform_missing", f"is true but time_to_success has {BASELINE!r}")
        _require(not speedup, source, "speedup_vs_uniform", "must be empty when uniform_missing is true")
        return
    _require(BASELINE in tts, source, "uniform_missing", f"is false but time_to_success has no {BASELINE!r}")
    _require(set(speedup) == set(tts), source, "speedup_vs_uniform", "must have the same methods as time_to_success")
    base = tts[BASELINE]
    for name, levels in speedup.items():
        _check_level_map(levels, source, f"speedup_vs_uniform.{name}")
        for key in LEVEL_KEYS:
            b, t, s = base[key], tts[name][key], levels[key]
            expected = _ratio(b, t)
            _require((s is None) == (expected is None)
                     and (s is None or expected is None or math.isclose(s, expected, rel_tol=1e-6)),
                     source, f"speedup_vs_uniform.{name}.{key}",
                     f"must equal time_to_success.{BASELINE}.{key} / time_to_success.{name}.{key} ({expected})")


def _reject_constant(name: str) -> None:
    raise ValueError(f"{name} is not valid JSON")


def read_json(path: Path) -> Any:
    if not path.is_file():
        raise CprmInputError(f"{path}: file is missing (run the benchmark to write it)")
    try:
        return json.loads(path.read_text(encoding="utf-8"), parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise CprmInputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise CprmInputError(f"{path}: not valid JSON ({exc})") from None
    except OSError as exc:
        raise CprmInputError(f"{path}: cannot read ({exc.strerror})") from None


def load_run(folder: str | os.PathLike) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read and check ``results.json`` and ``summary.json`` of a benchmark run folder,
    and that both describe the same methods (a stale summary is an error)."""
    root = Path(folder)
    if not root.is_dir():
        raise CprmInputError(f"{root}: benchmark run folder does not exist")
    results_path, summary_path = root / "results.json", root / "summary.json"
    results, summary = read_json(results_path), read_json(summary_path)
    validate_results(results, str(results_path))
    validate_summary(summary, str(summary_path))
    if set(summary["time_to_success"]) != set(results["methods"]):
        raise CprmInputError(f"{summary_path}: time_to_success methods {sorted(summary['time_to_success'])} do not match "
                             f"{results_path} methods {sorted(results['methods'])} (stale summary? rerun summarize)")
    return results, summary
