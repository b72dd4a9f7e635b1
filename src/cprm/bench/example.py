"""The paper's Fig. 2 for a benchmark: Critical PRM beside uniform PRM at equal time.

The budgets follow a rule, stated in the figure and the report, not a pick:

* Critical PRM takes the smallest sweep budget at which its success rate over the
  benchmark reached ``EXAMPLE_LEVEL`` (its largest budget if it never did);
* uniform PRM takes the largest budget whose mean time did not exceed Critical PRM's
  there (its smallest if none), so both spend about the same computation;
* both solve the benchmark's first problem, with seed 0.

Coverage and bridging of the passages are printed in the panels' titles.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cprm.bench.passages import bridging, coverage
from cprm.bench.problems import Problem
from cprm.collision import CollisionChecker
from cprm.learning.model import CriticalityModel
from cprm.planners.base import PRMConfig
from cprm.planners.registry import make

#: The success level whose budget the example shows.
EXAMPLE_LEVEL = 0.9


@dataclass
class ExampleChoice:
    """The budgets the rule picked, and the rule in words."""

    critical_n: int
    uniform_n: int
    rule: str


def choose_budgets(results: Mapping[str, Any], method: str) -> ExampleChoice | None:
    """Apply the module's rule to a benchmark's results (``None`` without both methods)."""
    points = results["methods"].get(method)
    uniform = results["methods"].get("uniform")
    if not points or not uniform:
        return None
    reached = [p for p in points if p["success_rate"] >= EXAMPLE_LEVEL]
    crit = reached[0] if reached else points[-1]
    cheaper = [p for p in uniform if p["mean_time_s"] <= crit["mean_time_s"]]
    uni = cheaper[-1] if cheaper else uniform[0]
    how = (f"{method} at its smallest n reaching {EXAMPLE_LEVEL:.0%} success" if reached
           else f"{method} at its largest n (it never reached {EXAMPLE_LEVEL:.0%})")
    rule = f"{how} ({crit['mean_time_s'] * 1e3:.2g} ms mean); uniform at the largest n costing no more " \
           f"({uni['mean_time_s'] * 1e3:.2g} ms mean)"
    return ExampleChoice(int(crit["n"]), int(uni["n"]), rule)


def example_figure(problem: Problem, method: str, model: CriticalityModel | None, choice: ExampleChoice,
                   configs: Mapping[str, Mapping[str, Any]], out: Path, seed: int = 0, robot: str = "point") -> Path:
    """Draw the two roadmaps on ``problem`` (see the module docstring for the budgets)."""
    from cprm.planners.registry import config_class
    from cprm.plots import plot_roadmap_panels

    checker = CollisionChecker.for_robot(problem.world, robot)
    panels = []
    for name, n in ((method, choice.critical_n), ("uniform", choice.uniform_n)):
        cfg: PRMConfig = config_class(name)(n=n, seed=seed, **configs.get(name, {}))
        planner = make(name, checker, cfg, model if name == method else None)
        r = planner.plan(problem.start, problem.goal)
        critical = getattr(planner, "critical_", np.zeros(0, dtype=np.intp))
        i, j, _ = r.roadmap.edges()
        status = f"path cost {r.cost:.3f}" if r.success else "no path"
        notes = []
        if len(critical):
            notes.append(f"coverage {coverage(problem.world, r.roadmap.nodes[critical]):.0%}")
        bridged = bridging(problem.world, r.roadmap)
        if bridged is not None:
            notes.append(f"bridging {bridged:.0%}")
        panels.append({"title": f"{name}, n = {n}: {status}, {r.timings['total'] * 1e3:.2f} ms" +
                       (f"\n{', '.join(notes)} of passages" if notes else ""),
                       "nodes": r.roadmap.nodes, "edges": np.column_stack([i, j]), "path": r.path,
                       "start": problem.start, "goal": problem.goal, "highlight": critical})
    path = out / "example.png"
    title = f"{problem.label}" + (f" (model {model.name})" if model else "") + f"\n{choice.rule}"
    plot_roadmap_panels(path, problem.world, checker.space, panels, title)
    return path
