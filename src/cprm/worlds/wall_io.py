"""The wall-world JSON format, version 1.

::

    {
      "format": "cprm-wall-world",
      "version": 1,
      "bounds": [[0, 1], [0, 1]],
      "walls": [{"center": [0.4, 0.3], "angle": 0.52, "length": 0.2, "thickness": 0.025}, ...],
      "family": "voronoi2d",          # optional: generator that made it
      "seed": 3,                      # optional: its seed
      "params": {"gap": 0.055},       # optional: its parameters
      "queries": [{"start": [x, y, theta], "goal": [x, y, theta]}],  # optional: poses
      "passages": [{"center": [...], "along": [...], "gap": 0.055, "thickness": 0.025}],
      "sites": [[x, y], ...],         # optional: Voronoi sites (regions)
      "links": [[i, j], ...]          # optional: region pairs a passage joins
    }

``angle`` is the direction of the wall's length in radians; ``length`` and
``thickness`` are full sizes. Queries hold 2 numbers (a position) or 3 (an SE(2) pose).
The loader follows the box-world rules: unknown keys are rejected, and every error
names the file and the field.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from cprm.errors import CprmInputError
from cprm.io import atomic_write_text
from cprm.worlds.box import Query
from cprm.worlds.box_io import check_common, origin_fields, vector
from cprm.worlds.walls import WallPassage, WallWorld

FORMAT = "cprm-wall-world"
VERSION = 1
_KEYS = {"format", "version", "bounds", "walls", "family", "seed", "params", "queries", "passages", "sites", "links"}
_WALL_KEYS = {"center", "angle", "length", "thickness"}
_PASSAGE_KEYS = {"center", "along", "gap", "thickness"}


def wall_world_to_dict(world: WallWorld) -> dict[str, Any]:
    """The JSON-ready dict for ``world``."""
    out: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "bounds": world.bounds.tolist(),
        "walls": [{"center": c.tolist(), "angle": float(a), "length": float(2 * h[0]), "thickness": float(2 * h[1])}
                  for c, a, h in zip(world.centers, world.angles, world.half)],
        **origin_fields(world),
    }
    if world.queries:
        out["queries"] = [{"start": q.start.tolist(), "goal": q.goal.tolist()} for q in world.queries]
    if world.passages:
        out["passages"] = [{"center": p.centre.tolist(), "along": p.along.tolist(), "gap": p.gap,
                            "thickness": p.thickness} for p in world.passages]
    if world.sites is not None:
        out["sites"] = world.sites.tolist()
    if world.links is not None:
        out["links"] = world.links.tolist()
    return out


def save_wall_world(world: WallWorld, path: str | os.PathLike) -> None:
    """Write ``world`` as JSON, atomically."""
    atomic_write_text(path, json.dumps(wall_world_to_dict(world), indent=1) + "\n")


def _number(value: Any, where: str, positive: bool = False) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not np.isfinite(value):
        raise CprmInputError(f"{where} must be a finite number, got {json.dumps(value)[:40]}")
    if positive and not value > 0:
        raise CprmInputError(f"{where} must be positive, got {value}")
    return float(value)


def _list(data: dict[str, Any], key: str, source: str) -> list[Any]:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise CprmInputError(f"{source}: field '{key}' must be a list")
    return value


def wall_world_from_dict(data: Any, source: str = "<dict>") -> WallWorld:
    """Validate a parsed wall-world document; ``source`` names it in errors."""
    bounds, family, seed, params = check_common(data, source, FORMAT, VERSION, _KEYS, dims=(2,))
    walls = data.get("walls")
    if not isinstance(walls, list):
        raise CprmInputError(f"{source}: field 'walls' must be a list of {{'center', 'angle', 'length', 'thickness'}}")
    centers = np.zeros((len(walls), 2))
    angles = np.zeros(len(walls))
    half = np.zeros((len(walls), 2))
    for k, wall in enumerate(walls):
        where = f"{source}: field 'walls[{k}]"
        if not isinstance(wall, dict) or set(wall) != _WALL_KEYS:
            raise CprmInputError(f"{where}' must have exactly the keys {', '.join(sorted(_WALL_KEYS))}")
        centers[k] = vector(wall["center"], f"{where}.center'", 2)
        angles[k] = _number(wall["angle"], f"{where}.angle'")
        half[k] = [_number(wall["length"], f"{where}.length'", True) / 2,
                   _number(wall["thickness"], f"{where}.thickness'", True) / 2]
    queries = []
    for k, q in enumerate(_list(data, "queries", source)):
        where = f"{source}: field 'queries[{k}]"
        if not isinstance(q, dict) or set(q) != {"start", "goal"}:
            raise CprmInputError(f"{where}' must have exactly the keys 'start' and 'goal'")
        start, goal = vector(q["start"], f"{where}.start'"), vector(q["goal"], f"{where}.goal'")
        if start.size not in (2, 3) or goal.size != start.size:
            raise CprmInputError(f"{where}' needs start and goal of 2 numbers (x, y) or 3 (x, y, theta), "
                                 f"got {start.size} and {goal.size}")
        queries.append(Query(start, goal))
    passages = []
    for k, p in enumerate(_list(data, "passages", source)):
        where = f"{source}: field 'passages[{k}]"
        if not isinstance(p, dict) or set(p) != _PASSAGE_KEYS:
            raise CprmInputError(f"{where}' must have exactly the keys {', '.join(sorted(_PASSAGE_KEYS))}")
        along = vector(p["along"], f"{where}.along'", 2)
        if not abs(float(np.hypot(*along)) - 1.0) < 1e-6:
            raise CprmInputError(f"{where}.along' must be a unit vector, got {along.tolist()}")
        passages.append(WallPassage(vector(p["center"], f"{where}.center'", 2), along,
                                    _number(p["gap"], f"{where}.gap'", True),
                                    _number(p["thickness"], f"{where}.thickness'", True)))
    sites = None
    if "sites" in data:
        raw = _list(data, "sites", source)
        sites = np.array([vector(s, f"{source}: field 'sites[{k}]'", 2) for k, s in enumerate(raw)]).reshape(-1, 2)
    links = None
    if "links" in data:
        n_sites = 0 if sites is None else len(sites)
        rows = []
        for k, pair in enumerate(_list(data, "links", source)):
            if (not isinstance(pair, list) or len(pair) != 2 or any(type(i) is not int for i in pair)
                    or not all(0 <= i < n_sites for i in pair)):
                raise CprmInputError(f"{source}: field 'links[{k}]' must be two site indices in 0..{n_sites - 1}")
            rows.append(pair)
        links = np.array(rows, dtype=np.intp).reshape(-1, 2)
    try:
        return WallWorld(bounds, centers, angles, half, family=family, seed=seed, params=params, queries=queries,
                         passages=passages, sites=sites, links=links)
    except CprmInputError as exc:
        raise CprmInputError(f"{source}: {exc}") from None
