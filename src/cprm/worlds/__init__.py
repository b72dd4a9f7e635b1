"""Obstacle worlds: axis-aligned boxes, occupancy grids, their files and generators."""

from cprm.worlds.base import World
from cprm.worlds.box import BoxWorld, Query
from cprm.worlds.box_io import load_box_world, save_box_world
from cprm.worlds.families import FAMILIES, generate_world, make_params
from cprm.worlds.grid import GridWorld

__all__ = [
    "World", "BoxWorld", "Query", "GridWorld", "FAMILIES",
    "generate_world", "make_params", "load_box_world", "save_box_world",
]
