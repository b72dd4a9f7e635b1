"""Exact radius and k-nearest neighbour search under a space's metric.

A ``scipy.spatial.cKDTree`` is built on the space's :class:`~cprm.spaces.Embedding`,
whose distances never exceed the true metric. Candidates from the tree are therefore a
superset of the true neighbours, and an exact-metric filter (skipped when the embedding
is exact) removes the rest.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from cprm.arrays import unique_pairs
from cprm.spaces import FloatArray, StateSpace

IntArray = NDArray[np.intp]


class NeighborIndex:
    """A KD-tree over ``states`` answering exact-metric neighbour queries."""

    def __init__(self, space: StateSpace, states: FloatArray):
        self.space = space
        self.states = np.asarray(states, dtype=np.float64)
        self._emb = space.embed(self.states)
        self._tree = cKDTree(self._emb.points, boxsize=self._emb.boxsize, balanced_tree=False, compact_nodes=False)

    def __len__(self) -> int:
        return len(self.states)

    def pairs_within(self, radius: float) -> tuple[IntArray, IntArray]:
        """All pairs ``i < j`` with ``distance(states[i], states[j]) <= radius``."""
        raw = self._tree.query_pairs(radius, output_type="ndarray")
        if raw.size == 0:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty
        i = self._emb.owner[raw[:, 0]]
        j = self._emb.owner[raw[:, 1]]
        if not self._emb.exact:
            keep = i != j
            i, j = np.minimum(i[keep], j[keep]), np.maximum(i[keep], j[keep])
            i, j = unique_pairs(i, j, len(self))
            close = self.space.distance(self.states[i], self.states[j]) <= radius
            i, j = i[close], j[close]
        return i.astype(np.intp), j.astype(np.intp)

    def within(self, queries: FloatArray, radius: float) -> tuple[IntArray, IntArray]:
        """Pairs ``(q, i)``: indexed state ``i`` lies within ``radius`` of ``queries[q]``."""
        q = np.atleast_2d(np.asarray(queries, dtype=np.float64))
        qe = self.space.embed(q)
        counts, flat = _flatten(self._tree.query_ball_point(qe.points, radius))
        qi = np.repeat(qe.owner, counts)
        si = self._emb.owner[flat]
        if not (qe.exact and self._emb.exact):
            qi, si = unique_pairs(qi, si, len(self))
            close = self.space.distance(q[qi], self.states[si]) <= radius
            qi, si = qi[close], si[close]
        return qi, si

    def k_nearest_pairs(self, k: int) -> tuple[IntArray, IntArray]:
        """Pairs ``(i, j)``: ``j`` is one of the ``k`` nearest other states of ``i`` (directed)."""
        n = len(self)
        k = min(k, n - 1)
        if k <= 0:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty
        if self._emb.exact:
            _, idx = self._tree.query(self._emb.points, k=k + 1)
            drop = idx == np.arange(n)[:, None]
            # A row whose own point is not among its k + 1 (exact duplicates) drops its last.
            drop[~drop.any(axis=1), -1] = True
            return np.repeat(np.arange(n), k), idx[~drop]
        # Lower-bound embedding: the true k-th distance is at most the k-th smallest true
        # distance among the embedding's candidates, so a ball of that radius in the
        # embedding holds every true k-nearest neighbour. Each state has two copies, so
        # 2k + 2 candidates hold at least k other states.
        _, idx = self._tree.query(self._emb.points[:n], k=min(2 * k + 2, len(self._emb.points)))
        cand = np.sort(self._emb.owner[idx], axis=1)
        d = self.space.distance(self.states[:, None, :], self.states[cand])
        d[cand == np.arange(n)[:, None]] = np.inf
        d[:, 1:][cand[:, 1:] == cand[:, :-1]] = np.inf  # count each state once
        d.sort(axis=1)
        counts, flat = _flatten(self._tree.query_ball_point(self._emb.points[:n], d[:, k - 1] * (1 + 1e-12)))
        i = np.repeat(np.arange(n), counts)
        j = self._emb.owner[flat]
        i, j = unique_pairs(i, j, n)
        keep = i != j
        i, j = i[keep], j[keep]
        order = np.lexsort((self.space.distance(self.states[i], self.states[j]), i))
        i, j = i[order], j[order]
        rank = np.arange(len(i)) - np.searchsorted(i, i)
        return i[rank < k].astype(np.intp), j[rank < k].astype(np.intp)


def _flatten(lists: np.ndarray) -> tuple[IntArray, IntArray]:
    """``query_ball_point``'s list of index lists as (length of each, all indices)."""
    counts = np.fromiter((len(x) for x in lists), dtype=np.intp, count=len(lists))
    flat = np.fromiter((v for x in lists for v in x), dtype=np.intp, count=int(counts.sum()))
    return counts, flat
