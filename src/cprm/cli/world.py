"""``cprm world generate`` and ``cprm world show``."""

from __future__ import annotations

import click

from cprm.cli.app import CprmGroup
from cprm.errors import CprmInputError
from cprm.io import check_figure_path, check_output_file
from cprm.worlds import BoxWorld, generate_world, load_world, save_world
from cprm.worlds.families import FAMILIES, parse_param_strings
from cprm.worlds.grid import GridWorld
from cprm.worlds.grid_io import save_ros_map
from cprm.worlds.walls import WallWorld


@click.group(cls=CprmGroup)
def world() -> None:
    """Generate and inspect worlds."""


@world.command("generate")
@click.option("--family", required=True, type=click.Choice(sorted(FAMILIES)))
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--param", "params", multiple=True, help="Family parameter key=value (repeatable).")
@click.option("--out", required=True, type=click.Path(dir_okay=False))
def world_generate(family: str, seed: int, params: tuple[str, ...], out: str) -> None:
    """Generate a seeded world of FAMILY and save it (.json; grid families such as
    office: a ROS map .yaml with its .pgm beside it)."""
    grid = FAMILIES[family].kind == "grid"
    if grid and not out.lower().endswith((".yaml", ".yml")):
        raise CprmInputError(f"{out}: {family} worlds are occupancy grids, saved as a ROS map: use a .yaml file name "
                             "(the .pgm image is written beside it)")
    if not grid and not out.lower().endswith(".json"):
        raise CprmInputError(f"{out}: generated worlds are saved as .json")
    check_output_file(out)
    w = generate_world(family, seed, parse_param_strings(params))
    if isinstance(w, GridWorld):
        save_ros_map(w, out)
        (sx, sy), (rx, ry) = w.bounds[:, 1] - w.bounds[:, 0], w.shape
        click.echo(f"wrote {out} (+ .pgm): {family}, seed {seed}, {sx:g} x {sy:g} m ({rx} x {ry} cells), "
                   f"{len(w.rooms)} rooms, {len(w.doors)} doors")
        return
    if isinstance(w, WallWorld):  # a default query for the L, as the SE(2) benchmark draws them
        import numpy as np

        from cprm.bench.problems import region_query
        from cprm.collision import CollisionChecker
        from cprm.worlds.box import Query

        start, goal = region_query(w, CollisionChecker.for_robot(w, "l-shape"), np.random.default_rng(seed))
        w.queries = [Query(start, goal)]
    save_world(w, out)
    what = f"{w.n_walls} walls, {len(w.passages)} passages" if isinstance(w, WallWorld) else f"{w.n_boxes} boxes"
    click.echo(f"wrote {out}: {family}, seed {seed}, {what}")


@world.command("show")
@click.argument("world_path", metavar="WORLD")
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="Figure to write (.png, .svg, .pdf).")
def world_show(world_path: str, out: str) -> None:
    """Draw a world file (box or wall world, ROS map, grid) with its stored queries."""
    from cprm.plots import plot_world

    check_figure_path(out)
    w = load_world(world_path)
    if isinstance(w, BoxWorld):
        what = f"{w.n_boxes} boxes"
    elif isinstance(w, WallWorld):
        what = f"{w.n_walls} walls"
    else:
        what = f"grid {'x'.join(map(str, getattr(w, 'shape', ())))}"
    plot_world(out, w, f"{world_path}: {what}")
    click.echo(f"wrote {out}")
