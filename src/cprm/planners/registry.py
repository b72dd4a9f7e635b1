"""The one place that maps a planner's name to the planner.

``make(name, checker, config, model)`` builds any of them; the CLI, the benchmark and
Python callers all go through it, so a name means the same planner everywhere.

==========================  ==================================================  ==============
name                        planner                                             needs
==========================  ==================================================  ==============
``uniform``                 :class:`UniformPRM` (PRM* r_n or k-nearest)
``hybrid``                  :class:`HybridPRM` (Exp3 over uniform, Gaussian,
                            RBB)
``critical``                :class:`CriticalPRM`, critical states linked        a model
                            globally
``critical-local``          :class:`CriticalPRM`, critical states within r_n    a model
``critical-paper``          :class:`CriticalPRM` drawing from Γ·n uniform       a model
                            candidates (the paper's rule, whatever the model's)
``critical-exact``          :class:`CriticalPRM` with an exact-input model      exact model
``critical-oracle``         :class:`OraclePRM`: critical states placed by hand  passages
``ompl-prm``                OMPL's PRM with cprm's checker                      ``ompl``
``ompl-prmstar``            OMPL's PRM* with cprm's checker                     ``ompl``
``prm-rl``                  :class:`~cprm.planners.prm_rl.PRMRL`: edges kept    a policy,
                            when a navigation policy completes every noisy      a grid floor
                            rollout
``critical-prm-rl``         :class:`~cprm.planners.critical_prm_rl.             a policy and a
                            CriticalPRMRL`: critical nodes linked as far as     floor model
                            the policy reaches
``critical-local-prm-rl``   the same, critical nodes within r_n only            a policy and a
                                                                                floor model
==========================  ==================================================  ==============
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, Protocol

from numpy.typing import ArrayLike

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.planners.base import PRMConfig
from cprm.planners.critical import CriticalConfig, CriticalPRM, OraclePRM
from cprm.planners.hybrid import HybridConfig, HybridPRM
from cprm.planners.uniform import UniformPRM

if TYPE_CHECKING:
    from cprm.learning.model import CriticalityModel
    from cprm.nav.policy import NavPolicy
    from cprm.planners.ompl import OMPLConfig

ROADMAP_METHODS = ("uniform", "hybrid", "critical", "critical-local", "critical-paper", "critical-exact",
                   "critical-oracle")
OMPL_METHODS = ("ompl-prm", "ompl-prmstar")
#: Planners whose local planner is a navigation policy (occupancy-grid floors).
POLICY_METHODS = ("prm-rl", "critical-prm-rl", "critical-local-prm-rl")
METHODS = ROADMAP_METHODS + OMPL_METHODS + POLICY_METHODS
#: Methods that need a criticality model.
LEARNED = ("critical", "critical-local", "critical-paper", "critical-exact")


class Planner(Protocol):
    """What every planner offers: a name and one query at a time."""

    name: str

    def plan(self, start: ArrayLike, goal: ArrayLike) -> Any: ...


def check_method(name: str) -> str:
    """``name`` if it is a planner, or a clear error listing them."""
    if name not in METHODS:
        raise CprmInputError(f"unknown planner {name!r}; planners: {', '.join(METHODS)}", field="planner")
    return name


def config_class(name: str) -> type[PRMConfig]:
    """The config class a roadmap planner takes."""
    check_method(name)
    if name == "hybrid":
        return HybridConfig
    if name in POLICY_METHODS:
        from cprm.planners.critical_prm_rl import CriticalPRMRLConfig
        from cprm.planners.prm_rl import PRMRLConfig

        return PRMRLConfig if name == "prm-rl" else CriticalPRMRLConfig
    if name.startswith("critical"):
        return CriticalConfig
    return PRMConfig


def make(
    name: str,
    checker: CollisionChecker,
    config: PRMConfig | OMPLConfig | None = None,
    model: CriticalityModel | None = None,
    policy: NavPolicy | None = None,
) -> Planner:
    """The planner called ``name`` on ``checker``'s world.

    Roadmap planners take a :class:`PRMConfig` (a plain one gets each planner's own
    defaults for its extra fields); the OMPL planners take an ``OMPLConfig`` (or a
    ``PRMConfig``, whose seed they use). Learned planners need ``model``; the policy
    planners need ``policy`` and plan for its disc robot on the checker's grid world.
    """
    check_method(name)
    if name in POLICY_METHODS:
        from cprm.planners.critical_prm_rl import CriticalPRMRL, CriticalPRMRLConfig
        from cprm.planners.prm_rl import PRMRL, PRMRLConfig

        if policy is None:
            raise CprmInputError(f"policy missing: planner {name} needs a navigation policy (a shipped name or a .pt file)",
                                 field="policy")
        if config is not None and not isinstance(config, PRMConfig):
            raise CprmInputError(f"planner {name} takes a PRMConfig, got {type(config).__name__}")
        if name == "prm-rl":
            return PRMRL(checker.world, policy, PRMRLConfig.from_config(config))  # type: ignore[arg-type]
        if model is None:
            raise CprmInputError(f"model missing: planner {name} needs a floor-plan criticality model (such as "
                                 "office-prmrl-compact)", field="model")
        ccfg = CriticalPRMRLConfig.from_config(config)
        if name == "critical-local-prm-rl":
            ccfg = dataclasses.replace(ccfg, critical_connection="radius")
        return CriticalPRMRL(checker.world, policy, model, ccfg, name=name)  # type: ignore[arg-type]
    if name in OMPL_METHODS:
        from cprm.planners.ompl import OMPLConfig, OMPLPlanner

        kind = name.removeprefix("ompl-")
        if isinstance(config, OMPLConfig):
            return OMPLPlanner(checker, dataclasses.replace(config, planner=kind))  # type: ignore[arg-type]
        seed = max(config.seed, 1) if isinstance(config, PRMConfig) else 1
        return OMPLPlanner(checker, OMPLConfig(kind, seed=seed))  # type: ignore[arg-type]
    if config is not None and not isinstance(config, PRMConfig):
        raise CprmInputError(f"planner {name} takes a PRMConfig, got {type(config).__name__}")
    if name == "uniform":
        return UniformPRM(checker, config)
    if name == "hybrid":
        return HybridPRM(checker, HybridConfig.from_config(config))
    if name == "critical-oracle":
        return OraclePRM(checker, config)
    if model is None:
        raise CprmInputError(f"model missing: planner {name} needs a criticality model (a shipped name or a checkpoint file)",
                             field="model")
    if name == "critical-exact" and model.spec.kind != "exact":
        raise CprmInputError(f"model {model.name} takes local features; planner critical-exact needs an exact-input model",
                             field="model")
    cfg = CriticalConfig.from_config(config)
    if name == "critical-local":
        cfg = dataclasses.replace(cfg, critical_connection="radius")
    if name == "critical-paper":
        cfg = dataclasses.replace(cfg, selection="proportional")
    return CriticalPRM(checker, model, cfg, name=name)
