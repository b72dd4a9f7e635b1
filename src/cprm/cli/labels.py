"""``cprm label``, ``label-stats`` and ``plot-labels``: criticality datasets."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from cprm.cli.app import command, gamma_multiplier_option, plural, resolution_option
from cprm.errors import CprmInputError
from cprm.io import check_figure_path
from cprm.robots import ROBOTS
from cprm.worlds.families import FAMILIES, parse_param_strings


@command()
@click.option("--family", type=click.Choice(sorted(FAMILIES)), default="narrow2d", show_default=True)
@click.option("--param", "params", multiple=True, help="Family parameter key=value (repeatable).")
@click.option("--worlds", type=int, default=1000, show_default=True)
@click.option("--world-files", type=str, default=None, help="Label the .json box worlds in this folder instead.")
@click.option("--n", "n", type=int, default=1000, show_default=True, help="Roadmap samples per world.")
@click.option("--roadmaps-per-world", type=int, default=1, show_default=True,
              help="Roadmaps labelled on each world, each with its own samples (many labels from few worlds).")
@click.option("--roots", type=int, default=None, help="Shortest-path roots m per world (default: n, exact).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--no-smoothing", "smoothing", is_flag=True, flag_value=False, default=True,
              help="Plain betweenness, without the smoothing rule.")
@gamma_multiplier_option
@resolution_option
@click.option("--robot", type=click.Choice(ROBOTS), default="point", show_default=True,
              help="The robot whose roadmaps are labelled (l-shape: SE(2) states x,y,theta; "
                   "rod: SE(3) states x,y,z,qw,qx,qy,qz).")
@click.option("--local-planner", type=click.Choice(["policy", "straight"]), default=None,
              help="Floor plans (family office): PRM-RL roadmaps of policy rollouts (default), or straight-line "
                   "ones (the SL ablation).")
@click.option("--policy", type=str, default=None,
              help="Floor plans: the navigation policy (shipped name or .pt file; default office-ppo).")
@click.option("--trials", type=int, default=None,
              help="Floor plans: rollouts per edge and shortcut, all of which must arrive (default 20).")
@click.option("--max-edge-length", type=float, default=None,
              help="Floor plans: longest edge or shortcut tried, in metres (default 5).")
@click.option("--shard-size", type=int, default=50, show_default=True, help="Worlds per shard.")
@click.option("--grid-cells", type=int, default=None, help="Grid cells per axis (default 100 in 2D, 36 in 3D).")
@click.option("--executor", type=click.Choice(["local", "ray"]), default="local", show_default=True)
@click.option("--workers", type=int, default=None, help="Local processes or Ray CPUs (default: all cores).")
@click.option("--ray-address", type=str, default=None, help="Connect to this Ray cluster instead of starting one.")
@click.option("--out", required=True, type=click.Path(file_okay=False))
def label(family: str, params: tuple[str, ...], worlds: int, world_files: str | None, n: int,
          roadmaps_per_world: int, roots: int | None,
          seed: int, smoothing: bool, gamma_multiplier: float, resolution: float | None, robot: str,
          local_planner: str | None, policy: str | None, trials: int | None, max_edge_length: float | None,
          shard_size: int, grid_cells: int | None, executor: str, workers: int | None, ray_address: str | None,
          out: str) -> None:
    """Build and label PRMs on many worlds (PRM-RL roadmaps on floor plans) into a
    sharded, resumable dataset."""
    from cprm.labels.job import LabelJob, world_files_job
    from cprm.labels.run import run_label_job

    fields: dict[str, Any] = dict(
        n=n, roots=roots, seed=seed, smoothing=smoothing,
        gamma_multiplier=gamma_multiplier, resolution=resolution, shard_size=shard_size, grid_cells=grid_cells,
        robot=robot, roadmaps_per_world=roadmaps_per_world,
    )
    floor_flags = {"--local-planner": local_planner, "--policy": policy, "--trials": trials,
                   "--max-edge-length": max_edge_length}
    if FAMILIES[family].kind == "grid" and world_files is None:
        fields.update({k.removeprefix("--").replace("-", "_"): v for k, v in floor_flags.items() if v is not None})
    else:
        given = [flag for flag, value in floor_flags.items() if value is not None]
        if given:
            raise CprmInputError(f"{given[0]} applies only to floor-plan families (office)")
    if workers is not None and workers < 1:
        raise CprmInputError(f"workers must be >= 1, got {workers}", field="workers")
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
        f"{out}: {plural(report.shards_written, 'shard')} written, {report.shards_skipped} already done, "
        f"{plural(report.worlds_labelled, 'world' if job.roadmaps_per_world == 1 else 'roadmap')} labelled "
        f"in {report.seconds:.1f} s"
    )


@command("label-stats")
@click.argument("data", type=str)
def label_stats(data: str) -> None:
    """Summarise a labelled dataset: worlds, samples, fraction critical, score quantiles."""
    from cprm.labels.store import label_stats as stats_of

    st = stats_of(data)
    click.echo(f"dataset          {data}")
    click.echo(f"worlds           {st.worlds}")
    click.echo(f"samples          {st.samples}")
    click.echo(f"critical (>0)    {st.critical_fraction:.4%}")
    click.echo("quantile         " + "  ".join(f"{k:>9s}" for k in st.quantiles))
    click.echo("all scores       " + "  ".join(f"{v:9.4g}" for v in st.quantiles.values()))
    click.echo("critical scores  " + "  ".join(f"{v:9.4g}" for v in st.critical_quantiles.values()))


@command("plot-labels")
@click.option("--data", required=True, type=str, help="Dataset folder.")
@click.option("--world", "world_id", type=int, default=0, show_default=True)
@click.option("--out", required=True, type=click.Path(dir_okay=False))
def plot_labels(data: str, world_id: int, out: str) -> None:
    """Draw a world's samples sized and coloured by log criticality (SE(2) poses as the
    dataset's robot)."""
    from cprm.labels.store import load_labelled_world, read_manifest
    from cprm.plots import plot_labels as draw
    from cprm.robots import robot_setup

    check_figure_path(out)
    lw = load_labelled_world(data, world_id)
    _, body = robot_setup(read_manifest(Path(data))["config"].get("robot", "point"), lw.world.bounds)
    crit = int((lw.scores > 0).sum())
    draw(out, lw.world, lw.states, lw.scores, f"{data}: world {world_id}, {crit} of {len(lw.scores)} critical",
         robot=body)
    click.echo(f"wrote {out}")
