"""cprm: Learned Critical Probabilistic Roadmaps (Ichter et al., ICRA 2020).

The public API, one import away::

    import cprm
    world = cprm.generate_world("narrow2d", seed=3)
    checker = cprm.CollisionChecker.point_robot(world)
    planner = cprm.make_planner("critical", checker, cprm.PRMConfig(n=50), model=cprm.load_model("narrow2d-local"))
    result = planner.plan(world.queries[0].start, world.queries[0].goal)

Names are loaded on first use, so ``import cprm`` stays cheap (torch loads only with a
model).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.2.0"

_EXPORTS = {
    "CprmInputError": "cprm.errors",
    "BoxWorld": "cprm.worlds",
    "GridWorld": "cprm.worlds",
    "World": "cprm.worlds",
    "generate_world": "cprm.worlds",
    "load_world": "cprm.worlds",
    "save_world": "cprm.worlds",
    "BoxSpace": "cprm.spaces",
    "SE2Space": "cprm.spaces",
    "SE3Space": "cprm.spaces",
    "RigidBody": "cprm.robots",
    "CollisionChecker": "cprm.collision",
    "CollisionConfig": "cprm.collision",
    "Roadmap": "cprm.roadmap",
    "RoadmapConfig": "cprm.roadmap",
    "PRMConfig": "cprm.planners",
    "PlanResult": "cprm.planners",
    "UniformPRM": "cprm.planners",
    "HybridConfig": "cprm.planners",
    "HybridPRM": "cprm.planners",
    "CriticalConfig": "cprm.planners",
    "CriticalPRM": "cprm.planners",
    "validate_path": "cprm.validation",
    "load_model": "cprm.learning.model",
    "CriticalityModel": "cprm.learning.model",
    "load_map": "cprm.maps",
    "load_policy": "cprm.nav.policy",
    "PRMRL": "cprm.planners.prm_rl",
    "PRMRLConfig": "cprm.planners.prm_rl",
}
_RENAMED = {"make_planner": ("cprm.planners.registry", "make")}

__all__ = sorted([*_EXPORTS, *_RENAMED, "__version__"])


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    if name in _RENAMED:
        module, attr = _RENAMED[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'cprm' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
