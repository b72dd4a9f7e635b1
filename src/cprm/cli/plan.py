"""``cprm plan``: one query with any planner of the registry, on any world file."""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

import click
import numpy as np

from cprm import __version__
from cprm.cli.app import command, gamma_multiplier_option, options, parse_state, resolution_option
from cprm.collision import CollisionChecker, CollisionConfig
from cprm.errors import CprmInputError
from cprm.io import check_figure_path, check_output_file, write_json
from cprm.planners.base import PRMConfig, config_dict
from cprm.planners.critical import CriticalConfig
from cprm.planners.registry import LEARNED, METHODS, OMPL_METHODS, POLICY_METHODS, make
from cprm.roadmap import RoadmapConfig
from cprm.robots import ROBOTS, RigidBody
from cprm.spaces import BoxSpace
from cprm.worlds import World, load_world


def endpoints(world: World, start: str | None, goal: str | None, source: str) -> tuple[np.ndarray, np.ndarray, str]:
    """Start and goal typed by the user, or the world's first stored query, with a label
    that error messages put in front of them."""
    if (start is None) != (goal is None):
        raise CprmInputError("give both --start and --goal, or neither to use the world's first query")
    if start is not None and goal is not None:
        return parse_state(start, "start"), parse_state(goal, "goal"), ""
    queries = getattr(world, "queries", [])
    if not queries:
        raise CprmInputError(f"{source}: the world has no queries; pass --start and --goal")
    return queries[0].start, queries[0].goal, f"{source}: query 0: "


def make_checker(world: World, robot: str, robot_radius: float | None, collision: CollisionConfig) -> CollisionChecker:
    """A named robot (``point``, ``l-shape`` or ``rod``), or a disc/sphere robot of
    ``robot_radius`` (obstacles grow by it)."""
    if robot != "point":
        if robot_radius is not None:
            raise CprmInputError(f"--robot-radius makes a disc robot; it cannot be combined with --robot {robot}")
        return CollisionChecker.for_robot(world, robot, collision)
    if robot_radius is None:
        return CollisionChecker.point_robot(world, collision)
    if not (robot_radius > 0 and math.isfinite(robot_radius)):
        raise CprmInputError(f"robot_radius must be a positive number, got {robot_radius}", field="robot_radius")
    return CollisionChecker(world, BoxSpace(world.bounds), RigidBody.ball(robot_radius, world.dim), collision)


def summary(result: Any, connection: str) -> str:
    """One line: the outcome, the roadmap and the phases."""
    t = result.timings
    head = f"path found, cost {result.cost:.4f}, {len(result.path)} states" if result.success else "no path found"
    if not hasattr(result, "roadmap"):  # an OMPL result
        return f"{head}; {result.vertices} milestones, {result.edges} edges; time {t['total'] * 1e3:.1f} ms ({result.status})"
    rm = result.roadmap
    link = f"k={result.build.k}" if connection == "knearest" else f"r_n={result.build.radius:.4f}"
    names = ("prepare", "sample", "predict", "connect", "link", "search")
    phases = ", ".join(f"{k} {t[k] * 1e3:.1f} ms" for k in names if k in t)
    return (f"{head}; roadmap {rm.n_nodes} nodes, {rm.n_edges} edges, {link}; {phases}; "
            f"build {t['build'] * 1e3:.1f} ms + query {t['query'] * 1e3:.1f} ms = total {t['total'] * 1e3:.1f} ms")


@command()
@click.option("--world", "world_path", required=True, type=str, help="World file (.json, .yaml, .npz).")
@click.option("--start", type=str, default=None, help="Start state, e.g. 0.05,0.5.")
@click.option("--goal", type=str, default=None, help="Goal state.")
@options(
    click.option("--planner", type=click.Choice(METHODS), default="uniform", show_default=True),
    click.option("--n", "n", type=int, default=None, help="Roadmap samples (default: 2000; 300 for prm-rl)."),
    click.option("--seed", type=int, default=0, show_default=True),
    click.option("--connection", type=click.Choice(["radius", "knearest"]), default="radius", show_default=True,
                 help="How roadmap states connect: within PRM*'s r_n, or to the k nearest."),
    gamma_multiplier_option,
    click.option("--query-connection", type=click.Choice(["radius", "global"]), default=None,
                 help="How start and goal join the roadmap (default: the planner's own; global for Critical PRM)."),
    resolution_option,
    click.option("--model", type=str, default=None, help="Criticality model for critical planners: shipped name or .pt file."),
    click.option("--lam", type=float, default=None, help="λ: round(λ·log n) critical states (default: the model's)."),
    click.option("--candidates-per-sample", "gamma", type=float, default=None,
                 help="Γ: candidates predicted per roadmap sample (default: the model's)."),
    click.option("--time-limit", type=float, default=1.0, show_default=True, help="OMPL planners' time budget (s)."),
    click.option("--robot", type=click.Choice(ROBOTS), default="point", show_default=True,
                 help="The robot: a point in the world's box, the L of the SE(2) experiment (states x,y,theta; "
                      "theta in radians), or the rod of the SE(3) one (states x,y,z,qw,qx,qy,qz; a unit quaternion)."),
    click.option("--robot-radius", type=float, default=None,
                 help="A disc robot of this radius (world units) instead of a point: obstacles grow by it."),
    click.option("--policy", type=str, default=None,
                 help="prm-rl: the navigation policy (shipped name or .pt file; default office-ppo); its disc robot plans."),
    click.option("--max-edge-length", type=float, default=None,
                 help="prm-rl: longest edge tried, in metres (default 5)."),
    click.option("--trials", type=int, default=None,
                 help="prm-rl: noisy rollouts per edge, all of which must succeed (default 20)."),
    click.option("--separation", type=float, default=None,
                 help="critical-prm-rl: metres between critical states (default 1.5; 0: the paper's plain draw)."),
    click.option("--headings", type=click.Choice(["uniform", "spread"]), default=None,
                 help="prm-rl: start headings of an edge's trials, independent draws (default) or one per slice "
                      "of the circle, which no narrow band of failing headings escapes."),
)
@click.option("--json", "json_out", type=click.Path(dir_okay=False), default=None, help="Write the result as JSON.")
@click.option("--save-roadmap", is_flag=True, help="Put the roadmap's states and edges into the JSON (large).")
@click.option("--plot", "plot_out", type=click.Path(dir_okay=False), default=None, help="Draw the plan (.png, .svg, .pdf).")
def plan(world_path: str, start: str | None, goal: str | None, planner: str, n: int, seed: int, connection: str,
         gamma_multiplier: float, query_connection: str | None, resolution: float | None, model: str | None,
         lam: float | None, gamma: float | None, time_limit: float, robot: str, robot_radius: float | None,
         policy: str | None, max_edge_length: float | None, trials: int | None, separation: float | None,
         headings: str | None, json_out: str | None, save_roadmap: bool, plot_out: str | None) -> None:
    """Plan from start to goal in a world file."""
    if json_out:
        check_output_file(json_out)
    if plot_out:
        check_figure_path(plot_out)
    if save_roadmap and not json_out:
        raise CprmInputError("--save-roadmap needs --json")
    if planner in LEARNED and model is None:
        raise CprmInputError(f"planner {planner} needs --model (a shipped model such as narrow2d-local, or a .pt file)")
    if planner in POLICY_METHODS:
        learned = planner != "prm-rl"
        unused = [flag for flag, given in (
            ("--robot", robot != "point"), ("--robot-radius", robot_radius is not None),
            ("--model", model is not None and not learned), ("--lam", lam is not None and not learned),
            ("--candidates-per-sample", gamma is not None and not learned),
            ("--separation", separation is not None and not learned),
            ("--connection", connection != "radius"), ("--gamma-multiplier", gamma_multiplier != 1.1),
            ("--query-connection", query_connection is not None), ("--resolution", resolution is not None),
            ("--time-limit", time_limit != 1.0)) if given]
        if unused:
            raise CprmInputError(f"{unused[0]} does not apply to planner {planner}: its robot is the policy's disc and "
                                 "its edges are policy rollouts")
        return plan_with_policy(world_path, start, goal, n, seed, policy, max_edge_length, trials, json_out,
                                save_roadmap, plot_out, planner, model, lam, gamma, separation, headings)
    if separation is not None:
        raise CprmInputError(f"--separation applies only to the learned policy planners, not to {planner}")
    policy_only = [flag for flag, value in (("--policy", policy), ("--max-edge-length", max_edge_length),
                                            ("--trials", trials), ("--headings", headings)) if value is not None]
    if policy_only:
        raise CprmInputError(f"{policy_only[0]} applies only to the policy planners ({', '.join(POLICY_METHODS)})")
    n = 2000 if n is None else n
    rcfg = RoadmapConfig(connection=connection, gamma_multiplier=gamma_multiplier)  # type: ignore[arg-type]
    fields: dict[str, Any] = dict(n=n, seed=seed, roadmap=rcfg)
    if query_connection is not None:
        fields["query_connection"] = query_connection
    config: Any
    if planner in LEARNED:
        config = CriticalConfig(gamma=gamma, lam=lam, **fields)
    elif planner in OMPL_METHODS:
        from cprm.planners.ompl import OMPLConfig

        PRMConfig(**fields)  # the shared fields are checked alike for every planner
        config = OMPLConfig(time_limit=time_limit, seed=max(seed, 1))
    else:
        config = PRMConfig(**fields)
    collision = CollisionConfig(resolution=resolution)
    world = load_world(world_path)
    s, g, where = endpoints(world, start, goal, world_path)
    checker = make_checker(world, robot, robot_radius, collision)
    try:
        s = checker.check_free(s, "start")
        g = checker.check_free(g, "goal")
    except CprmInputError as exc:
        raise CprmInputError(f"{where}{exc}") from None
    loaded = None
    if model is not None:
        from cprm.learning.model import load_model

        loaded = load_model(model)
    chosen = make(planner, checker, config, loaded)
    result = chosen.plan(s, g)
    if json_out:
        data = result.to_json(roadmap=save_roadmap) if hasattr(result, "roadmap") else result.to_json()
        data.update(world=world_path, start=s.tolist(), goal=g.tolist(), config=config_dict(config),
                    robot=checker.robot.to_dict(), collision_config=dataclasses.asdict(checker.config),
                    cprm_version=__version__)
        write_json(json_out, data)
    if plot_out:
        draw(plot_out, world, checker, result, planner, n, seed, s, g, getattr(chosen, "critical_", None))
    click.echo(summary(result, connection))
    sys.exit(0 if result.success else 1)


def draw(out: str, world: World, checker: CollisionChecker, result: Any, planner: str, n: int, seed: int,
         start: np.ndarray, goal: np.ndarray, highlight: np.ndarray | None) -> None:
    from cprm.plots import plot_plan

    status = f"cost {result.cost:.3f}" if result.success else "no path"
    if hasattr(result, "roadmap"):
        i, j, _ = result.roadmap.edges()
        nodes, edges, budget = result.roadmap.nodes, np.column_stack([i, j]), f"n={n}"
    else:
        nodes, edges, budget = np.zeros((0, checker.space.dim)), np.zeros((0, 2), dtype=np.intp), "OMPL"
    title = f"{planner}, {budget}, seed={seed}: {status}, {result.timings['total'] * 1e3:.0f} ms"
    plot_plan(out, world, checker.space, nodes, edges, result.path, start, goal, title, highlight=highlight,
              robot=checker.robot)


def plan_with_policy(world_path: str, start: str | None, goal: str | None, n: int | None, seed: int, policy: str | None,
                     max_edge_length: float | None, trials: int | None, json_out: str | None, save_roadmap: bool,
                     plot_out: str | None, planner: str = "prm-rl", model: str | None = None,
                     lam: float | None = None, gamma: float | None = None, separation: float | None = None,
                     headings: str | None = None) -> None:
    """``cprm plan --planner prm-rl`` (or ``critical-prm-rl``, ``critical-local-prm-rl``):
    a roadmap of policy rollouts on a floor (ROS map or grid)."""
    from cprm.cli.nav import load_floor
    from cprm.nav.policy import load_policy
    from cprm.planners.critical_prm_rl import CriticalPRMRLConfig
    from cprm.planners.prm_rl import PRMRLConfig

    extra: dict[str, Any] = {k: v for k, v in (("n", n), ("max_edge_length", max_edge_length), ("trials", trials),
                                               ("headings", headings)) if v is not None}
    loaded = None
    config: PRMRLConfig
    if planner == "prm-rl":
        config = PRMRLConfig(seed=seed, **extra)
    else:
        from cprm.learning.model import load_model

        if separation is not None:
            extra["separation"] = separation
        config = CriticalPRMRLConfig(seed=seed, lam=lam, gamma=gamma, **extra)
        if model is None:
            raise CprmInputError(f"planner {planner} needs --model (a floor-plan model such as office-prmrl-compact)")
        loaded = load_model(model)
    world = load_floor(world_path, f"planner {planner}")
    s, g, where = endpoints(world, start, goal, world_path)
    policy = policy or "office-ppo"
    nav = load_policy(policy)
    chosen = make(planner, CollisionChecker.point_robot(world), config, loaded, policy=nav)
    try:
        chosen.check_endpoint(s, "start")  # type: ignore[attr-defined]
        chosen.check_endpoint(g, "goal")  # type: ignore[attr-defined]
    except CprmInputError as exc:
        raise CprmInputError(f"{where}{exc}") from None
    result = chosen.plan(s, g)
    rm = result.roadmap
    if json_out:
        data = result.to_json(roadmap=save_roadmap)
        data.update(world=world_path, start=s.tolist(), goal=g.tolist(), config=config_dict(config), policy=policy,
                    robot_radius=nav.config.robot.radius, cprm_version=__version__)
        if loaded is not None:
            data.update(model=model, critical=chosen.critical_.tolist())  # type: ignore[attr-defined]
        write_json(json_out, data)
    if plot_out:
        from cprm.nav.plots import plot_floor_plan

        i, j, _ = rm.edges()
        status = f"cost {result.cost:.2f} m" if result.success else "no path"
        plot_floor_plan(plot_out, world, rm.nodes, np.column_stack([i, j]), result.path, s, g,
                        f"{planner}, n={config.n}, {config.trials} trials per edge, seed={seed}: {status}",
                        highlight=getattr(chosen, "critical_", None))
    t, st = result.timings, result.collision_stats
    head = f"path found, cost {result.cost:.2f} m, {len(result.path)} waypoints" if result.success else "no path found"
    if loaded is not None:
        head += (f"; {len(chosen.critical_)} critical nodes of {config.n}, "  # type: ignore[attr-defined]
                 f"predicted in {t['predict']:.1f} s")
    click.echo(f"{head}; roadmap {rm.n_nodes} nodes, {rm.n_edges} directed edges of {rm.candidates} candidates "
               f"(edges up to {config.max_edge_length:g} m, {config.trials} rollouts each); "
               f"rollouts: {st['build_rollouts']:,} building ({st['build_robot_steps']:,} robot-steps), "
               f"{st['query_rollouts']:,} linking start and goal; "
               f"build {t['build']:.1f} s + query {t['query']:.1f} s")
    sys.exit(0 if result.success else 1)
