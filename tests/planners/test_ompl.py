"""OMPL baselines (cprm.ompl_planners) and OMPL benchmark logs (cprm.ompl_log).

Logs are checked twice: against a strict parser of the grammar written here (which runs
without OMPL, and is itself checked on a log from OMPL's own ``Benchmark``), and with
OMPL's ``ompl_benchmark_statistics.py`` into SQLite when the wheel is installed.
"""

from __future__ import annotations

import math
import re
import sqlite3
import subprocess
import sys
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cprm
from cprm.bench.ompl_log import format_ompl_log, write_ompl_log
from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.planners.ompl import OMPLConfig, OMPLPlanner, ompl_available
from cprm.robots import RigidBody
from cprm.spaces import SE2Space, SE3Space
from cprm.validation import validate_path
from cprm.worlds import generate_world
from cprm.worlds.box import BoxWorld

TYPES = "REAL|INTEGER|BOOLEAN|STRING|ENUM"


# ------------------------------------------------------------------- strict log parser
def parse_log(text: str) -> dict[str, Any]:
    """Parse an OMPL benchmark log, asserting every fixed line of the grammar."""
    lines = iter(text.split("\n"))

    def expect(pattern: str) -> tuple[str, ...]:
        line = next(lines)
        m = re.fullmatch(pattern, line)
        assert m, f"expected /{pattern}/, got {line!r}"
        return m.groups()

    def block() -> str:
        assert next(lines) == "<<<|"
        body = []
        while (line := next(lines)) != "|>>>":
            body.append(line + "\n")
        return "".join(body)

    def value(field: str, typ: str) -> Any:
        convert = {"REAL": float, "INTEGER": int, "ENUM": int, "STRING": str, "BOOLEAN": {"0": False, "1": True}.__getitem__}
        return convert[typ](field)

    out: dict[str, Any] = {}
    out["library"], out["version"] = expect(r"(\S+) version (\S+)")
    (out["experiment"],) = expect(r"Experiment (.+)")
    (n,) = expect(r"(\d+) experiment properties")
    props = [expect(rf"(\w+) ({TYPES}) = (.*)") for _ in range(int(n))]
    out["properties"] = {k: value(v, t) for k, t, v in props}
    (out["host"],) = expect(r"Running on (.+)")
    (out["date"],) = expect(r"Starting at (\d{4}-\d\d-\d\d \d\d:\d\d:\d\d)")
    out["setup"], out["cpu"] = block(), block()
    out["seed"] = int(expect(r"(\d+) is the random seed")[0])
    out["time_limit"] = float(expect(r"(\S+) seconds per run")[0])
    out["memory_limit"] = float(expect(r"(\S+) MB per run")[0])
    out["run_count"] = int(expect(r"(\d+) runs per planner")[0])
    out["total_time"] = float(expect(r"(\S+) seconds spent to collect the data")[0])
    assert next(lines) == "1 enum type"
    out["status"] = expect(r"status((?:\|[^|]+)+)")[0].split("|")[1:]
    out["planners"] = {}
    for _ in range(int(expect(r"(\d+) planners")[0])):
        name = next(lines)
        common = dict(expect(r"(.+?) = (.*)") for _ in range(int(expect(r"(\d+) common properties")[0])))
        assert list(common) == sorted(common)
        names = [expect(rf"(.+) ({TYPES})") for _ in range(int(expect(r"(\d+) properties for each run")[0]))]
        assert [f"{n} {t}" for n, t in names] == sorted(f"{n} {t}" for n, t in names)
        runs = []
        for _ in range(int(expect(r"(\d+) runs")[0])):
            line = next(lines)
            assert line.endswith("; ") or not names, line
            fields = line.split("; ")[:-1]
            assert len(fields) == len(names), line
            runs.append({n: value(f, t) for (n, t), f in zip(names, fields) if f})
        line = next(lines)
        if line != ".":  # optional progress data, as OMPL writes for some planners
            count = re.fullmatch(r"(\d+) progress properties for each run", line)
            assert count, line
            for _ in range(int(count.group(1))):
                expect(rf"(.+) ({TYPES})")
            for _ in range(int(expect(r"(\d+) runs")[0])):
                next(lines)
            assert next(lines) == "."
        out["planners"][name] = {"common": common, "types": dict(names), "runs": runs}
    assert next(lines) == "" and next(lines, None) is None, "text after the last planner"
    return out


PLANNERS: dict[str, list[dict[str, Any]]] = {
    "ompl-prmstar": [
        {"time": 0.25, "solved": True, "status": 6, "solution length": 1.3605, "milestone count": 458, "note": "a"},
        {"time": 1.0, "solved": False, "status": "Timeout", "solution length": None, "milestone count": 900, "note": "b"},
        {"time": 0.125, "solved": True, "status": 6, "solution length": 2.0648, "milestone count": 347, "note": "c"},
    ],
    "cprm-uniform": [
        {"time": 0.03, "solved": True, "status": 6, "solution length": 1.5, "samples INTEGER": 2000, "best cost": 1.5},
        {"time": 2, "solved": False, "status": 4, "solution length": math.inf, "samples INTEGER": 2000, "best cost": math.inf},
    ],
}
OPTIONS: dict[str, Any] = {
    "host": "testhost",
    "date": datetime(2024, 5, 1, 12, 30, 5),
    "seed": 7,
    "setup": "narrow2d worlds 0..2\nresolution 0.005",
    "cpu_info": "test CPU",
    "properties": {"world_seed": 3, "family": "narrow2d", "resolution": 0.005},
    "common": {"ompl-prmstar": {"planner": "PRMstar", "longest_valid_segment_fraction": 0.0035}},
}
TYPES_EXPECTED = {
    "time": "REAL", "solved": "BOOLEAN", "status": "ENUM", "solution length": "REAL",
    "milestone count": "INTEGER", "note": "STRING", "samples": "INTEGER", "best cost": "REAL",
}


def expected_value(name: str, value: Any) -> Any:
    """What a parser should read back for one written value."""
    if name == "status" and isinstance(value, str):
        return 4 if value == "Timeout" else 6
    if TYPES_EXPECTED[name] == "REAL" and value is not None:
        return float(value)
    return value


def test_log_round_trip_strict_parser(tmp_path: Path) -> None:
    path = write_ompl_log(tmp_path / "bench.log", "narrow2d-ompl", PLANNERS, 1.0, **OPTIONS)
    log = parse_log(path.read_text())
    assert (log["library"], log["version"], log["experiment"]) == ("cprm", cprm.__version__, "narrow2d-ompl")
    assert log["properties"] == {"family": "narrow2d", "resolution": 0.005, "world_seed": 3}
    assert (log["host"], log["date"], log["seed"]) == ("testhost", "2024-05-01 12:30:05", 7)
    assert (log["setup"], log["cpu"]) == (OPTIONS["setup"] + "\n", "test CPU\n")
    assert (log["time_limit"], log["memory_limit"], log["run_count"]) == (1.0, 0.0, 3)
    assert log["total_time"] == pytest.approx(0.25 + 1.0 + 0.125 + 0.03 + 2)
    assert log["status"][4] == "Timeout" and log["status"][6] == "Exact solution"
    assert list(log["planners"]) == list(PLANNERS)
    assert log["planners"]["ompl-prmstar"]["common"] == {"longest_valid_segment_fraction": "0.0035", "planner": "PRMstar"}
    for name, runs in PLANNERS.items():
        parsed = log["planners"][name]
        for key in parsed["types"]:
            assert parsed["types"][key] == TYPES_EXPECTED[key]
        want = [{k.removesuffix(" INTEGER"): expected_value(k.removesuffix(" INTEGER"), v)
                 for k, v in run.items() if v is not None} for run in runs]
        assert parsed["runs"] == want


def test_log_round_trip_ompl_benchmark_statistics(tmp_path: Path) -> None:
    pytest.importorskip("ompl.ompl_benchmark_statistics")
    log = write_ompl_log(tmp_path / "bench.log", "narrow2d-ompl", PLANNERS, 1.0, **OPTIONS)
    db = tmp_path / "bench.db"
    proc = subprocess.run(
        [sys.executable, "-m", "ompl.ompl_benchmark_statistics", str(log), "-d", str(db)],
        capture_output=True, text=True, timeout=60, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    (exp,) = con.execute("SELECT * FROM experiments").fetchall()
    assert (exp["name"], exp["version"], exp["hostname"], exp["date"]) == (
        "narrow2d-ompl", f"cprm {cprm.__version__}", "testhost", "2024-05-01 12:30:05")
    assert (exp["timelimit"], exp["memorylimit"], exp["runcount"], exp["seed"]) == (1.0, 0.0, 3, "7")
    assert (exp["setup"], exp["cpuinfo"]) == (OPTIONS["setup"] + "\n", "test CPU\n")
    assert (exp["world_seed"], exp["family"], exp["resolution"]) == (3, "narrow2d", 0.005)
    planners = {r["id"]: r for r in con.execute("SELECT * FROM plannerConfigs")}
    assert [p["name"] for p in planners.values()] == list(PLANNERS)
    assert next(iter(planners.values()))["settings"] == "longest_valid_segment_fraction = 0.0035\n;planner = PRMstar\n;"
    assert con.execute("SELECT description FROM enums WHERE name = 'status' AND value = 6").fetchone()[0] == "Exact solution"
    for pid, planner in planners.items():
        rows = [dict(r) for r in con.execute("SELECT * FROM runs WHERE plannerid = ? ORDER BY id", (pid,))]
        want = []
        for run in PLANNERS[planner["name"]]:
            values = {k.removesuffix(" INTEGER"): v for k, v in run.items()}
            row = {n.replace(" ", "_"): None for n in TYPES_EXPECTED}
            for k, v in values.items():
                got = expected_value(k, v)
                row[k.replace(" ", "_")] = None if isinstance(got, float) and math.isinf(got) else got
            want.append(row)
        assert [{k: r[k] for k in want[0]} for r in rows] == want
    # The views OMPL computes over every database work on this one too.
    assert len(con.execute("SELECT * FROM bestPlannerConfigs").fetchall()) == 2


def test_strict_parser_reads_ompls_own_log(tmp_path: Path) -> None:
    """The grammar above is OMPL's: its ``Benchmark`` output parses (C++ planners only)."""
    pytest.importorskip("ompl")
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import tools as ot

    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: True)
    start, goal = space.allocState(), space.allocState()
    start[0], start[1], goal[0], goal[1] = 0.1, 0.1, 0.9, 0.9
    ss.setStartAndGoalStates(start, goal)
    bench = ot.Benchmark(ss, "free")
    bench.addPlanner(og.RRTConnect(ss.getSpaceInformation()))
    bench.addPlanner(og.PRM(ss.getSpaceInformation()))
    bench.addExperimentParameter("world_seed", "INTEGER", "3")
    bench.benchmark(ot.Request(0.05, 1000.0, 2, 0.05, False, False, False))
    path = tmp_path / "ompl.log"
    bench.saveResultsToFile(str(path))
    log = parse_log(path.read_text())
    assert log["library"] == "OMPL" and log["properties"] == {"world_seed": 3}
    rrt = log["planners"]["geometric_RRTConnect"]
    assert len(rrt["runs"]) == 2 and rrt["types"]["time"] == "REAL" and rrt["types"]["solved"] == "BOOLEAN"
    # The writer's status names agree with OMPL's wherever OMPL names a status.
    ours = parse_log(format_ompl_log("x", {"p": [{"time": 0.1}]}, 1.0))["status"]
    assert [a for a, b in zip(ours, log["status"]) if b != "Unknown status"] == [
        b for b in log["status"] if b != "Unknown status"
    ]


@pytest.mark.parametrize(
    ("planners", "options", "match"),
    [
        ({}, {}, "at least one planner"),
        ({"p": [{"time": "fast"}]}, {}, "REAL"),
        ({"p": [{"x": 1}, {"x": "a"}]}, {}, "one type"),
        ({"p": [{"x": None}]}, {}, "one type"),
        ({"p": [{"bad;name": 1}]}, {}, "letters, digits"),
        ({"p": [{"a b": 1, "a_b": 2}]}, {}, "database column"),
        ({"p": [{"plannerid": 1}]}, {}, "database column"),
        ({"p": [{"time": 1.0, "time REAL": 2.0}]}, {}, "twice"),
        ({"p": [{"note": "x; y"}]}, {}, "';'"),
        ({"p": [{"status": 12}]}, {}, "status 12"),
        ({"p\nq": [{"time": 1.0}]}, {}, "planner name"),
        ({"p": [{"time": 1.0}]}, {"properties": {"seed": 1}}, "database column"),
        ({"p": [{"time": 1.0}]}, {"common": {"q": {"a": 1}}}, "unknown planners"),
        ({"p": [{"time": 1.0}]}, {"setup": "x\n|>>>\n"}, "'|>>>'"),
        ({"p": [{"time": 1.0}]}, {"seed": -1}, "seed"),
    ],
)
def test_log_rejects_bad_input(planners: dict, options: dict, match: str) -> None:
    with pytest.raises(CprmInputError, match=re.escape(match) if "'" in match else match):
        format_ompl_log("e", planners, 1.0, **options)


# ---------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    "kwargs",
    [
        {"planner": "rrt"},
        {"time_limit": 0},
        {"time_limit": -1.0},
        {"time_limit": math.inf},
        {"time_limit": math.nan},
        {"time_limit": "1"},
        {"time_limit": True},
        {"seed": 0},
        {"seed": -3},
        {"seed": 1.5},
        {"seed": True},
        {"seed": 2**32},
        {"resolution": 0.0},
        {"resolution": math.nan},
    ],
)
def test_bad_config_is_an_input_error(kwargs: dict) -> None:
    with pytest.raises(CprmInputError):
        OMPLConfig(**kwargs)


def test_missing_ompl_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    import cprm.planners.ompl as op

    monkeypatch.setattr(op, "_modules", lambda: None)
    assert not op.ompl_available()
    world = generate_world("narrow2d", 0)
    with pytest.raises(CprmInputError, match=re.escape("pip install -e .[ompl]")):
        OMPLPlanner(CollisionChecker.point_robot(world))


# ----------------------------------------------------------------------- OMPL planning
needs_ompl = pytest.mark.skipif(not ompl_available(), reason="ompl is not installed")


@needs_ompl
@pytest.mark.parametrize("planner", ["prm", "prmstar"])
def test_ompl_solves_narrow2d(planner: str) -> None:
    world = generate_world("narrow2d", 0)
    checker = CollisionChecker.point_robot(world)
    q = world.queries[0]
    result = OMPLPlanner(checker, OMPLConfig(planner, time_limit=20.0, seed=1)).plan(q.start, q.goal)
    assert result.planner == f"ompl-{planner}"
    assert result.success and result.status == "Exact solution"
    np.testing.assert_array_equal(result.path[0], q.start)
    np.testing.assert_array_equal(result.path[-1], q.goal)
    report = validate_path(world, checker.space, result.path, resolution=5e-4)
    assert report.valid, report
    assert result.cost == pytest.approx(report.length)
    assert result.cost >= float(np.linalg.norm(np.subtract(q.goal, q.start)))
    assert result.vertices >= 2 and result.edges >= 1
    assert result.collision_stats["states_checked"] > 0 and result.collision_stats["motions_checked"] > 0
    assert set(result.timings) == {"setup", "solve", "total"} and result.timings["solve"] == result.time_s
    run = result.to_run()
    assert run["solved"] is True and run["status"] == 6 and run["solution segments"] == len(result.path) - 1
    assert result.to_json()["cost"] == result.cost


def rod_world() -> tuple[BoxWorld, CollisionChecker, RigidBody]:
    """A wall with a wide opening and a short rod robot in SE(2)."""
    world = BoxWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), [[0.45, 0.0]], [[0.55, 0.6]])
    rod = RigidBody(np.array([[-0.03, 0.0], [0.0, 0.0], [0.03, 0.0]]), np.full(3, 0.01), "rod")
    return world, CollisionChecker(world, SE2Space(world.bounds, rotation_weight=0.03), rod), rod


@needs_ompl
def test_ompl_solves_se2_rod() -> None:
    world, checker, rod = rod_world()
    start, goal = np.array([0.2, 0.2, 0.0]), np.array([0.8, 0.2, math.pi / 2])
    result = OMPLPlanner(checker, OMPLConfig("prm", time_limit=20.0)).plan(start, goal)
    assert result.success
    np.testing.assert_allclose(result.path[[0, -1]], [start, goal], atol=1e-12)
    report = validate_path(world, checker.space, result.path, resolution=5e-4, robot=rod)
    assert report.valid, report


@needs_ompl
@pytest.mark.parametrize("space", [SE2Space(rotation_weight=0.03), SE3Space(rotation_weight=0.07)], ids=["SE2", "SE3"])
def test_ompl_checks_motions_at_most_resolution_apart(space: SE2Space | SE3Space) -> None:
    """OMPL's per-subspace segment counts keep checked states within ``resolution`` in cprm's metric."""
    d = space.workspace_dim
    world = BoxWorld(np.array([[0.0, 1.0]] * d), np.zeros((0, d)), np.zeros((0, d)))
    planner = OMPLPlanner(CollisionChecker(world, space), OMPLConfig())
    ompl_space = planner._space()
    ompl_space.setLongestValidSegmentFraction(planner.resolution / space.extent())
    ompl_space.setup()
    rng = np.random.default_rng(0)
    a, b = space.sample_uniform(300, rng), space.sample_uniform(300, rng)
    sa, sb = ompl_space.allocState(), ompl_space.allocState()
    for x, y in zip(a, b):
        planner._write(sa, x)
        planner._write(sb, y)
        assert space.distance(x, y) / ompl_space.validSegmentCount(sa, sb) <= planner.resolution * (1 + 1e-12)
        assert space.distance(x, y) <= ompl_space.distance(sa, sb) * (1 + 1e-12) <= math.sqrt(2) * space.distance(x, y)


@needs_ompl
def test_ompl_rejects_bad_query() -> None:
    world = generate_world("narrow2d", 0)
    planner = OMPLPlanner(CollisionChecker.point_robot(world), OMPLConfig(time_limit=0.1))
    with pytest.raises(CprmInputError, match="start"):
        planner.plan([2.0, 0.5], world.queries[0].goal)


@needs_ompl
def test_ompl_checks_motions_with_the_exact_segment_test_among_boxes() -> None:
    """Where cprm's sweep is exact, OMPL's motion validator is cprm's exact segment test:
    every motion OMPL checks is counted by the checker, and the paths it returns are
    free along their whole length (the conftest guard validates them densely)."""
    world = generate_world("narrow2d", 3, {"gap": 0.05})
    checker = CollisionChecker.point_robot(world)
    assert checker.sweep == "exact"
    r = OMPLPlanner(checker, OMPLConfig("prm", time_limit=5.0, seed=1)).plan(world.queries[0].start, world.queries[0].goal)
    assert r.success
    assert r.collision_stats["motions_checked"] == checker.stats.motions_checked > 0
    assert checker.stats.segment_tests == checker.stats.motions_checked  # one exact test per motion, no discretization
    assert checker.stats.motion_states_checked == 0
