"""Success curves of the floor bench: time to a rate, bootstrap intervals of time
ratios, the problems that cap every curve, and costs on the problems both solve."""

from __future__ import annotations

import json
import math
from dataclasses import asdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.bench.curves import bootstrap_ratios, budgets, hard_problems, interval_lines, paired_cost_lines, time_to
from cprm.bench.floors import confidence_lines


def run(method: str, n: int, seed: int, build_s: float, solved: list[bool], query_s: float = 0.0) -> dict:
    return {"method": method, "n": n, "seed": seed, "build_s": build_s,
            "problems": [{"success": s, "query_s": query_s, "cost": 1.0 if s else None} for s in solved]}


def test_time_to_interpolates_on_log_time():
    assert time_to(0.5, [(10.0, 0.8), (1.0, 0.2)]) == pytest.approx(math.sqrt(10.0))
    assert time_to(0.1, [(1.0, 0.2), (10.0, 0.8)]) == 1.0  # reached at the first budget
    assert time_to(0.9, [(1.0, 0.2), (10.0, 0.8)]) is None  # never reached
    assert time_to(0.5, [(1.0, 0.6), (2.0, 0.4), (4.0, 0.9)]) == 1.0


def test_budgets_group_runs_by_n_with_seeds_in_order():
    runs = [run("a", 200, 1, 4.0, [True, False]), run("a", 100, 0, 1.0, [False, False]),
            run("a", 200, 0, 2.0, [True, True]), run("b", 100, 0, 9.0, [True, True])]
    grid = budgets(runs, "a")
    assert [b.n for b in grid] == [100, 200]
    np.testing.assert_array_equal(grid[1].success, [[True, True], [True, False]])
    np.testing.assert_array_equal(grid[1].build_s, [2.0, 4.0])


def test_runs_that_do_not_vary_give_a_point_interval():
    # the method solves everything at 1 s; the base nothing at 2 s and everything at 4 s
    runs = [run("m", 100, s, 1.0, [True] * 5) for s in (0, 1)]
    runs += [run("b", 100, s, 2.0, [False] * 5) for s in (0, 1)] + [run("b", 200, s, 4.0, [True] * 5) for s in (0, 1)]
    (iv,) = bootstrap_ratios(runs, [("m", "b")], [0.9], rounds=200)
    expected = 2 ** 1.9 / 1.0  # 90% of the way from 2 s to 4 s in log time
    assert iv.low == pytest.approx(expected) and iv.high == pytest.approx(expected)
    assert iv.sooner == 1.0 and iv.rounds == 200 and iv.neither == 0


def test_a_rate_only_one_method_reaches_counts_as_infinite_or_zero():
    runs = [run("m", 100, 0, 1.0, [True] * 4), run("b", 100, 0, 1.0, [False] * 4), run("c", 100, 0, 1.0, [False] * 4)]
    ivs = bootstrap_ratios(runs, [("m", "b")], [0.5], rounds=50)
    assert len(ivs) == 1 and ivs[0].low == math.inf and ivs[0].sooner == 1.0
    (slow,) = bootstrap_ratios(runs, [("b", "m")], [0.5], rounds=50)
    assert slow.high == 0.0 and slow.sooner == 0.0
    (none,) = bootstrap_ratios(runs, [("c", "b")], [0.5], rounds=50)
    assert none.rounds == 0 and none.neither == 50 and math.isnan(none.median)
    assert "neither reached" in interval_lines([none], 50)[-1]


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 3), st.integers(2, 12))
def test_intervals_are_ordered_repeatable_and_count_every_resample(seed, seeds, problems):
    rng = np.random.default_rng(seed)
    runs = [run(m, n, s, float(rng.uniform(0.5, 2.0) * n / 100), list(rng.random(problems) < p))
            for m, p in (("m", 0.8), ("b", 0.6)) for n in (100, 200, 400) for s in range(seeds)]
    ivs = bootstrap_ratios(runs, [("m", "b")], [0.5, 0.9], rounds=100, seed=3)
    assert ivs == bootstrap_ratios(runs, [("m", "b")], [0.5, 0.9], rounds=100, seed=3)
    for iv in ivs:
        assert iv.rounds + iv.neither == 100
        if iv.rounds:
            assert iv.low <= iv.median <= iv.high and 0.0 <= iv.sooner <= 1.0


def test_runs_answering_different_problem_counts_are_refused():
    with pytest.raises(ValueError, match="different numbers of problems"):
        bootstrap_ratios([run("m", 100, 0, 1.0, [True]), run("b", 100, 0, 1.0, [True, True])], [("m", "b")], [0.5])


def test_hard_problems_are_those_no_method_solves_half_the_time_at_its_largest_budget():
    runs = [run("a", 100, 0, 1.0, [False, False, False]),  # a smaller budget does not count
            run("a", 200, 0, 1.0, [True, False, False]), run("a", 200, 1, 1.0, [True, True, False]),
            run("b", 100, 0, 1.0, [False, True, False])]
    assert hard_problems(runs, ["a", "b"]) == [2]
    assert hard_problems(runs, ["a"]) == [2]  # problem 1: solved in half of a's runs
    assert hard_problems(runs, ["b"]) == [0, 2]


def test_the_report_section_holds_json_numbers_only():
    runs = [run("critical-prm-rl", 100, 0, 1.0, [True, True, True, False]), run("prm-rl", 100, 0, 1.0, [False] * 4),
            run("prm-rl", 200, 0, 2.0, [False] * 4)]
    summary: dict = {}
    lines = confidence_lines(runs, ["prm-rl", "critical-prm-rl"], 100, summary)
    assert any(line.startswith("| critical-prm-rl | prm-rl | ∞ [∞, ∞], sooner 100%") for line in lines)
    assert summary["hard_problems"] == [3] and lines[-1].endswith(": 3 (1 of 4).")
    assert summary["intervals"][0]["low"] is None  # infinite: the base never reached 75%
    json.dumps(summary, allow_nan=False)
    assert confidence_lines(runs, ["prm-rl", "critical-prm-rl"], 0, {}) == ["", lines[-1]]  # no resamples


def test_interval_table_rows_follow_the_levels():
    runs = [run("m", 100, 0, 1.0, [True] * 4), run("b", 100, 0, 2.0, [True] * 4)]
    ivs = bootstrap_ratios(runs, [("m", "b")], [0.9, 0.5], rounds=20)
    table = interval_lines(ivs, 20)
    assert "| method | vs | time to 50% | time to 90% |" in table
    assert table[-1] == "| m | b | 2.0x [2.0x, 2.0x], sooner 100% | 2.0x [2.0x, 2.0x], sooner 100% |"
    assert asdict(ivs[0])["confidence"] == 0.95


def test_the_sl_ablation_is_timed_against_critical_prm_rl_too():
    runs = [run(m, 100, 0, t, [True] * 4) for m, t in (("prm-rl", 8.0), ("critical-prm-rl", 1.0),
                                                       ("critical-prm-rl-sl", 2.0))]
    lines = confidence_lines(runs, ["prm-rl", "critical-prm-rl", "critical-prm-rl-sl"], 20, {})
    costs = lines.index("Path cost on the problems both methods solve (same problem, budget and roadmap seed):")
    rows = [line.split(" | ")[:2] for line in lines[:costs] if line.startswith("| critical")]
    assert [line.split(" | ")[:2] for line in lines[costs:] if line.startswith("| critical")] == rows  # the same pairs
    assert rows == [["| critical-prm-rl", "prm-rl"], ["| critical-prm-rl-sl", "prm-rl"],
                    ["| critical-prm-rl-sl", "critical-prm-rl"]]
    assert any(line.startswith("| critical-prm-rl-sl | critical-prm-rl | 0.5x [0.5x, 0.5x], sooner 0%")
               for line in lines)


def costed(method: str, n: int, seed: int, costs: list[float | None]) -> dict:
    return {"method": method, "n": n, "seed": seed,
            "problems": [{"success": c is not None, "cost": c} for c in costs]}


def test_path_costs_are_compared_only_where_both_methods_solve_the_same_problem():
    """A problem one method alone solves (here a long one, 40 m) stays out of both
    means, and a budget or seed only one method ran is not compared."""
    runs = [costed("critical-prm-rl", 100, 0, [10.0, 12.0, None, 30.0]), costed("prm-rl", 100, 0, [20.0, 12.0, 40.0, None]),
            costed("critical-prm-rl", 100, 1, [8.0, None, None, None]), costed("prm-rl", 100, 1, [16.0, 5.0, 5.0, 5.0]),
            costed("critical-prm-rl", 200, 0, [1.0, 1.0, 1.0, 1.0]), costed("prm-rl", 300, 0, [1.0, 1.0, 1.0, 1.0]),
            costed("critical-prm-rl", 100, 2, [1.0, 1.0, 1.0, 1.0])]
    lines = paired_cost_lines(runs, [("critical-prm-rl", "prm-rl")])
    rows = [line for line in lines if line.startswith("| critical-prm-rl |")]
    # pairs (10, 20), (12, 12), (8, 16): means 10.0 and 16.0, ratios 0.5, 1, 0.5
    assert rows == ["| critical-prm-rl | prm-rl | 100 | 3 | 10.0 | 16.0 | 0.500 |"]
    assert paired_cost_lines(runs, [("critical-prm-rl", "prm-rl-range")]) == []
