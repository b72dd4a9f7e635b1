"""Benchmark problems: held-out generated worlds that no model in use trained on, or
the box-world files of a folder with all their stored queries."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob, world_seeds
from cprm.learning.model import CriticalityModel
from cprm.worlds import BoxWorld, World, generate_world, load_world
from cprm.worlds.walls import WallWorld

#: Entropy that keeps benchmark world seeds apart from every other seed stream.
TEST_STREAM = 0x7E57_C0DE


@dataclass
class Problem:
    """One planning problem: a world and a query."""

    world: World
    start: np.ndarray
    goal: np.ndarray
    label: str


def training_world_seeds(models: list[CriticalityModel]) -> set[int]:
    """The world seeds behind every training dataset these models record."""
    seeds: set[int] = set()
    for m in models:
        config = m.info.get("dataset")
        if not config:
            continue
        try:
            job = LabelJob(**config)
        except TypeError as exc:
            raise CprmInputError(
                f"model {m.name}: its training-dataset record is not a label job this cprm reads ({exc})"
            ) from None
        if job.world_files is None:
            seeds.update(world_seeds(job, i)[0] for i in range(job.n_worlds))
    return seeds


def held_out_problems(family: str, k: int, seed: int, params: dict[str, Any], exclude: set[int],
                      robot: str = "point") -> list[Problem]:
    """k generated worlds from the benchmark's own seed stream, skipping ``exclude``.

    Worlds with a stored query use it; Voronoi worlds get one from :func:`region_query`.
    """
    stream = np.random.SeedSequence([TEST_STREAM, seed]).generate_state(2 * k + len(exclude) + 8)
    seeds = [int(s) for s in stream if int(s) not in exclude][:k]
    problems = []
    for s in seeds:
        w = generate_world(family, s, params)
        if isinstance(w, BoxWorld):
            start, goal = w.queries[0].start, w.queries[0].goal
        elif isinstance(w, WallWorld):
            start, goal = region_query(w, CollisionChecker.for_robot(w, robot), np.random.default_rng([TEST_STREAM, s]))
        else:
            raise CprmInputError(f"family {family} makes occupancy-grid floors, which have no benchmark queries here")
        problems.append(Problem(w, start, goal, f"{family} seed {s}"))
    return problems


#: Borders a start and goal in a Voronoi world lie apart (fewer where no region pair is
#: this far apart).
QUERY_HOPS = 3


def region_query(world: WallWorld, checker: CollisionChecker, rng: np.random.Generator,
                 hops: int = QUERY_HOPS) -> tuple[np.ndarray, np.ndarray]:
    """A free start and goal pose in regions ``hops`` borders apart (through passages):
    a pair of regions drawn among those that far apart, then a free pose drawn in each."""
    far = world.region_hops()
    want = min(hops, int(far.max()))
    pairs = np.argwhere(far >= want)
    a, b = pairs[int(rng.integers(len(pairs)))]
    poses: list[np.ndarray] = []
    for region in (a, b):
        for _ in range(100):
            x = checker.space.sample_uniform(512, rng)
            ok = checker.check_states(x) & (world.region_of(checker.space.position(x)) == region)
            if ok.any():
                poses.append(x[int(np.flatnonzero(ok)[0])])
                break
        else:
            raise CprmInputError(f"{world!r}: found no free pose in region {region} for robot {checker.robot.name}")
    return poses[0], poses[1]


def problems_from_folder(folder: str | Path) -> list[Problem]:
    """Every query of every box- or wall-world ``.json`` file in ``folder``."""
    path = Path(folder)
    if not path.is_dir():
        raise CprmInputError(f"--worlds {folder}: not a folder")
    files = sorted(path.glob("*.json"))
    if not files:
        raise CprmInputError(f"--worlds {folder}: no .json world files in it")
    problems = []
    for f in files:
        world = load_world(f)
        if not isinstance(world, (BoxWorld, WallWorld)) or not world.queries:
            raise CprmInputError(f"{f}: a benchmark world needs at least one stored query")
        for q_index, q in enumerate(world.queries):
            problems.append(Problem(world, q.start, q.goal, f"{f.name} query {q_index}"))
    return problems
