"""Real occupancy maps shipped with cprm (ROS map_server YAML + PGM, Apache-2.0).

Copied unchanged from the TurtleBot3 and Nav2 repositories (see ``README.md`` here for
sources, sizes and the train / held-out split, ``LICENSE-APACHE-2.0`` for the notice).
They load as :class:`~cprm.worlds.grid.GridWorld` in metres; unknown cells block.

>>> load_map("nav2_depot").shape
(604, 307)
"""

from __future__ import annotations

from pathlib import Path

from cprm.errors import CprmInputError
from cprm.worlds.grid import GridWorld
from cprm.worlds.grid_io import load_ros_map

#: Names of the shipped maps (``<name>.yaml`` beside ``<name>.pgm``).
MAPS: tuple[str, ...] = ("tb3_world", "nav2_tb3_sandbox", "tb3_office_raw", "nav2_depot")
#: Maps meant for training, and those held out for testing.
TRAIN_MAPS: tuple[str, ...] = ("tb3_world", "nav2_tb3_sandbox")
HELD_OUT_MAPS: tuple[str, ...] = ("tb3_office_raw", "nav2_depot")

_HERE = Path(__file__).resolve().parent


def map_path(name: str) -> Path:
    """The YAML file of the shipped map ``name``."""
    if name not in MAPS:
        raise CprmInputError(f"unknown map {name!r}; shipped maps: {', '.join(MAPS)}")
    return _HERE / f"{name}.yaml"


def load_map(name: str) -> GridWorld:
    """The shipped map ``name`` as a grid world (via :func:`~cprm.worlds.grid_io.load_ros_map`)."""
    world = load_ros_map(map_path(name))
    world.name = name
    return world
