"""Tests for the ``cprm`` command line: exit codes, outputs and one-line errors."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run
from cprm.cli import main
from cprm.maps import map_path
from cprm.worlds.box_io import load_box_world

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CPRM = Path(sys.executable).parent / "cprm"

#: A hand-made world: one wall at x in [0.45, 0.55] with a gap y in (0.4, 0.6).
WALL_WORLD = {
    "format": "cprm-box-world",
    "version": 1,
    "bounds": [[0, 1], [0, 1]],
    "boxes": [{"min": [0.45, 0.0], "max": [0.55, 0.4]}, {"min": [0.45, 0.6], "max": [0.55, 1.0]}],
    "queries": [{"start": [0.1, 0.5], "goal": [0.9, 0.5]}],
}


def assert_one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("cprm: error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, err)


@pytest.fixture
def wall_world(tmp_path: Path) -> Path:
    path = tmp_path / "wall.json"
    path.write_text(json.dumps(WALL_WORLD))
    return path


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    """A generated narrow2d world with wide gaps, so a modest roadmap finds a path."""
    path = tmp_path_factory.mktemp("gen") / "world.json"
    main_ok(["world", "generate", "--family", "narrow2d", "--seed", "0", "--param", "gap=0.1",
             "--param", "walls=2", "--out", str(path)])
    return path


def main_ok(argv: list[str]) -> None:
    try:
        main(argv)
    except SystemExit as exc:
        assert exc.code in (0, None), exc.code


def check_path(world_path: Path, path: np.ndarray, start, goal, cost: float) -> None:
    """The path runs from start to goal, every densely checked state is free, cost is its length."""
    world = load_box_world(world_path)
    np.testing.assert_allclose(path[0], start, atol=1e-12)
    np.testing.assert_allclose(path[-1], goal, atol=1e-12)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert cost == pytest.approx(seg.sum(), rel=1e-9)
    assert cost >= np.linalg.norm(np.subtract(goal, start)) - 1e-12
    for a, b, length in zip(path[:-1], path[1:], seg):
        t = np.linspace(0, 1, max(int(length / 1e-3), 1) + 1)[:, None]
        assert not world.points_collide(a + t * (b - a)).any()


# -- success ------------------------------------------------------------------------------


def test_generate_then_plan(generated: Path, tmp_path: Path, capsys) -> None:
    data = json.loads(generated.read_text())
    assert data["format"] == "cprm-box-world" and data["family"] == "narrow2d" and data["seed"] == 0
    assert data["params"]["gap"] == 0.1 and data["params"]["walls"] == 2

    out_json, out_png = tmp_path / "result.json", tmp_path / "plan.png"
    code, out, err = run(["plan", "--world", generated, "--n", "1500", "--json", out_json, "--save-roadmap",
                          "--plot", out_png], capsys)
    assert code == 0, (out, err)
    assert "path found" in out and err == ""
    result = json.loads(out_json.read_text())
    assert result["success"] is True
    assert isinstance(result["cost"], float) and result["cost"] > 0
    t = result["timings"]
    assert set(t) >= {"prepare", "sample", "connect", "build", "link", "search", "query", "total"}
    assert all(isinstance(v, float) and v >= 0 for v in t.values())
    assert t["total"] == pytest.approx(t["build"] + t["query"], rel=1e-12)
    assert t["query"] == pytest.approx(t["link"] + t["search"], rel=1e-12)
    assert t["prepare"] + t["sample"] + t["connect"] <= t["build"]
    nodes = np.array(result["roadmap"]["states"])
    edges = np.array(result["roadmap"]["edge_list"])
    assert result["roadmap"]["nodes"] == 1500 and result["roadmap"]["edges"] == len(edges)
    assert nodes.shape == (1500, 2) and edges.ndim == 2 and edges.shape[1] == 2
    assert edges.min() >= 0 and edges.max() < len(nodes)
    world = load_box_world(generated)
    q = world.queries[0]
    assert result["start"] == q.start.tolist() and result["goal"] == q.goal.tolist()
    assert result["world"] == str(generated)
    assert result["config"]["n"] == 1500
    check_path(generated, np.array(result["path"]), q.start, q.goal, result["cost"])
    png = out_png.read_bytes()
    assert png.startswith(PNG_SIGNATURE) and len(png) > 1000
    assert not list(tmp_path.glob("*.tmp"))


def test_plan_with_explicit_endpoints(wall_world: Path, tmp_path: Path, capsys) -> None:
    out_json = tmp_path / "r.json"
    code, out, err = run(["plan", "--world", wall_world, "--start", "0.2,0.9", "--goal", "0.8,0.9",
                          "--n", "400", "--query-connection", "global", "--json", out_json], capsys)
    assert code == 0, (out, err)
    result = json.loads(out_json.read_text())
    assert result["start"] == [0.2, 0.9] and result["goal"] == [0.8, 0.9]
    path = np.array(result["path"])
    check_path(wall_world, path, [0.2, 0.9], [0.8, 0.9], result["cost"])
    # The straight line is blocked, so the path dips through the gap (y < 0.6 at the wall)
    # and is longer than the shortest route via the gap's upper corners.
    assert len(path) >= 3
    assert result["cost"] >= 2 * math.hypot(0.25, 0.3) + 0.1 - 1e-9


def test_world_generate_params_reach_file(tmp_path: Path, capsys) -> None:
    out = tmp_path / "w.json"
    code, stdout, err = run(["world", "generate", "--family", "narrow2d", "--seed", "4",
                             "--param", "gap=0.01", "--param", "walls=3", "--out", out], capsys)
    assert code == 0, err
    assert f"wrote {out}" in stdout
    w = load_box_world(out)
    assert w.params["gap"] == 0.01 and w.params["walls"] == 3 and w.seed == 4
    assert w.n_boxes == 6
    assert np.sum(w.exact != -1) == 6


def test_world_generate_is_deterministic(tmp_path: Path, capsys) -> None:
    for name in ("a.json", "b.json"):
        code, _, err = run(["world", "generate", "--family", "narrow3d", "--seed", "9", "--out", tmp_path / name], capsys)
        assert code == 0, err
    assert (tmp_path / "a.json").read_text() == (tmp_path / "b.json").read_text()
    assert load_box_world(tmp_path / "a.json").dim == 3


# -- no path ------------------------------------------------------------------------------


def test_no_path_exits_1_and_writes_json(tmp_path: Path, capsys) -> None:
    world = tmp_path / "tight.json"
    code, _, err = run(["world", "generate", "--family", "narrow2d", "--seed", "0", "--param", "gap=0.005",
                        "--param", "walls=3", "--out", world], capsys)
    assert code == 0, err
    out_json, out_png = tmp_path / "r.json", tmp_path / "p.png"
    code, out, err = run(["plan", "--world", world, "--n", "5", "--json", out_json, "--plot", out_png], capsys)
    assert code == 1, (out, err)
    assert "no path found" in out and "Traceback" not in err
    result = json.loads(out_json.read_text())
    assert result["success"] is False
    assert result["cost"] is None
    assert result["path"] == []
    assert result["roadmap"]["nodes"] == 5 and "states" not in result["roadmap"]  # counts only, by default
    assert out_png.read_bytes().startswith(PNG_SIGNATURE)


def test_no_path_in_closed_world(tmp_path: Path, capsys) -> None:
    doc = dict(WALL_WORLD, boxes=[{"min": [0.45, 0.0], "max": [0.55, 1.0]}])  # the wall has no gap
    world = tmp_path / "closed.json"
    world.write_text(json.dumps(doc))
    out_json = tmp_path / "r.json"
    code, _, err = run(["plan", "--world", world, "--n", "300", "--query-connection", "global", "--json", out_json], capsys)
    assert code == 1, err
    result = json.loads(out_json.read_text())
    assert result["success"] is False and result["cost"] is None


# -- bad input ----------------------------------------------------------------------------


def test_start_out_of_bounds(wall_world: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", wall_world, "--start", "1.5,0.5", "--goal", "0.9,0.5", "--n", "10"], capsys)
    assert_one_line_error(code, err, "start", "(1.5, 0.5)", "out of bounds")


def test_goal_in_collision(wall_world: Path, tmp_path: Path, capsys) -> None:
    out_json = tmp_path / "r.json"
    code, _, err = run(["plan", "--world", wall_world, "--start", "0.1,0.5", "--goal", "0.5,0.2", "--n", "10",
                        "--json", out_json], capsys)
    assert_one_line_error(code, err, "goal", "(0.5, 0.2)", "collision")
    assert not out_json.exists()


def test_start_nan(wall_world: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", wall_world, "--start", "nan,0.5", "--goal", "0.9,0.5", "--n", "10"], capsys)
    assert_one_line_error(code, err, "start", "NaN")


def test_start_not_numbers(wall_world: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", wall_world, "--start", "0.1;0.5", "--goal", "0.9,0.5"], capsys)
    assert_one_line_error(code, err, "--start", "'0.1;0.5'")


@pytest.mark.parametrize("start,goal,bad", [("0.1,0.5,0.5", "0.9,0.5", "start"), ("0.1,0.5", "0.9", "goal")])
def test_wrong_dimension(wall_world: Path, capsys, start: str, goal: str, bad: str) -> None:
    code, _, err = run(["plan", "--world", wall_world, "--start", start, "--goal", goal, "--n", "10"], capsys)
    assert_one_line_error(code, err, bad, "dimension")


@pytest.mark.parametrize("n", ["0", "-3"])
def test_n_below_one(wall_world: Path, capsys, n: str) -> None:
    code, _, err = run(["plan", "--world", wall_world, "--n", n], capsys)
    assert_one_line_error(code, err, "n must be an integer >= 1", n)


def test_n_not_integer(wall_world: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", wall_world, "--n", "many"], capsys)
    assert_one_line_error(code, err, "--n", "many")


def test_negative_seed(wall_world: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", wall_world, "--n", "10", "--seed", "-1"], capsys)
    assert_one_line_error(code, err, "--seed", "-1")


def test_nonpositive_resolution(wall_world: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", wall_world, "--n", "10", "--resolution", "0"], capsys)
    assert_one_line_error(code, err, "resolution")


def test_malformed_world_file(tmp_path: Path, capsys) -> None:
    world = tmp_path / "broken.json"
    world.write_text('{"format": "cprm-box-world", "version": 1, "bounds": [[0, 1], [0, 1]]')
    code, _, err = run(["plan", "--world", world], capsys)
    assert_one_line_error(code, err, str(world), "not valid JSON")


def test_binary_world_file(tmp_path: Path, capsys) -> None:
    world = tmp_path / "binary.json"
    world.write_bytes(PNG_SIGNATURE + b"\x00\xcd\xff" * 10)
    code, _, err = run(["plan", "--world", world], capsys)
    assert_one_line_error(code, err, str(world))


def test_world_field_error(tmp_path: Path, capsys) -> None:
    world = tmp_path / "box.json"
    world.write_text(json.dumps(dict(WALL_WORLD, boxes=[{"min": [0.5, 0.5], "max": [0.4, 0.6]}])))
    code, _, err = run(["plan", "--world", world], capsys)
    assert_one_line_error(code, err, str(world), "boxes[0]")


def test_unknown_version(tmp_path: Path, capsys) -> None:
    world = tmp_path / "v2.json"
    world.write_text(json.dumps(dict(WALL_WORLD, version=2)))
    code, _, err = run(["plan", "--world", world], capsys)
    assert_one_line_error(code, err, str(world), "version", "2")


def test_missing_world_file(tmp_path: Path, capsys) -> None:
    world = tmp_path / "absent.json"
    code, _, err = run(["plan", "--world", world], capsys)
    assert_one_line_error(code, err, str(world), "does not exist")


def test_unknown_world_extension(tmp_path: Path, capsys) -> None:
    world = tmp_path / "w.txt"
    world.write_text("{}")
    code, _, err = run(["plan", "--world", world], capsys)
    assert_one_line_error(code, err, str(world), ".txt")


def test_world_without_queries_needs_endpoints(tmp_path: Path, capsys) -> None:
    world = tmp_path / "noq.json"
    world.write_text(json.dumps({k: v for k, v in WALL_WORLD.items() if k != "queries"}))
    code, _, err = run(["plan", "--world", world, "--n", "10"], capsys)
    assert_one_line_error(code, err, str(world), "no queries", "--start")


@pytest.mark.parametrize(
    "param,needle",
    [("gap", "key=value"), ("gapp=0.1", "gapp"), ("gap=wide", "gap='wide'"), ("walls=4", "walls"),
     ("walls=2.5", "walls='2.5'"), ("min_spacing=0.5", "min_spacing=0.5")],
)
def test_bad_param(tmp_path: Path, capsys, param: str, needle: str) -> None:
    out = tmp_path / "w.json"
    code, _, err = run(["world", "generate", "--family", "narrow2d", "--param", param, "--out", out], capsys)
    assert_one_line_error(code, err, needle)
    assert not out.exists()


def test_generate_bad_inputs(tmp_path: Path, capsys) -> None:
    code, _, err = run(["world", "generate", "--family", "narrow9d", "--out", tmp_path / "w.json"], capsys)
    assert_one_line_error(code, err, "narrow9d")
    code, _, err = run(["world", "generate", "--family", "narrow2d", "--out", tmp_path / "w.yaml"], capsys)
    assert_one_line_error(code, err, "w.yaml", ".json")
    code, _, err = run(["world", "generate", "--family", "narrow2d", "--out", tmp_path / "no" / "w.json"], capsys)
    assert_one_line_error(code, err, "does not exist")
    code, _, err = run(["world", "generate", "--family", "narrow2d", "--seed", "-2", "--out", tmp_path / "w.json"], capsys)
    assert_one_line_error(code, err, "seed", "-2")
    code, _, err = run(["world", "generate", "--out", tmp_path / "w.json"], capsys)
    assert_one_line_error(code, err, "--family")


@pytest.mark.parametrize("which", ["--start", "--goal"])
def test_start_without_goal(wall_world: Path, capsys, which: str) -> None:
    code, _, err = run(["plan", "--world", wall_world, which, "0.1,0.5", "--n", "10"], capsys)
    assert_one_line_error(code, err, "--start", "--goal")


@pytest.mark.parametrize("flag", ["--json", "--plot"])
def test_output_directory_missing(wall_world: Path, tmp_path: Path, capsys, flag: str) -> None:
    target = tmp_path / "nodir" / "out.file"
    code, _, err = run(["plan", "--world", wall_world, "--n", "10", flag, target], capsys)
    assert_one_line_error(code, err, str(target.parent), "does not exist")


def test_unknown_option(capsys) -> None:
    code, _, err = run(["plan", "--bogus", "1"], capsys)
    assert_one_line_error(code, err, "--bogus")


def test_version(capsys) -> None:
    code, out, _ = run(["--version"], capsys)
    assert code == 0 and out.startswith("cprm, version ")


# -- demo ---------------------------------------------------------------------------------


def test_demo_runs_the_reduced_benchmark(tmp_path: Path, capsys) -> None:
    out_dir = tmp_path / "demo" / "nested"
    code, out, err = run(["demo", "--out", out_dir, "--problems", "2"], capsys)
    assert code == 0, err
    assert "Traceback" not in err
    for name in ("results.json", "summary.json", "runs.json", "report.md", "success_vs_time.png", "cost_vs_time.png",
                 "example.png", "headline.md"):
        assert (out_dir / name).exists(), name
    methods = set(json.loads((out_dir / "results.json").read_text())["methods"])
    assert {"uniform", "hybrid", "critical", "critical-local"} <= methods
    report = (out_dir / "report.md").read_text()
    assert "| critical |" in report and "success_vs_time.png" in report
    assert out.rstrip().splitlines()[-1].startswith("files:")


# -- a real process -----------------------------------------------------------------------


def _subprocess(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    assert CPRM.exists(), f"console script not found at {CPRM}"
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([str(CPRM), *map(str, args)], cwd=cwd, capture_output=True, text=True, env=env, timeout=120)


def test_subprocess_bad_inputs_have_no_traceback(wall_world: Path, tmp_path: Path) -> None:
    p = _subprocess(["plan", "--world", wall_world, "--start", "0.1,0.5", "--goal", "0.5,0.9", "--n", "20"], tmp_path)
    assert_one_line_error(p.returncode, p.stderr, "goal", "(0.5, 0.9)", "collision")
    assert p.stdout == ""
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    p = _subprocess(["plan", "--world", binary], tmp_path)
    assert_one_line_error(p.returncode, p.stderr, str(binary))


def test_subprocess_generate_and_no_path(tmp_path: Path) -> None:
    p = _subprocess(["world", "generate", "--family", "narrow2d", "--param", "gap=0.005", "--param", "walls=3",
                     "--out", "w.json"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert "wrote w.json" in p.stdout
    p = _subprocess(["plan", "--world", "w.json", "--n", "5", "--json", "r.json"], tmp_path)
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr
    result = json.loads((tmp_path / "r.json").read_text())
    assert result["success"] is False and result["cost"] is None


def test_missing_choice_option_is_one_line(tmp_path: Path, capsys) -> None:
    code, _, err = run(["world", "generate", "--out", tmp_path / "w.json"], capsys)
    assert_one_line_error(code, err, "Missing option '--family'", "narrow2d", "narrow3d")


def test_bare_command_prints_help(capsys) -> None:
    code, out, err = run([], capsys)
    assert code == 2
    assert "Usage: cprm" in err and "plan" in err and "cprm: error" not in err


def test_plot_with_unknown_extension(wall_world: Path, tmp_path: Path, capsys) -> None:
    target = tmp_path / "plan.file"
    code, _, err = run(["plan", "--world", wall_world, "--n", "10", "--plot", target], capsys)
    assert_one_line_error(code, err, str(target), "'.file'", "png")
    assert not target.exists()


def test_plot_formats(wall_world: Path, tmp_path: Path, capsys) -> None:
    for name, magic in (("p.PNG", PNG_SIGNATURE), ("p.svg", b"<?xml"), ("p.pdf", b"%PDF")):
        code, _, err = run(["plan", "--world", wall_world, "--n", "50", "--plot", tmp_path / name], capsys)
        assert code in (0, 1), err
        assert (tmp_path / name).read_bytes().startswith(magic)


def test_too_fine_resolution_and_absurd_bounds_are_rejected(tmp_path: Path, capsys) -> None:
    world = tmp_path / "w.json"
    assert run(["world", "generate", "--family", "narrow2d", "--out", world], capsys)[0] == 0
    code, _, err = run(["plan", "--world", world, "--resolution", "1e-20"], capsys)
    assert_one_line_error(code, err, "resolution", "too fine")
    huge = tmp_path / "huge.json"
    huge.write_text(json.dumps({"format": "cprm-box-world", "version": 1, "bounds": [[0, 1e308], [0, 1e308]], "boxes": []}))
    code, _, err = run(["plan", "--world", huge, "--start", "1,1", "--goal", "2,2"], capsys)
    assert_one_line_error(code, err, "bounds", "sides between")


def test_plan_on_a_ros_map(tmp_path: Path, capsys) -> None:
    ros = map_path("tb3_world")
    out = tmp_path / "r.json"
    code, _, err = run(["plan", "--world", ros, "--start", "-2,-0.5", "--goal", "1.5,0.5", "--n", "1500", "--json", out], capsys)
    assert code == 0, err
    result = json.loads(out.read_text())
    assert result["collision_config"]["resolution"] == pytest.approx(0.005 * 19.2)
    code, _, err = run(["plan", "--world", ros, "--start", "-9,-9", "--goal", "1.5,0.5"], capsys)
    assert_one_line_error(code, err, "start", "(-9, -9)")
