"""The benchmark harness end to end: files and schemas, OMPL log parsing, held-out
seeds, --worlds folders and bad input."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run
from cprm.bench.preset import load_bench_preset
from cprm.bench.problems import held_out_problems, problems_from_folder, training_world_seeds
from cprm.bench.stats import load_run, validate_results, validate_summary
from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob, world_seeds
from cprm.learning.model import CriticalityModel
from cprm.learning.preset import load_preset
from cprm.planners.ompl import ompl_available
from cprm.worlds import generate_world, save_world


@pytest.fixture(scope="module")
def bench_preset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small bench preset whose learned methods use an (untrained) checkpoint."""
    folder = tmp_path_factory.mktemp("bench")
    model = CriticalityModel.untrained(load_preset("narrow2d-local"), seed=0)
    model.info["dataset"] = LabelJob(family="narrow2d", worlds=30, seed=0).to_dict()
    ckpt = model.save(folder / "m.pt")
    path = folder / "small.toml"
    path.write_text(f"""
name = "small"
family = "narrow2d"
problems = 3
ompl_budgets = [0.05, 0.5, 2.0]
[models]
critical = "{ckpt}"
critical-local = "{ckpt}"
[sweeps]
uniform = [300, 3000]
critical = [20, 300]
critical-local = [20, 300]
hybrid = [300, 3000]
critical-oracle = [20]
[configs]
hybrid = {{ sigma = 0.02, query_connection = "global" }}
""")
    return path


def test_small_benchmark_end_to_end(bench_preset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    methods = "uniform,hybrid,critical,critical-local,critical-oracle" + (",ompl-prm" if ompl_available() else "")
    code, stdout, err = run(["bench", "--preset", bench_preset, "--out", out, "--methods", methods], capsys)
    assert code == 0, err
    results = json.loads((out / "results.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    validate_results(results)
    validate_summary(summary)
    assert results["problems"] == 3
    assert set(results["methods"]) == set(methods.split(","))
    for point in results["methods"]["uniform"]:
        assert set(point) >= {"n", "success_rate", "mean_time_s", "median_time_s", "mean_cost", "mean_normalized_cost"}
        assert set(point["mean_phases_s"]) == {"prepare", "sample", "connect", "query"}
        assert point["coverage"] is None and 0 <= point["bridging"] <= 1  # uniform has no critical states
    for point in results["methods"]["critical"]:
        assert set(point["mean_phases_s"]) == {"prepare", "sample", "predict", "connect", "query"}
        assert 0 <= point["coverage"] <= 1
    # The hand-placed oracle covers every passage.
    assert results["methods"]["critical-oracle"][0]["coverage"] == 1.0
    prov = results["provenance"]
    assert set(prov) == {"code", "machine", "load_average", "threads", "libraries"}
    assert prov["threads"]["torch"] == 1 and prov["code"]["cprm"] and prov["machine"]["cores"] >= 1
    assert summary["provenance"] == prov
    assert set(summary) >= {"time_to_success", "speedup_vs_uniform"}
    assert set(summary["time_to_success"]["critical"]) == {"0.5", "0.75", "0.9"}
    runs = json.loads((out / "runs.json").read_text())["runs"]
    assert runs and all(r["valid"] for r in runs if r["success"])
    for png in ("success_vs_time.png", "cost_vs_time.png", "example.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
    headline = (out / "headline.md").read_text()
    assert headline.startswith("| method |") and "| critical |" in headline and "| critical |" in stdout
    # plot-bench redraws from results.json alone.
    code, stdout, err = run(["plot-bench", out, "--out", tmp_path / "plots"], capsys)
    assert code == 0, err
    assert (tmp_path / "plots" / "success_vs_time.png").exists()
    load_run(out)


def test_repeated_runs_extend_an_unrepeated_benchmark(bench_preset: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """``--repeats 2``: each problem runs twice per point; the first runs are an
    unrepeated benchmark's (same seeds, same outcomes), the second ones have seeds of
    their own, and rates count every run."""
    args = ["bench", "--preset", bench_preset, "--methods", "uniform", "--n", "20,60"]
    code, _, err = run([*args, "--out", tmp_path / "once"], capsys)
    assert code == 0, err
    code, _, err = run([*args, "--out", tmp_path / "twice", "--repeats", "2"], capsys)
    assert code == 0, err
    once, twice = (json.loads((tmp_path / f / "runs.json").read_text()) for f in ("once", "twice"))
    assert twice["repeats"] == 2 and twice["problems"] == once["problems"] + [f"{p} #1" for p in once["problems"]]
    assert len(twice["runs"]) == 2 * len(once["runs"])

    def outcome(r: dict) -> tuple:
        return r["n"], r["of_problem"], r["success"], r["cost"], r["segments"]

    first = [outcome(r) for r in twice["runs"] if r["repeat"] == 0]
    second = [outcome(r) for r in twice["runs"] if r["repeat"] == 1]
    assert first == [outcome(r) for r in once["runs"]]
    assert first != second  # other seeds, other roadmaps
    results = json.loads((tmp_path / "twice" / "results.json").read_text())
    validate_results(results)
    assert results["problems"] == 6
    for point in results["methods"]["uniform"]:
        wins = sum(r["success"] for r in twice["runs"] if r["n"] == point["n"])
        assert point["success_rate"] == pytest.approx(wins / 6)
    code, _, err = run([*args, "--out", tmp_path / "none", "--repeats", "0"], capsys)
    assert code == 2 and "--repeats must be >= 1" in err


@pytest.mark.skipif(not ompl_available(), reason="needs the ompl extra")
def test_ompl_log_parses_with_ompl_benchmark_statistics(bench_preset: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code, _, err = run(["bench", "--preset", bench_preset, "--out", out, "--methods", "uniform,ompl-prmstar",
                        "--problems", "2"], capsys)
    assert code == 0, err
    db = tmp_path / "bench.db"
    subprocess.run([sys.executable, "-m", "ompl.ompl_benchmark_statistics", str(out / "ompl.log"), "-d", str(db)],
                   check=True, capture_output=True)
    with sqlite3.connect(db) as con:
        planners = {row[0] for row in con.execute("SELECT name FROM plannerConfigs")}
        runs = con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    assert "ompl-prmstar" in planners and any(p.startswith("uniform_n") for p in planners)
    n_uniform_points = len(json.loads((out / "results.json").read_text())["methods"]["uniform"])
    assert runs == 2 * (1 + n_uniform_points)
    # Every OMPL budget point derives from the one run per problem at the largest budget.
    pts = json.loads((out / "results.json").read_text())["methods"]["ompl-prmstar"]
    assert [p["n"] for p in pts] == [0.05, 0.5, 2]
    rates = [p["success_rate"] for p in pts]
    assert rates == sorted(rates)


def test_held_out_worlds_skip_training_seeds() -> None:
    job = LabelJob(family="narrow2d", worlds=50, seed=0)
    model = CriticalityModel.untrained(load_preset("narrow2d-local"))
    model.info["dataset"] = job.to_dict()
    train = training_world_seeds([model])
    assert train == {world_seeds(job, i)[0] for i in range(50)}
    first = held_out_problems("narrow2d", 5, 0, {}, set())
    seeds = [int(p.label.split()[-1]) for p in first]
    again = held_out_problems("narrow2d", 5, 0, {}, {seeds[0]})
    assert [int(p.label.split()[-1]) for p in again] == seeds[1:] + [int(again[-1].label.split()[-1])]
    assert seeds[0] not in [int(p.label.split()[-1]) for p in again]
    np.testing.assert_array_equal(first[1].world.mins, again[0].world.mins)


def test_worlds_folder(tmp_path: Path, bench_preset: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "worlds"
    folder.mkdir()
    for s in (1, 2):
        save_world(generate_world("narrow2d", s), folder / f"w{s}.json")
    assert len(problems_from_folder(folder)) == 2
    code, _, err = run(["bench", "--preset", bench_preset, "--out", tmp_path / "r", "--worlds", folder,
                        "--methods", "uniform"], capsys)
    assert code == 0, err
    assert json.loads((tmp_path / "r" / "results.json").read_text())["problems"] == 2


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--methods", "uniform,magic"], "unknown method 'magic'"),
        (["--methods", "uniform,uniform"], "method 'uniform' is listed twice"),
        (["--n", "1,20"], "--n '1,20' must be ascending integers >= 2"),
        (["--worlds", "EMPTY"], "no .json world files"),
        (["--worlds", "BROKEN"], "broken.json"),
        (["--preset", "nosuch"], "unknown bench preset 'nosuch'"),
        (["--problems", "0"], "--problems must be >= 1"),
    ],
)
def test_bad_bench_input_exits_2(tmp_path: Path, bench_preset: Path, capsys: pytest.CaptureFixture[str],
                                 extra: list[str], message: str) -> None:
    (tmp_path / "EMPTY").mkdir()
    (tmp_path / "BROKEN").mkdir()
    (tmp_path / "BROKEN" / "broken.json").write_text("{not json")
    extra = [str(tmp_path / e) if e in ("EMPTY", "BROKEN") else e for e in extra]
    argv = ["bench", "--preset", bench_preset, "--out", tmp_path / "out", *extra]
    if "--preset" in extra:
        argv = ["bench", "--out", tmp_path / "out", *extra]
    code, _, err = run(argv, capsys)
    assert code == 2, err
    assert message in err and "Traceback" not in err


def test_budget_below_lambda_log_n_exits_2(tmp_path: Path, bench_preset: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    preset = load_preset("narrow2d-local")
    preset.planner.lam = 10.0
    ckpt = CriticalityModel.untrained(preset).save(tmp_path / "lam10.pt")
    text = bench_preset.read_text().replace('critical = "', f'critical = "{ckpt}"\nignored = "', 1)
    bad = tmp_path / "lam10.toml"
    bad.write_text(text.replace('\nignored = "', "\n# ", 1))
    code, _, err = run(["bench", "--preset", bad, "--out", tmp_path / "o", "--methods", "critical", "--n", "20,50"],
                       capsys)
    assert code == 2 and "n=20 must exceed λ·log n" in err and "Traceback" not in err


def test_problems_are_checked_before_any_timed_run(tmp_path: Path, bench_preset: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "worlds"
    folder.mkdir()
    save_world(generate_world("narrow2d", 1), folder / "a.json")
    save_world(generate_world("narrow3d", 1), folder / "b.json")
    out = tmp_path / "o"
    code, stdout, err = run(["bench", "--preset", bench_preset, "--out", out, "--worlds", folder,
                             "--methods", "uniform,critical"], capsys)
    assert code == 2 and "b.json query 0: the model takes 2D worlds" in err
    assert "done in" not in stdout and not (out / "results.json").exists()


def test_model_that_does_not_fit_the_family_exits_2(tmp_path: Path, bench_preset: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    text = bench_preset.read_text().replace('family = "narrow2d"', 'family = "narrow3d"')
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    code, _, err = run(["bench", "--preset", bad, "--out", tmp_path / "o", "--methods", "critical"], capsys)
    assert code == 2 and "takes 2D worlds, but the world is 3D" in err


def test_missing_ompl_is_skipped_with_a_message(monkeypatch: pytest.MonkeyPatch, bench_preset: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    import cprm.planners.ompl as op

    monkeypatch.setattr(op, "ompl_available", lambda: False)
    code, out, err = run(["bench", "--preset", bench_preset, "--out", tmp_path / "o", "--methods", "uniform,ompl-prm",
                          "--problems", "1"], capsys)
    assert code == 0, err
    assert "skipping ompl-prm" in out and "pip install" in out
    assert set(json.loads((tmp_path / "o" / "results.json").read_text())["methods"]) == {"uniform"}


def test_bench_preset_fields_are_checked(tmp_path: Path) -> None:
    from cprm.bench.preset import BenchPreset

    with pytest.raises(CprmInputError, match="problems must be an integer"):
        BenchPreset(name="x", family="narrow2d", problems="many")  # type: ignore[arg-type]
    with pytest.raises(CprmInputError, match=r"\[configs.hybrid\]: sigma must be a positive number"):
        BenchPreset(name="x", family="narrow2d", configs={"hybrid": {"sigma": -1.0}})
    with pytest.raises(CprmInputError, match=r"\[configs.uniform\]: .*unexpected keyword argument 'sigma'"):
        BenchPreset(name="x", family="narrow2d", configs={"uniform": {"sigma": 0.1}})
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nfamily = "narrow2d"\n[configs]\nmagic = {}\n')
    with pytest.raises(CprmInputError, match=f"{bad}: unknown method 'magic' in \\[configs\\]"):
        load_bench_preset(bad)


def test_shipped_bench_presets_load() -> None:
    for name in ("narrow2d", "narrow3d", "demo"):
        p = load_bench_preset(name)
        assert p.sweeps["uniform"][-1] >= 50_000 and p.models["critical"].endswith("-local")
    with pytest.raises(CprmInputError, match="sweeps.uniform must be ascending"):
        from cprm.bench.preset import BenchPreset

        BenchPreset(name="x", family="narrow2d", sweeps={"uniform": [5, 3]})
