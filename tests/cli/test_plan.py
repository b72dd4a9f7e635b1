"""``cprm plan`` with every planner of the registry, robots, outputs and its error messages."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run
from cprm.collision import CollisionChecker
from cprm.maps import map_path
from cprm.robots import RigidBody
from cprm.spaces import BoxSpace
from cprm.validation import validate_path
from cprm.worlds import generate_world, load_world, save_world

MAPS = map_path("tb3_world").parent  # the shipped real maps


@pytest.fixture(scope="module")
def narrow(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("w") / "narrow.json"
    save_world(generate_world("narrow2d", 12345, {"walls": 2}), path)
    return path


@pytest.mark.parametrize("planner", ["critical", "critical-local"])
def test_critical_planner_from_the_command_line(narrow: Path, tmp_path: Path, capsys, planner: str) -> None:
    out = tmp_path / "r.json"
    code, stdout, err = run(["plan", "--world", narrow, "--planner", planner, "--model", "narrow2d-local", "--n", "300",
                             "--lam", "3", "--candidates-per-sample", "5", "--json", out, "--plot", tmp_path / "p.png"],
                            capsys)
    assert code == 0, (stdout, err)
    result = json.loads(out.read_text())
    assert result["planner"] == planner and result["success"]
    assert result["config"]["lam"] == 3 and result["config"]["gamma"] == 5
    assert {"predict", "features", "network"} <= set(result["timings"])
    world = load_world(narrow)
    assert validate_path(world, BoxSpace(world.bounds), np.array(result["path"]), resolution=5e-4).valid


def test_critical_exact_needs_an_exact_model(narrow: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", narrow, "--planner", "critical-exact", "--model", "narrow2d-local"], capsys)
    assert code == 2 and "--model" in err and "exact-input model" in err
    code, _, err = run(["plan", "--world", narrow, "--planner", "critical"], capsys)
    assert code == 2 and "needs --model" in err


def test_planner_fields_map_to_their_flags(narrow: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", narrow, "--planner", "critical", "--model", "narrow2d-local",
                        "--candidates-per-sample", "0.5"], capsys)
    assert code == 2 and err.startswith("cprm: error: --candidates-per-sample (Γ")
    code, _, err = run(["plan", "--world", narrow, "--gamma-multiplier", "-1"], capsys)
    assert code == 2 and err.startswith("cprm: error: --gamma-multiplier must be a positive number")


def test_knearest_reports_k_not_a_radius(narrow: Path, capsys) -> None:
    code, out, _ = run(["plan", "--world", narrow, "--connection", "knearest", "--n", "500", "--seed", "1"], capsys)
    assert code in (0, 1)
    assert "k=" in out and "r_n=" not in out
    code, out, _ = run(["plan", "--world", narrow, "--n", "500", "--seed", "1"], capsys)
    assert "r_n=" in out and " k=" not in out


def test_summary_phases_add_up(narrow: Path, capsys) -> None:
    code, out, _ = run(["plan", "--world", narrow, "--n", "800"], capsys)
    assert "prepare" in out and "build" in out and "query" in out and "= total" in out


def test_stored_query_in_collision_names_file_and_query(tmp_path: Path, capsys) -> None:
    world = generate_world("narrow2d", 1, {"walls": 1})
    wall = world.mins[0]
    world.queries[0].start = np.array([wall[0] + 0.01, 0.001 + wall[1]])  # inside the wall's lower box
    path = tmp_path / "bad.json"
    save_world(world, path)
    code, _, err = run(["plan", "--world", path, "--n", "50"], capsys)
    assert code == 2 and f"{path}: query 0: start" in err and "collision" in err


def test_world_show_draws_box_worlds_and_ros_maps(narrow: Path, tmp_path: Path, capsys) -> None:
    for src in (narrow, MAPS / "tb3_world.yaml"):
        out = tmp_path / f"{src.stem}.png"
        code, stdout, err = run(["world", "show", src, "--out", out], capsys)
        assert code == 0, err
        assert out.read_bytes().startswith(b"\x89PNG") and f"wrote {out}" in stdout
    code, _, err = run(["world", "show", narrow, "--out", tmp_path / "x.nope"], capsys)
    assert code == 2 and "'.nope'" in err


def test_robot_radius_keeps_the_footprint_clear_on_a_ros_map(tmp_path: Path, capsys) -> None:
    ros = MAPS / "tb3_world.yaml"
    out = tmp_path / "r.json"
    code, _, err = run(["plan", "--world", ros, "--start", "-2,-0.5", "--goal", "1.5,0.5", "--n", "2000",
                        "--robot-radius", "0.1", "--json", out], capsys)
    assert code == 0, err
    result = json.loads(out.read_text())
    assert result["robot"]["radii"] == [0.1]
    world = load_world(ros)
    disc = RigidBody.ball(0.1, 2)
    path = np.array(result["path"])
    assert validate_path(world, BoxSpace(world.bounds), path, resolution=0.01, robot=disc).valid
    # The disc's clearance is real: its path keeps 0.1 m from the walls, which a point's need not.
    d = world.distance_field[tuple(world.cell_index(path)[0].T)]
    assert d.min() >= 0.1 - world.resolution * np.sqrt(2)
    code, _, err = run(["plan", "--world", ros, "--start", "-2,-0.5", "--goal", "1.5,0.5", "--robot-radius", "0"], capsys)
    assert code == 2 and "--robot-radius must be a positive number" in err
    # A start that a point may take but the disc may not is refused for the disc.
    checker = CollisionChecker(world, BoxSpace(world.bounds), disc)
    free = world.cell_centers()[(world.distance_field > 0.04) & (world.distance_field < 0.06)]
    s = free[0]
    assert not checker.check_states(s[None])[0]
    code, _, err = run(["plan", "--world", ros, "--start", f"{s[0]},{s[1]}", "--goal", "1.5,0.5",
                        "--robot-radius", "0.1"], capsys)
    assert code == 2 and "start" in err


def test_save_roadmap_needs_json(narrow: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", narrow, "--save-roadmap"], capsys)
    assert code == 2 and "--save-roadmap needs --json" in err


def test_ompl_planner_from_the_command_line(narrow: Path, tmp_path: Path, capsys) -> None:
    pytest.importorskip("ompl")
    out = tmp_path / "o.json"
    code, stdout, err = run(["plan", "--world", narrow, "--planner", "ompl-prmstar", "--time-limit", "5", "--json", out],
                            capsys)
    assert code in (0, 1), err
    result = json.loads(out.read_text())
    assert result["planner"] == "ompl-prmstar" and "milestones" in stdout
