"""Roadmaps: nodes, collision-checked edges in CSR form, connection strategies, queries.

A :class:`Roadmap` owns free states and undirected edges weighted by the space's
metric. Edges are kept as canonical ``i < j`` arrays (so adding an edge twice is a
no-op) and exposed as a symmetric ``scipy.sparse.csr_array`` for graph algorithms.

Connection strategies (OMPL's ``ConnectionStrategy``) are methods:
:meth:`Roadmap.connect_radius` (PRM*'s ``r_n``), :meth:`Roadmap.connect_k_nearest`,
and :meth:`Roadmap.connect_subset`, which links chosen nodes to *all* nodes or within a
large radius, as Critical PRM does for its critical states. Queries never change the
roadmap (OMPL's ``clearQuery``): start and goal are linked into a temporary copy of
the graph, so one roadmap serves many queries.

Example
-------
>>> import numpy as np
>>> from cprm.collision import CollisionChecker
>>> from cprm.roadmap import Roadmap
>>> from cprm.worlds import BoxWorld
>>> world = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.zeros((0, 2)), np.zeros((0, 2)))
>>> rm = Roadmap(CollisionChecker.point_robot(world), np.array([[0.1, 0.1], [0.5, 0.5], [0.9, 0.9]]))
>>> rm.connect_radius(0.6)
2
>>> rm.query([0.1, 0.1], [0.9, 0.9], connect="radius", radius=0.6).success
True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse
from scipy.sparse import csgraph

from cprm.arrays import pair_keys, symmetric_csr_arrays, unique_pairs
from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.neighbors import NeighborIndex
from cprm.spaces import FloatArray

IntArray = NDArray[np.intp]
#: The connection vocabulary, shared by every config and flag: ``radius`` (within a
#: radius, PRM*'s r_n unless given), ``knearest`` (to the k nearest), ``global`` (to
#: every node, or within a large constant radius).
ROADMAP_CONNECTIONS = ("radius", "knearest")
QUERY_CONNECTIONS = ("radius", "global")
#: Edge weights are floored at this, because csgraph drops explicit zeros.
MIN_EDGE_WEIGHT = 1e-12


def unit_ball_volume(d: int) -> float:
    """Volume of the unit d-ball, ``pi^(d/2) / Gamma(d/2 + 1)``."""
    return math.pi ** (d / 2) / math.gamma(d / 2 + 1)


def prm_star_gamma(d: int, free_volume: float) -> float:
    """Karaman & Frazzoli's lower bound ``gamma* = 2 (1 + 1/d)^(1/d) (mu(X_free) / zeta_d)^(1/d)``."""
    return 2.0 * (1.0 + 1.0 / d) ** (1.0 / d) * (free_volume / unit_ball_volume(d)) ** (1.0 / d)


def prm_star_radius(n: int, d: int, free_volume: float, gamma_multiplier: float = 1.1) -> float:
    """PRM*'s connection radius ``r_n = gamma (log n / n)^(1/d)`` with ``gamma = multiplier * gamma*``."""
    if n < 1:
        raise CprmInputError(f"n must be >= 1, got {n}")
    if n == 1:
        return 0.0
    return gamma_multiplier * prm_star_gamma(d, free_volume) * (math.log(n) / n) ** (1.0 / d)


def prm_star_k(n: int, d: int) -> int:
    """k-nearest PRM*'s ``k = ceil(e (1 + 1/d) log n)``, as in OMPL."""
    return int(math.ceil(math.e * (1.0 + 1.0 / d) * math.log(max(n, 1))))


@dataclass
class RoadmapConfig:
    """How a uniform PRM roadmap is connected."""

    #: ``"radius"`` (PRM*'s r_n) or ``"knearest"`` (k-nearest PRM*).
    connection: Literal["radius", "knearest"] = "radius"
    #: ``gamma = gamma_multiplier * gamma*``; PRM* needs ``gamma > gamma*``.
    gamma_multiplier: float = 1.1
    #: Fixed radius instead of r_n (``None`` = r_n).
    radius: float | None = None
    #: Fixed k instead of PRM*'s k (``None`` = PRM*'s).
    k: int | None = None
    #: mu(X_free); ``None`` estimates it as the space volume times the sampler's acceptance.
    free_volume: float | None = None

    def __post_init__(self) -> None:
        if self.connection not in ROADMAP_CONNECTIONS:
            raise CprmInputError(f"connection must be 'radius' or 'knearest', got {self.connection!r}", field="connection")
        if not (self.gamma_multiplier > 0 and math.isfinite(self.gamma_multiplier)):
            raise CprmInputError(
                f"gamma_multiplier must be a positive number, got {self.gamma_multiplier}", field="gamma_multiplier"
            )
        if self.radius is not None and not (self.radius > 0 and math.isfinite(self.radius)):
            raise CprmInputError(f"radius must be a positive number, got {self.radius}", field="radius")
        if self.k is not None and self.k < 1:
            raise CprmInputError(f"k must be >= 1, got {self.k}", field="k")


@dataclass
class QueryResult:
    """The answer to one start/goal query on a roadmap."""

    success: bool
    cost: float
    #: States along the path, start and goal included (empty on failure).
    path: FloatArray
    #: Roadmap node indices strictly between start and goal.
    path_nodes: IntArray
    timings: dict[str, float] = field(default_factory=dict)


class Roadmap:
    """Free states and collision-free edges between them."""

    def __init__(self, checker: CollisionChecker, nodes: ArrayLike):
        self.checker = checker
        self.space = checker.space
        self.nodes: FloatArray = np.asarray(nodes, dtype=np.float64)
        if self.nodes.size == 0:
            self.nodes = self.nodes.reshape(0, self.space.dim)
        if self.nodes.ndim != 2 or self.nodes.shape[1] != self.space.dim:
            raise CprmInputError(f"roadmap nodes must be an array [N, {self.space.dim}], got shape {self.nodes.shape}")
        self._ei = np.zeros(0, dtype=np.intp)
        self._ej = np.zeros(0, dtype=np.intp)
        self._ew = np.zeros(0, dtype=np.float64)
        self._graph: sparse.csr_array | None = None
        self._index: NeighborIndex | None = None

    # -- structure -----------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self._ei.shape[0])

    @property
    def index(self) -> NeighborIndex:
        """A KD-tree over the nodes, built on first use."""
        if self._index is None:
            self._index = NeighborIndex(self.space, self.nodes)
        return self._index

    def edges(self) -> tuple[IntArray, IntArray, FloatArray]:
        """Canonical edge arrays ``(i, j, weight)`` with ``i < j``."""
        return self._ei, self._ej, self._ew

    @property
    def graph(self) -> sparse.csr_array:
        """The symmetric weighted adjacency matrix."""
        if self._graph is None:
            self._graph = _symmetric_csr(self.n_nodes, self._ei, self._ej, self._ew)
        return self._graph

    def components(self) -> tuple[int, IntArray]:
        """Number of connected components and each node's component label."""
        count, labels = csgraph.connected_components(self.graph, directed=False)
        return int(count), labels.astype(np.intp)

    # -- connection ----------------------------------------------------------------
    def add_checked_edges(self, i: ArrayLike, j: ArrayLike, canonical: bool = False) -> int:
        """Check the motions ``nodes[i] -> nodes[j]`` and add the valid ones; returns how many.

        Self-pairs, duplicates and existing edges are skipped, unless the caller
        promises ``canonical`` input: unique ``i < j`` pairs that are not yet edges.
        """
        lo = np.asarray(i, dtype=np.intp)
        hi = np.asarray(j, dtype=np.intp)
        if not canonical:
            lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
            keep = lo != hi
            lo, hi = unique_pairs(lo[keep], hi[keep], self.n_nodes)
            if self.n_edges:
                fresh = ~np.isin(pair_keys(lo, hi, self.n_nodes), pair_keys(self._ei, self._ej, self.n_nodes))
                lo, hi = lo[fresh], hi[fresh]
        if lo.size == 0:
            return 0
        a, b = self.nodes.take(lo, axis=0), self.nodes.take(hi, axis=0)
        lengths = self.space.distance(a, b)
        ok = self.checker.check_motions(a, b, endpoints_valid=True, lengths=lengths)
        w = np.maximum(lengths[ok], MIN_EDGE_WEIGHT)
        self._ei = np.concatenate([self._ei, lo[ok]])
        self._ej = np.concatenate([self._ej, hi[ok]])
        self._ew = np.concatenate([self._ew, w])
        self._graph = None
        return int(ok.sum())

    def set_trusted_edges(self, i: IntArray, j: IntArray, lengths: FloatArray) -> None:
        """Replace the edges with motions a caller has already checked (unique, canonical ``i < j``).

        Incremental planners such as Hybrid PRM check each new node's motions as they
        go; this keeps them from checking every motion a second time.
        """
        self._ei, self._ej = np.asarray(i, dtype=np.intp), np.asarray(j, dtype=np.intp)
        self._ew = np.maximum(np.asarray(lengths, dtype=np.float64), MIN_EDGE_WEIGHT)
        self._graph = None

    def connect_pairs(self, i: ArrayLike, j: ArrayLike) -> int:
        """Check unique pairs ``i < j`` that are not yet edges and add the free ones (for
        callers that build their pair sets themselves, such as Critical PRM)."""
        return self.add_checked_edges(i, j, canonical=True)

    def connect_radius(self, radius: float) -> int:
        """Check every pair within ``radius`` and add the collision-free ones."""
        i, j = self.index.pairs_within(radius)
        return self.add_checked_edges(i, j, canonical=self.n_edges == 0)

    def connect_k_nearest(self, k: int) -> int:
        """Link each node with its ``k`` nearest neighbours (the union is undirected)."""
        i, j = self.index.k_nearest_pairs(k)
        return self.add_checked_edges(i, j)

    def connect_subset(self, subset: ArrayLike, radius: float | None = None) -> int:
        """Link the nodes in ``subset`` to every node (``radius=None``) or to those within ``radius``.

        Critical PRM connects its critical states this way; a large constant radius
        bounds the cost in big spaces.
        """
        sub = np.unique(np.asarray(subset, dtype=np.intp))
        if sub.size and (sub.min() < 0 or sub.max() >= self.n_nodes):
            raise CprmInputError(f"subset indices must lie in 0..{self.n_nodes - 1}")
        if radius is None:
            i = np.repeat(sub, self.n_nodes)
            j = np.tile(np.arange(self.n_nodes), sub.size)
        else:
            qi, j = self.index.within(self.nodes[sub], radius)
            i = sub[qi]
        return self.add_checked_edges(i, j)

    # -- queries -------------------------------------------------------------------
    def query(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        connect: Literal["radius", "global"] = "radius",
        radius: float | None = None,
        checked: bool = False,
    ) -> QueryResult:
        """Shortest roadmap path from ``start`` to ``goal`` (Dijkstra).

        ``connect="radius"`` links start and goal to the nodes within ``radius``;
        ``"global"`` links them to every node they can see in a straight line. The
        direct start-goal motion is tried too. Raises :class:`CprmInputError` for a
        start or goal that is malformed, out of bounds or in collision, unless the
        caller has ``checked`` them already (normalised, with ``check_free``).
        """
        t0 = time.perf_counter()
        if checked:
            s, g = np.asarray(start, dtype=np.float64), np.asarray(goal, dtype=np.float64)
        else:
            s = self.checker.check_free(start, "start")
            g = self.checker.check_free(goal, "goal")
        if connect not in QUERY_CONNECTIONS:
            raise CprmInputError(f"query connect must be 'radius' or 'global', got {connect!r}")
        if connect == "radius" and radius is None:
            raise CprmInputError("a radius query needs the connection radius")
        n = self.n_nodes
        ends = np.stack([s, g])
        if connect == "global" or n == 0:
            qi = np.repeat([0, 1], n)
            ni = np.tile(np.arange(n), 2)
        else:
            assert radius is not None
            qi, ni = self.index.within(ends, radius)
        direct_len = float(self.space.distance(s, g))
        try_direct = connect == "global" or direct_len <= (radius or 0.0)
        a = np.concatenate([ends[qi], s[None]]) if try_direct else ends[qi]
        b = np.concatenate([self.nodes[ni], g[None]]) if try_direct else self.nodes[ni]
        ok = self.checker.check_motions(a, b, endpoints_valid=True)
        w = np.maximum(self.space.distance(a[ok], b[ok]), MIN_EDGE_WEIGHT)
        # Start is node n, goal n + 1, in a temporary graph.
        src = np.concatenate([qi, [0]])[ok] + n if try_direct else qi[ok] + n
        dst = np.concatenate([ni, [n + 1]])[ok] if try_direct else ni[ok]
        ei = np.concatenate([self._ei, src])
        ej = np.concatenate([self._ej, dst])
        ew = np.concatenate([self._ew, w])
        graph = _symmetric_csr(n + 2, ei, ej, ew)
        t1 = time.perf_counter()
        # The CSR holds both directions, so a directed search is exact (and faster).
        dist, pred = csgraph.dijkstra(graph, directed=True, indices=n, return_predecessors=True)
        if math.isfinite(dist[n + 1]):
            chain = [n + 1]
            while chain[-1] != n:
                chain.append(int(pred[chain[-1]]))
            chain.reverse()
            inner = np.array(chain[1:-1], dtype=np.intp)
            path = np.vstack([s[None], self.nodes[inner], g[None]])
            # The cost is the path's own length (edge weights are floored for csgraph).
            cost = float(self.space.distance(path[:-1], path[1:]).sum())
            result = QueryResult(True, cost, path, inner)
        else:
            result = QueryResult(False, math.inf, np.zeros((0, self.space.dim)), np.zeros(0, dtype=np.intp))
        t2 = time.perf_counter()
        result.timings = {"link": t1 - t0, "search": t2 - t1}
        return result


def _symmetric_csr(n: int, i: IntArray, j: IntArray, w: FloatArray) -> sparse.csr_array:
    """Both directions of unique undirected edges, built straight into CSR (a counting
    sort, :func:`~cprm.arrays.symmetric_csr_arrays`), without a COO round trip."""
    indptr, indices, data = symmetric_csr_arrays(n, i, j, w)
    return sparse.csr_array((data, indices, indptr), shape=(n, n))
