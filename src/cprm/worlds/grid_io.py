"""Reading and writing :class:`~cprm.worlds.grid.GridWorld` files.

Two formats:

* ROS map_server / Nav2 maps (a ``.yaml`` naming a PGM/PNG image), 2D only, with the
  pixel rules of Nav2's ``nav2_map_server`` ``map_io.cpp`` (``loadMapYaml``,
  ``loadMapFromFile``, ``saveMapToFile``, per-pixel version as in Humble to Jazzy), so
  maps made for Nav2 load here as Nav2 loads them and our maps load in Nav2.
* ``.npz`` archives (``format = "cprm-grid"``, ``version = 1``) for 2D and 3D grids,
  which keep cells, resolution and origin exactly.

Image row 0 is the *top* of a ROS map (largest y) while our cells are x-first with
``iy = 0`` at the bottom, so ``cells[ix, iy] == pixel[height - 1 - iy, ix]``.
Every bad input raises :class:`~cprm.errors.CprmInputError` naming the file and field.
"""

from __future__ import annotations

import math
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray
from PIL import Image

from cprm.errors import CprmInputError
from cprm.worlds.grid import GridWorld

PathLike = str | os.PathLike[str]

ROS_MODES = ("trinary", "scale", "raw")
NPZ_FORMAT = "cprm-grid"
NPZ_VERSION = 1
NPZ_KEYS = ("format", "version", "cells", "resolution", "origin", "occupied_at", "unknown_is_obstacle")

# Nav2 map_saver's defaults, used to sort cells into free/occupied/unknown when saving
# trinary maps (``cell <= rint(100 * free)`` free, ``cell >= rint(100 * occupied)`` occupied).
_SAVE_FREE_THRESH = 0.25
_SAVE_OCCUPIED_THRESH = 0.65
# Thresholds written to a trinary yaml: they must separate the three pixel values written
# (254 -> occ 0.004, 205 -> occ 0.196078, 0 -> occ 1), which Nav2's old default 0.25 does not
# (it reads 205 back as free); current Nav2 writes these same two values.
_TRINARY_YAML_THRESH = (0.196, 0.65)  # (free, occupied)
_TRINARY_PIXELS = (254, 0, 205)  # free, occupied, unknown


def _show(value: Any) -> str:
    """A short one-line rendering of a bad value for an error message."""
    text = repr(value).replace("\n", " ")
    return text if len(text) <= 60 else text[:57] + "..."


def _err(path: PathLike, msg: str) -> CprmInputError:
    return CprmInputError(f"{os.fspath(path)}: {msg}")


# ----------------------------------------------------------------------------- ROS yaml


_FIELD = object()  # "read the field itself" marker for _number


def _number(doc: dict[str, Any], key: str, path: PathLike, value: Any = _FIELD) -> float:
    """A finite number; numeric strings count, as yaml-cpp's ``as<double>`` accepts them."""
    v = doc[key] if value is _FIELD else value
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(path, f"field '{key}' must be a finite number, got {_show(v)}")
    return float(v)


def _read_yaml(path: PathLike) -> dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except FileNotFoundError:
        raise _err(path, "map yaml file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise _err(path, f"cannot read map yaml file: {e}") from None
    except yaml.YAMLError as e:
        raise _err(path, f"not valid YAML: {' '.join(str(e).split())}") from None
    if not isinstance(doc, dict):
        raise _err(path, f"map yaml must be a mapping of fields, got {type(doc).__name__}")
    return doc


def _parse_ros_yaml(path: PathLike) -> dict[str, Any]:
    """The map fields, checked; Nav2 requires all but ``mode``."""
    doc = _read_yaml(path)
    for key in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"):
        if key not in doc:
            raise _err(path, f"missing required field '{key}'")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise _err(path, f"field 'image' must be a non-empty file name, got {_show(image)}")
    resolution = _number(doc, "resolution", path)
    if resolution <= 0:
        raise _err(path, f"field 'resolution' must be positive (metres per pixel), got {resolution}")
    origin = doc["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise _err(path, f"field 'origin' must be a list [x, y, yaw] of 3 numbers, got {_show(origin)}")
    ox, oy, yaw = (_number(doc, "origin", path, v) for v in origin)
    if yaw != 0.0:
        raise _err(path, f"field 'origin' has yaw {yaw}; cprm grids are axis-aligned, so yaw must be 0")
    negate = doc["negate"]
    if not isinstance(negate, int):  # Nav2 reads an int, else a bool (bool is an int here)
        raise _err(path, f"field 'negate' must be 0/1 or true/false, got {_show(negate)}")
    occupied = _number(doc, "occupied_thresh", path)
    free = _number(doc, "free_thresh", path)
    for key, t in (("occupied_thresh", occupied), ("free_thresh", free)):
        if not 0.0 <= t <= 1.0:
            raise _err(path, f"field '{key}' must lie in [0, 1], got {t}")
    if free > occupied:
        raise _err(path, f"field 'free_thresh' ({free}) must not exceed 'occupied_thresh' ({occupied})")
    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in ROS_MODES:
        raise _err(path, f"field 'mode' must be one of {', '.join(ROS_MODES)}, got {_show(mode)}")
    mode = mode.lower()  # Nav2's map_mode_from_string lowercases
    if mode == "scale" and free == occupied:
        raise _err(path, f"field 'free_thresh' must be below 'occupied_thresh' in scale mode, both are {free}")
    image_path = Path(image) if os.path.isabs(image) else Path(path).parent / image
    return dict(
        image=image_path, resolution=resolution, origin=(ox, oy), negate=bool(negate),
        occupied_thresh=occupied, free_thresh=free, mode=mode,
    )


def _read_pixels(yaml_path: PathLike, image_path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """Per pixel, the colour channels' mean and the alpha (or None), both scaled to [0, 1].

    Nav2 (GraphicsMagick) averages R, G and B; a grey image has R = G = B.
    """
    try:
        with Image.open(image_path) as img:
            img.load()
            if img.mode in ("I", "I;16", "I;16B", "I;16L", "I;16N"):  # 16-bit grey
                return np.asarray(img, dtype=np.float64) / 65535.0, None
            has_alpha = "A" in img.getbands() or "transparency" in img.info
            if img.mode == "L" and not has_alpha:
                return np.asarray(img, dtype=np.float64) / 255.0, None
            rgba = np.asarray(img.convert("RGBA" if has_alpha else "RGB"), dtype=np.float64)
    except FileNotFoundError:
        raise _err(yaml_path, f"field 'image' names {image_path}, which does not exist") from None
    except Exception as e:  # Pillow raises many types for bad or truncated images
        reason = " ".join(str(e).split()) or type(e).__name__
        raise _err(yaml_path, f"field 'image': cannot read image {image_path}: {reason}") from None
    mean = rgba[..., :3].sum(axis=-1) / 3.0 / 255.0
    return mean, (rgba[..., 3] / 255.0 if has_alpha else None)


def load_ros_map(yaml_path: PathLike) -> GridWorld:
    """Load a ROS / Nav2 map (yaml + image) into a 2D grid, cell values as Nav2 computes them.

    ``occ = 1 - shade`` (``shade`` if ``negate``) with ``shade`` the pixel's brightness in
    [0, 1]. trinary: ``occupied_thresh < occ`` -> 100, else ``occ < free_thresh`` -> 0, else
    -1; an alpha channel is averaged in with the colours. scale: not fully opaque -> -1,
    the same two strict tests, else ``rint(100 * (occ - free) / (occupied - free))``.
    raw: ``round(255 * shade)`` if in 0..100, else -1 (``negate`` ignored).
    """
    p = _parse_ros_yaml(yaml_path)
    shade, alpha = _read_pixels(yaml_path, p["image"])
    mode, occ_t, free_t = p["mode"], p["occupied_thresh"], p["free_thresh"]
    if mode == "raw":
        value = np.floor(shade * 255.0 + 0.5)  # std::round: halves away from zero
        pix = np.where((value >= 0) & (value <= 100), value, -1)
    else:
        if mode == "trinary" and alpha is not None:
            shade = (3.0 * shade + alpha) / 4.0
        occ = shade if p["negate"] else 1.0 - shade
        between = -1.0 if mode == "trinary" else np.rint((occ - free_t) / (occ_t - free_t) * 100.0)
        pix = np.where(occ_t < occ, 100, np.where(occ < free_t, 0, between))
        if mode == "scale" and alpha is not None:
            pix = np.where(alpha < 1.0, -1, pix)
    cells = np.ascontiguousarray(pix.astype(np.int8)[::-1, :].T)  # row 0 is the top (max y)
    try:
        return GridWorld(cells, p["resolution"], origin=p["origin"], units="m")  # ROS maps are in metres (REP 103)
    except CprmInputError as e:
        raise _err(yaml_path, str(e)) from None


def save_ros_map(world: GridWorld, yaml_path: PathLike, mode: str = "trinary") -> None:
    """Write a 2D grid as a Nav2 map: ``yaml_path`` plus an image beside it.

    The image (``.pgm`` for trinary and raw, RGBA ``.png`` for scale, Nav2's defaults) is
    named after the yaml. Pixels as Nav2's saver: trinary 254 free (cell <= 25), 0 occupied
    (cell >= 65), 205 otherwise; scale grey ``(100 - cell) / 100``, unknown transparent; raw
    grey = cell, unknown 255. The yaml holds only Nav2's seven keys, floats at full
    precision. Scale maps get thresholds 0 and 1 so that reloading gives the cells back
    exactly (Nav2's saver would write its 0.25/0.65, which rescales the cells).
    """
    if not isinstance(world, GridWorld) or world.dim != 2:
        raise _err(yaml_path, "ROS maps are 2D; save 3D grids with save_grid_npz")
    yaml_path = Path(yaml_path)
    if yaml_path.suffix.lower() not in (".yaml", ".yml"):
        raise _err(yaml_path, "map yaml file name must end in .yaml or .yml")
    if not isinstance(mode, str) or mode.lower() not in ROS_MODES:
        raise _err(yaml_path, f"mode must be one of {', '.join(ROS_MODES)}, got {_show(mode)}")
    mode = mode.lower()
    rows = world.cells.T[::-1, :].astype(np.int16)  # image row 0 is the top (max y)
    known = (rows >= 0) & (rows <= 100)
    if mode == "trinary":
        free_px, occ_px, unknown_px = _TRINARY_PIXELS
        pix = np.full(rows.shape, unknown_px, dtype=np.uint8)
        pix[known & (rows <= round(100 * _SAVE_FREE_THRESH))] = free_px
        pix[known & (rows >= round(100 * _SAVE_OCCUPIED_THRESH))] = occ_px
        image, ext = Image.fromarray(pix), ".pgm"
        free_t, occ_t = _TRINARY_YAML_THRESH
    elif mode == "scale":
        grey = np.rint((100.0 - rows) * 255.0 / 100.0)
        rgba = np.empty(rows.shape + (4,), dtype=np.uint8)
        rgba[..., :3] = np.where(known, grey, 128)[..., None]
        rgba[..., 3] = np.where(known, 255, 0)
        image, ext = Image.fromarray(rgba), ".png"
        free_t, occ_t = 0.0, 1.0
    else:
        pix = np.where(known, rows, 255).astype(np.uint8)
        image, ext = Image.fromarray(pix), ".pgm"
        free_t, occ_t = _TRINARY_YAML_THRESH  # unused by raw mode, but Nav2 requires them
    image_path = yaml_path.with_suffix(ext)
    meta = {
        "image": image_path.name,
        "mode": mode,
        "resolution": float(world.resolution),
        "origin": [float(world.origin[0]), float(world.origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": occ_t,
        "free_thresh": free_t,
    }
    try:
        image.save(image_path)
        with open(yaml_path, "w", encoding="utf-8") as f:
            yaml.safe_dump(meta, f, sort_keys=False, default_flow_style=None)
    except OSError as e:
        raise _err(yaml_path, f"cannot write map: {e}") from None


# ----------------------------------------------------------------------------- npz


def save_grid_npz(world: GridWorld, path: PathLike) -> None:
    """Write a 2D or 3D grid losslessly to a ``cprm-grid`` version-1 ``.npz``."""
    arrays: dict[str, Any] = {
        "format": np.array(NPZ_FORMAT),
        "version": np.array(NPZ_VERSION, dtype=np.int64),
        "cells": np.asarray(world.cells, dtype=np.int8),
        "resolution": np.array(world.resolution, dtype=np.float64),
        "origin": np.asarray(world.origin, dtype=np.float64),
        "occupied_at": np.array(world.occupied_at, dtype=np.int64),
        "unknown_is_obstacle": np.array(world.unknown_is_obstacle, dtype=np.bool_),
    }
    try:
        with open(path, "wb") as f:  # a file object stops numpy appending ".npz"
            np.savez_compressed(f, **arrays)
    except OSError as e:
        raise _err(path, f"cannot write grid file: {e}") from None


def _scalar(a: NDArray[Any], key: str, path: PathLike, kinds: str, what: str) -> Any:
    if a.shape != () or a.dtype.kind not in kinds:
        raise _err(path, f"field '{key}' must be {what}, got dtype {a.dtype} shape {a.shape}")
    return a.item()


def load_grid_npz(path: PathLike) -> GridWorld:
    """Load a ``cprm-grid`` ``.npz``, checking every key; nothing is unpickled."""
    try:
        archive = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise _err(path, "grid file not found") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise _err(path, f"not a readable .npz archive: {' '.join(str(e).split())}") from None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise _err(path, "holds a single .npy array, not a cprm-grid .npz archive")
    with archive:
        for key in NPZ_KEYS:
            if key not in archive.files:
                hint = " (not a cprm grid file?)" if key == "format" else ""
                raise _err(path, f"missing field '{key}'{hint}")
        extra = sorted(set(archive.files) - set(NPZ_KEYS))
        if extra:
            raise _err(path, f"unexpected field '{extra[0]}' (a cprm-grid version {NPZ_VERSION} file has {', '.join(NPZ_KEYS)})")
        data: dict[str, NDArray[Any]] = {}
        for key in NPZ_KEYS:
            try:
                data[key] = archive[key]
            except ValueError:
                raise _err(path, f"field '{key}' holds pickled Python objects, which cprm never loads") from None
            except Exception as e:
                raise _err(path, f"field '{key}' cannot be read: {' '.join(str(e).split())}") from None
    fmt = _scalar(data["format"], "format", path, "U", f"the string {NPZ_FORMAT!r}")
    if fmt != NPZ_FORMAT:
        raise _err(path, f"field 'format' is {_show(fmt)}, not {NPZ_FORMAT!r}")
    version = _scalar(data["version"], "version", path, "iu", "an integer")
    if version != NPZ_VERSION:
        raise _err(path, f"field 'version' is {version}; this cprm reads cprm-grid version {NPZ_VERSION} only")
    cells = data["cells"]
    if cells.dtype != np.int8 or cells.ndim not in (2, 3) or min(cells.shape) < 1:
        raise _err(path, f"field 'cells' must be a non-empty 2D or 3D int8 array, got dtype {cells.dtype} shape {cells.shape}")
    if cells.min() < -1 or cells.max() > 100:
        raise _err(path, "field 'cells' must hold values in -1..100 (-1 unknown, 0 free, 100 occupied)")
    resolution = _scalar(data["resolution"], "resolution", path, "fiu", "a number")
    if not (math.isfinite(resolution) and resolution > 0):
        raise _err(path, f"field 'resolution' must be a positive number, got {resolution}")
    origin = data["origin"]
    if origin.shape != (cells.ndim,) or origin.dtype.kind not in "fiu" or not np.all(np.isfinite(origin)):
        raise _err(path, f"field 'origin' must be {cells.ndim} finite numbers, got dtype {origin.dtype} shape {origin.shape}")
    occupied_at = _scalar(data["occupied_at"], "occupied_at", path, "iu", "an integer")
    if not 1 <= occupied_at <= 100:
        raise _err(path, f"field 'occupied_at' must lie in 1..100, got {occupied_at}")
    unknown = _scalar(data["unknown_is_obstacle"], "unknown_is_obstacle", path, "b", "a boolean")
    try:
        return GridWorld(cells, float(resolution), origin=origin.astype(np.float64),
                         occupied_at=int(occupied_at), unknown_is_obstacle=bool(unknown))
    except CprmInputError as e:
        raise _err(path, str(e)) from None


def load_grid(path: PathLike) -> GridWorld:
    """Load a grid, choosing the format by extension: ``.yaml``/``.yml`` ROS map, ``.npz``."""
    suffix = Path(path).suffix.lower()
    if suffix in (".yaml", ".yml"):
        return load_ros_map(path)
    if suffix == ".npz":
        return load_grid_npz(path)
    raise _err(path, f"unknown grid file type {suffix or '(none)'!r}; use a ROS map .yaml/.yml or a cprm .npz")
