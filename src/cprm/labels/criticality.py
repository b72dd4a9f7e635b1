"""Criticality labels: approximate betweenness centrality with smoothing.

For each of ``m`` roots drawn without replacement, solve the single-source shortest-path
tree over the roadmap (``scipy.sparse.csgraph.dijkstra`` with predecessors). A node
lies strictly inside the shortest paths from the root to every node of its subtree but
itself, so without smoothing it gains ``|subtree(v)| - 1``. Summed over all ``m = n``
roots this counts every ordered pair, i.e. twice networkx's unnormalized undirected
betweenness.

Smoothing (Ichter et al. 2020): on a path ``x_i, x_{i+1}, x_{i+2}``, ``x_{i+1}`` gets
no credit if the straight motion ``x_i -> x_{i+2}`` is collision-free. On a tree, a
node ``v`` with parent ``p`` gains ``|subtree(c)|`` only for the children ``c`` whose
motion ``p -> c`` is in collision. Those (grandparent, grandchild) motions are gathered
over all roots, deduplicated and checked in one batch, so each is checked once.

Scores are raw counts. With ``m < n`` roots each root is drawn with probability
``m / n``, so the expected score is ``m / n`` times the exact one.

Subtree sizes need one pass over each tree from the leaves up, a loop that cannot be
vectorized; it is compiled with numba.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse import csgraph

from cprm.arrays import unique_ints
from cprm.errors import CprmInputError
from cprm.roadmap import Roadmap

#: Roots per Dijkstra batch are capped so ``roots x nodes`` stays near this many entries.
BATCH_ENTRIES = 4_000_000
#: Roadmaps with at most this many node pairs cache shortcut validity in a dense table.
DENSE_SHORTCUT_TABLE = 16_000_000


@dataclass
class CriticalityConfig:
    """How criticality labels are computed."""

    #: Number of shortest-path roots m (``None`` = all nodes, the exact value).
    roots: int | None = None
    #: Apply the paper's smoothing rule.
    smoothing: bool = True

    def __post_init__(self) -> None:
        if self.roots is not None and (not isinstance(self.roots, (int, np.integer)) or self.roots < 1):
            raise CprmInputError(f"roots must be a positive integer, got {self.roots!r}")


@dataclass
class CriticalityResult:
    """Scores per roadmap node and what computing them cost."""

    scores: NDArray[np.float64]
    roots: NDArray[np.intp]
    smoothing: bool
    #: Distinct shortcut motions checked for smoothing.
    motions_checked: int = 0
    timings: dict[str, float] = field(default_factory=dict)


@numba.njit(cache=True, nogil=True)
def subtree_sizes(pred: np.ndarray, order: np.ndarray, reachable: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Subtree sizes of each shortest-path tree, visiting nodes from the farthest in."""
    m, n = pred.shape
    sizes = np.zeros((m, n), dtype=np.int64)
    for i in range(m):
        for v in range(n):
            if reachable[i, v]:
                sizes[i, v] = 1
        for k in range(n - 1, -1, -1):
            v = order[i, k]
            p = pred[i, v]
            if p >= 0:
                sizes[i, p] += sizes[i, v]
    return sizes


def choose_roots(n: int, roots: int | None, rng: np.random.Generator) -> NDArray[np.intp]:
    """``roots`` distinct node indices (all of them, in order, when ``roots`` is ``None`` or ``n``)."""
    if n < 1:
        raise CprmInputError("cannot label an empty roadmap (it has no nodes)")
    if roots is None or roots == n:
        return np.arange(n, dtype=np.intp)
    if roots > n:
        raise CprmInputError(f"roots m={roots} exceeds the roadmap's n={n} nodes (m <= n)")
    return np.sort(rng.choice(n, size=roots, replace=False)).astype(np.intp)


class _ShortcutCache:
    """Validity of (grandparent, grandchild) motions, each checked once per labelling.

    Up to ``DENSE_SHORTCUT_TABLE`` node pairs the cache is a dense table indexed by pair
    key (one byte per pair), which makes the million lookups per labelling nearly free;
    beyond that it keeps sorted keys and searches them.
    """

    def __init__(self, roadmap: Roadmap):
        self.roadmap = roadmap
        n = roadmap.n_nodes
        self.table = np.zeros(n * n, dtype=np.int8) if n * n <= DENSE_SHORTCUT_TABLE else None
        self.keys = np.zeros(0, dtype=np.int64)
        self.valid = np.zeros(0, dtype=bool)
        self.checked = 0

    def _check(self, fresh: NDArray[np.integer]) -> NDArray[np.bool_]:
        n = self.roadmap.n_nodes
        a = self.roadmap.nodes.take(fresh // n, axis=0)
        b = self.roadmap.nodes.take(fresh % n, axis=0)
        self.checked += fresh.size
        return self.roadmap.checker.check_motions(a, b, endpoints_valid=True)

    def __call__(self, keys: NDArray[np.int64]) -> NDArray[np.bool_]:
        if self.table is not None:
            unknown = keys[self.table[keys] == 0]
            if unknown.size:
                fresh = unique_ints(unknown)
                self.table[fresh] = np.where(self._check(fresh), 1, 2)
            return self.table[keys] == 1
        fresh = unique_ints(keys)
        if self.keys.size:
            pos = np.clip(np.searchsorted(self.keys, fresh), 0, self.keys.size - 1)
            fresh = fresh[self.keys[pos] != fresh]
        if fresh.size:
            ok = self._check(fresh)
            keys_all = np.concatenate([self.keys, fresh]).astype(np.int64, copy=False)
            order = np.argsort(keys_all, kind="stable")
            self.keys, self.valid = keys_all[order], np.concatenate([self.valid, ok])[order]
        return self.valid[np.searchsorted(self.keys, keys)]


#: ``shortcut_valid(keys)``: for pair keys ``grandparent * n + grandchild``, whether the
#: straight motion between the two is collision-free.
ShortcutOracle = Callable[[NDArray[np.int64]], NDArray[np.bool_]]


def tree_betweenness(
    graph: sparse.csr_array | sparse.csr_matrix,
    roots: NDArray[np.intp],
    shortcut_valid: ShortcutOracle | None = None,
    timings: dict[str, float] | None = None,
) -> NDArray[np.float64]:
    """Betweenness counts over the shortest-path trees of ``roots`` in a symmetric graph.

    Without ``shortcut_valid`` this is plain (unnormalized, ordered-pair) betweenness;
    with it, the smoothing rule credits a node only for children whose shortcut from
    its parent is invalid.
    """
    n = graph.shape[0]
    scores = np.zeros(n, dtype=np.float64)
    timings = timings if timings is not None else {}
    for key in ("shortest_paths", "accumulate", "smoothing"):
        timings.setdefault(key, 0.0)
    batch = max(1, BATCH_ENTRIES // max(n, 1))
    for lo in range(0, len(roots), batch):
        chunk = roots[lo : lo + batch]
        t0 = time.perf_counter()
        # The CSR holds both directions, so a directed search is exact (and faster).
        dist, pred = csgraph.dijkstra(graph, directed=True, indices=chunk, return_predecessors=True)
        t1 = time.perf_counter()
        order = np.argsort(dist, axis=1, kind="stable")
        sizes = subtree_sizes(pred.astype(np.int64), order, np.isfinite(dist))
        has_parent = pred >= 0
        t2 = time.perf_counter()
        timings["shortest_paths"] += t1 - t0
        timings["accumulate"] += t2 - t1
        if shortcut_valid is None:
            # Inner node of the path to every node of its subtree but itself; roots and
            # unreachable nodes have no parent and gain nothing.
            scores += np.where(has_parent, sizes - 1, 0).sum(axis=0)
            continue
        rows, child = np.nonzero(has_parent)
        parent = pred[rows, child]
        grand = pred[rows, parent]
        inner = grand >= 0  # the parent is not the root
        rows, child, parent, grand = rows[inner], child[inner], parent[inner], grand[inner]
        blocked = ~shortcut_valid(grand.astype(np.int64) * n + child)
        scores += np.bincount(parent[blocked], weights=sizes[rows[blocked], child[blocked]], minlength=n)
        timings["smoothing"] += time.perf_counter() - t2
    return scores


def betweenness(
    roadmap: Roadmap,
    config: CriticalityConfig | None = None,
    rng: np.random.Generator | None = None,
) -> CriticalityResult:
    """Approximate betweenness of every roadmap node, smoothed by its collision checker."""
    cfg = config or CriticalityConfig()
    roots = choose_roots(roadmap.n_nodes, cfg.roots, rng if rng is not None else np.random.default_rng(0))
    cache = _ShortcutCache(roadmap) if cfg.smoothing else None
    timings: dict[str, float] = {}
    scores = tree_betweenness(roadmap.graph, roots, cache, timings)
    motions = cache.checked if cache is not None else 0
    return CriticalityResult(scores, roots, cfg.smoothing, motions, timings)
