"""The navigation commands end to end: train-policy (tiny, resumable), eval-policy,
plan --planner prm-rl, execute, and their one-line errors."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch

from cli_runner import run
from cprm.nav.config import NavConfig
from cprm.nav.floors import FloorSet
from cprm.nav.policy import NavPolicy, build_actor
from cprm.worlds.grid_io import load_ros_map

SMALL_FLOOR = ["--param", "size_min=20", "--param", "size_max=20"]


@pytest.fixture(scope="module")
def floor(tmp_path_factory):
    from cprm.cli import main

    d = tmp_path_factory.mktemp("floor")
    main(["world", "generate", "--family", "office", "--seed", "5", *SMALL_FLOOR, "--out", str(d / "f.yaml")])
    return d / "f.yaml"


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    """A small random policy: the commands' plumbing does not depend on its skill."""
    torch.manual_seed(0)
    cfg = NavConfig()
    p = NavPolicy(build_actor(cfg.observation_size, [16], "tanh"), cfg, [16], "tanh")
    return p.save(tmp_path_factory.mktemp("policy") / "tiny.pt")


def two_free_points(floor_path, distance=3.0):
    fs = FloorSet([load_ros_map(floor_path)], 0.3)
    rng = np.random.default_rng(0)
    xy, cells = fs.sample_starts(rng, 0, 1)
    g, found = fs.sample_goals(rng, 0, cells, distance - 0.2, distance + 0.2)
    assert found.all()
    return xy[0], g[0]


def test_plan_prm_rl_and_execute(floor, policy_file, tmp_path, capsys):
    s, g = two_free_points(floor)
    out = tmp_path / "plan.json"
    code, text, err = run(["plan", "--planner", "prm-rl", "--world", floor, "--start", f"{s[0]},{s[1]}",
                           "--goal", f"{g[0]},{g[1]}", "--policy", policy_file, "--n", 30, "--trials", 2,
                           "--headings", "spread", "--json", out, "--save-roadmap", "--plot", tmp_path / "plan.png"],
                          capsys)
    assert code in (0, 1), err
    assert "directed edges of" in text and "rollouts" in text
    data = json.loads(out.read_text())
    assert data["planner"] == "prm-rl" and data["roadmap"]["nodes"] == 30
    assert data["config"]["trials"] == 2 and data["config"]["headings"] == "spread"
    assert (tmp_path / "plan.png").stat().st_size > 0
    # execute runs any path given as x,y lines
    path = tmp_path / "path.csv"
    path.write_text(f"{s[0]},{s[1]}\n{g[0]},{g[1]}\n")
    code, text, err = run(["execute", "--world", floor, "--path", path, "--policy", policy_file, "--trials", 4,
                           "--json", tmp_path / "ex.json", "--plot", tmp_path / "ex.png"], capsys)
    assert code in (0, 1), err
    assert "of 4 runs arrived" in text
    ex = json.loads((tmp_path / "ex.json").read_text())
    assert len(ex["reached"]) == 4 and ex["success_rate"] == np.mean(ex["reached"])
    assert (tmp_path / "ex.png").stat().st_size > 0


def test_eval_policy_on_a_floor_file(floor, policy_file, tmp_path, capsys):
    code, text, err = run(["eval-policy", "--policy", policy_file, "--floor", floor, "--distances", "2,4",
                           "--episodes", 10, "--by-way", "--json", tmp_path / "e.json", "--plot", tmp_path / "e.png"],
                          capsys)
    assert code == 0, err
    assert "| 2 |" in text and "| 4 |" in text and "way ≥ 3×" in text
    data = json.loads((tmp_path / "e.json").read_text())
    rows = data["results"]
    assert [r["distance"] for r in rows] == [2.0, 4.0]
    for r in rows:
        assert r["success"] + r["collision"] + r["timeout"] == pytest.approx(1.0)
    # every episode of a distance falls in one way bin
    for r in rows:
        assert sum(w["episodes"] for w in data["by_way"] if w["distance"] == r["distance"]) == r["episodes"]


def test_train_policy_is_resumable(tmp_path, capsys):
    preset = tmp_path / "tiny.toml"
    preset.write_text("""
name = "tiny"
eval_every = 256
eval_episodes = 5
[train]
office_seeds = [1]
office_params = {size_min = 20.0, size_max = 20.0}
[validation]
office_seeds = [2]
office_params = {size_min = 20.0, size_max = 20.0}
[test]
office_seeds = [3]
[ppo]
n_envs = 8
n_steps = 16
batch_size = 64
n_epochs = 1
hidden = [16]
total_timesteps = 256
""")
    out = tmp_path / "run"
    code, text, err = run(["train-policy", "--preset", preset, "--out", out, "--no-progress"], capsys)
    assert code == 0, err
    assert (out / "policy.pt").is_file() and (out / "checkpoint.zip").is_file()
    first = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert first[-1]["timesteps"] >= 256
    code, _, err = run(["train-policy", "--preset", preset, "--out", out, "--no-progress"], capsys)
    assert code == 2 and "--resume" in err
    code, _, err = run(["train-policy", "--preset", preset, "--out", out, "--resume", "--timesteps", 512,
                        "--no-progress"], capsys)
    assert code == 0, err
    rows = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert rows[-1]["timesteps"] >= 512 and rows[-1]["timesteps"] > first[-1]["timesteps"]


@pytest.mark.parametrize("argv, message", [
    (["eval-policy", "--distances", "2,x"], "--distances '2,x' must be comma-separated"),
    (["eval-policy", "--distances", "-1"], "positive numbers"),
    (["eval-policy", "--policy", "nope"], "unknown policy 'nope'"),
    (["eval-policy", "--preset", "nope"], "unknown policy preset 'nope'"),
    (["execute", "--world", "FLOOR", "--path", "missing.json"], "missing.json: path file not found"),
    (["execute", "--world", "FLOOR", "--path", "BADPATH"], "is in collision"),
    (["execute", "--world", "FLOOR", "--path", "SHORT"], "at least 2 finite"),
    (["plan", "--planner", "prm-rl", "--world", "BOXES", "--start", "0.1,0.5", "--goal", "0.9,0.5"],
     "needs a 2D floor plan"),
    (["plan", "--planner", "prm-rl", "--world", "FLOOR", "--start", "0,0", "--goal", "3,3"], "start .* collision"),
    (["plan", "--planner", "prm-rl", "--world", "FLOOR", "--start", "1,1", "--goal", "2,2", "--trials", "0"],
     "--trials must be an integer >= 1"),
    (["plan", "--planner", "prm-rl", "--world", "FLOOR", "--start", "1,1", "--goal", "2,2", "--model", "x"],
     "--model does not apply to planner prm-rl"),
    (["plan", "--planner", "prm-rl", "--world", "FLOOR", "--start", "1,1", "--goal", "2,2", "--robot-radius", "2"],
     "--robot-radius does not apply"),
    (["plan", "--planner", "uniform", "--world", "BOXES", "--trials", "3"], "--trials applies only to the policy planners"),
    (["plan", "--planner", "uniform", "--world", "BOXES", "--headings", "spread"],
     "--headings applies only to the policy planners"),
    (["execute", "--world", "FLOOR", "--path", "BADPATH", "--seed", "-1"], "--seed"),
    (["train-policy", "--out", "OUT", "--timesteps", "0"], "--timesteps"),
])
def test_errors_are_one_line(argv, message, floor, policy_file, tmp_path, capsys):
    from cprm.worlds import generate_world, save_world

    boxes = tmp_path / "boxes.json"
    save_world(generate_world("narrow2d", 0), boxes)
    (tmp_path / "bad.csv").write_text("0,0\n3,3\n")
    (tmp_path / "short.csv").write_text("3,3\n")
    subs = {"FLOOR": str(floor), "BOXES": str(boxes), "BADPATH": str(tmp_path / "bad.csv"),
            "SHORT": str(tmp_path / "short.csv"), "missing.json": str(tmp_path / "missing.json")}
    argv = [subs.get(a, a) for a in argv]
    argv = [str(tmp_path / "run") if a == "OUT" else a for a in argv]
    if "--policy" not in argv and argv[0] != "train-policy" and argv[1:3] != ["--planner", "uniform"]:
        argv += ["--policy", str(policy_file)]
    code, _, err = run(argv, capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert re.search(message, err), err


def test_label_floors_and_plan_with_critical_prm_rl(floor, policy_file, tmp_path, capsys):
    from cprm.learning.model import CriticalityModel
    from cprm.learning.preset import Preset

    code, text, err = run(["label", "--family", "office", *SMALL_FLOOR, "--worlds", 2, "--n", 40, "--roots", 10,
                           "--local-planner", "straight", "--shard-size", 1, "--workers", 1,
                           "--out", tmp_path / "sl"], capsys)
    assert code == 0, err
    assert "2 shards written" in text
    code, _, err = run(["label", "--family", "narrow2d", "--worlds", 1, "--local-planner", "straight",
                        "--out", tmp_path / "x"], capsys)
    assert code == 2 and "--local-planner applies only to floor-plan families" in err
    preset = Preset.from_dict({"name": "floor-tiny", "family": "office",
                               "features": {"kind": "local", "dim": 2, "cell_size": 0.1, "patch": 10},
                               "network": {"type": "mlp", "hidden": [8]}, "planner": {"lam": 2.0}})
    model = CriticalityModel.untrained(preset).save(tmp_path / "floor-tiny.pt")
    s, g = two_free_points(floor)
    out = tmp_path / "crit.json"
    code, text, err = run(["plan", "--planner", "critical-prm-rl", "--world", floor, "--start", f"{s[0]},{s[1]}",
                           "--goal", f"{g[0]},{g[1]}", "--policy", policy_file, "--model", model, "--n", 30,
                           "--trials", 2, "--separation", 0.5, "--json", out, "--plot", tmp_path / "crit.png"], capsys)
    assert code in (0, 1), err
    data = json.loads(out.read_text())
    k = round(2.0 * np.log(30))
    assert data["planner"] == "critical-prm-rl" and data["critical"] == list(range(k))
    assert data["config"]["separation"] == 0.5
    assert f"{k} critical" in text
    code, _, err = run(["plan", "--planner", "critical-prm-rl", "--world", floor, "--policy", policy_file], capsys)
    assert code == 2 and "needs --model" in err
    code, _, err = run(["plan", "--planner", "prm-rl", "--world", floor, "--policy", policy_file,
                        "--separation", 1], capsys)
    assert code == 2 and "--separation does not apply to planner prm-rl" in err
    code, _, err = run(["plan", "--world", floor, "--separation", 1], capsys)
    assert code == 2 and "--separation applies only to the learned policy planners, not to uniform" in err
