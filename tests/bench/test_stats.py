"""Tests for the benchmark statistics (cprm.bench_stats) and figures (cprm.bench_plots):
known answers worked out by hand, schema checks, and properties."""

from __future__ import annotations

import copy
import json
import math
import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.bench.plots import method_style, plot_benchmark
from cprm.bench.stats import (
    LEVEL_KEYS,
    Z95,
    RunRecord,
    aggregate,
    headline_table,
    load_run,
    summarize,
    time_to_success,
    validate_results,
    validate_summary,
    wilson_interval,
)
from cprm.errors import CprmInputError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FAIL = math.inf


def rec(method: str, sweep: float, problem: int, success: bool, time_s: float, cost: float = FAIL) -> RunRecord:
    return RunRecord(method, sweep, problem, success, time_s, cost)


#: Two problems. Best costs: problem 0 -> 1.0 (critical n=100), problem 1 -> 3.0.
RECORDS = [
    rec("uniform", 100, 0, True, 1.0, 2.0),
    rec("uniform", 100, 1, False, 1.0, math.nan),
    rec("uniform", 1000, 0, True, 10.0, 1.5),
    rec("uniform", 1000, 1, True, 10.0, 3.0),
    rec("critical", 100, 0, True, 0.5, 1.0),
    rec("critical", 100, 1, True, 0.5, 4.0),
    rec("critical", 1000, 0, True, 2.0, 1.2),
    rec("critical", 1000, 1, True, 2.0, 3.0),
    rec("ompl-prm", 0.5, 0, True, 0.5, 1.1),
    rec("ompl-prm", 0.5, 1, False, 0.5),
    rec("ompl-prm", 1.0, 0, True, 1.0, 1.1),
    rec("ompl-prm", 1.0, 1, False, 1.0),
]


@pytest.fixture
def results() -> dict:
    return aggregate(RECORDS, problems=2)


# --- Wilson interval -----------------------------------------------------------------

def test_wilson_known_values() -> None:
    z2 = Z95**2
    assert Z95 == pytest.approx(1.959964, abs=1e-6)
    # 0/n: lo = 0, hi = z^2 / (n + z^2); n/n: lo = n / (n + z^2), hi = 1.
    assert wilson_interval(0, 10) == (0.0, pytest.approx(z2 / (10 + z2)))
    assert wilson_interval(10, 10) == (pytest.approx(10 / (10 + z2)), 1.0)
    # 5/10: centred on 1/2, half width z / (1 + z^2/n) * sqrt(1/(4n) + z^2/(4n^2)).
    half = Z95 / (1 + z2 / 10) * math.sqrt(0.25 / 10 + z2 / 400)
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == (pytest.approx(0.5 - half), pytest.approx(0.5 + half))
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)


def test_wilson_rejects_bad_counts() -> None:
    with pytest.raises(CprmInputError):
        wilson_interval(3, 2)
    with pytest.raises(CprmInputError):
        wilson_interval(0, 0)


# --- aggregate -----------------------------------------------------------------------

def test_aggregate_known_answer(results: dict) -> None:
    assert results["problems"] == 2
    assert list(results["methods"]) == ["uniform", "critical", "ompl-prm"]
    u100, u1000 = results["methods"]["uniform"]
    assert (u100["n"], u100["successes"], u100["runs"], u100["success_rate"]) == (100, 1, 2, 0.5)
    assert u100["success_ci95"] == list(wilson_interval(1, 2))
    assert (u100["mean_time_s"], u100["median_time_s"]) == (1.0, 1.0)
    assert u100["mean_cost"] == 2.0 and u100["mean_normalized_cost"] == 2.0
    assert u1000["mean_cost"] == pytest.approx(2.25)
    assert u1000["mean_normalized_cost"] == pytest.approx((1.5 / 1.0 + 3.0 / 3.0) / 2)
    c100, c1000 = results["methods"]["critical"]
    assert c100["mean_normalized_cost"] == pytest.approx((1.0 + 4.0 / 3.0) / 2)
    assert c1000["mean_normalized_cost"] == pytest.approx((1.2 + 1.0) / 2)
    assert [p["n"] for p in results["methods"]["ompl-prm"]] == [0.5, 1]


def test_aggregate_sorts_by_n_and_nulls_costs_without_successes() -> None:
    out = aggregate([rec("m", 50, 0, False, 2.0), rec("m", 10, 0, False, 1.0)], problems=1)
    points = out["methods"]["m"]
    assert [p["n"] for p in points] == [10, 50]
    assert all(p["mean_cost"] is None and p["mean_normalized_cost"] is None for p in points)
    assert points[0]["success_ci95"][0] == 0.0
    json.dumps(out, allow_nan=False)


@pytest.mark.parametrize(
    ("records", "problems", "message"),
    [
        ([], 2, "no run records"),
        (RECORDS + [rec("critical", 100, 1, True, 0.5, 4.0)], 2, "method 'critical', n=100, problem 1: duplicate"),
        (RECORDS[:-1], 2, "method 'ompl-prm', n=1: no run record for problem(s) 1 of 0..1"),
        (RECORDS + [rec("hybrid", 100, 0, False, 1.0), rec("hybrid", 100, 1, False, 1.0)], 3,
         "no run record for problem(s) 2 of 0..2"),
        (RECORDS + [rec("critical", 100, 2, True, 0.5, 4.0)], 2,
         "method 'critical', n=100: problem 2 must be an integer in 0..1"),
        ([rec("uniform", 100, 0, True, 1.0, math.inf)], 1, "method 'uniform', n=100, problem 0: a successful run needs"),
        ([rec("uniform", 100, 0, False, math.nan)], 1, "time_s nan must be a positive"),
        ([rec("uniform", 0, 0, False, 1.0)], 1, "sweep 0 must be a positive"),
        ([rec("", 10, 0, False, 1.0)], 1, "method must be a non-empty string"),
        (RECORDS, 0, "problems must be a positive integer"),
    ],
)
def test_aggregate_rejects_bad_records(records: list, problems: int, message: str) -> None:
    with pytest.raises(CprmInputError, match=re.escape(message)):
        aggregate(records, problems)


# --- time to success -----------------------------------------------------------------

SWEEP = [(0.1, 0.0), (1.0, 0.4), (10.0, 0.8), (100.0, 1.0)]


def test_time_to_success_interpolates_in_log_time() -> None:
    # Level 0.5 lies a quarter of the way from 0.4 to 0.8: 10 ** 0.25 between 1 s and 10 s.
    assert time_to_success(SWEEP, 0.5) == pytest.approx(10**0.25)
    assert time_to_success(SWEEP, 0.75) == pytest.approx(10**0.875)
    assert time_to_success(SWEEP, 0.9) == pytest.approx(10**1.5)
    assert time_to_success(SWEEP, 0.4) == 1.0  # reached exactly at a sweep point
    assert time_to_success(SWEEP, 1.0) == 100.0


def test_time_to_success_first_point_and_never() -> None:
    assert time_to_success([(0.3, 0.95), (3.0, 1.0)], 0.9) == 0.3
    assert time_to_success([(0.3, 0.5), (3.0, 0.89)], 0.9) is None
    assert time_to_success([], 0.5) is None


def test_time_to_success_uses_first_crossing() -> None:
    # The rate dips below the level after first reaching it: the first crossing counts.
    points = [(1.0, 0.6), (2.0, 0.4), (4.0, 0.9)]
    assert time_to_success(points, 0.5) == 1.0
    assert time_to_success(points, 0.7) == pytest.approx(2.0 * 2.0**0.6)


@pytest.mark.parametrize("bad", [[(0.0, 0.5)], [(1.0, 1.5)], [(math.nan, 0.5)]])
def test_time_to_success_rejects_bad_points(bad: list) -> None:
    with pytest.raises(CprmInputError, match="point 0"):
        time_to_success(bad, 0.5)


@pytest.mark.parametrize("level", [0.0, 1.5, math.nan])
def test_time_to_success_rejects_bad_level(level: float) -> None:
    with pytest.raises(CprmInputError, match="level"):
        time_to_success(SWEEP, level)


@settings(max_examples=200, deadline=None)
@given(
    times=st.lists(st.floats(1e-3, 1e3), min_size=1, max_size=8),
    rates=st.lists(st.floats(0.0, 1.0), min_size=8, max_size=8),
    levels=st.tuples(st.floats(1e-6, 1.0), st.floats(1e-6, 1.0)),
)
def test_time_to_success_bounded_and_monotone(times: list, rates: list, levels: tuple) -> None:
    points = list(zip(sorted(times), rates[: len(times)], strict=True))
    low, high = sorted(levels)
    t_low, t_high = time_to_success(points, low), time_to_success(points, high)
    for t in (t_low, t_high):
        if t is not None:
            assert min(times) <= t <= max(times)
    if t_high is not None:
        assert t_low is not None and t_low <= t_high
    if t_low is None:
        assert t_high is None and max(rate for _, rate in points) < low


# --- summary and table ---------------------------------------------------------------

def test_summary_speedups(results: dict) -> None:
    summary = summarize(results)
    validate_summary(summary)
    assert summary["uniform_missing"] is False
    uni = summary["time_to_success"]["uniform"]
    assert uni["0.5"] == 1.0
    assert uni["0.75"] == pytest.approx(10**0.5)
    assert uni["0.9"] == pytest.approx(10**0.8)
    assert summary["time_to_success"]["critical"] == {"0.5": 0.5, "0.75": 0.5, "0.9": 0.5}
    crit = summary["speedup_vs_uniform"]["critical"]
    assert crit["0.5"] == pytest.approx(2.0)
    assert crit["0.75"] == pytest.approx(2 * 10**0.5)
    assert crit["0.9"] == pytest.approx(2 * 10**0.8)
    assert summary["speedup_vs_uniform"]["uniform"] == {k: pytest.approx(1.0) for k in LEVEL_KEYS}
    assert summary["speedup_vs_uniform"]["ompl-prm"] == {"0.5": pytest.approx(2.0), "0.75": None, "0.9": None}


def test_summary_without_uniform() -> None:
    out = aggregate([rec("critical", 10, 0, True, 1.0, 1.0)], problems=1)
    summary = summarize(out)
    validate_summary(summary)
    assert summary["uniform_missing"] is True and summary["speedup_vs_uniform"] == {}
    assert "| critical | 1 | 1 | 1 | n/a | 100.0% | 1.000 | n/a | n/a |" in headline_table(out, summary)


def test_headline_table(results: dict) -> None:
    table = headline_table(results, summarize(results)).splitlines()
    assert len(table) == 2 + 3
    assert table[0].startswith("| method | time to 50% (s) |")
    assert table[2] == "| uniform | 1 | 3.16 | 6.31 | 1.00 | 100.0% | 1.250 | n/a | n/a |"
    assert table[3] == "| critical | 0.5 | 0.5 | 0.5 | 12.62 | 100.0% | 1.100 | n/a | n/a |"
    assert table[4] == "| ompl-prm | 0.5 | n/a | n/a | n/a | 50.0% | 1.100 | n/a | n/a |"


def test_coverage_bridging_and_phases_are_means_over_the_runs() -> None:
    recs = [RunRecord("critical", 20, 0, True, 1.0, 1.0, {"sample": 0.25, "predict": 0.5}, 1.0, 0.5),
            RunRecord("critical", 20, 1, False, 3.0, math.inf, {"sample": 0.75, "predict": 1.5}, 0.5, None)]
    point = aggregate(recs, problems=2)["methods"]["critical"][0]
    assert point["mean_phases_s"] == {"sample": 0.5, "predict": 1.0}
    assert point["coverage"] == 0.75 and point["bridging"] == 0.5  # unknown values are left out
    assert point["mean_time_s"] == 2.0  # over all runs, the failure included
    table = headline_table(aggregate(recs, 2), summarize(aggregate(recs, 2))).splitlines()
    assert table[2].endswith("| 0.75 | 0.50 |")


# --- schema checks -------------------------------------------------------------------

def _set(obj: dict, path: list, value) -> dict:
    out = copy.deepcopy(obj)
    target = out
    for key in path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return out


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (["methods", "uniform", 1, "success_rate"], 1.5,
         "results.json: methods.uniform[1].success_rate must be a number in [0, 1]"),
        (["methods", "uniform", 1, "success_rate"], 0.5, "methods.uniform[1].success_rate must equal successes / runs = 2/2"),
        (["methods", "uniform", 0, "success_rate"], "0.5", "methods.uniform[0].success_rate must be a number"),
        (["methods", "critical", 0, "runs"], 3, "methods.critical[0].runs must be an integer equal to problems (2)"),
        (["methods", "critical", 0, "successes"], True, "methods.critical[0].successes must be an integer"),
        (["methods", "critical", 0, "mean_time_s"], None, "methods.critical[0].mean_time_s must be a positive number"),
        (["methods", "critical", 1, "n"], 50, "methods.critical[1].n must be larger than the previous"),
        (["methods", "critical", 1, "success_ci95"], [0.5], "methods.critical[1].success_ci95 must be [lo, hi]"),
        (["methods", "critical", 1, "success_ci95"], [0.1, 0.9], "methods.critical[1].success_ci95 must be [lo, hi]"),
        (["methods", "critical", 1, "mean_normalized_cost"], 0.5, "methods.critical[1].mean_normalized_cost must be a >= 1"),
        (["methods", "critical", 1, "median_time_s"], _DELETE, "methods.critical[1].median_time_s is missing"),
        (["methods", "critical", 1, "speed"], 3, "methods.critical[1].speed is not a known field"),
        (["methods", "critical"], [], "methods.critical must be a non-empty list"),
        (["methods"], {}, "methods must be a non-empty object"),
        (["problems"], 2.0, "problems must be a positive integer"),
        (["problems"], _DELETE, "problems is missing"),
    ],
)
def test_validate_results_names_bad_field(results: dict, path: list, value, message: str) -> None:
    validate_results(results)
    with pytest.raises(CprmInputError, match=re.escape(message)):
        validate_results(_set(results, path, value))


def test_validate_results_null_costs_only_without_successes() -> None:
    out = aggregate([rec("m", 10, 0, False, 1.0)], problems=1)
    with pytest.raises(CprmInputError, match=r"methods.m\[0\].mean_cost must be null when there are no successes"):
        validate_results(_set(out, ["methods", "m", 0, "mean_cost"], 2.0))
    with pytest.raises(CprmInputError, match="top level must be a JSON object"):
        validate_results([1, 2])


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (["speedup_vs_uniform", "critical", "0.9"], 3.0, "summary.json: speedup_vs_uniform.critical.0.9 must equal"),
        (["speedup_vs_uniform", "ompl-prm", "0.9"], 1.0, "speedup_vs_uniform.ompl-prm.0.9 must equal"),
        (["time_to_success", "critical", "0.75"], -1.0, "time_to_success.critical.0.75 must be a positive number or null"),
        (["time_to_success", "critical", "0.5"], _DELETE, "time_to_success.critical.0.5 is missing"),
        (["uniform_missing"], True, "uniform_missing is true but time_to_success has 'uniform'"),
        (["speedup_vs_uniform", "critical"], _DELETE, "speedup_vs_uniform must have the same methods"),
        (["time_basis"], "median_time_s", "time_basis must be"),
    ],
)
def test_validate_summary_names_bad_field(results: dict, path: list, value, message: str) -> None:
    summary = summarize(results)
    with pytest.raises(CprmInputError, match=re.escape(message)):
        validate_summary(_set(summary, path, value))


# --- JSON round trip and run folders -------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(st.data())
def test_aggregate_round_trips_through_json(data: st.DataObject) -> None:
    problems = data.draw(st.integers(1, 4))
    sweeps = data.draw(st.lists(st.integers(1, 10_000), min_size=1, max_size=3, unique=True))
    methods = data.draw(st.lists(st.sampled_from(["uniform", "critical", "hybrid"]), min_size=1, max_size=3, unique=True))
    records = []
    for method in methods:
        for sweep in sweeps:
            for problem in range(problems):
                success = data.draw(st.booleans())
                time_s = data.draw(st.floats(1e-4, 1e3))
                cost = data.draw(st.floats(1e-3, 1e3)) if success else math.nan
                records.append(rec(method, sweep, problem, success, time_s, cost))
    results = json.loads(json.dumps(aggregate(records, problems), allow_nan=False))
    validate_results(results)
    summary = json.loads(json.dumps(summarize(results), allow_nan=False))
    validate_summary(summary)
    assert summary["uniform_missing"] == ("uniform" not in methods)


def _write_run(folder: Path, results: dict) -> None:
    folder.mkdir(exist_ok=True)
    (folder / "results.json").write_text(json.dumps(results))
    (folder / "summary.json").write_text(json.dumps(summarize(results)))


def test_load_run(tmp_path: Path, results: dict) -> None:
    _write_run(tmp_path / "run", results)
    loaded, summary = load_run(tmp_path / "run")
    assert loaded == results and summary == json.loads(json.dumps(summarize(results)))


def test_load_run_errors_name_the_file(tmp_path: Path, results: dict) -> None:
    with pytest.raises(CprmInputError, match="benchmark run folder does not exist"):
        load_run(tmp_path / "nope")
    run = tmp_path / "run"
    run.mkdir()
    with pytest.raises(CprmInputError, match=r"results\.json: file is missing"):
        load_run(run)
    (run / "results.json").write_text("{\"problems\": 2,")
    with pytest.raises(CprmInputError, match=r"results\.json: not valid JSON"):
        load_run(run)
    (run / "results.json").write_text(json.dumps(results).replace("1.25", "NaN", 1))
    with pytest.raises(CprmInputError, match=r"results\.json: not valid JSON \(NaN"):
        load_run(run)
    (run / "results.json").write_text(json.dumps(results))
    with pytest.raises(CprmInputError, match=r"summary\.json: file is missing"):
        load_run(run)
    (run / "summary.json").write_text("[]")
    with pytest.raises(CprmInputError, match=r"summary\.json: the top level must be a JSON object"):
        load_run(run)
    stale = {"problems": 2, "methods": {"uniform": results["methods"]["uniform"]}, "provenance": {}}
    (run / "summary.json").write_text(json.dumps(summarize(stale)))
    with pytest.raises(CprmInputError, match=r"summary\.json: time_to_success methods .* do not match"):
        load_run(run)
    bad = _set(results, ["methods", "uniform", 0, "success_rate"], 2)
    (run / "results.json").write_text(json.dumps(bad))
    with pytest.raises(CprmInputError, match=r"run/results\.json: methods\.uniform\[0\]\.success_rate"):
        load_run(run)


# --- figures -------------------------------------------------------------------------

def test_plots_write_pngs(tmp_path: Path, results: dict) -> None:
    paths = plot_benchmark(results, tmp_path / "figs")
    assert [p.name for p in paths] == ["success_vs_time.png", "cost_vs_time.png"]
    for path in paths:
        data = path.read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 1000
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["cost_vs_time.png", "success_vs_time.png"]


def test_plots_without_any_success(tmp_path: Path) -> None:
    out = aggregate([rec("uniform", 10, 0, False, 1.0), rec("uniform", 20, 0, False, 2.0)], problems=1)
    for path in plot_benchmark(out, tmp_path):
        assert path.read_bytes().startswith(PNG_SIGNATURE)


def test_plot_rejects_bad_results(tmp_path: Path, results: dict) -> None:
    with pytest.raises(CprmInputError, match="success_rate"):
        plot_benchmark(_set(results, ["methods", "uniform", 0, "success_rate"], -1), tmp_path)


def test_method_styles_follow_the_paper() -> None:
    assert method_style("critical")[0] == "tab:blue"
    assert method_style("uniform")[0] == "tab:red"
    assert method_style("critical-local")[0] == "tab:orange"
    colors = {method_style(m)[0] for m in ["critical", "uniform", "critical-local", "hybrid", "critical-exact",
                                           "ompl-prm", "ompl-prmstar"]}
    assert len(colors) == 7
