"""The box-world JSON format, version 1.

::

    {
      "format": "cprm-box-world",
      "version": 1,
      "bounds": [[0, 1], [0, 1]],
      "boxes": [{"min": [0.4, 0.0], "max": [0.45, 0.3]}, ...],
      "family": "narrow2d",          # optional: generator that made it
      "seed": 3,                     # optional: its seed
      "params": {"gap": 0.02},       # optional: its parameters
      "exact": [0.42, 0.31, ...],    # optional: the family's exact representation
      "queries": [{"start": [...], "goal": [...]}],  # optional: default problems (positions,
                                                     # or in 3D rod poses x, y, z, qw, qx, qy, qz)
      "passages": [{"min": [...], "max": [...], "axis": 0}]  # optional: the narrow passages
    }

Unknown top-level keys are rejected so typos do not pass silently. Every error names
the file and the field.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from cprm.errors import CprmInputError
from cprm.io import atomic_write_text
from cprm.worlds.box import BoxWorld, Passage, Query

FORMAT = "cprm-box-world"
VERSION = 1
_KEYS = {"format", "version", "bounds", "boxes", "family", "seed", "params", "exact", "queries", "passages"}


def origin_fields(world: Any) -> dict[str, Any]:
    """The optional ``family``, ``seed`` and ``params`` of a generated world (the writer's
    side of :func:`check_common`)."""
    out: dict[str, Any] = {}
    if world.family is not None:
        out["family"] = world.family
    if world.seed is not None:
        out["seed"] = int(world.seed)
    if world.params:
        out["params"] = dict(world.params)
    return out


def box_world_to_dict(world: BoxWorld) -> dict[str, Any]:
    """The JSON-ready dict for ``world``."""
    out: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "bounds": world.bounds.tolist(),
        "boxes": [{"min": lo.tolist(), "max": hi.tolist()} for lo, hi in zip(world.mins, world.maxs)],
        **origin_fields(world),
    }
    if world.exact is not None:
        out["exact"] = world.exact.tolist()
    if world.queries:
        out["queries"] = [{"start": q.start.tolist(), "goal": q.goal.tolist()} for q in world.queries]
    if world.passages:
        out["passages"] = [{"min": p.lo.tolist(), "max": p.hi.tolist(), "axis": p.axis} for p in world.passages]
    return out


def save_box_world(world: BoxWorld, path: str | os.PathLike) -> None:
    """Write ``world`` as JSON, atomically (a temp file, then a rename)."""
    atomic_write_text(path, json.dumps(box_world_to_dict(world), indent=1) + "\n")


def read_world_json(path: str | os.PathLike) -> Any:
    """The parsed JSON of a world file, or a one-line error naming the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise CprmInputError(f"{path}: cannot read world file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise CprmInputError(f"{path}: not valid JSON (not UTF-8 text)") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise CprmInputError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None


def load_box_world(path: str | os.PathLike) -> BoxWorld:
    """Read and validate a box-world JSON file."""
    return box_world_from_dict(read_world_json(path), str(path))


def vector(value: Any, where: str, length: int | None = None) -> np.ndarray:
    if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise CprmInputError(f"{where} must be a list of numbers, got {json.dumps(value)[:60]}")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except OverflowError:
        raise CprmInputError(f"{where} contains a number too large for a float") from None
    if length is not None and arr.shape != (length,):
        raise CprmInputError(f"{where} must have {length} numbers, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise CprmInputError(f"{where} contains a non-finite number")
    return arr


def check_common(data: Any, source: str, fmt: str, version: int, keys: set[str],
                 dims: tuple[int, ...]) -> tuple[np.ndarray, str | None, int | None, dict[str, Any]]:
    """The fields every world format shares: the format tag and version, no unknown
    keys, the bounds (``dims`` axes), and the optional family, seed and params."""
    if not isinstance(data, dict):
        raise CprmInputError(f"{source}: top level must be a JSON object")
    if data.get("format") != fmt:
        raise CprmInputError(f"{source}: field 'format' must be {fmt!r}, got {data.get('format')!r}")
    got = data.get("version")
    if type(got) is not int or got != version:
        raise CprmInputError(f"{source}: field 'version' is {got!r}; this cprm reads version {version}")
    extra = sorted(set(data) - keys)
    if extra:
        raise CprmInputError(f"{source}: unknown field {extra[0]!r} (known: {', '.join(sorted(keys))})")
    if "bounds" not in data:
        raise CprmInputError(f"{source}: missing field 'bounds'")
    bounds_raw = data["bounds"]
    axes = " or ".join(str(d) for d in dims)
    if not isinstance(bounds_raw, list) or len(bounds_raw) not in dims:
        raise CprmInputError(f"{source}: field 'bounds' must list {axes} [lo, hi] pairs")
    bounds = np.stack([vector(b, f"{source}: field 'bounds[{k}]'", 2) for k, b in enumerate(bounds_raw)])
    if np.any(bounds[:, 1] <= bounds[:, 0]):
        raise CprmInputError(f"{source}: field 'bounds' needs lo < hi on every axis, got {bounds.tolist()}")
    family = data.get("family")
    if family is not None and not isinstance(family, str):
        raise CprmInputError(f"{source}: field 'family' must be a string")
    seed = data.get("seed")
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
        raise CprmInputError(f"{source}: field 'seed' must be a non-negative integer, got {seed!r}")
    params = data.get("params", {})
    if not isinstance(params, dict):
        raise CprmInputError(f"{source}: field 'params' must be an object")
    for key, value in params.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise CprmInputError(f"{source}: field 'params.{key}' is not finite")
    return bounds, family, seed, params


def box_world_from_dict(data: Any, source: str = "<dict>") -> BoxWorld:
    """Validate a parsed box-world document; ``source`` names it in errors."""
    bounds, family, seed, params = check_common(data, source, FORMAT, VERSION, _KEYS, dims=(2, 3))
    d = bounds.shape[0]
    boxes = data.get("boxes")
    if not isinstance(boxes, list):
        raise CprmInputError(f"{source}: field 'boxes' must be a list of {{'min': [...], 'max': [...]}}")
    mins = np.zeros((len(boxes), d))
    maxs = np.zeros((len(boxes), d))
    for k, box in enumerate(boxes):
        if not isinstance(box, dict) or set(box) != {"min", "max"}:
            raise CprmInputError(f"{source}: field 'boxes[{k}]' must have exactly the keys 'min' and 'max'")
        mins[k] = vector(box["min"], f"{source}: field 'boxes[{k}].min'", d)
        maxs[k] = vector(box["max"], f"{source}: field 'boxes[{k}].max'", d)
        if np.any(mins[k] > maxs[k]):
            raise CprmInputError(f"{source}: field 'boxes[{k}]' has min > max ({mins[k].tolist()} > {maxs[k].tolist()})")
    exact = data.get("exact")
    exact_arr = None if exact is None else vector(exact, f"{source}: field 'exact'")
    queries_raw = data.get("queries", [])
    if not isinstance(queries_raw, list):
        raise CprmInputError(f"{source}: field 'queries' must be a list")
    queries = []
    for k, q in enumerate(queries_raw):
        if not isinstance(q, dict) or set(q) != {"start", "goal"}:
            raise CprmInputError(f"{source}: field 'queries[{k}]' must have exactly the keys 'start' and 'goal'")
        # A point's position, or in 3D a rod pose (x, y, z, qw, qx, qy, qz).
        width = d + 4 if d == 3 and isinstance(q["start"], list) and len(q["start"]) == d + 4 else d
        start = vector(q["start"], f"{source}: field 'queries[{k}].start'", width)
        goal = vector(q["goal"], f"{source}: field 'queries[{k}].goal'", width)
        queries.append(Query(start, goal))
    passages_raw = data.get("passages", [])
    if not isinstance(passages_raw, list):
        raise CprmInputError(f"{source}: field 'passages' must be a list")
    passages = []
    for k, q in enumerate(passages_raw):
        if not isinstance(q, dict) or set(q) != {"min", "max", "axis"}:
            raise CprmInputError(f"{source}: field 'passages[{k}]' must have exactly the keys 'min', 'max' and 'axis'")
        lo = vector(q["min"], f"{source}: field 'passages[{k}].min'", d)
        hi = vector(q["max"], f"{source}: field 'passages[{k}].max'", d)
        if np.any(lo > hi):
            raise CprmInputError(f"{source}: field 'passages[{k}]' has min > max")
        if type(q["axis"]) is not int or not 0 <= q["axis"] < d:
            raise CprmInputError(f"{source}: field 'passages[{k}].axis' must be an axis index in 0..{d - 1}")
        passages.append(Passage(lo, hi, q["axis"]))
    return BoxWorld(bounds, mins, maxs, family=family, seed=seed, params=params, exact=exact_arr, queries=queries,
                    passages=passages)
