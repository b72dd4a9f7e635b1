"""The physical-experiment analogue: a tiny execution comparison end to end on a real
map, its totals, and the floor bench on a map."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cprm.bench.execution import ExecutionComparisonConfig, run_execution_comparison, summary_lines
from cprm.bench.floors import FloorBenchConfig, problems
from cprm.errors import CprmInputError
from cprm.learning.model import CriticalityModel
from cprm.learning.preset import Preset
from cprm.maps import load_map
from cprm.nav.floors import FloorSet


def test_map_problems_lie_in_its_largest_free_region_far_apart() -> None:
    a = problems(0, 10, 6.0, "tb3_office_raw")
    assert a.shape == (10, 2, 2) and np.all(np.linalg.norm(a[:, 0] - a[:, 1], axis=1) >= 6.0)
    fs = FloorSet([load_map("tb3_office_raw")], 0.3, 0.1)
    region = fs.region(a.reshape(-1, 2), 0, margin=False)
    assert np.all(region >= 0) and len(set(region.tolist())) == 1
    assert not np.array_equal(a, problems(0, 10, 6.0))  # the office floor's are others


def test_unknown_maps_are_refused() -> None:
    with pytest.raises(CprmInputError, match="unknown map 'atlantis'"):
        FloorBenchConfig(map="atlantis")
    with pytest.raises(CprmInputError, match="unknown map 'atlantis'"):
        ExecutionComparisonConfig(map="atlantis")
    with pytest.raises(CprmInputError, match="executions must be >= 1, got 0"):
        ExecutionComparisonConfig(executions=0)
    with pytest.raises(CprmInputError, match="uniform must be one of prm-rl, prm-rl-range, got 'rrt'"):
        ExecutionComparisonConfig(uniform="rrt")


def test_totals_count_a_pair_without_a_path_as_every_execution_failing() -> None:
    run = {"success": True, "path": [[0, 0], [1, 0], [2, 0]], "cost": 2.0, "arrived": 3}
    report = {"config": {"executions": 4}, "kinds": ["prm-rl", "critical-prm-rl"],
              "pairs": [[[0, 0], [3, 4]], [[0, 0], [6, 8]]],
              "roadmaps": {"prm-rl": {"n": 10, "critical": 0, "edges": 5, "build_s": 1.0, "radius": 2.0,
                                      "runs": [run, {"success": False}]},
                           "critical-prm-rl": {"n": 10, "critical": 3, "edges": 9, "build_s": 2.0, "radius": 5.0,
                                               "runs": [run, {**run, "arrived": 4}]}}}
    text = "\n".join(summary_lines(report))
    assert "| 0 | 5.0 | 3, 2.0, 3/4 | 3, 2.0, 3/4 |" in text and "| 1 | 10.0 | no path | 3, 2.0, 4/4 |" in text
    assert "1/2 pairs planned; 3/8 executions arrived (38%" in text
    assert "2/2 pairs planned; 7/8 executions arrived (88%" in text


def near_pairs(count: int) -> np.ndarray:
    """Start/goal pairs 1-2 m apart with a free straight line between them on the map."""
    fs = FloorSet([load_map("tb3_office_raw")], 0.3, 0.1)
    far = problems(0, count, 6.0, "tb3_office_raw")[:, 0]
    cells = fs.free_xy[fs.free_region == fs.region(far[:1], 0, margin=False)[0]]
    out = []
    for s in far:
        d = np.linalg.norm(cells - s, axis=1)
        near = cells[(d > 1.0) & (d < 2.0)]
        ok = fs.segment_free(np.repeat(s[None], len(near), axis=0), near, 0)
        out.append([s, near[np.flatnonzero(ok)[0]]])
    return np.array(out)


def test_a_tiny_comparison_runs_end_to_end_on_a_real_map(tmp_path, monkeypatch) -> None:
    # near problems, so that even a tiny roadmap solves some (the start links to the goal directly)
    pairs = near_pairs(2)
    monkeypatch.setattr("cprm.bench.floors.problems", lambda *args: pairs)
    preset = Preset.from_dict({"name": "floor-tiny", "family": "office",
                               "features": {"kind": "local", "dim": 2, "cell_size": 0.2, "patch": 10},
                               "network": {"type": "mlp", "hidden": [8]}, "planner": {"lam": 2.0}})
    model = str(CriticalityModel.untrained(preset).save(tmp_path / "tiny.pt"))
    cfg = ExecutionComparisonConfig(uniform="prm-rl-range", uniform_n=20, critical_n=20, pairs=2, executions=3,
                                    model=model)
    text = run_execution_comparison(cfg, tmp_path / "cmp")
    report = json.loads((tmp_path / "cmp.json").read_text())
    assert report["kinds"] == ["prm-rl-range", "critical-prm-rl"]
    assert report["roadmaps"]["critical-prm-rl"]["critical"] == round(2.0 * np.log(20))
    assert report["roadmaps"]["prm-rl-range"]["radius"] == 5.0  # the policy's whole range
    solved = [r for rm in report["roadmaps"].values() for r in rm["runs"] if r["success"]]
    assert solved and report["pairs"] == pairs.tolist()
    for r in solved:
        assert len(r["traces"]) == len(r["reached"]) == 3 and sum(r["reached"]) == r["arrived"] <= 3
        assert np.allclose(r["traces"][0][0], r["path"][0], atol=1e-3)  # every run starts at the start
    assert "executions arrived" in text and (tmp_path / "cmp.png").stat().st_size > 0
