"""Valid-state samplers (OMPL's ``ValidStateSampler`` slot).

Samplers draw candidate states in batches and keep the collision-free ones, so the
cost is a few vectorized ``check_states`` calls rather than one call per sample. The
acceptance rate they report estimates the free fraction of the space, which the PRM*
radius needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.spaces import FloatArray


@dataclass
class SampleBatch:
    """Free states and how many candidates it took to find them."""

    states: FloatArray
    attempts: int
    #: Free candidates among the attempts (may exceed ``len(states)``: extras are cut).
    accepted: int

    @property
    def acceptance(self) -> float:
        """Estimated free fraction of the space."""
        return self.accepted / max(self.attempts, 1)


class UniformSampler:
    """Uniform rejection sampling of free states."""

    #: Give up after this many candidates per requested state (a world with no
    #: reachable free space must not hang the planner).
    max_attempts_per_state = 10_000

    def __init__(self, checker: CollisionChecker):
        self.checker = checker

    def sample(self, n: int, rng: np.random.Generator) -> SampleBatch:
        """Exactly ``n`` free states, drawn uniformly from the free space."""
        if n < 0:
            raise CprmInputError(f"number of samples must be >= 0, got {n}")
        space = self.checker.space
        found: list[FloatArray] = []
        have = attempts = 0
        acceptance = 1.0
        limit = self.max_attempts_per_state * max(n, 1)
        while have < n:
            want = n - have
            batch = int(min(max(1.2 * want / max(acceptance, 1e-3), 64), 4 * want + 10_000))
            cand = space.sample_uniform(batch, rng)
            ok = self.checker.check_states(cand)
            attempts += batch
            found.append(cand[ok])
            have += int(ok.sum())
            acceptance = max(have, 1) / attempts
            if attempts > limit:
                margin = self.checker.sweep_margin
                why = (f"; every state needs a clearance of {margin:g} (half the motion-check resolution), "
                       "so a finer resolution frees more space" if margin > 0 else "")
                raise CprmInputError(
                    f"found only {have} of {n} free states in {attempts} samples: the world has (almost) no free space{why}"
                )
        states = np.concatenate(found)[:n] if found else np.zeros((0, space.dim))
        return SampleBatch(states, attempts, have)
