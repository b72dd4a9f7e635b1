"""``cprm bench-merge``: runs split across folders aggregate as one benchmark."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from cli_runner import run
from cprm.bench.merge import merge_runs
from cprm.bench.stats import load_run

PROBLEMS = ["world 0", "world 1"]


def write_runs(folder: Path, methods: list[str], runs: list[dict], problems: list[str] = PROBLEMS) -> Path:
    folder.mkdir(parents=True)
    (folder / "runs.json").write_text(json.dumps({"problems": problems, "methods": methods, "runs": runs}))
    return folder


def one(method: str, n: int, problem: int, time_s: float, cost: float | None) -> dict:
    return {"method": method, "n": n, "problem": problem, "success": cost is not None, "time_s": time_s,
            "cost": cost, "timings": {"connect": time_s / 2, "total": time_s}, "coverage": None, "bridging": 0.5}


@pytest.fixture
def split(tmp_path: Path) -> list[Path]:
    """Uniform in one folder, critical in another. Best costs: problem 0 -> 2.0 (critical),
    problem 1 -> 3.0 (uniform)."""
    a = write_runs(tmp_path / "a", ["uniform"], [one("uniform", 100, 0, 1.0, None), one("uniform", 100, 1, 1.0, 3.0),
                                                  one("uniform", 200, 0, 4.0, 4.0), one("uniform", 200, 1, 4.0, 3.0)])
    b = write_runs(tmp_path / "b", ["critical"], [one("critical", 50, 0, 0.5, 2.0), one("critical", 50, 1, 0.5, 6.0)])
    return [a, b]


def test_merged_costs_are_normalized_by_the_best_of_every_folder(split: list[Path]) -> None:
    results, summary = merge_runs(split)
    uniform, critical = results["methods"]["uniform"], results["methods"]["critical"]
    assert [p["success_rate"] for p in uniform] == [0.5, 1.0]
    assert uniform[1]["mean_normalized_cost"] == pytest.approx((4.0 / 2.0 + 3.0 / 3.0) / 2)  # 2.0 is critical's
    assert critical[0]["mean_normalized_cost"] == pytest.approx((1.0 + 6.0 / 3.0) / 2)
    assert critical[0]["mean_phases_s"] == {"connect": 0.25}
    # critical is at 100% at 0.5 s; uniform passes 90% at 4^0.8 s (50% at 1 s, 100% at 4 s,
    # linear in log time): the speedup comes from one summary
    assert summary["speedup_vs_uniform"]["critical"]["0.9"] == pytest.approx(4**0.8 / 0.5)
    assert [s["folder"] for s in results["provenance"]["merged_from"]] == [str(p) for p in split]


def test_bench_merge_writes_a_loadable_benchmark(split: list[Path], tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(["bench-merge", *split, "--out", tmp_path / "merged"], capsys)
    assert code == 0, err
    results, summary = load_run(tmp_path / "merged")
    assert list(results["methods"]) == ["uniform", "critical"]
    assert "| critical |" in out and (tmp_path / "merged" / "success_vs_time.png").is_file()
    assert math.isclose(summary["time_to_success"]["uniform"]["0.9"], 4**0.8)


def test_a_folder_spec_takes_only_the_methods_it_names(split: list[Path], tmp_path: Path) -> None:
    both = write_runs(tmp_path / "both", ["uniform", "hybrid"], [one("uniform", 100, 0, 9.0, 9.0),
                                                                one("hybrid", 100, 0, 1.0, 1.0),
                                                                one("hybrid", 100, 1, 1.0, 1.5)])
    results, _ = merge_runs([*split, f"{both}:hybrid"])
    assert list(results["methods"]) == ["uniform", "critical", "hybrid"]
    assert results["methods"]["uniform"][0]["mean_time_s"] == 1.0  # the first folder's uniform, not 9 s
    assert results["methods"]["hybrid"][0]["mean_normalized_cost"] == 1.0  # the best on both problems


def test_bench_merge_refuses_other_problems_a_method_twice_and_one_folder(
        split: list[Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    other = write_runs(tmp_path / "c", ["hybrid"], [one("hybrid", 100, 0, 1.0, 2.0)], problems=["world 9", "world 1"])
    code, _, err = run(["bench-merge", *split, other, "--out", tmp_path / "m1"], capsys)
    assert code != 0 and "its problems differ" in err and str(other) in err and len(err.strip().splitlines()) == 1
    again = write_runs(tmp_path / "d", ["uniform"], [one("uniform", 100, 0, 1.0, 2.0)])
    code, _, err = run(["bench-merge", *split, again, "--out", tmp_path / "m2"], capsys)
    assert code != 0 and "method 'uniform' is in both" in err
    code, _, err = run(["bench-merge", *split, f"{again}:hybrid", "--out", tmp_path / "m2"], capsys)
    assert code != 0 and "method 'hybrid' was not run there" in err
    code, _, err = run(["bench-merge", split[0], "--out", tmp_path / "m3"], capsys)
    assert code != 0 and "at least two" in err
    broken = tmp_path / "e"
    broken.mkdir()
    (broken / "runs.json").write_text(json.dumps({"problems": PROBLEMS, "methods": ["x"], "runs": [{"method": "x"}]}))
    code, _, err = run(["bench-merge", split[0], broken, "--out", tmp_path / "m4"], capsys)
    assert code != 0 and "runs[0] is not a benchmark run record" in err
    assert not (tmp_path / "m1").exists() and not (tmp_path / "m4").exists()
