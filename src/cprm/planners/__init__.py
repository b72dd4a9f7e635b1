"""Roadmap planners (uniform, Hybrid PRM, Critical PRM), the OMPL baselines, and the
registry that maps a name to each (:func:`make`)."""

from cprm.planners.base import BuildInfo, PlanResult, PRMConfig, RoadmapPlanner
from cprm.planners.critical import CriticalConfig, CriticalPRM
from cprm.planners.hybrid import HybridConfig, HybridPRM
from cprm.planners.registry import LEARNED, METHODS, OMPL_METHODS, ROADMAP_METHODS, make
from cprm.planners.uniform import UniformPRM

__all__ = [
    "BuildInfo", "PlanResult", "PRMConfig", "RoadmapPlanner", "UniformPRM", "HybridConfig", "HybridPRM",
    "CriticalConfig", "CriticalPRM", "make", "METHODS", "ROADMAP_METHODS", "OMPL_METHODS", "LEARNED",
]
