"""The paper's Fig. 2 for a benchmark: Critical PRM with few samples beside uniform PRM
with many, on the benchmark's first problem."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cprm.bench.preset import BenchPreset
from cprm.bench.problems import Problem
from cprm.collision import CollisionChecker
from cprm.learning.model import CriticalityModel
from cprm.planners.base import PRMConfig
from cprm.planners.critical import CriticalConfig, CriticalPRM
from cprm.planners.uniform import UniformPRM


def example_figure(preset: BenchPreset, problem: Problem, model: CriticalityModel, out: Path, seed: int = 0) -> Path:
    """The paper's Fig. 2: Critical PRM with few samples beside uniform PRM with many."""
    from cprm.plots import plot_roadmap_panels

    checker = CollisionChecker.point_robot(problem.world)
    n_c, n_u = preset.example["critical_n"], preset.example["uniform_n"]
    crit = CriticalPRM(checker, model, CriticalConfig(n=n_c, seed=seed))
    rc = crit.plan(problem.start, problem.goal)
    ru = UniformPRM(checker, PRMConfig(n=n_u, seed=seed, query_connection="global")).plan(problem.start, problem.goal)
    panels = []
    for r, label, hi in ((rc, f"Critical PRM, n = {n_c}", crit.critical_), (ru, f"uniform PRM, n = {n_u}", [])):
        i, j, _ = r.roadmap.edges()
        status = f"path cost {r.cost:.3f}" if r.success else "no path"
        panels.append({"title": f"{label}: {status}, {r.timings['total'] * 1e3:.1f} ms", "nodes": r.roadmap.nodes,
                       "edges": np.column_stack([i, j]), "path": r.path, "start": problem.start,
                       "goal": problem.goal, "highlight": hi})
    path = out / "example.png"
    plot_roadmap_panels(path, problem.world, checker.space, panels, f"{problem.label} (model {model.name})")
    return path
