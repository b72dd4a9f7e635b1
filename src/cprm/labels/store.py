"""Labelled datasets on disk: a manifest and atomically written shards, and reading them back.

Layout of a dataset folder::

    manifest.json       format, version, the full job config, the code version
    shard-00000.npz     worlds [0, shard_size), every array needed to train on them
    shard-00001.npz     ...

Per world a shard stores the roadmap states and their scores, the world id and seeds,
the world itself (bounds and boxes), its exact representation, and its occupancy grid
at the resolution learning needs (100^2 in 2D, 36^3 in 3D) — once per world, not as
pre-cut patches, which are cut at training time. A shard is written atomically (a temp
file, then a rename), so a killed run leaves only whole shards; a rerun with different
arguments, or by a different code version, is refused.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cprm import __version__
from cprm.errors import CprmInputError
from cprm.io import atomic_write, atomic_write_text, make_output_dir
from cprm.labels.job import LabelJob
from cprm.provenance import source_digest
from cprm.worlds import BoxWorld, World, generate_world
from cprm.worlds.families import FAMILIES

MANIFEST = "manifest.json"


MANIFEST_FORMAT = "cprm-label-dataset"


SHARD_FORMAT = "cprm-label-shard"


#: 2: shards record each world's family and parameters.
FORMAT_VERSION = 2


#: Bumped whenever labels computed for the same config would change.
LABEL_ALGORITHM_VERSION = 1


SHARD_KEYS = (
    "format", "version", "shard", "families", "params", "world_ids", "world_seeds", "offsets", "states", "scores",
    "bounds", "box_offsets", "box_min", "box_max", "exact", "grid", "grid_resolution",
)


def shard_path(out: Path, shard: int) -> Path:
    return out / f"shard-{shard:05d}.npz"


def _pack_shard(shard: int, worlds: list[dict[str, Any]]) -> dict[str, Any]:
    counts = [len(w["scores"]) for w in worlds]
    box_counts = [len(w["box_min"]) for w in worlds]
    exact_len = max(len(w["exact"]) for w in worlds)
    exact = np.full((len(worlds), exact_len), np.nan)
    for k, w in enumerate(worlds):
        exact[k, : len(w["exact"])] = w["exact"]
    return {
        "format": np.array(SHARD_FORMAT),
        "version": np.int64(FORMAT_VERSION),
        "shard": np.int64(shard),
        "families": np.array([w["family"] for w in worlds], dtype=np.str_),
        "params": np.array([w["params"] for w in worlds], dtype=np.str_),
        "world_ids": np.array([w["world_id"] for w in worlds], dtype=np.int64),
        "world_seeds": np.array([w["world_seed"] for w in worlds], dtype=np.int64),
        "offsets": np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        "states": np.concatenate([w["states"] for w in worlds]),
        "scores": np.concatenate([w["scores"] for w in worlds]),
        "bounds": np.stack([w["bounds"] for w in worlds]),
        "box_offsets": np.concatenate([[0], np.cumsum(box_counts)]).astype(np.int64),
        "box_min": np.concatenate([w["box_min"] for w in worlds]),
        "box_max": np.concatenate([w["box_max"] for w in worlds]),
        "exact": exact,
        "grid": np.stack([w["grid"] for w in worlds]),
        "grid_resolution": np.array([w["grid_resolution"] for w in worlds]),
    }


def write_shard(out: Path, shard: int, worlds: list[dict[str, Any]]) -> None:
    """Write one shard atomically."""
    arrays = _pack_shard(shard, worlds)

    def save(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())

    atomic_write(shard_path(out, shard), save)


def read_shard(path: Path) -> dict[str, Any]:
    """Load and validate one shard (every array is read, so zip CRCs are checked)."""
    if not path.exists():
        raise CprmInputError(f"{path}: shard is missing; rerun the same `cprm label` command to finish the dataset")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise CprmInputError(f"{path}: shard is corrupt ({exc}); delete it and rerun `cprm label` to recompute it") from None
    missing = [k for k in SHARD_KEYS if k not in arrays]
    if missing:
        raise CprmInputError(f"{path}: shard is corrupt: missing field {missing[0]!r}")
    if str(arrays["format"]) != SHARD_FORMAT or int(arrays["version"]) != FORMAT_VERSION:
        raise CprmInputError(f"{path}: field 'format'/'version' is not {SHARD_FORMAT} v{FORMAT_VERSION}")
    offsets = arrays["offsets"]
    if offsets[-1] != len(arrays["scores"]) or len(arrays["states"]) != len(arrays["scores"]):
        raise CprmInputError(f"{path}: shard is corrupt: field 'offsets' does not match 'states'/'scores'")
    return arrays


def _manifest(job: LabelJob) -> dict[str, Any]:
    return {
        "format": MANIFEST_FORMAT,
        "version": FORMAT_VERSION,
        "code_version": {"cprm": __version__, "label_algorithm": LABEL_ALGORITHM_VERSION, "source": source_digest()},
        "n_worlds": job.n_worlds,
        "n_shards": job.n_shards,
        "config": job.to_dict(),
    }


def read_manifest(out: Path) -> dict[str, Any]:
    """The manifest of a dataset folder, validated."""
    path = out / MANIFEST
    if not path.exists():
        raise CprmInputError(f"{out}: not a cprm dataset (no {MANIFEST})")
    try:
        manifest = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CprmInputError(f"{path}: manifest is not valid JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT:
        raise CprmInputError(f"{path}: field 'format' must be {MANIFEST_FORMAT!r}")
    if manifest.get("version") != FORMAT_VERSION:
        raise CprmInputError(f"{path}: field 'version' is {manifest.get('version')!r}; this cprm reads {FORMAT_VERSION}")
    for key in ("config", "n_worlds", "n_shards", "code_version"):
        if key not in manifest:
            raise CprmInputError(f"{path}: missing field {key!r}")
    for key in ("n_worlds", "n_shards"):
        if not isinstance(manifest[key], int) or isinstance(manifest[key], bool) or manifest[key] < 0:
            raise CprmInputError(f"{path}: field {key!r} must be a non-negative integer")
    try:
        job = LabelJob(**manifest["config"])
    except (TypeError, CprmInputError) as exc:
        raise CprmInputError(f"{path}: field 'config' is not a valid label job ({exc})") from None
    if job.n_shards != manifest["n_shards"] or job.n_worlds != manifest["n_worlds"]:
        raise CprmInputError(f"{path}: fields 'n_worlds'/'n_shards' disagree with 'config'")
    manifest["config"] = job.to_dict()  # fields added since it was written take their defaults
    return manifest


def first_difference(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> str | None:
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            diff = first_difference(a, b, f"{prefix}{key}.")
            if diff:
                return diff
        elif a != b:
            return f"{prefix}{key} was {a!r}, now {b!r}"
    return None


def prepare_output(out: Path, job: LabelJob) -> tuple[list[int], bool]:
    """Create or reopen a dataset folder; return the shards still to compute and
    whether this call created the dataset (so a failed first run can remove it)."""
    manifest = _manifest(job)
    if out.exists() and not out.is_dir():
        raise CprmInputError(f"{out}: exists and is not a folder")
    if out.exists() and (out / MANIFEST).exists():
        old = read_manifest(out)
        diff = first_difference({"config": old["config"], "code_version": old["code_version"]},
                                 {"config": manifest["config"], "code_version": manifest["code_version"]})
        if diff:
            what = "code" if diff.startswith("code_version") else "arguments"
            raise CprmInputError(
                f"{out}: holds a dataset made with different {what} ({diff}); use another --out folder or delete it"
            )
    elif out.exists() and any(out.iterdir()):
        raise CprmInputError(f"{out}: folder is not empty and holds no {MANIFEST}; refusing to write into it")
    else:
        created = not out.exists()
        make_output_dir(out)
        atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=1) + "\n")
        return list(range(job.n_shards)), created
    for stale in out.glob("*.tmp-*"):
        stale.unlink()
    todo = []
    for shard in range(job.n_shards):
        path = shard_path(out, shard)
        if path.exists():
            read_shard(path)  # a finished shard must be whole; say so now, not at training time
        else:
            todo.append(shard)
    return todo, False


# -- reading ---------------------------------------------------------------------------
@dataclass
class LabelledWorld:
    """One world of a dataset with its labelled states."""

    world_id: int
    world_seed: int
    world: World
    states: np.ndarray
    scores: np.ndarray
    exact: np.ndarray
    grid: np.ndarray
    grid_resolution: float


def iter_shards(out: str | os.PathLike) -> Iterator[dict[str, Any]]:
    """Every shard of a finished dataset, in order."""
    path = Path(out)
    manifest = read_manifest(path)
    for shard in range(int(manifest["n_shards"])):
        yield read_shard(shard_path(path, shard))


def world_from_shard(arrays: dict[str, Any], k: int) -> LabelledWorld:
    lo, hi = arrays["offsets"][k], arrays["offsets"][k + 1]
    blo, bhi = arrays["box_offsets"][k], arrays["box_offsets"][k + 1]
    exact = arrays["exact"][k]
    exact = exact[~np.isnan(exact)]
    family, params, seed = str(arrays["families"][k]) or None, json.loads(str(arrays["params"][k])), int(arrays["world_seeds"][k])
    world: World
    if family in FAMILIES and FAMILIES[family].kind != "boxes":
        world = generate_world(family, seed, params)  # a deterministic function of these
    else:
        world = BoxWorld(arrays["bounds"][k], arrays["box_min"][blo:bhi], arrays["box_max"][blo:bhi],
                         family=family, params=params, seed=seed, exact=exact if exact.size else None)
    return LabelledWorld(int(arrays["world_ids"][k]), int(arrays["world_seeds"][k]), world,
                         arrays["states"][lo:hi], arrays["scores"][lo:hi], exact,
                         arrays["grid"][k], float(arrays["grid_resolution"][k]))


def load_labelled_world(out: str | os.PathLike, world_id: int) -> LabelledWorld:
    """One world of a dataset, by id."""
    path = Path(out)
    manifest = read_manifest(path)
    job = LabelJob(**manifest["config"])
    if not 0 <= world_id < job.n_worlds:
        raise CprmInputError(f"--world {world_id} is out of range: the dataset has worlds 0..{job.n_worlds - 1}")
    arrays = read_shard(shard_path(path, world_id // job.shard_size))
    k = int(np.flatnonzero(arrays["world_ids"] == world_id)[0])
    return world_from_shard(arrays, k)


@dataclass
class LabelStats:
    """Summary numbers of a dataset."""

    worlds: int
    samples: int
    critical_fraction: float
    quantiles: dict[str, float]
    critical_quantiles: dict[str, float]


QUANTILES = (0.5, 0.9, 0.99, 0.999, 1.0)


def label_stats(out: str | os.PathLike) -> LabelStats:
    """Worlds, samples, fraction critical (score > 0) and score quantiles."""
    worlds = 0
    scores = []
    for arrays in iter_shards(out):
        worlds += len(arrays["world_ids"])
        scores.append(arrays["scores"])
    all_scores = np.concatenate(scores) if scores else np.zeros(0)
    critical = all_scores[all_scores > 0]

    def q(x: np.ndarray) -> dict[str, float]:
        return {f"q{p * 100:g}": float(np.quantile(x, p)) if x.size else float("nan") for p in QUANTILES}

    frac = float(critical.size / all_scores.size) if all_scores.size else 0.0
    return LabelStats(worlds, int(all_scores.size), frac, q(all_scores), q(critical))
