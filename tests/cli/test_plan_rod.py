"""``cprm plan --robot rod`` and ``cprm world generate --family narrow3d-rod``: a plan
checked by the independent validator with the rod's spheres, and one-line errors for
bad quaternions, a 2D world, and a stored query that is not a rod pose."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run
from cprm.collision import CollisionChecker
from cprm.validation import validate_path
from cprm.worlds import generate_world, load_world, save_world


@pytest.fixture(scope="module")
def wide(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A narrow3d-rod world with 0.16 holes, its stored query a pair of rod poses."""
    path = tmp_path_factory.mktemp("w") / "rod.json"
    save_world(generate_world("narrow3d-rod", 3, {"gap": 0.16}), path)
    return path


def test_rod_plan_from_the_stored_query_validates(wide: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "r.json"
    code, stdout, err = run(["plan", "--world", wide, "--robot", "rod", "--n", "1000", "--query-connection", "global",
                             "--json", out, "--plot", tmp_path / "p.png"], capsys)
    assert code == 0, (stdout, err)
    result = json.loads(out.read_text())
    assert result["success"] and result["robot"]["name"] == "rod" and "capsule" in result["robot"]
    world = load_world(wide)
    checker = CollisionChecker.for_robot(world, "rod")
    path = np.array(result["path"])
    assert path.shape[1] == 7
    np.testing.assert_allclose(np.linalg.norm(path[:, 3:], axis=1), 1.0)
    assert validate_path(world, checker.space, path, resolution=5e-4, robot=checker.robot).valid
    assert (tmp_path / "p.png").stat().st_size > 0


START = "0.125,0.5,0.5,0.7071,0,0,0.7071"
GOAL = "0.875,0.5,0.5,0.7071,0,0,0.7071"


@pytest.mark.parametrize(("args", "message"), [
    (["--start", "0.125,0.5,0.5,2,0,0,0", "--goal", GOAL], "has norm 2"),
    (["--start", "0.125,0.5,0.5,0,0,0,0", "--goal", GOAL], "has norm 0"),
    (["--start", START, "--goal", "0.875,0.5,0.5,nan,0,0,1"], "contains NaN"),
    (["--start", "0.125,0.5,0.5", "--goal", GOAL], "needs 7 values"),
    (["--start", "0.05,0.5,0.5,1,0,0,0", "--goal", GOAL], "in collision"),  # an end pokes out of the cube
    (["--start", START, "--goal", GOAL, "--robot-radius", "0.01"], "cannot be combined"),
    (["--planner", "critical", "--model", "narrow3d-local"], "positions only"),
])
def test_bad_rod_poses_get_one_line_errors(wide: Path, capsys, args: list[str], message: str) -> None:
    code, _, err = run(["plan", "--world", wide, "--robot", "rod", "--n", "100", *args], capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_rod_in_a_2d_world_and_a_point_query_are_refused(tmp_path: Path, capsys) -> None:
    flat = tmp_path / "flat.json"
    save_world(generate_world("narrow2d", 1), flat)
    code, _, err = run(["plan", "--world", flat, "--robot", "rod", "--n", "100"], capsys)
    assert code == 2 and "rod moves in 3D" in err and len(err.strip().splitlines()) == 1, err
    cube = tmp_path / "cube.json"
    save_world(generate_world("narrow3d", 1), cube)  # its stored query holds positions
    code, _, err = run(["plan", "--world", cube, "--robot", "rod", "--n", "100"], capsys)
    assert code == 2 and "query 0" in err and "needs 7 values" in err and len(err.strip().splitlines()) == 1, err


def test_world_generate_stores_a_rod_query(tmp_path: Path, capsys) -> None:
    out = tmp_path / "r.json"
    code, stdout, err = run(["world", "generate", "--family", "narrow3d-rod", "--seed", "2", "--out", out], capsys)
    assert code == 0 and "boxes" in stdout, err
    world = load_world(out)
    q = world.queries[0]
    assert q.start.shape == (7,)
    assert CollisionChecker.for_robot(world, "rod").check_states(np.stack([q.start, q.goal])).all()
    code, _, err = run(["world", "show", out, "--out", tmp_path / "r.png"], capsys)
    assert code == 0, err


def test_a_rod_model_refuses_the_point_robot(tmp_path: Path, capsys) -> None:
    cube = tmp_path / "cube.json"
    save_world(generate_world("narrow3d-rod", 1), cube)
    code, _, err = run(["plan", "--world", cube, "--start", "0.1,0.5,0.5", "--goal", "0.9,0.5,0.5",
                        "--planner", "critical", "--model", "narrow3d-se3-exact", "--n", "100"], capsys)
    assert code == 2 and "narrow3d-se3-exact" in err and len(err.strip().splitlines()) == 1, err
