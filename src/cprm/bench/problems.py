"""Benchmark problems: held-out generated worlds that no model in use trained on, or
the box-world files of a folder with all their stored queries."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob, world_seeds
from cprm.learning.model import CriticalityModel
from cprm.worlds import BoxWorld, generate_world, load_world

#: Entropy that keeps benchmark world seeds apart from every other seed stream.
TEST_STREAM = 0x7E57_C0DE


@dataclass
class Problem:
    """One planning problem: a world and a query."""

    world: BoxWorld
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


def held_out_problems(family: str, k: int, seed: int, params: dict[str, Any], exclude: set[int]) -> list[Problem]:
    """k generated worlds from the benchmark's own seed stream, skipping ``exclude``."""
    stream = np.random.SeedSequence([TEST_STREAM, seed]).generate_state(2 * k + len(exclude) + 8)
    seeds = [int(s) for s in stream if int(s) not in exclude][:k]
    problems = []
    for s in seeds:
        w = generate_world(family, s, params)
        problems.append(Problem(w, w.queries[0].start, w.queries[0].goal, f"{family} seed {s}"))
    return problems


def problems_from_folder(folder: str | Path) -> list[Problem]:
    """Every query of every box-world ``.json`` file in ``folder``."""
    path = Path(folder)
    if not path.is_dir():
        raise CprmInputError(f"--worlds {folder}: not a folder")
    files = sorted(path.glob("*.json"))
    if not files:
        raise CprmInputError(f"--worlds {folder}: no .json world files in it")
    problems = []
    for f in files:
        world = load_world(f)
        if not isinstance(world, BoxWorld) or not world.queries:
            raise CprmInputError(f"{f}: a benchmark world needs at least one stored query")
        for q_index, q in enumerate(world.queries):
            problems.append(Problem(world, q.start, q.goal, f"{f.name} query {q_index}"))
    return problems
