"""Labelled datasets: sharded, resumable, parallel criticality labelling of many worlds.

Layout of a dataset folder::

    manifest.json       format, version, the full job config, the code version
    shard-00000.npz     worlds [0, shard_size), every array needed to train on them
    shard-00001.npz     ...

Each world is labelled by a pure function of ``(job, world index)``: its seeds come
from ``numpy.random.SeedSequence(job.seed, spawn_key=(index,))``, so any executor, in
any order, produces the same arrays. The driver gathers finished worlds and writes a
shard as soon as all of its worlds are done, atomically (a temp file, then a rename),
so a killed run leaves only whole shards and a rerun with the same arguments skips
them. A rerun with different arguments, or by a different code version, is refused.

Per world a shard stores the roadmap states and their scores, the world id and seeds,
the world itself (bounds and boxes), its exact representation, and its occupancy grid
at the resolution learning needs (100^2 in 2D, 36^3 in 3D) — once per world, not as
pre-cut patches, which are cut at training time.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cprm import __version__
from cprm.atomic import atomic_write, atomic_write_text, make_output_dir
from cprm.collision import CollisionChecker, CollisionConfig
from cprm.criticality import CriticalityConfig, betweenness
from cprm.errors import CprmInputError
from cprm.planners import PRMConfig, UniformPRM
from cprm.roadmap import RoadmapConfig
from cprm.worlds import BoxWorld, generate_world, load_box_world, make_params
from cprm.worlds.families import get_family

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "cprm-label-dataset"
SHARD_FORMAT = "cprm-label-shard"
FORMAT_VERSION = 1
#: Bumped whenever labels computed for the same config would change.
LABEL_ALGORITHM_VERSION = 1


def source_digest() -> str:
    """SHA-256 over cprm's own source files: any code change gives a new code version,
    so a resumed dataset never mixes shards made by different code."""
    import hashlib

    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]
SHARD_KEYS = (
    "format", "version", "shard", "world_ids", "world_seeds", "offsets", "states", "scores",
    "bounds", "box_offsets", "box_min", "box_max", "exact", "grid", "grid_resolution",
)
#: Default occupancy-grid cells per axis, by workspace dimension (the paper's appendix).
DEFAULT_GRID_CELLS = {2: 100, 3: 36}
#: Upper bound on grid cells per axis (a 3D grid of 400^3 bytes is 64 MB per world).
MAX_GRID_CELLS = 400


@dataclass
class LabelJob:
    """Everything that determines a labelled dataset."""

    #: World family (ignored when ``world_files`` is given).
    family: str = "narrow2d"
    #: Family parameter overrides.
    params: dict[str, Any] = field(default_factory=dict)
    #: Number of worlds (ignored when ``world_files`` is given).
    worlds: int = 1000
    #: Roadmap samples per world.
    n: int = 1000
    #: Shortest-path roots per world (``None`` = n, exact).
    roots: int | None = None
    seed: int = 0
    smoothing: bool = True
    gamma_multiplier: float = 1.1
    #: Motion-check resolution (``None`` = the checker's default for each world).
    resolution: float | None = None
    #: Worlds per shard.
    shard_size: int = 50
    #: Grid cells per axis (``None`` = 100 in 2D, 36 in 3D).
    grid_cells: int | None = None
    #: Box-world JSON files to label instead of a family, with their SHA-256 digests.
    world_files: list[str] | None = None
    world_digests: list[str] | None = None

    @property
    def n_worlds(self) -> int:
        return len(self.world_files) if self.world_files is not None else self.worlds

    @property
    def n_shards(self) -> int:
        return -(-self.n_worlds // self.shard_size)

    def validate(self) -> None:
        """Reject a job that cannot run, before anything is written."""
        if self.world_files is None:
            get_family(self.family)
            make_params(self.family, self.params)
            if self.worlds < 1:
                raise CprmInputError(f"--worlds must be >= 1, got {self.worlds}")
        elif not self.world_files:
            raise CprmInputError("no world files to label")
        if self.n < 1:
            raise CprmInputError(f"--n must be >= 1 (an empty roadmap has nothing to label), got {self.n}")
        if self.roots is not None and not 1 <= self.roots <= self.n:
            raise CprmInputError(f"--roots m={self.roots} must satisfy 1 <= m <= n={self.n}")
        if self.shard_size < 1:
            raise CprmInputError(f"--shard-size must be >= 1, got {self.shard_size}")
        if self.seed < 0:
            raise CprmInputError(f"--seed must be non-negative, got {self.seed}")
        if self.grid_cells is not None and not 1 <= self.grid_cells <= MAX_GRID_CELLS:
            raise CprmInputError(f"--grid-cells must lie in 1..{MAX_GRID_CELLS}, got {self.grid_cells}")
        RoadmapConfig(gamma_multiplier=self.gamma_multiplier)
        CollisionConfig(resolution=self.resolution)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def world_seeds(job: LabelJob, index: int) -> tuple[int, int, int]:
    """Seeds of world ``index``: (world generator, roadmap sampler, root choice)."""
    state = np.random.SeedSequence(job.seed, spawn_key=(index,)).generate_state(3)
    return int(state[0]), int(state[1]), int(state[2])


def file_digest(path: str | os.PathLike) -> str:
    """SHA-256 of a file, so a resumed job notices changed world files."""
    import hashlib

    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise CprmInputError(f"{path}: cannot read world file ({exc.strerror})") from None


def world_files_job(folder: str | os.PathLike, **fields: Any) -> LabelJob:
    """A job labelling every ``*.json`` box world in ``folder`` (sorted by name; id = position)."""
    root = Path(folder)
    if not root.is_dir():
        raise CprmInputError(f"--world-files {root}: not a folder")
    files = sorted(str(p.resolve()) for p in root.glob("*.json"))
    if not files:
        raise CprmInputError(f"--world-files {root}: holds no .json world files")
    dims = {}
    for path in files:
        dims.setdefault(load_box_world(path).dim, path)  # a bad file fails here, before anything is written
    if len(dims) > 1:
        (d1, f1), (d2, f2) = sorted(dims.items())[:2]
        raise CprmInputError(f"--world-files {root}: mixes {d1}D worlds ({f1}) and {d2}D worlds ({f2}); label them separately")
    return LabelJob(world_files=files, world_digests=[file_digest(p) for p in files], **fields)


def load_job_world(job: LabelJob, index: int) -> BoxWorld:
    """The world with id ``index`` of a job."""
    if job.world_files is not None:
        return load_box_world(job.world_files[index])
    return generate_world(job.family, world_seeds(job, index)[0], job.params)


def label_world(job: LabelJob, index: int) -> dict[str, np.ndarray]:
    """Build and label world ``index``; a pure function of its arguments."""
    seed_world, seed_roadmap, seed_roots = world_seeds(job, index)
    world = load_job_world(job, index)
    if job.world_files is not None:
        seed_world = world.seed if world.seed is not None else -1  # the file's own seed, if it has one
    try:
        checker = CollisionChecker.point_robot(world, CollisionConfig(resolution=job.resolution))
        config = PRMConfig(n=job.n, seed=seed_roadmap, roadmap=RoadmapConfig(gamma_multiplier=job.gamma_multiplier))
        roadmap = UniformPRM(checker, config).build().roadmap_
        assert roadmap is not None
        labels = betweenness(roadmap, CriticalityConfig(job.roots, job.smoothing), np.random.default_rng(seed_roots))
        grid = world.rasterize(job.grid_cells or DEFAULT_GRID_CELLS[world.dim])
    except CprmInputError as exc:
        source = job.world_files[index] if job.world_files is not None else f"world {index}"
        raise CprmInputError(f"{source}: {exc}") from None
    exact = world.exact if world.exact is not None else np.zeros(0)
    return {
        "world_id": np.int64(index),
        "world_seed": np.int64(seed_world),
        "states": roadmap.nodes,
        "scores": labels.scores,
        "bounds": world.bounds,
        "box_min": world.mins,
        "box_max": world.maxs,
        "exact": exact,
        "grid": grid.blocked.astype(np.uint8),
        "grid_resolution": np.float64(grid.resolution),
    }


def _label_world_from_dict(job: dict[str, Any], index: int) -> dict[str, np.ndarray]:
    """Process-pool and Ray entry point (plain data crosses process boundaries)."""
    return label_world(LabelJob(**job), index)


def shard_path(out: Path, shard: int) -> Path:
    return out / f"shard-{shard:05d}.npz"


def _pack_shard(shard: int, worlds: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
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


def write_shard(out: Path, shard: int, worlds: list[dict[str, np.ndarray]]) -> None:
    """Write one shard atomically."""
    arrays = _pack_shard(shard, worlds)

    def save(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())

    atomic_write(shard_path(out, shard), save)


def read_shard(path: Path) -> dict[str, np.ndarray]:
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
        job.validate()
    except (TypeError, CprmInputError) as exc:
        raise CprmInputError(f"{path}: field 'config' is not a valid label job ({exc})") from None
    if job.n_shards != manifest["n_shards"] or job.n_worlds != manifest["n_worlds"]:
        raise CprmInputError(f"{path}: fields 'n_worlds'/'n_shards' disagree with 'config'")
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


def _shard_worlds(job: LabelJob, shard: int) -> range:
    return range(shard * job.shard_size, min((shard + 1) * job.shard_size, job.n_worlds))


def _run_local(job: LabelJob, worlds: list[int], workers: int) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    if workers <= 1:
        for index in worlds:
            yield index, label_world(job, index)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    spec = job.to_dict()
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(_label_world_from_dict, spec, i): i for i in worlds}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def _run_ray(job: LabelJob, worlds: list[int], workers: int, address: str | None) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    try:
        import ray
    except ImportError:
        raise CprmInputError("--executor ray needs the ray extra: pip install 'cprm[ray]'") from None
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    task = ray.remote(_label_world_from_dict)
    spec = job.to_dict()
    pending = {task.remote(spec, i): i for i in worlds}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                index = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    # Bad input inside a task is still bad input: surface the one-line reason.
                    if isinstance(exc.cause, CprmInputError):
                        raise CprmInputError(str(exc.cause)) from None
                    raise
                yield index, result
    finally:
        for ref in pending:
            ray.cancel(ref)


def available_cpus() -> int:
    """CPUs this process may run on (respects affinity masks and container limits)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@dataclass
class LabelReport:
    """What a labelling run did."""

    shards_written: int
    shards_skipped: int
    worlds_labelled: int
    seconds: float


def run_label_job(
    job: LabelJob,
    out: str | os.PathLike,
    executor: str = "local",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
) -> LabelReport:
    """Label every world of ``job`` into ``out``, resuming where a previous run stopped."""
    job.validate()
    if executor not in ("local", "ray"):
        raise CprmInputError(f"--executor must be 'local' or 'ray', got {executor!r}")
    if ray_address and executor != "ray":
        raise CprmInputError("--ray-address needs --executor ray")
    out_path = Path(out)
    t0 = time.perf_counter()
    todo, created = prepare_output(out_path, job)
    workers = workers or available_cpus()
    worlds = [i for shard in todo for i in _shard_worlds(job, shard)]
    from tqdm import tqdm

    waiting: dict[int, dict[int, dict[str, np.ndarray]]] = {s: {} for s in todo}
    written = 0
    try:
        stream = _run_ray(job, worlds, workers, ray_address) if executor == "ray" else _run_local(job, worlds, workers)
        with tqdm(total=len(worlds), desc="labelling worlds", unit="world", disable=None if progress else True) as bar:
            for index, result in stream:
                shard = index // job.shard_size
                waiting[shard][index] = result
                bar.update(1)
                if len(waiting[shard]) == len(_shard_worlds(job, shard)):
                    write_shard(out_path, shard, [waiting[shard][i] for i in _shard_worlds(job, shard)])
                    del waiting[shard]
                    written += 1
    except BaseException:
        if written == 0 and not any(out_path.glob("shard-*.npz")):
            # Nothing was labelled: leave no dataset behind, so a corrected rerun starts clean.
            (out_path / MANIFEST).unlink(missing_ok=True)
            if created:
                out_path.rmdir()
        raise
    return LabelReport(written, job.n_shards - len(todo), len(worlds), time.perf_counter() - t0)


# -- reading ---------------------------------------------------------------------------
@dataclass
class LabelledWorld:
    """One world of a dataset with its labelled states."""

    world_id: int
    world_seed: int
    world: BoxWorld
    states: np.ndarray
    scores: np.ndarray
    exact: np.ndarray
    grid: np.ndarray
    grid_resolution: float


def iter_shards(out: str | os.PathLike) -> Iterator[dict[str, np.ndarray]]:
    """Every shard of a finished dataset, in order."""
    path = Path(out)
    manifest = read_manifest(path)
    for shard in range(int(manifest["n_shards"])):
        yield read_shard(shard_path(path, shard))


def _world_from_shard(arrays: dict[str, np.ndarray], k: int) -> LabelledWorld:
    lo, hi = arrays["offsets"][k], arrays["offsets"][k + 1]
    blo, bhi = arrays["box_offsets"][k], arrays["box_offsets"][k + 1]
    exact = arrays["exact"][k]
    exact = exact[~np.isnan(exact)]
    world = BoxWorld(arrays["bounds"][k], arrays["box_min"][blo:bhi], arrays["box_max"][blo:bhi],
                     seed=int(arrays["world_seeds"][k]), exact=exact if exact.size else None)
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
    return _world_from_shard(arrays, k)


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

