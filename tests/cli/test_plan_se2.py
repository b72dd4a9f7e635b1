"""``cprm plan --robot l-shape`` and ``cprm world`` on wall worlds: plans checked against
the exact L, and one-line errors for bad poses and robots a model does not fit."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run
from cprm.collision import CollisionChecker
from cprm.validation import validate_path
from cprm.worlds import load_world, save_world
from cprm.worlds.walls import WallWorld

START, GOAL = "0.3,0.25,0.0", "0.3,0.68,0.0"


@pytest.fixture(scope="module")
def slot(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One wall across the square at y = 0.5 with a 0.1 gap at x = 0.5."""
    path = tmp_path_factory.mktemp("w") / "slot.json"
    save_world(WallWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), centers=[[0.225, 0.5], [0.775, 0.5]],
                         angles=[0.0, 0.0], half=[[0.225, 0.0125], [0.225, 0.0125]]), path)
    return path


def test_l_robot_plan_crosses_the_slot_and_validates(slot: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "r.json"
    code, stdout, err = run(["plan", "--world", slot, "--robot", "l-shape", "--start", START, "--goal", GOAL,
                             "--n", "1500", "--json", out, "--plot", tmp_path / "p.png"], capsys)
    assert code == 0, (stdout, err)
    result = json.loads(out.read_text())
    assert result["success"] and result["robot"]["name"] == "l-shape"
    world = load_world(slot)
    checker = CollisionChecker.for_robot(world, "l-shape")
    path = np.array(result["path"])
    assert path.shape[1] == 3
    assert validate_path(world, checker.space, path, resolution=5e-4, robot=checker.robot).valid
    assert (tmp_path / "p.png").stat().st_size > 0


@pytest.mark.parametrize(("args", "message"), [
    (["--start", "0.3,0.25,nan", "--goal", GOAL], "contains NaN"),
    (["--start", "0.3,0.25", "--goal", GOAL], "needs 3 values"),
    (["--start", "0.5,0.5,0.0", "--goal", GOAL], "in collision"),
    (["--start", START, "--goal", GOAL, "--robot-radius", "0.01"], "cannot be combined"),
    (["--start", START, "--goal", GOAL, "--planner", "critical", "--model", "narrow2d-local"], "positions only"),
])
def test_bad_poses_and_robots_get_one_line_errors(slot: Path, capsys, args: list[str], message: str) -> None:
    code, _, err = run(["plan", "--world", slot, "--robot", "l-shape", "--n", "200", *args], capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_an_se2_model_refuses_the_point_robot(slot: Path, capsys) -> None:
    code, _, err = run(["plan", "--world", slot, "--start", "0.3,0.25", "--goal", "0.3,0.7", "--planner", "critical",
                        "--model", "voronoi2d-se2", "--n", "200"], capsys)
    assert code == 2 and "voronoi2d-se2" in err and len(err.strip().splitlines()) == 1, err


def test_world_generate_stores_an_l_query_and_show_draws_it(tmp_path: Path, capsys) -> None:
    out = tmp_path / "v.json"
    code, stdout, err = run(["world", "generate", "--family", "voronoi2d", "--seed", "4", "--out", out], capsys)
    assert code == 0 and "walls" in stdout, err
    world = load_world(out)
    assert isinstance(world, WallWorld) and len(world.queries) == 1
    checker = CollisionChecker.for_robot(world, "l-shape")
    q = world.queries[0]
    assert checker.check_states(np.array([q.start, q.goal])).all()
    hops = world.region_hops()
    assert hops[world.region_of(q.start[:2])[0], world.region_of(q.goal[:2])[0]] >= min(3, hops.max())
    code, _, err = run(["world", "show", out, "--out", tmp_path / "v.png"], capsys)
    assert code == 0, err


def test_label_command_labels_l_robot_roadmaps(tmp_path: Path, capsys) -> None:
    from cprm.labels.store import load_labelled_world, read_manifest

    out = tmp_path / "ds"
    code, stdout, err = run(["label", "--family", "voronoi2d", "--robot", "l-shape", "--worlds", "1", "--n", "150",
                             "--roots", "30", "--workers", "1", "--out", out], capsys)
    assert code == 0, err
    assert read_manifest(out)["config"]["robot"] == "l-shape"
    lw = load_labelled_world(out, 0)
    assert isinstance(lw.world, WallWorld) and lw.states.shape == (150, 3)
    checker = CollisionChecker.for_robot(lw.world, "l-shape")
    assert checker.check_states(lw.states).all()  # the roadmap's states are free poses of the L
