"""One entry point for every world file: box- and wall-world JSON, ROS map YAML, grid NPZ."""

from __future__ import annotations

import os
from pathlib import Path

from cprm.errors import CprmInputError
from cprm.worlds.base import World
from cprm.worlds.box import BoxWorld
from cprm.worlds.box_io import FORMAT as BOX_FORMAT
from cprm.worlds.box_io import box_world_from_dict, read_world_json, save_box_world
from cprm.worlds.grid import GridWorld
from cprm.worlds.grid_io import load_grid, save_grid_npz, save_ros_map
from cprm.worlds.wall_io import FORMAT as WALL_FORMAT
from cprm.worlds.wall_io import save_wall_world, wall_world_from_dict
from cprm.worlds.walls import WallWorld


def load_world(path: str | os.PathLike) -> World:
    """Load a world, choosing the format by extension (``.json``, ``.yaml``/``.yml``, ``.npz``)
    and, for JSON, by its ``format`` field."""
    p = Path(path)
    if not p.exists():
        raise CprmInputError(f"{p}: world file does not exist")
    if p.suffix.lower() == ".json":
        data = read_world_json(p)
        if isinstance(data, dict) and data.get("format") == WALL_FORMAT:
            return wall_world_from_dict(data, str(p))
        if isinstance(data, dict) and data.get("format") not in (BOX_FORMAT, WALL_FORMAT):
            raise CprmInputError(f"{p}: field 'format' must be {BOX_FORMAT!r} or {WALL_FORMAT!r}, got {data.get('format')!r}")
        return box_world_from_dict(data, str(p))
    if p.suffix.lower() in (".yaml", ".yml", ".npz"):
        return load_grid(p)
    raise CprmInputError(f"{p}: unknown world file type {p.suffix!r}; use .json (boxes), .yaml (ROS map) or .npz (grid)")


def save_world(world: World, path: str | os.PathLike) -> None:
    """Save a world in the format its extension names."""
    p = Path(path)
    suffix = p.suffix.lower()
    if isinstance(world, BoxWorld) and suffix == ".json":
        save_box_world(world, p)
    elif isinstance(world, WallWorld) and suffix == ".json":
        save_wall_world(world, p)
    elif isinstance(world, GridWorld) and suffix in (".yaml", ".yml") and world.dim == 2:
        save_ros_map(world, p)
    elif isinstance(world, GridWorld) and suffix == ".npz":
        save_grid_npz(world, p)
    else:
        raise CprmInputError(f"{p}: cannot save a {type(world).__name__} ({world.dim}D) as {suffix or 'no extension'!r}")
