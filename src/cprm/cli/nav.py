"""``cprm train-policy``, ``eval-policy`` and ``execute``: the PRM-RL navigation policy."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import click
import numpy as np

from cprm.cli.app import command
from cprm.errors import CprmInputError
from cprm.io import check_figure_path, check_output_file, write_json


@command("train-policy")
@click.option("--preset", default="office-ppo", show_default=True, help="Policy preset name or a .toml file.")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Run folder: checkpoint, log, and the best policy as policy.pt.")
@click.option("--resume", is_flag=True, help="Continue the run in --out from its last checkpoint.")
@click.option("--timesteps", type=click.IntRange(min=1), default=None, help="Override the preset's total timesteps.")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def train_policy(preset: str, out_dir: str, resume: bool, timesteps: int | None, no_progress: bool) -> None:
    """Train the navigation policy with PPO (curriculum on goal distance, periodic evaluation)."""
    from cprm.nav.training import load_policy_preset
    from cprm.nav.training import train_policy as run

    path = run(load_policy_preset(preset), out_dir, resume=resume, progress=not no_progress,
               total_timesteps=timesteps, echo=lambda s: click.echo(s, err=True))
    click.echo(f"wrote {path}")


def parse_distances(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CprmInputError(f"--distances {text!r} must be comma-separated metres, e.g. 1,2.5,5") from None
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise CprmInputError(f"--distances {text!r} must be positive numbers")
    return values


@command("eval-policy")
@click.option("--policy", default="office-ppo", show_default=True, help="Shipped policy name or a .pt file.")
@click.option("--preset", default="office-ppo", show_default=True, help="Policy preset whose floors to use.")
@click.option("--split", type=click.Choice(["test", "validation", "train"]), default="test", show_default=True,
              help="Which of the preset's floor lists (test floors are never trained on).")
@click.option("--floor", "floor_files", multiple=True, help="Evaluate on these floor files instead (repeatable).")
@click.option("--distances", default="1,2.5,5,7.5,10", show_default=True, help="Goal distances (m).")
@click.option("--episodes", type=click.IntRange(min=1), default=200, show_default=True, help="Episodes per distance.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--no-noise", is_flag=True, help="Evaluate without the noise model.")
@click.option("--by-floor", is_flag=True, help="Also a table per map, and one for the procedural floors together.")
@click.option("--by-way", is_flag=True,
              help="Also rates by how much longer than straight the shortest way to the goal is (a Dijkstra per goal).")
@click.option("--json", "json_out", type=click.Path(dir_okay=False), default=None, help="Write the results as JSON.")
@click.option("--plot", "plot_out", type=click.Path(dir_okay=False), default=None,
              help="Draw success, collision and time against distance.")
def eval_policy(policy: str, preset: str, split: str, floor_files: tuple[str, ...], distances: str, episodes: int,
                seed: int, no_noise: bool, by_floor: bool, by_way: bool, json_out: str | None,
                plot_out: str | None) -> None:
    """Success, collision and time to goal of a navigation policy against goal distance."""
    from cprm.nav.evaluation import by_way as way_rows
    from cprm.nav.evaluation import format_table, format_way_table, run_episodes, summarise, to_json
    from cprm.nav.floors import FloorSet
    from cprm.nav.policy import load_policy
    from cprm.nav.training import load_policy_preset

    if json_out:
        check_output_file(json_out)
    if plot_out:
        check_figure_path(plot_out)
    dist = parse_distances(distances)
    if floor_files:
        worlds = [load_floor(f) for f in floor_files]
        where = ", ".join(floor_files)
        groups = {f: [k] for k, f in enumerate(floor_files)}
    else:
        spec = getattr(load_policy_preset(preset), split)
        worlds = spec.worlds()
        where = f"{preset} {split} floors ({len(spec.office_seeds)} office seeds, maps: {', '.join(spec.maps) or 'none'})"
        n_office = len(spec.office_seeds)
        groups = {f"{n_office} procedural office floors": list(range(n_office))} if n_office else {}
        groups.update({f"map {m}": [n_office + k] for k, m in enumerate(spec.maps)})
    nav = load_policy(policy)
    config = nav.config.without_noise() if no_noise else nav.config
    floors = FloorSet(worlds, nav.config.robot.radius)
    episodes_run = run_episodes(nav, floors, dist, episodes, seed, config, ways=by_way)
    results = summarise(episodes_run)
    click.echo(f"policy {policy} on {where}, {'no noise' if no_noise else 'noise on'}, seed {seed}")
    click.echo(format_table(results))
    parts = {}
    if by_floor:
        for name, members in groups.items():
            parts[name] = summarise(episodes_run, np.array(members))
            click.echo(f"\n{name}:")
            click.echo(format_table(parts[name]))
    ways = way_rows(episodes_run) if by_way else []
    if ways:
        click.echo("\nepisodes: success (collisions), by the shortest way's length over the straight distance:")
        click.echo(format_way_table(ways))
    if json_out:
        write_json(json_out, {"policy": policy, "floors": where, "noise": not no_noise, "seed": seed,
                              "results": to_json(results), "by_floor": {k: to_json(v) for k, v in parts.items()},
                              "by_way": to_json(ways)})
    if plot_out:
        from cprm.nav.plots import plot_evaluation

        plot_evaluation(plot_out, results, f"{policy}: {where}")


def load_floor(path: str, user: str = "this command") -> Any:
    """A floor plan file, or one line saying that ``user`` needs one."""
    from cprm.worlds import load_world
    from cprm.worlds.grid import GridWorld

    world = load_world(path)
    if not isinstance(world, GridWorld) or world.dim != 2:
        raise CprmInputError(f"{path}: {user} needs a 2D floor plan (a ROS map .yaml or a grid .npz)")
    return world


def read_path(path: str) -> np.ndarray:
    """Waypoints from a ``cprm plan --json`` file (its ``path``) or a text file of x,y rows."""
    p = Path(path)
    if not p.is_file():
        raise CprmInputError(f"{path}: path file not found")
    if p.suffix == ".json":
        try:
            data = json.loads(p.read_text())
            points = np.asarray(data["path"], dtype=np.float64)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            raise CprmInputError(f"{path}: expected a cprm plan JSON with a 'path' list of [x, y] waypoints") from None
    else:
        try:
            points = np.loadtxt(p, delimiter=",", ndmin=2)
        except ValueError:
            raise CprmInputError(f"{path}: expected one 'x,y' waypoint per line") from None
    if points.ndim != 2 or points.shape[1] < 2 or len(points) < 2 or not np.all(np.isfinite(points)):
        raise CprmInputError(f"{path}: a path needs at least 2 finite x,y waypoints, got shape {points.shape}")
    return points[:, :2]


@command("execute")
@click.option("--world", "world_path", required=True, help="Floor plan (ROS map .yaml or grid .npz).")
@click.option("--path", "path_file", required=True, help="Waypoints: a `cprm plan --json` file or x,y lines.")
@click.option("--policy", default="office-ppo", show_default=True, help="Shipped policy name or a .pt file.")
@click.option("--trials", type=click.IntRange(min=1), default=20, show_default=True, help="Runs of the path, all at once.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--no-noise", is_flag=True, help="Run without the noise model.")
@click.option("--json", "json_out", type=click.Path(dir_okay=False), default=None)
@click.option("--plot", "plot_out", type=click.Path(dir_okay=False), default=None, help="Draw the runs' traces.")
def execute(world_path: str, path_file: str, policy: str, trials: int, seed: int, no_noise: bool,
            json_out: str | None, plot_out: str | None) -> None:
    """Run the policy waypoint to waypoint along a path, TRIALS times, and report the success rate."""
    from cprm.nav.floors import FloorSet
    from cprm.nav.policy import load_policy
    from cprm.nav.rollout import execute_path

    if json_out:
        check_output_file(json_out)
    if plot_out:
        check_figure_path(plot_out)
    world = load_floor(world_path)
    waypoints = read_path(path_file)
    nav = load_policy(policy)
    floors = FloorSet([world], nav.config.robot.radius)
    bad = np.flatnonzero(floors.collides(waypoints, 0))
    if bad.size:
        raise CprmInputError(f"{path_file}: waypoint {bad[0]} {waypoints[bad[0]].tolist()} is in collision for the "
                             f"robot of radius {nav.config.robot.radius} m")
    config = nav.config.without_noise() if no_noise else nav.config
    res = execute_path(nav, floors, 0, waypoints, trials, np.random.default_rng(seed), config)
    ok = res.reached
    t = f", mean time {res.seconds[ok].mean():.1f} s" if ok.any() else ""
    click.echo(f"{path_file}: {ok.sum()} of {trials} runs arrived ({res.success_rate:.0%}), "
               f"{res.collided.sum()} collided, {(~ok & ~res.collided).sum()} timed out{t}")
    if json_out:
        write_json(json_out, {"world": world_path, "path": waypoints.tolist(), "policy": policy, "trials": trials,
                              "seed": seed, "noise": not no_noise, "success_rate": res.success_rate,
                              "reached": ok.tolist(), "collided": res.collided.tolist(),
                              "waypoint": res.waypoint.tolist(), "seconds": res.seconds.tolist()})
    if plot_out:
        from cprm.nav.plots import plot_floor_plan

        plot_floor_plan(plot_out, world, np.zeros((0, 2)), np.zeros((0, 2)), waypoints, waypoints[0], waypoints[-1],
                        f"{policy}: {ok.sum()}/{trials} runs arrived", traces=res.traces, reached=ok)
    sys.exit(0 if ok.all() else 1)
