"""The ``cprm`` command.

Exit status: 0 success, 1 planning found no path (results still written), 2 bad input
(one line on stderr, no traceback).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import click
import numpy as np

from cprm import __version__
from cprm.atomic import atomic_write_text, check_output_file
from cprm.collision import CollisionChecker, CollisionConfig
from cprm.errors import CprmInputError
from cprm.hybrid import HybridPRM
from cprm.planners import PLANNERS as _BASE_PLANNERS, PRMConfig, PlanResult, config_dict
from cprm.roadmap import RoadmapConfig
from cprm.worlds import BoxWorld, World, generate_world, load_world, save_world
from cprm.worlds.families import FAMILIES, parse_param_strings

#: Planners `cprm plan` offers (the learned ones need a model: see `cprm bench`).
PLANNERS = {**_BASE_PLANNERS, "hybrid": HybridPRM}


def _parse_state(text: str, what: str) -> np.ndarray:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise CprmInputError(f"--{what} {text!r} must be comma-separated numbers, e.g. 0.1,0.5") from None
    return np.array(values)


def _write_json(path: str | os.PathLike, data: Any) -> None:
    """Write JSON atomically, so a failed run never leaves half a file (callers check
    the path before planning, so a bad one fails early)."""
    atomic_write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


def _endpoints(world: World, start: str | None, goal: str | None, source: str) -> tuple[np.ndarray, np.ndarray]:
    if (start is None) != (goal is None):
        raise CprmInputError("give both --start and --goal, or neither to use the world's first query")
    if start is not None and goal is not None:
        return _parse_state(start, "start"), _parse_state(goal, "goal")
    queries = world.queries if isinstance(world, BoxWorld) else []
    if not queries:
        raise CprmInputError(f"{source}: the world has no queries; pass --start and --goal")
    return queries[0].start, queries[0].goal


def _check_figure_path(out: str) -> None:
    """Fail before any work if a figure cannot be written: a missing folder, no
    extension, or a format matplotlib does not know."""
    check_output_file(out)
    suffix = Path(out).suffix.lower()
    from matplotlib.backend_bases import FigureCanvasBase

    kinds = FigureCanvasBase.get_supported_filetypes()
    if suffix.lstrip(".") not in kinds:
        raise CprmInputError(
            f"{out}: cannot write a figure as {suffix or 'a file without extension'!r}; use one of {', '.join(sorted(kinds))}"
        )


def run_plan(
    world: World,
    source: str,
    start: str | None,
    goal: str | None,
    planner_name: str,
    config: PRMConfig,
    collision: CollisionConfig,
    json_out: str | None,
    plot_out: str | None,
) -> PlanResult:
    """Plan once and write the requested outputs (shared by ``plan`` and ``demo``)."""
    if json_out:
        check_output_file(json_out)
    if plot_out:
        _check_figure_path(plot_out)
    s, g = _endpoints(world, start, goal, source)
    checker = CollisionChecker.point_robot(world, collision)
    result = PLANNERS[planner_name](checker, config).plan(s, g)
    if json_out:
        data = result.to_json()
        data.update(
            world=source, start=s.tolist(), goal=g.tolist(), config=config_dict(config),
            collision_config=dataclasses.asdict(checker.config), cprm_version=__version__,
        )
        _write_json(json_out, data)
    if plot_out:
        from cprm.plots import plot_plan

        i, j, _ = result.roadmap.edges()
        status = f"cost {result.cost:.3f}" if result.success else "no path"
        title = f"{planner_name} PRM, n={config.n}, seed={config.seed}: {status}, {result.timings['total'] * 1e3:.0f} ms"
        plot_plan(plot_out, world, checker.space, result.roadmap.nodes, np.column_stack([i, j]), result.path, s, g, title)
    return result


def _summary(result: PlanResult) -> str:
    t = result.timings
    head = f"path found, cost {result.cost:.4f}, {len(result.path)} states" if result.success else "no path found"
    rm = result.roadmap
    return (
        f"{head}; roadmap {rm.n_nodes} nodes, {rm.n_edges} edges, r_n={result.build.radius:.4f}; "
        f"time sample {t['sample'] * 1e3:.1f} ms, connect {t['connect'] * 1e3:.1f} ms, "
        f"search {t['search'] * 1e3:.1f} ms, total {t['total'] * 1e3:.1f} ms"
    )


gamma_option = click.option("--gamma", "gamma", type=float, default=1.1, show_default=True,
                            help="PRM* multiplier: gamma = this * gamma*.")
resolution_option = click.option("--resolution", type=float, default=None,
                                 help="Motion-check step (default: 0.005 x the world's longest side).")
planner_options = [
    click.option("--planner", type=click.Choice(sorted(PLANNERS)), default="uniform", show_default=True),
    click.option("--n", "n", type=int, default=2000, show_default=True, help="Roadmap samples."),
    click.option("--seed", type=int, default=0, show_default=True),
    click.option("--connection", type=click.Choice(["radius", "knearest"]), default="radius", show_default=True),
    gamma_option,
    click.option("--query-connection", type=click.Choice(["radius", "global"]), default="radius", show_default=True),
    resolution_option,
]


def with_planner_options(f: Any) -> Any:
    for option in reversed(planner_options):
        f = option(f)
    return f


def _configs(n: int, seed: int, connection: str, gamma: float, query_connection: str, resolution: float | None) -> tuple[PRMConfig, CollisionConfig]:
    if not math.isfinite(gamma):
        raise CprmInputError(f"--gamma must be finite, got {gamma}")
    if seed < 0:
        raise CprmInputError(f"--seed must be a non-negative integer, got {seed}")
    rcfg = RoadmapConfig(connection=connection, gamma_multiplier=gamma)  # type: ignore[arg-type]
    return PRMConfig(n=n, seed=seed, roadmap=rcfg, query_connection=query_connection), CollisionConfig(resolution=resolution)  # type: ignore[arg-type]


@click.group()
@click.version_option(__version__, prog_name="cprm")
def cli() -> None:
    """Learned Critical Probabilistic Roadmaps."""


@cli.group()
def world() -> None:
    """Generate and inspect worlds."""


@world.command("generate")
@click.option("--family", required=True, type=click.Choice(sorted(FAMILIES)))
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--param", "params", multiple=True, help="Family parameter key=value (repeatable).")
@click.option("--out", required=True, type=click.Path(dir_okay=False))
def world_generate(family: str, seed: int, params: tuple[str, ...], out: str) -> None:
    """Generate a seeded world of FAMILY and save it (.json)."""
    w = generate_world(family, seed, parse_param_strings(params))
    if not out.lower().endswith(".json"):
        raise CprmInputError(f"{out}: generated box worlds are saved as .json")
    check_output_file(out)
    save_world(w, out)
    click.echo(f"wrote {out}: {family}, seed {seed}, {w.n_boxes} boxes")


@cli.command()
@click.option("--world", "world_path", required=True, type=str, help="World file (.json, .yaml, .npz).")
@click.option("--start", type=str, default=None, help="Start state, e.g. 0.05,0.5.")
@click.option("--goal", type=str, default=None, help="Goal state.")
@with_planner_options
@click.option("--json", "json_out", type=click.Path(dir_okay=False), default=None)
@click.option("--plot", "plot_out", type=click.Path(dir_okay=False), default=None)
def plan(world_path: str, start: str | None, goal: str | None, planner: str, n: int, seed: int, connection: str,
         gamma: float, query_connection: str, resolution: float | None, json_out: str | None, plot_out: str | None) -> None:
    """Plan from start to goal in a world file."""
    config, collision = _configs(n, seed, connection, gamma, query_connection, resolution)
    w = load_world(world_path)
    result = run_plan(w, world_path, start, goal, planner, config, collision, json_out, plot_out)
    click.echo(_summary(result))
    sys.exit(0 if result.success else 1)


@cli.command()
@click.option("--family", type=click.Choice(sorted(FAMILIES)), default="narrow2d", show_default=True)
@click.option("--param", "params", multiple=True, help="Family parameter key=value (repeatable).")
@click.option("--worlds", type=int, default=1000, show_default=True)
@click.option("--world-files", type=str, default=None, help="Label the .json box worlds in this folder instead.")
@click.option("--n", "n", type=int, default=1000, show_default=True, help="Roadmap samples per world.")
@click.option("--roots", type=int, default=None, help="Shortest-path roots m per world (default: n, exact).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--no-smoothing", is_flag=True, help="Plain betweenness, without the smoothing rule.")
@gamma_option
@resolution_option
@click.option("--shard-size", type=int, default=50, show_default=True, help="Worlds per shard.")
@click.option("--grid-cells", type=int, default=None, help="Grid cells per axis (default 100 in 2D, 36 in 3D).")
@click.option("--executor", type=click.Choice(["local", "ray"]), default="local", show_default=True)
@click.option("--workers", type=int, default=None, help="Local processes or Ray CPUs (default: all cores).")
@click.option("--ray-address", type=str, default=None, help="Connect to this Ray cluster instead of starting one.")
@click.option("--out", required=True, type=click.Path(file_okay=False))
def label(family: str, params: tuple[str, ...], worlds: int, world_files: str | None, n: int, roots: int | None,
          seed: int, no_smoothing: bool, gamma: float, resolution: float | None, shard_size: int, grid_cells: int | None,
          executor: str, workers: int | None, ray_address: str | None, out: str) -> None:
    """Build and label PRMs on many worlds into a sharded, resumable dataset."""
    from cprm.dataset import LabelJob, run_label_job, world_files_job

    fields: dict[str, Any] = dict(
        n=n, roots=roots, seed=seed, smoothing=not no_smoothing,
        gamma_multiplier=gamma, resolution=resolution, shard_size=shard_size, grid_cells=grid_cells,
    )
    if workers is not None and workers < 1:
        raise CprmInputError(f"--workers must be >= 1, got {workers}")
    if world_files is not None:
        ctx = click.get_current_context()
        flags = {"family": "--family", "worlds": "--worlds", "params": "--param"}
        given = [flag for name, flag in flags.items()
                 if ctx.get_parameter_source(name) is click.core.ParameterSource.COMMANDLINE]
        if given:
            raise CprmInputError(f"--world-files labels the given files; drop {', '.join(given)}")
        job = world_files_job(world_files, **fields)
    else:
        job = LabelJob(family=family, params=parse_param_strings(params), worlds=worlds, **fields)
    report = run_label_job(job, out, executor=executor, workers=workers, ray_address=ray_address)
    click.echo(
        f"{out}: {report.shards_written} shards written, {report.shards_skipped} already done, "
        f"{report.worlds_labelled} worlds labelled in {report.seconds:.1f} s"
    )


@cli.command("label-stats")
@click.argument("data", type=str)
def label_stats_cmd(data: str) -> None:
    """Summarise a labelled dataset: worlds, samples, fraction critical, score quantiles."""
    from cprm.dataset import label_stats

    st = label_stats(data)
    click.echo(f"dataset          {data}")
    click.echo(f"worlds           {st.worlds}")
    click.echo(f"samples          {st.samples}")
    click.echo(f"critical (>0)    {st.critical_fraction:.4%}")
    click.echo("quantile         " + "  ".join(f"{k:>9s}" for k in st.quantiles))
    click.echo("all scores       " + "  ".join(f"{v:9.4g}" for v in st.quantiles.values()))
    click.echo("critical scores  " + "  ".join(f"{v:9.4g}" for v in st.critical_quantiles.values()))


@cli.command("plot-labels")
@click.option("--data", required=True, type=str, help="Dataset folder.")
@click.option("--world", "world_id", type=int, default=0, show_default=True)
@click.option("--out", required=True, type=click.Path(dir_okay=False))
def plot_labels_cmd(data: str, world_id: int, out: str) -> None:
    """Draw a world's samples sized and coloured by log criticality."""
    from cprm.dataset import load_labelled_world
    from cprm.plots import plot_labels

    _check_figure_path(out)
    lw = load_labelled_world(data, world_id)
    crit = int((lw.scores > 0).sum())
    plot_labels(out, lw.world, lw.states, lw.scores, f"{data}: world {world_id}, {crit} of {len(lw.scores)} critical")
    click.echo(f"wrote {out}")


def main(argv: list[str] | None = None) -> None:
    """Console entry point: bad input becomes one line on stderr and exit status 2."""
    try:
        cli.main(args=argv, prog_name="cprm", standalone_mode=False)
    except CprmInputError as exc:
        click.echo(f"cprm: error: {exc}", err=True)
        sys.exit(2)
    except MemoryError:
        click.echo("cprm: error: out of memory: the job is too large for this machine (lower --n, --worlds or the grid size)", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("cprm: aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        if isinstance(exc, getattr(click.exceptions, "NoArgsIsHelpError", ())):
            click.echo(exc.format_message(), err=True)  # bare `cprm` / `cprm world`: the help text
        else:
            # Some click messages (e.g. a missing Choice option) span lines; keep one.
            click.echo(f"cprm: error: {' '.join(exc.format_message().split())}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)


# Commands defined in their own modules register themselves on `cli`.
from cprm import cli_bench, cli_learn  # noqa: E402,F401
