"""The floor-plan bench: its interpolation, its problems, and a tiny run end to end."""

from __future__ import annotations

import argparse
import json
import math
import re
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from cprm.bench.floors import (
    FloorBenchConfig,
    confidence_lines,
    integers,
    make_planner,
    problems,
    rates,
    report_file,
    run_floor_bench,
    run_script,
    summarise,
)
from cprm.errors import CprmInputError
from cprm.learning.model import CriticalityModel
from cprm.learning.preset import Preset


def test_report_files_keep_a_dotted_name():
    assert report_file("out/sep1.5", ".json").as_posix() == "out/sep1.5.json"
    assert report_file("out/bench.json", ".png").as_posix() == "out/bench.png"
    assert report_file("out/bench", ".txt").as_posix() == "out/bench.txt"
    assert report_file("out/bench.txt", "").as_posix() == "out/bench"


def test_problems_are_far_apart_and_repeatable():
    a = problems(2000, 20, 8.0)
    assert a.shape == (20, 2, 2)
    assert np.all(np.linalg.norm(a[:, 0] - a[:, 1], axis=1) >= 8.0)
    np.testing.assert_array_equal(a, problems(2000, 20, 8.0))
    with pytest.raises(CprmInputError, match="too few start/goal pairs"):
        problems(2000, 5, 500.0)


def test_a_larger_floor_spreads_its_problems_over_its_whole_side():
    small, large = problems(2000, 50, 8.0), problems(2000, 50, 8.0, size=50.0)
    assert small.max() < 25.0 and large.max() <= 50.0 and large.max() > 30.0
    separation = np.linalg.norm(large[:, 0] - large[:, 1], axis=1)
    assert separation.min() >= 8.0 and separation.mean() > np.linalg.norm(small[:, 0] - small[:, 1], axis=1).mean()


def test_bad_config_is_refused():
    with pytest.raises(CprmInputError, match="unknown method 'rrt'"):
        FloorBenchConfig(methods=("rrt",))
    for field, bad in (("bootstrap", -1), ("problems", None), ("problems", 2.5), ("executions", "3"),
                       ("workers", 0), ("floor_size", 0.0), ("floor_size", "50"), ("ns", ()),
                       ("methods", ("prm-rl", "prm-rl")), ("methods", ())):
        with pytest.raises(CprmInputError, match=rf"^{field} must") as info:
            FloorBenchConfig(**{field: bad})
        assert info.value.field == field
    with pytest.raises(CprmInputError, match="method critical-prm-rl needs a criticality model"):
        make_planner("critical-prm-rl", None, None, None, 100, 0)


def test_a_tiny_comparison_runs_end_to_end(tmp_path):
    preset = Preset.from_dict({"name": "floor-tiny", "family": "office",
                               "features": {"kind": "local", "dim": 2, "cell_size": 0.2, "patch": 10},
                               "network": {"type": "mlp", "hidden": [8]}, "planner": {"lam": 2.0}})
    model = str(CriticalityModel.untrained(preset).save(tmp_path / "tiny.pt"))
    cfg = FloorBenchConfig(problems=2, ns=(40,), methods=("prm-rl", "critical-prm-rl"), model=model,
                           executions=1, min_distance=3.0)
    text = run_floor_bench(cfg, tmp_path / "bench")
    data = json.loads((tmp_path / "bench.json").read_text())
    assert {r["method"] for r in data["table"]} == {"prm-rl", "critical-prm-rl"}
    crit = next(r for r in data["runs"] if r["method"] == "critical-prm-rl")
    assert crit["critical"] == round(2.0 * math.log(40)) and len(crit["problems"]) == 2
    assert "| critical-prm-rl | 40 |" in text and (tmp_path / "bench.png").stat().st_size > 0


def test_resume_reuses_matching_runs_and_adds_uniform_budgets(tmp_path):
    cfg = FloorBenchConfig(problems=2, ns=(30,), methods=("prm-rl",), executions=0, min_distance=3.0)
    run_floor_bench(cfg, tmp_path / "b")
    first = json.loads((tmp_path / "b.json").read_text())["runs"][0]
    more = FloorBenchConfig(problems=2, ns=(30,), methods=("prm-rl",), executions=0, min_distance=3.0, uniform_ns=(40,))
    text = run_floor_bench(more, tmp_path / "b", resume=True)
    runs = json.loads((tmp_path / "b.json").read_text())["runs"]
    assert [r["n"] for r in runs] == [30, 40] and runs[0] == first
    assert "1 runs reused from the previous report" in text
    # another floor's report is not reused
    other = FloorBenchConfig(floor_seed=2001, problems=2, ns=(30,), methods=("prm-rl",), executions=0, min_distance=3.0)
    assert "reused" not in run_floor_bench(other, tmp_path / "b", resume=True)
    # nor another size of the same floor; a report from before floor_size was a field ran 25 m
    base = dict(problems=2, ns=(30,), methods=("prm-rl",), executions=0, min_distance=3.0)
    run_floor_bench(FloorBenchConfig(**base), tmp_path / "s")
    legacy = json.loads((tmp_path / "s.json").read_text())
    del legacy["config"]["floor_size"]
    (tmp_path / "legacy.json").write_text(json.dumps(legacy))
    assert "1 runs reused" in run_floor_bench(FloorBenchConfig(**base), tmp_path / "t", reuse=(tmp_path / "legacy.json",))
    with pytest.raises(CprmInputError, match="its floor_size is 25.0, this run's 30.0"):
        run_floor_bench(FloorBenchConfig(**base, floor_size=30.0), tmp_path / "u", reuse=(tmp_path / "legacy.json",))


def test_runs_of_other_reports_are_reused_into_a_new_one(tmp_path):
    cfg = FloorBenchConfig(problems=2, ns=(30,), methods=("prm-rl",), executions=0, min_distance=3.0)
    run_floor_bench(cfg, tmp_path / "a")
    first = json.loads((tmp_path / "a.json").read_text())["runs"][0]
    more = FloorBenchConfig(problems=2, ns=(30,), seeds=(0, 1), methods=("prm-rl",), executions=0, min_distance=3.0)
    text = run_floor_bench(more, tmp_path / "c", reuse=(tmp_path / "a.json",))
    runs = json.loads((tmp_path / "c.json").read_text())["runs"]
    assert [r["seed"] for r in runs] == [0, 1] and runs[0] == first and runs[1] != first
    assert "1 runs reused from a" in text
    with pytest.raises(CprmInputError, match="no such report to reuse runs from"):
        run_floor_bench(more, tmp_path / "c", reuse=(tmp_path / "missing.json",))


def test_a_report_of_another_model_lambda_or_separation_lends_only_its_uniform_runs(tmp_path):
    """Uniform runs do not depend on the model, λ or the critical states' spacing, so
    they are reused across all three; the learned runs are not (and λ sets the critical
    count). A report from before ``separation`` was a field ran plain draws."""
    preset = Preset.from_dict({"name": "floor-tiny", "family": "office",
                               "features": {"kind": "local", "dim": 2, "cell_size": 0.2, "patch": 10},
                               "network": {"type": "mlp", "hidden": [8]}, "planner": {"lam": 2.0}})
    tiny = str(CriticalityModel.untrained(preset, seed=0).save(tmp_path / "tiny.pt"))
    other = str(CriticalityModel.untrained(preset, seed=1).save(tmp_path / "other.pt"))
    base = dict(problems=2, ns=(40,), methods=("prm-rl", "critical-prm-rl"), executions=0, min_distance=3.0)
    run_floor_bench(FloorBenchConfig(**base, model=tiny), tmp_path / "a")
    first = {r["method"]: r for r in json.loads((tmp_path / "a.json").read_text())["runs"]}
    for name, cfg in (("lam", FloorBenchConfig(**base, model=tiny, lam=3.0)),
                      ("model", FloorBenchConfig(**base, model=other)),
                      ("spaced", FloorBenchConfig(**base, model=tiny, separation=1.0))):
        text = run_floor_bench(cfg, tmp_path / name, reuse=(tmp_path / "a.json",))
        runs = {r["method"]: r for r in json.loads((tmp_path / f"{name}.json").read_text())["runs"]}
        assert "1 runs reused from a" in text and runs["prm-rl"] == first["prm-rl"]
        assert runs["critical-prm-rl"] != first["critical-prm-rl"]
    assert runs["critical-prm-rl"]["critical"] == first["critical-prm-rl"]["critical"] == round(2.0 * math.log(40))
    lam_run = json.loads((tmp_path / "lam.json").read_text())["runs"][1]
    assert lam_run["critical"] == round(3.0 * math.log(40))
    assert "2 runs reused" in run_floor_bench(FloorBenchConfig(**base, model=tiny, lam=3.0), tmp_path / "lam",
                                               resume=True)
    with pytest.raises(CprmInputError, match="lam"):
        FloorBenchConfig(lam=0.0)
    with pytest.raises(CprmInputError, match="separation"):
        FloorBenchConfig(separation=-0.5)
    plain = FloorBenchConfig(**base, model=tiny, separation=0.0)
    run_floor_bench(plain, tmp_path / "a0")
    legacy = json.loads((tmp_path / "a0.json").read_text())
    del legacy["config"]["separation"]
    (tmp_path / "legacy.json").write_text(json.dumps(legacy))
    assert "2 runs reused" in run_floor_bench(FloorBenchConfig(**base, model=tiny, separation=0.0), tmp_path / "plain",
                                               reuse=(tmp_path / "legacy.json",))
    assert "1 runs reused" in run_floor_bench(FloorBenchConfig(**base, model=tiny), tmp_path / "spaced2",
                                               reuse=(tmp_path / "legacy.json",))


def fake_run(method: str, n: int, build_s: float, solved: int) -> dict:
    probs = [{"success": k < solved, "cost": 10.0 if k < solved else None, "query_s": 0.0, "executed": None}
             for k in range(10)]
    return {"method": method, "n": n, "seed": 0, "build_s": build_s, "link_radius": 5.0, "critical": 0,
            "predict_s": 0.0, "problems": probs}


def test_learned_methods_are_timed_against_both_uniform_baselines() -> None:
    runs = [fake_run("prm-rl", 100, 10.0, 4), fake_run("prm-rl", 200, 100.0, 8),
            fake_run("prm-rl-range", 100, 20.0, 6), fake_run("prm-rl-range", 200, 40.0, 7),
            fake_run("critical-prm-rl", 100, 5.0, 9)]
    lines, summary = summarise(runs, ["prm-rl", "prm-rl-range", "critical-prm-rl"])
    row = next(line for line in lines if line.startswith("| critical-prm-rl | 5.0 s"))
    # 50%: prm-rl at 10^(1 + 1/4) s, prm-rl-range at 20 s; 75%: prm-rl at 10^(1 + 7/8) s, never prm-rl-range
    assert f"({10 ** 1.25 / 5:.1f}x sooner than prm-rl, 4.0x sooner than prm-rl-range)" in row
    assert f"({10 ** 1.875 / 5:.1f}x sooner than prm-rl, prm-rl-range: not reached)" in row
    assert summary["time_to"]["prm-rl-range"]["0.90"] is None
    assert next(line for line in lines if line.startswith("| prm-rl-range | 20.0 s |")).endswith("not reached |")


def test_ratios_do_not_depend_on_method_order_and_say_later_when_slower() -> None:
    runs = [fake_run("critical-prm-rl", 100, 50.0, 9), fake_run("prm-rl", 100, 10.0, 9)]
    lines, _ = summarise(runs, ["critical-prm-rl", "prm-rl"])  # the learned method listed first
    assert any(line.startswith("| critical-prm-rl | 50.0 s (5.0x later than prm-rl)") for line in lines)


def test_reports_give_times_to_the_chosen_levels() -> None:
    """A map whose curves end below 50% is compared at lower rates: at 30%, prm-rl
    (3 then 4 of 10) is there at its first budget and critical-prm-rl (2 then 6) a quarter
    of the way, in log time, from 10 s to 100 s."""
    runs = [fake_run("prm-rl", 100, 10.0, 3), fake_run("prm-rl", 200, 100.0, 4),
            fake_run("critical-prm-rl", 100, 10.0, 2), fake_run("critical-prm-rl", 200, 100.0, 6)]
    lines, summary = summarise(runs, ["prm-rl", "critical-prm-rl"], levels=(0.3, 0.5))
    assert "| method | time to 30% | time to 50% |" in lines
    assert summary["time_to"]["critical-prm-rl"] == {"0.30": pytest.approx(10 ** 1.25), "0.50": pytest.approx(10 ** 1.75)}
    assert summary["time_to"]["prm-rl"] == {"0.30": 10.0, "0.50": None}
    assert (f"| critical-prm-rl | {10 ** 1.25:.1f} s ({10 ** 1.25 / 10:.1f}x later than prm-rl) | "
            f"{10 ** 1.75:.1f} s (prm-rl: not reached) |") in lines
    assert "| method | vs | time to 30% |" in confidence_lines(runs, ["prm-rl", "critical-prm-rl"], 50, {}, (0.3,))
    assert rates("0.3,0.4") == (0.3, 0.4)
    with pytest.raises(ValueError):
        rates("0.3,x")
    for bad in ((), (0.0,), (0.5, 1.5)):
        with pytest.raises(CprmInputError, match="levels must be distinct success rates in"):
            FloorBenchConfig(levels=bad)
    with pytest.raises(CprmInputError, match="interval_levels must be"):
        FloorBenchConfig(interval_levels=(-0.1,))


def test_budgets_for_a_method_not_run_are_refused() -> None:
    with pytest.raises(CprmInputError, match="range_ns gives budgets to prm-rl-range, which is not among the methods"):
        FloorBenchConfig(range_ns=(500,))
    assert FloorBenchConfig(methods=("prm-rl", "critical-prm-rl-sl")).models == ("office-prmrl-sl",)
    assert FloorBenchConfig(methods=("prm-rl", "prm-rl-range")).models == ()


def test_resume_refuses_runs_of_other_weights(tmp_path) -> None:
    cfg = FloorBenchConfig(problems=2, ns=(30,), methods=("prm-rl",), executions=0, min_distance=3.0)
    run_floor_bench(cfg, tmp_path / "b")
    report = json.loads((tmp_path / "b.json").read_text())
    assert report["digests"] == cfg.digests() and "office-ppo" in report["digests"]
    report["digests"]["office-ppo"] = "0" * 64  # as if the policy had been retrained since
    (tmp_path / "b.json").write_text(json.dumps(report))
    assert "reused" not in run_floor_bench(cfg, tmp_path / "b", resume=True)


def test_budgets_seeds_and_levels_that_would_mislead_are_refused() -> None:
    """A repeated seed would count one roadmap twice (narrower intervals); levels equal in
    whole percent would share one report column; a bad budget or seed would fail only
    after the runs before it."""
    for field, bad in (("seeds", (0, 0)), ("seeds", (-1,)), ("seeds", (0.5,)), ("ns", (0,)), ("uniform_ns", (-5,)),
                       ("levels", (0.3, 0.3)), ("levels", (0.301, 0.304)), ("levels", (0.29, 0.295)), ("levels", (True,)),
                       ("levels", (float("nan"),)), ("levels", 0.5)):
        with pytest.raises(CprmInputError, match=rf"^{field} must be") as info:
            FloorBenchConfig(**{field: bad})
        assert info.value.field == field
    assert FloorBenchConfig(seeds=[2, 0], ns=[100]).seeds == (2, 0)  # lists are taken as tuples
    assert integers("100,200") == (100, 200) and integers("") == ()
    with pytest.raises(ValueError):
        integers("1,,2")


def test_bench_scripts_turn_bad_input_into_one_line_naming_the_flag(capsys) -> None:
    def job(_: argparse.Namespace) -> None:
        FloorBenchConfig(levels=(1.5,))

    parser = argparse.ArgumentParser(prog="bench")
    parser.add_argument("--levels")
    with pytest.raises(SystemExit) as info:
        run_script(parser, job, [])
    assert info.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1].startswith("bench: error: --levels must be distinct success rates")


def fake_report(cfg: FloorBenchConfig, runs: list) -> dict:
    return {"config": asdict(cfg), "digests": cfg.digests(), "runs": runs}


def test_a_report_to_reuse_that_is_broken_or_lends_nothing_is_refused_before_any_run(tmp_path) -> None:
    cfg = FloorBenchConfig(problems=10, ns=(100,), methods=("prm-rl",), executions=0)
    good = fake_run("prm-rl", 100, 1.0, 5)
    cases = {"truncated.json": '{"config": {', "list.json": "[1, 2]",
             "no-build.json": json.dumps(fake_report(cfg, [{k: v for k, v in good.items() if k != "build_s"}])),
             "short.json": json.dumps(fake_report(cfg, [{**good, "problems": good["problems"][:3]}])),
             "other-map.json": json.dumps(fake_report(FloorBenchConfig(problems=10, ns=(100,), methods=("prm-rl",),
                                                                       executions=0, map="nav2_depot"), [good])),
             "other-n.json": json.dumps(fake_report(cfg, [{**good, "n": 999}])),
             "other-method.json": json.dumps(fake_report(cfg, [{**good, "method": "prm-rl-range"}])),
             "bad-method.json": json.dumps(fake_report(cfg, [{**good, "method": 5}])),
             "bad-config.json": json.dumps({**fake_report(cfg, [good]), "config": None})}
    expect = {"truncated.json": "not a floor-bench report", "list.json": "not a floor-bench report (no list of runs)",
              "no-build.json": "run 0 lacks build_s", "short.json": "answers 3 problems, not 10",
              "other-map.json": "lends no runs to this report (its map is 'nav2_depot', this run's None)",
              "other-n.json": "lends no runs to this report (none of its runs matches",
              "other-method.json": "; it holds runs of prm-rl-range, which this run's methods leave out)",
              "bad-method.json": "run 0 needs a method name and integer n and seed, got 5, 100, 0",
              "bad-config.json": "not a floor-bench report (config is not a table)"}
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(CprmInputError, match="^" + re.escape(f"{tmp_path / name}: ")) as info:
            run_floor_bench(cfg, tmp_path / "out", reuse=(tmp_path / name,))
        assert expect[name] in str(info.value) and info.value.field == "reuse"
    with pytest.raises(CprmInputError, match="not a floor-bench report"):
        run_floor_bench(cfg, tmp_path / "out", reuse=(tmp_path,))  # a folder
    assert not (tmp_path / "out.json").exists()


def test_runs_are_saved_as_they_end_so_a_crash_loses_none(tmp_path, monkeypatch) -> None:
    import cprm.bench.floors as floors

    calls = []

    def crash_on_second(method: str, n: int, seed: int, args: dict) -> dict:
        calls.append((method, n, seed))
        if len(calls) == 2:
            raise RuntimeError("the machine went away")
        return {**fake_run(method, n, 1.0, 5), "seed": seed}

    monkeypatch.setattr(floors, "run_one", crash_on_second)
    cfg = FloorBenchConfig(problems=10, ns=(100,), seeds=(0, 1), methods=("prm-rl",), executions=0, bootstrap=0)
    with pytest.raises(RuntimeError):
        run_floor_bench(cfg, tmp_path / "b")
    saved = json.loads((tmp_path / "b.json").read_text())["runs"]
    assert [(r["method"], r["n"], r["seed"]) for r in saved] == [("prm-rl", 100, 0)]
    calls.clear()
    text = run_floor_bench(cfg, tmp_path / "b", resume=True)
    assert calls == [("prm-rl", 100, 1)] and "1 runs reused from the previous report" in text


def _fail_seed_one(method: str, n: int, seed: int, args: dict) -> dict:
    """A run that fails for seed 1 and otherwise ends after a pause, leaving a mark in
    ``$CPRM_TEST_MARKS`` (module level, so that a spawned worker can import it)."""
    import os
    import time

    if seed == 1:
        raise RuntimeError("the machine went away")
    time.sleep(0.3)
    Path(os.environ["CPRM_TEST_MARKS"], str(seed)).touch()
    return {**fake_run(method, n, 1.0, 10), "seed": seed}


def test_a_failed_run_among_parallel_ones_keeps_the_others_that_ended(tmp_path, monkeypatch) -> None:
    """With two workers, every run that ends (the one under way beside the failed one,
    and any the pool had already queued) is saved, and the error reaches the caller."""
    import cprm.bench.floors as floors

    marks = tmp_path / "marks"
    marks.mkdir()
    monkeypatch.setenv("CPRM_TEST_MARKS", str(marks))
    monkeypatch.setattr(floors, "run_one", _fail_seed_one)
    cfg = FloorBenchConfig(problems=10, ns=(100,), seeds=(0, 1, 2, 3, 4, 5), methods=("prm-rl",), executions=0,
                           bootstrap=0, workers=2)
    with pytest.raises(RuntimeError, match="the machine went away"):
        run_floor_bench(cfg, tmp_path / "b")
    saved = {r["seed"] for r in json.loads((tmp_path / "b.json").read_text())["runs"]}
    assert saved == {int(p.name) for p in marks.iterdir()} and 0 in saved and 1 not in saved
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.json", "marks"]  # no temp file left


def test_a_resume_report_that_is_broken_is_refused_naming_resume(tmp_path) -> None:
    cfg = FloorBenchConfig(problems=10, ns=(100,), methods=("prm-rl",), executions=0)
    (tmp_path / "b.json").write_text('{"runs": [')
    with pytest.raises(CprmInputError, match="not a floor-bench report") as info:
        run_floor_bench(cfg, tmp_path / "b", resume=True)
    assert info.value.field == "resume"
