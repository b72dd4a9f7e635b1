"""Obstacle worlds: axis-aligned boxes, occupancy grids, their files and generators."""

from cprm.worlds.base import World
from cprm.worlds.box import BoxWorld, Query
from cprm.worlds.box_io import load_box_world, save_box_world
from cprm.worlds.families import FAMILIES, generate_world, make_params
from cprm.worlds.files import load_world, save_world
from cprm.worlds.grid import GridWorld
from cprm.worlds.grid_io import load_grid, load_grid_npz, load_ros_map, save_grid_npz, save_ros_map

__all__ = [
    "World", "BoxWorld", "Query", "GridWorld", "FAMILIES",
    "generate_world", "make_params", "load_box_world", "save_box_world",
    "load_world", "save_world", "load_grid", "load_grid_npz", "load_ros_map",
    "save_grid_npz", "save_ros_map",
]
