"""A labelling job: everything that determines a labelled dataset, and the pure
function that labels one of its worlds.

Each world is labelled by a pure function of ``(job, world index)``: its seeds come
from ``numpy.random.SeedSequence(job.seed, spawn_key=(index,))``, so any executor, in
any order, produces the same arrays (see :mod:`cprm.labels.run`).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cprm.collision import CollisionChecker, CollisionConfig
from cprm.errors import CprmInputError
from cprm.labels.criticality import CriticalityConfig, betweenness
from cprm.planners.base import PRMConfig
from cprm.planners.uniform import UniformPRM
from cprm.roadmap import RoadmapConfig
from cprm.robots import ROBOTS
from cprm.worlds import BoxWorld, generate_world, load_box_world, make_params
from cprm.worlds.families import GeneratedWorld, get_family
from cprm.worlds.grid import GridWorld

if TYPE_CHECKING:  # the navigation stack (torch, numba kernels) loads only for floor jobs
    from cprm.nav.policy import NavPolicy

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
    #: Roadmaps built and labelled on each world, each from its own seeds (the entries of
    #: world ``w`` are ``w * r .. w * r + r - 1``): many labels from a few worlds, as the
    #: paper's physical experiment's "2 environments, 5k samples", without one huge
    #: roadmap whose smoothing tests grow with n².
    roadmaps_per_world: int = 1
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
    #: The robot whose roadmaps are labelled (:data:`cprm.robots.ROBOTS`): its space
    #: and body decide which motions are free.
    robot: str = "point"
    #: Box-world JSON files to label instead of a family, with their SHA-256 digests.
    world_files: list[str] | None = None
    world_digests: list[str] | None = None
    #: Floor-plan families (kind "grid") only: the roadmap's local planner, ``"policy"``
    #: (PRM-RL: edges and shortcuts by the 20/20 rollout rule) or ``"straight"`` (the SL
    #: ablation: the same roadmap with straight-line edges and shortcuts).
    local_planner: str = "policy"
    #: The navigation policy (shipped name or file) whose robot, and for ``policy`` whose
    #: rollouts, make the roadmap; ``policy_digest`` (SHA-256 of its file) is filled in.
    policy: str = "office-ppo"
    policy_digest: str | None = None
    #: Rollouts per edge or shortcut, and the longest one tried (m).
    trials: int = 20
    max_edge_length: float = 5.0

    @property
    def n_worlds(self) -> int:
        """Labelled entries (one roadmap each): worlds × roadmaps_per_world, or one per file."""
        return len(self.world_files) if self.world_files is not None else self.worlds * self.roadmaps_per_world

    @property
    def n_shards(self) -> int:
        return -(-self.n_worlds // self.shard_size)

    def __post_init__(self) -> None:
        """Reject a job that cannot run, before anything is written."""
        if self.world_files is None:
            if self.floors:
                self._check_floor_fields()
            make_params(self.family, self.params)
            if self.worlds < 1:
                raise CprmInputError(f"worlds must be >= 1, got {self.worlds}", field="worlds")
        elif not self.world_files:
            raise CprmInputError("no world files to label", field="world_files")
        elif self.roadmaps_per_world != 1:
            raise CprmInputError("roadmaps_per_world applies to a family's worlds; label world files once each",
                                 field="roadmaps_per_world")
        if self.roadmaps_per_world < 1:
            raise CprmInputError(f"roadmaps_per_world must be >= 1, got {self.roadmaps_per_world}",
                                 field="roadmaps_per_world")
        if self.n < 1:
            raise CprmInputError(f"n must be >= 1 (an empty roadmap has nothing to label), got {self.n}", field="n")
        if self.roots is not None and not 1 <= self.roots <= self.n:
            raise CprmInputError(f"roots m={self.roots} must satisfy 1 <= m <= n={self.n}", field="roots")
        if self.shard_size < 1:
            raise CprmInputError(f"shard_size must be >= 1, got {self.shard_size}", field="shard_size")
        if self.seed < 0:
            raise CprmInputError(f"seed must be non-negative, got {self.seed}", field="seed")
        if self.grid_cells is not None and not 1 <= self.grid_cells <= MAX_GRID_CELLS:
            raise CprmInputError(f"grid_cells must lie in 1..{MAX_GRID_CELLS}, got {self.grid_cells}", field="grid_cells")
        if self.robot not in ROBOTS:
            raise CprmInputError(f"unknown robot {self.robot!r}; known: {', '.join(ROBOTS)}", field="robot")
        RoadmapConfig(gamma_multiplier=self.gamma_multiplier)
        CollisionConfig(resolution=self.resolution)

    @property
    def floors(self) -> bool:
        """Whether the job labels floor plans (PRM-RL or SL roadmaps) rather than PRMs."""
        return self.world_files is None and get_family(self.family).kind == "grid"

    def _check_floor_fields(self) -> None:
        if self.local_planner not in ("policy", "straight"):
            raise CprmInputError(f"local_planner must be 'policy' or 'straight', got {self.local_planner!r}",
                                 field="local_planner")
        if self.robot != "point":
            raise CprmInputError(f"family {self.family}: the robot is the policy's disc; drop robot={self.robot!r}",
                                 field="robot")
        from cprm.planners.prm_rl import PRMRLConfig

        PRMRLConfig(n=self.n, trials=self.trials, max_edge_length=self.max_edge_length)
        digest = policy_digest(self.policy)
        if self.policy_digest is None:
            self.policy_digest = digest
        elif self.policy_digest != digest:
            raise CprmInputError(f"policy {self.policy}: the file changed since this job was made "
                                 f"(SHA-256 {digest[:16]}, the job records {self.policy_digest[:16]})", field="policy")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def world_seeds(job: LabelJob, index: int) -> tuple[int, int, int]:
    """Seeds of entry ``index``: (world generator, roadmap sampler, root choice). The
    entries of one world share its generator seed and draw their own roadmaps."""
    world, copy = divmod(index, job.roadmaps_per_world)
    state = np.random.SeedSequence(job.seed, spawn_key=(world,)).generate_state(3)
    if copy == 0:
        return int(state[0]), int(state[1]), int(state[2])
    own = np.random.SeedSequence(job.seed, spawn_key=(world, copy)).generate_state(2)
    return int(state[0]), int(own[0]), int(own[1])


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
    dims: dict[int, str] = {}
    for path in files:
        dims.setdefault(load_box_world(path).dim, path)  # a bad file fails here, before anything is written
    if len(dims) > 1:
        (d1, f1), (d2, f2) = sorted(dims.items())[:2]
        raise CprmInputError(f"--world-files {root}: mixes {d1}D worlds ({f1}) and {d2}D worlds ({f2}); label them separately")
    return LabelJob(world_files=files, world_digests=[file_digest(p) for p in files], **fields)


def load_job_world(job: LabelJob, index: int) -> GeneratedWorld:
    """The world with id ``index`` of a job."""
    if job.world_files is not None:
        return load_box_world(job.world_files[index])
    return generate_world(job.family, world_seeds(job, index)[0], job.params)


def policy_digest(policy: str) -> str:
    """SHA-256 of a policy file (shipped name or path), so a dataset records which one made it."""
    import hashlib

    from cprm.policies import read_policy_file

    return hashlib.sha256(read_policy_file(policy)[1]).hexdigest()


@functools.lru_cache(maxsize=4)
def _policy(policy: str) -> NavPolicy:
    from cprm.nav.policy import load_policy

    return load_policy(policy)


def label_floor(job: LabelJob, index: int, world: GridWorld, seeds: tuple[int, int, int]) -> dict[str, Any]:
    """A floor's roadmap (PRM-RL, or straight-line for the SL ablation) and its labels."""
    from cprm.labels.policy import policy_betweenness
    from cprm.planners.prm_rl import PRMRL, PRMRLConfig, StraightLinePRM

    seed_world, seed_roadmap, seed_roots = seeds
    policy = _policy(job.policy)
    config = PRMRLConfig(n=job.n, seed=seed_roadmap, trials=job.trials, max_edge_length=job.max_edge_length)
    planner = (PRMRL(world, policy, config) if job.local_planner == "policy"
               else StraightLinePRM(world, policy.config.robot.radius, config))
    labels = policy_betweenness(planner, CriticalityConfig(job.roots, job.smoothing), np.random.default_rng(seed_roots))
    assert planner.roadmap_ is not None
    # The floor itself is regenerated from its family and seed when read back; its
    # occupancy at the model's cell size is cut then (see cprm.learning.features).
    return {
        "family": world.family or "",
        "params": json.dumps(world.params, sort_keys=True),
        "world_id": np.int64(index),
        "world_seed": np.int64(seed_world),
        "states": planner.roadmap_.nodes,
        "scores": labels.scores,
        "bounds": world.bounds,
        "box_min": np.zeros((0, 2)),
        "box_max": np.zeros((0, 2)),
        "exact": np.zeros(0),
        "grid": np.zeros((0, 0), dtype=np.uint8),
        "grid_resolution": np.float64(world.resolution),
    }


def label_world(job: LabelJob, index: int) -> dict[str, Any]:
    """Build and label world ``index``; a pure function of its arguments."""
    seed_world, seed_roadmap, seed_roots = world_seeds(job, index)
    world = load_job_world(job, index)
    if isinstance(world, GridWorld):
        return label_floor(job, index, world, (seed_world, seed_roadmap, seed_roots))
    if job.world_files is not None:
        seed_world = world.seed if world.seed is not None else -1  # the file's own seed, if it has one
    try:
        checker = CollisionChecker.for_robot(world, job.robot, CollisionConfig(resolution=job.resolution))
        config = PRMConfig(n=job.n, seed=seed_roadmap, roadmap=RoadmapConfig(gamma_multiplier=job.gamma_multiplier))
        roadmap = UniformPRM(checker, config).build().roadmap_
        assert roadmap is not None
        labels = betweenness(roadmap, CriticalityConfig(job.roots, job.smoothing), np.random.default_rng(seed_roots))
        grid = world.rasterize(job.grid_cells or DEFAULT_GRID_CELLS[world.dim])
    except CprmInputError as exc:
        source = job.world_files[index] if job.world_files is not None else f"world {index}"
        raise CprmInputError(f"{source}: {exc}") from None
    exact = world.exact if isinstance(world, BoxWorld) and world.exact is not None else np.zeros(0)
    # Box worlds store their boxes; worlds of other kinds (walls) are regenerated from
    # their family and seed when read back (:func:`cprm.labels.store.world_from_shard`).
    boxes = (world.mins, world.maxs) if isinstance(world, BoxWorld) else (np.zeros((0, world.dim)),) * 2
    return {
        "family": world.family or "",
        "params": json.dumps(world.params, sort_keys=True),
        "world_id": np.int64(index),
        "world_seed": np.int64(seed_world),
        "states": roadmap.nodes,
        "scores": labels.scores,
        "bounds": world.bounds,
        "box_min": boxes[0],
        "box_max": boxes[1],
        "exact": exact,
        "grid": grid.blocked.astype(np.uint8),
        "grid_resolution": np.float64(grid.resolution),
    }


def label_world_from_dict(job: dict[str, Any], index: int) -> dict[str, Any]:
    """Process-pool and Ray entry point (plain data crosses process boundaries)."""
    return label_world(LabelJob(**job), index)
