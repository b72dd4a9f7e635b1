"""What a benchmark's time means: the mean over all runs (failures are charged), the whole
run including prediction, and a sweep that stops at ``stop_at``."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from cprm.bench.preset import BenchPreset
from cprm.bench.problems import Problem
from cprm.bench.runner import method_config, run_benchmark, run_roadmap
from cprm.bench.stats import RunRecord, aggregate, summarize
from cprm.collision import CollisionChecker
from cprm.learning.model import CriticalityModel
from cprm.learning.preset import load_preset
from cprm.worlds import generate_world

#: Three problems, three sweep points; every run takes its own time and failures are slower.
#: n=100:   success 1 s, failures 4 s and 7 s   -> rate 1/3, mean 4 s (wins only: 1 s)
#: n=1000:  successes 2 s and 3 s, failure 10 s -> rate 2/3, mean 5 s (wins only: 2.5 s)
#: n=10000: successes 8, 9 and 10 s             -> rate 1,   mean 9 s
RUNS = [
    (100, 0, True, 1.0), (100, 1, False, 4.0), (100, 2, False, 7.0),
    (1000, 0, True, 2.0), (1000, 1, True, 3.0), (1000, 2, False, 10.0),
    (10000, 0, True, 8.0), (10000, 1, True, 9.0), (10000, 2, True, 10.0),
]


@pytest.fixture
def results() -> dict:
    records = [RunRecord("uniform", n, k, ok, t, 1.0 + k if ok else math.inf) for n, k, ok, t in RUNS]
    return aggregate(records, problems=3)


def test_mean_time_is_over_all_runs_failures_included(results: dict) -> None:
    points = results["methods"]["uniform"]
    assert [p["success_rate"] for p in points] == [1 / 3, 2 / 3, 1.0]
    assert [p["mean_time_s"] for p in points] == [4.0, 5.0, 9.0]
    assert [p["median_time_s"] for p in points] == [4.0, 3.0, 9.0]


def test_time_to_success_reads_the_all_runs_curve(results: dict) -> None:
    """Linear in log time between the bracketing points: level 0.5 lies halfway from 1/3
    to 2/3, so 4 * (5/4)^0.5 = sqrt(20); 0.75 and 0.9 lie 1/4 and 7/10 of the way from
    2/3 to 1, so 5 * (9/5)^0.25 and 5 * (9/5)^0.7. (Over successes only: sqrt(2.5) at 0.5.)"""
    tts = summarize(results)["time_to_success"]["uniform"]
    assert tts["0.5"] == pytest.approx(math.sqrt(20.0), rel=1e-12)
    assert tts["0.75"] == pytest.approx(5.0 * 1.8**0.25, rel=1e-12)
    assert tts["0.9"] == pytest.approx(5.0 * 1.8**0.7, rel=1e-12)


def test_sweep_stops_at_the_first_point_reaching_stop_at(tmp_path: Path) -> None:
    """Wide gaps: 500 uniform samples solve at least half the problems, so the sweep ends
    there and n=5000 is never run."""
    preset = BenchPreset(name="stop", family="narrow2d", problems=2, params={"gap": 0.1},
                         sweeps={"uniform": [500, 5000]}, stop_at=0.5)
    run_benchmark(preset, tmp_path / "out", methods=["uniform"], progress=lambda s: None)
    points = json.loads((tmp_path / "out" / "results.json").read_text())["methods"]["uniform"]
    assert [p["n"] for p in points] == [500]
    assert points[0]["success_rate"] >= 0.5
    runs = json.loads((tmp_path / "out" / "runs.json").read_text())["runs"]
    assert sorted({r["n"] for r in runs}) == [500] and len(runs) == 2


class SleepyModel(CriticalityModel):
    """A model that takes 0.02 s per call and predicts nothing critical."""

    def predict(self, world, states, inputs=None, timings=None, log=False):  # type: ignore[override]
        time.sleep(0.02)
        return np.zeros(len(states))

    def predict_cells(self, world, inputs, cells, centres, timings=None):  # type: ignore[override]
        time.sleep(0.02)
        return np.zeros(len(centres))


@pytest.mark.parametrize("selection", ["field", "proportional"])
def test_run_time_charges_prediction(selection: str) -> None:
    """A run's time is the plan's total, so the model's time is in it."""
    world = generate_world("narrow2d", 0, {"gap": 0.05})
    problem = Problem(world, world.queries[0].start, world.queries[0].goal, "narrow2d seed 0")
    checker = CollisionChecker.point_robot(world)
    model = SleepyModel.untrained(load_preset("narrow2d-local"))
    config = method_config("critical", 60, 0, {"selection": selection})
    o = run_roadmap("critical", checker, problem, config, model)
    assert o.timings["predict"] >= 0.02
    assert o.time_s >= 0.02 and o.time_s >= o.timings["query"] + 0.02
    assert o.time_s == o.timings["total"]
