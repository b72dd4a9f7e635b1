"""Hybrid PRM (Hsu, Sanchez-Ante & Sun 2005): an Exp3 bandit that picks, sample by
sample, among uniform, Gaussian and randomized-bridge-builder sampling.

The bandit
----------
With weights ``w`` (initially 1), ``K = 3`` samplers and ``lambda_h``:
``p0_i = (1 - lambda_h) w_i / sum(w) + lambda_h / K`` and ``p_i ∝ p0_i / c_i``, where
``c_i`` is sampler ``i``'s mean state checks per kept state so far. Each new node earns
``r = 1`` if it starts a new component or merges two or more, else ``exp(-4 v^2)``
with ``v`` the fraction of its motions to earlier nodes within ``r_n`` that are free;
then ``w_i <- w_i exp(lambda_h r / (p0_i K))`` for the sampler that drew it.

Costs start from a first round per sampler: the uniform arm's is the ``n``-state probe
that also estimates the free volume for ``r_n`` (as :class:`~cprm.planners.UniformPRM`
does), the others' a round of ``FIRST_ROUND`` candidates. Samplers draw in rounds and
keep their surplus for later picks; ``c_i`` counts every round drawn.

Batching (the one approximation)
--------------------------------
Nodes are drawn in batches of ``batch`` with ``p0`` and ``p`` fixed within a batch;
each batch's motions (to earlier nodes within ``r_n``, found by KD-trees over blocks of
doubling size, and within the batch) are checked in one ``check_motions`` call. Rewards
are then computed node by node, in order, with a union-find over components, exactly
as the sequential algorithm would. Because ``p0`` is fixed within the batch, the
multiplicative updates commute, so only the probabilities' staleness (at most one
batch) differs from the per-sample algorithm.

The checked motions are exactly the pairs within ``r_n``, so the final radius roadmap
is the same graph :meth:`Roadmap.connect_radius` would build over these nodes, without
checking any motion twice. A ``knearest`` roadmap is connected afterwards instead.

Example
-------
>>> from cprm.collision import CollisionChecker
>>> from cprm.worlds import generate_world
>>> world = generate_world("narrow2d", 0, {"gap": 0.05})
>>> planner = HybridPRM(CollisionChecker.point_robot(world), HybridConfig(n=300)).build()
>>> planner.roadmap_.n_nodes, sum(s["nodes"] for s in planner.sampler_stats_.values())
(300, 300)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.neighbors import NeighborIndex
from cprm.planners.base import BuildInfo, PRMConfig, RoadmapPlanner
from cprm.roadmap import Roadmap, prm_star_k, prm_star_radius
from cprm.samplers import (
    CostedSampler,
    GaussianSampler,
    RandomizedBridgeSampler,
    UniformSampler,
)
from cprm.spaces import FloatArray, StateSpace

IntArray = NDArray[np.intp]
#: The bandit's arms, in order.
SAMPLERS = ("uniform", "gaussian", "rbb")
#: Candidates in each obstacle-biased sampler's first round (its first cost estimate).
FIRST_ROUND = 1024
#: A sampler that cannot fill its picks gives up after this many checks per pick
#: (the picks are then redrawn; its cost, and so its probability, reflects the waste).
MAX_CHECKS_PER_PICK = 10_000
#: Weights are rescaled by their maximum once it passes this (``p`` is unchanged).
WEIGHT_RESCALE = 1e100


@dataclass
class HybridConfig(PRMConfig):
    """A Hybrid PRM: :class:`~cprm.planners.PRMConfig` plus the bandit's settings."""

    #: Exploration share ``lambda_h`` in ``(0, 1]``: every sampler keeps ``p0 >= lambda_h / K``.
    lambda_h: float = 0.5
    #: The Gaussian sampler's spread; ``None`` = 0.1 x the space's extent. Tune it per
    #: family to the passages' scale, as the Hybrid PRM paper intends (bench presets
    #: record the values a sweep chose).
    sigma: float | None = None
    #: The bridge test's spread (its bridge length); ``None`` = ``sigma``.
    bridge_sigma: float | None = None
    #: Nodes per batch (probabilities are fixed within one; see the module docstring).
    batch: int = 64
    #: Share of the randomized bridge builder's draws that are bridge tests.
    rbb_bridge_probability: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (0.0 < self.lambda_h <= 1.0):
            raise CprmInputError(f"lambda_h must lie in (0, 1], got {self.lambda_h!r}")
        for name in ("sigma", "bridge_sigma"):
            value = getattr(self, name)
            if value is not None and not (value > 0 and math.isfinite(value)):
                raise CprmInputError(f"{name} must be a positive number, got {value!r}", field=name)
        if isinstance(self.batch, bool) or not isinstance(self.batch, (int, np.integer)) or self.batch < 1:
            raise CprmInputError(f"batch must be an integer >= 1, got {self.batch!r}")
        if not (0.0 <= self.rbb_bridge_probability <= 1.0):
            raise CprmInputError(f"rbb_bridge_probability must lie in [0, 1], got {self.rbb_bridge_probability!r}")


def sampler_probabilities(weights: ArrayLike, costs: ArrayLike, lambda_h: float) -> tuple[FloatArray, FloatArray]:
    """``(p0, p)``: Exp3's mixed probabilities and the cost-adjusted ones actually sampled.

    >>> p0, p = sampler_probabilities([1.0, 1.0, 2.0], [1.0, 2.0, 1.0], 0.5)
    >>> p0.round(4).tolist(), p.round(4).tolist()
    ([0.2917, 0.2917, 0.4167], [0.3415, 0.1707, 0.4878])
    """
    w = np.asarray(weights, dtype=np.float64)
    p0 = (1.0 - lambda_h) * w / w.sum() + lambda_h / len(w)
    p = p0 / np.asarray(costs, dtype=np.float64)
    return p0, p / p.sum()


def exp3_update(weights: ArrayLike, p0: ArrayLike, chosen: ArrayLike, reward: ArrayLike, lambda_h: float) -> FloatArray:
    """Weights after rewarding ``chosen`` (one index or an array) with ``reward``.

    ``w_i <- w_i exp(lambda_h r_hat_i / K)``, ``r_hat_i = r / p0_i`` for the chosen
    sampler and 0 otherwise. Arrays apply several draws made under the same ``p0``
    (the updates commute). Weights past ``WEIGHT_RESCALE`` are divided by their maximum.

    >>> exp3_update([1.0, 1.0, 1.0], [1 / 3, 1 / 3, 1 / 3], 1, 1.0, 0.5).round(4).tolist()
    [1.0, 1.6487, 1.0]
    """
    w = np.asarray(weights, dtype=np.float64)
    p0 = np.asarray(p0, dtype=np.float64)
    idx = np.atleast_1d(np.asarray(chosen, dtype=np.intp))
    r = np.broadcast_to(np.asarray(reward, dtype=np.float64), idx.shape)
    gain = np.zeros_like(w)
    np.add.at(gain, idx, r / p0[idx])
    out = w * np.exp(lambda_h * gain / len(w))
    top = out.max()
    return out / top if top > WEIGHT_RESCALE else out


class _Arm:
    """One sampler's surplus states and its running cost."""

    def __init__(self, name: str, sampler: CostedSampler | None, states: FloatArray, candidates: int, kept: int, checks: int):
        self.name, self.sampler = name, sampler
        self.states, self.candidates, self.kept, self.checks = states, candidates, kept, checks
        self.nodes = 0

    @property
    def cost(self) -> float:
        """Mean state checks per kept state (a sampler that kept none counts as one)."""
        return self.checks / max(self.kept, 1)

    def take(self, k: int, rng: np.random.Generator) -> FloatArray:
        """Up to ``k`` states, drawing rounds while the surplus is short and the budget lasts."""
        spent = 0
        while len(self.states) < k and self.sampler is not None and spent <= MAX_CHECKS_PER_PICK * k:
            rate = self.kept / self.candidates
            want = k - len(self.states)
            got = self.sampler.draw(int(min(max(1.5 * want / max(rate, 1e-4), 256), 1 << 16)), rng)
            self.states = np.concatenate([self.states, got.states])
            self.candidates += got.candidates
            self.checks += got.checks
            self.kept += len(got.states)
            spent += got.checks
        out, self.states = self.states[:k], self.states[k:]
        self.nodes += len(out)
        return out


class _GrowingIndex:
    """Radius queries over a growing prefix of ``nodes``: KD-trees over blocks whose
    sizes double (Bentley-Saxe), so each node is re-indexed O(log n) times, not once
    per batch."""

    def __init__(self, space: StateSpace, nodes: FloatArray):
        self.space, self.nodes = space, nodes
        self.blocks: list[tuple[int, int, NeighborIndex]] = []

    def add(self, start: int, stop: int) -> None:
        """Index ``nodes[start:stop]``, merging equal-sized blocks."""
        while self.blocks and self.blocks[-1][1] - self.blocks[-1][0] <= stop - start:
            start = self.blocks.pop()[0]
        self.blocks.append((start, stop, NeighborIndex(self.space, self.nodes[start:stop])))

    def within(self, queries: FloatArray, radius: float) -> tuple[IntArray, IntArray]:
        """Pairs ``(q, i)``: indexed node ``i`` lies within ``radius`` of ``queries[q]``."""
        qs, ns = [np.zeros(0, dtype=np.intp)], [np.zeros(0, dtype=np.intp)]
        for start, _, index in self.blocks:
            q, i = index.within(queries, radius)
            qs.append(q)
            ns.append(i + start)
        return np.concatenate(qs), np.concatenate(ns)


class HybridPRM(RoadmapPlanner):
    """PRM whose nodes come from an Exp3 bandit over uniform, Gaussian and RBB sampling,
    connected within PRM*'s r_n (or k-nearest) and queried like :class:`UniformPRM`."""

    name = "hybrid"
    config_class = HybridConfig

    def __init__(self, checker: CollisionChecker, config: PRMConfig | None = None):
        super().__init__(checker, config)
        #: Per sampler: nodes drawn, candidates, kept states, state checks, cost and the
        #: final ``p0``, ``p`` and weight (JSON-ready).
        self.sampler_stats_: dict[str, dict[str, Any]] | None = None

    def _build(self, rng: np.random.Generator) -> tuple[Roadmap, BuildInfo]:
        """Sample nodes with the bandit, connecting each batch as it comes."""
        cfg, rcfg = self.config, self.config.roadmap
        checker, space = self.checker, self.checker.space
        t0 = time.perf_counter()
        probe = UniformSampler(checker).sample(cfg.n, rng)
        free_volume = rcfg.free_volume or space.volume() * probe.acceptance
        radius = rcfg.radius or prm_star_radius(cfg.n, space.manifold_dim, free_volume, rcfg.gamma_multiplier)
        biased = (
            GaussianSampler(checker, cfg.sigma),
            RandomizedBridgeSampler(checker, cfg.bridge_sigma or cfg.sigma, cfg.rbb_bridge_probability),
        )
        # The probe's n states serve every uniform pick, so that arm never draws again.
        arms = [_Arm("uniform", None, probe.states, probe.attempts, probe.accepted, probe.attempts)]
        for name, sampler in zip(SAMPLERS[1:], biased):
            first = sampler.draw(FIRST_ROUND, rng)
            arms.append(_Arm(name, sampler, first.states, first.candidates, len(first.states), first.checks))
        t_sample = time.perf_counter() - t0

        nodes = np.empty((cfg.n, space.dim))
        index = _GrowingIndex(space, nodes)
        label = np.empty(cfg.n, dtype=np.intp)  # component id of each node (a node index)
        edges: list[tuple[IntArray, IntArray, FloatArray]] = []
        weights = np.ones(len(arms))
        have = 0
        while have < cfg.n:
            p0, p = sampler_probabilities(weights, [a.cost for a in arms], cfg.lambda_h)
            picks = rng.choice(len(arms), size=min(cfg.batch, cfg.n - have), p=p)
            ts = time.perf_counter()
            slot_arm, states = _draw_batch(arms, picks, rng, space.dim)
            t_sample += time.perf_counter() - ts
            if not len(states):
                continue
            stop = have + len(states)
            nodes[have:stop] = states
            i, j, w, ok = _batch_motions(checker, index, nodes, have, stop, radius)
            rewards = _rewards(label, have, stop, i, j, ok)
            weights = exp3_update(weights, p0, slot_arm, rewards, cfg.lambda_h)
            edges.append((i[ok], j[ok], w[ok]))
            index.add(have, stop)
            have = stop

        roadmap = Roadmap(checker, nodes)
        k = None
        if rcfg.connection == "knearest":
            k = rcfg.k or prm_star_k(cfg.n, space.manifold_dim)
            roadmap.connect_k_nearest(k)
        else:
            roadmap.set_trusted_edges(*(np.concatenate(e) for e in zip(*edges)))
        t_total = time.perf_counter() - t0
        p0, p = sampler_probabilities(weights, [a.cost for a in arms], cfg.lambda_h)
        self.sampler_stats_ = {
            a.name: {
                "nodes": a.nodes,
                "candidates": a.candidates,
                "kept": a.kept,
                "checks": a.checks,
                "checks_per_sample": a.cost,
                "p0": float(p0[s]),
                "p": float(p[s]),
                "weight": float(weights[s]),
            }
            for s, a in enumerate(arms)
        }
        timings = {"sample": t_sample, "connect": t_total - t_sample}
        return roadmap, BuildInfo(radius, k, free_volume, rcfg.gamma_multiplier, timings)


def _draw_batch(arms: list[_Arm], picks: IntArray, rng: np.random.Generator, dim: int) -> tuple[IntArray, FloatArray]:
    """The batch's states in pick order, with the arm of each; picks an arm could not
    fill are dropped (the loop redraws them)."""
    states = np.empty((len(picks), dim))
    filled = np.zeros(len(picks), dtype=bool)
    for s, arm in enumerate(arms):
        slots = np.flatnonzero(picks == s)
        got = arm.take(len(slots), rng)
        slots = slots[: len(got)]
        states[slots] = got
        filled[slots] = True
    return picks[filled], states[filled]


def _batch_motions(
    checker: CollisionChecker, index: _GrowingIndex, nodes: FloatArray, start: int, stop: int, radius: float
) -> tuple[IntArray, IntArray, FloatArray, NDArray[np.bool_]]:
    """Every pair ``i < j`` within ``radius`` with ``j`` in the batch ``start:stop``,
    checked in one call: ``(i, j, length, free)``."""
    space = checker.space
    batch = nodes[start:stop]
    q, old = index.within(batch, radius)
    d = space.distance(batch[:, None, :], batch[None, :, :])
    lo, hi = np.nonzero(np.triu(d <= radius, k=1))
    i = np.concatenate([old, lo + start])
    j = np.concatenate([q, hi]) + start
    a, b = nodes[i], nodes[j]
    lengths = space.distance(a, b)
    ok = checker.check_motions(a, b, endpoints_valid=True, lengths=lengths)
    return i, j, lengths, ok


def _rewards(
    label: IntArray, start: int, stop: int, i: IntArray, j: IntArray, ok: NDArray[np.bool_]
) -> FloatArray:
    """Each batch node's reward, in order, updating the component ``label``s.

    Earlier nodes' labels are current at the batch's start; within the batch a small
    union-find over component ids resolves merges, and labels are rewritten at the end.
    """
    m = stop - start
    tries = np.bincount(j - start, minlength=m)
    hits = np.bincount(j[ok] - start, minlength=m)
    # A free edge joins j to the component of i (a batch node is its own, for now).
    label[start:stop] = np.arange(start, stop)
    key = label[i[ok]]
    code = np.unique((j[ok] - start).astype(np.int64) * stop + key)
    owner = (code // stop).astype(np.intp)
    keys = (code % stop).tolist()
    cuts = np.searchsorted(owner, np.arange(m + 1)).tolist()
    parent: dict[int, int] = {}

    def find(c: int) -> int:
        while c in parent:
            c = parent[c]
        return c

    rewards = np.empty(m)
    for t in range(m):
        roots = {find(c) for c in keys[cuts[t] : cuts[t + 1]]}
        if len(roots) == 1:
            rewards[t] = math.exp(-4.0 * (hits[t] / tries[t]) ** 2)
        else:
            rewards[t] = 1.0
        if roots:
            target = min(roots)
            for c in roots:
                if c != target:
                    parent[c] = target
            parent[start + t] = target
    if parent:
        remap = np.arange(stop)
        ids = np.fromiter(parent, dtype=np.intp, count=len(parent))
        remap[ids] = [find(c) for c in ids.tolist()]
        label[:stop] = remap[label[:stop]]
    return rewards
