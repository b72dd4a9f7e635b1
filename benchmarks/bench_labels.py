#!/usr/bin/env python
"""Benchmarks of cprm's criticality labelling: betweenness() on one roadmap, and a dataset.

Run from the repository root::

    .venv/bin/python benchmarks/bench_labels.py                  # full run (the dataset takes minutes)
    .venv/bin/python benchmarks/bench_labels.py --quick          # 100-world dataset, extrapolated
    .venv/bin/python benchmarks/bench_labels.py --skip-dataset   # sections 1-3 and 5 only
    .venv/bin/python benchmarks/bench_labels.py --json out.json

Sections
--------
1. ``betweenness()`` on one ``narrow2d`` roadmap, n = 1000, m = n roots (exact), with and
   without smoothing; the split from ``result.timings`` (shortest_paths / accumulate /
   smoothing) and the distinct shortcut motions checked. Target <= 1 s smoothed.
2. The same on n = 10^4 with m = 100 roots. Target <= 1 s.
3. networkx ``betweenness_centrality(G, k, normalized=False, weight='weight')`` (k=None,
   exact, for the m = n case; k = m otherwise) and igraph ``Graph.betweenness(weights=,
   sources=roots, directed=False)`` on the same graphs, built outside the timed region.
   Target: cprm (unsmoothed; networkx has no smoothing) >= 30x faster than networkx.
   Correctness: cprm's unsmoothed exact scores == 2 x networkx's exact, and cprm's
   unsmoothed scores == 2 x igraph's with the same sources (both libraries count an
   undirected pair once; cprm counts ordered pairs).
4. The default dataset, ``run_label_job(LabelJob(), tmp, executor='local', workers=cpu_count)``
   (1000 narrow2d worlds, n = 1000, m = 1000, smoothing), on all cores: wall time against
   the 10-minute target, worlds/s and ``label_stats``. ``--quick`` labels 100 worlds and
   extrapolates linearly. 4a first times the pieces of ``label_world`` serially, in process.
5. Where betweenness' time goes: ``tree_betweenness`` re-run step by step on the roadmaps of
   sections 1-2 (the replica's scores are checked against ``betweenness()``), plus a few
   measured alternatives that the suggestions rely on. ``--profile`` adds a cProfile of
   ``label_world``.

Sections 1-3 and 5 time with ``time.perf_counter`` best-of-k on one core: BLAS/OpenMP
threads are set to 1 before numpy is imported and the process is pinned to one CPU
(``--no-pin`` turns the pinning off). The pinning is undone before the dataset run of
section 4, whose worker processes would otherwise inherit it.
"""

from __future__ import annotations

import argparse  # noqa: E402
import json  # noqa: E402
import os
import platform  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from scipy.sparse import csgraph  # noqa: E402

import harness  # noqa: F401  (first: one BLAS/OpenMP thread, before numpy loads)
from cprm.arrays import unique_ints  # noqa: E402
from cprm.collision import CollisionChecker, CollisionConfig  # noqa: E402
from cprm.labels.criticality import BATCH_ENTRIES, CriticalityConfig, betweenness, choose_roots, subtree_sizes
from cprm.labels.job import LabelJob, label_world, load_job_world, world_seeds  # noqa: E402
from cprm.labels.run import run_label_job
from cprm.labels.store import label_stats
from cprm.planners.base import PRMConfig  # noqa: E402
from cprm.planners.uniform import UniformPRM
from cprm.roadmap import Roadmap, RoadmapConfig  # noqa: E402
from cprm.worlds.families import generate_world  # noqa: E402
from harness import best_of, emit, loadavg, ok, pin_one_cpu, table

LABEL_TARGET_S = 1.0
RATIO_TARGET = 30.0
DATASET_TARGET_S = 600.0


# ----------------------------------------------------------------------------- utils






# --------------------------------------------------------------------- the roadmaps
class Case:
    """One labelling workload: a roadmap and its roots."""

    def __init__(self, name: str, world_seed: int, n: int, m: int | None, root_seed: int = 0):
        self.name, self.world_seed, self.n, self.m, self.root_seed = name, world_seed, n, m, root_seed
        self.world = generate_world("narrow2d", world_seed)
        self.checker = CollisionChecker.point_robot(self.world, CollisionConfig())
        t0 = time.perf_counter()
        self.prm = UniformPRM(self.checker, PRMConfig(n=n, seed=0)).build()
        self.build_s = time.perf_counter() - t0
        self.roadmap: Roadmap = self.prm.roadmap_
        _ = self.roadmap.graph  # CSR built once, outside every timed region (betweenness reuses it)
        self.roots = choose_roots(n, m, np.random.default_rng(root_seed))

    @property
    def m_eff(self) -> int:
        return len(self.roots)

    def label(self, smoothing: bool):
        return betweenness(self.roadmap, CriticalityConfig(self.m, smoothing), np.random.default_rng(self.root_seed))


def make_cases(args) -> dict[str, Case]:
    cases = {"exact": Case(f"n={args.n1}, m=n", args.world_seed, args.n1, None)}
    cases["sampled"] = Case(f"n={args.n2}, m={args.m2}", args.world_seed, args.n2, args.m2)
    return cases


# -------------------------------------------------------------------- sections 1-2
def section_cprm(args, cases: dict[str, Case], results: dict, key: str, number: int) -> None:
    case = cases[key]
    k = args.repeats
    rm = case.roadmap
    rows = []
    res: dict[str, Any] = {"n": case.n, "m": case.m_eff, "world_seed": case.world_seed, "edges": rm.n_edges,
                           "radius": case.prm.build_.radius, "build_s": case.build_s, "target_s": LABEL_TARGET_S}
    for smoothing in (True, False):
        t_first, _ = best_of(lambda: case.label(smoothing), 1)  # first call (numba cache load on the very first)
        t, r = best_of(lambda: case.label(smoothing), k)
        tm = r.timings
        crit = float((r.scores > 0).mean())
        rows.append(["on" if smoothing else "off", case.n, case.m_eff, rm.n_edges, f"{t:.4f}", f"{t_first:.4f}",
                     f"{tm['shortest_paths']:.4f}", f"{tm['accumulate']:.4f}", f"{tm['smoothing']:.4f}",
                     f"{t - sum(tm.values()):.4f}", r.motions_checked, f"{crit:.4f}",
                     ok(t <= LABEL_TARGET_S) if smoothing else "-"])
        res["smoothed" if smoothing else "unsmoothed"] = {
            "time_s": t, "first_call_s": t_first, "timings": dict(tm), "motions_checked": r.motions_checked,
            "critical_fraction": crit}
    results[key] = res
    emit(table(
        f"{number}. cprm betweenness(), narrow2d world {case.world_seed}, n = {case.n}, m = "
        f"{'n (exact)' if case.m is None else case.m} roots, PRM* radius {case.prm.build_.radius:.5f} "
        f"(best of {k}; target smoothed <= {LABEL_TARGET_S:g} s)",
        ["smoothing", "n", "m", "edges", "total s", "first call s", "shortest_paths s", "accumulate s",
         "smoothing s", "other s", "motions checked", "frac > 0", "target"],
        rows,
    ))
    emit("   split = that best run's result.timings; other = total - their sum (root choice, cache setup);")
    emit("   motions checked = distinct (grandparent, grandchild) shortcuts = CriticalityResult.motions_checked;")
    emit(f"   first call = one call before the best-of-{k} (the process' first also loads numba's cached kernel).")
    emit(f"   Roadmap build (not timed above): {case.build_s:.3f} s, {rm.n_edges} edges.")
    emit()


# ------------------------------------------------------------------------ section 3
def igraph_api() -> tuple[bool, str]:
    import inspect

    import igraph

    try:
        params = inspect.signature(igraph.Graph.betweenness).parameters
        has = "sources" in params and "directed" in params
        return has, f"igraph {igraph.__version__} Graph.betweenness{inspect.signature(igraph.Graph.betweenness)}"
    except (TypeError, ValueError):
        doc = igraph.Graph.betweenness.__doc__ or ""
        return "sources" in doc, f"igraph {igraph.__version__} (signature from docstring)"


def section_refs(args, cases: dict[str, Case], results: dict) -> None:
    import igraph
    import networkx as nx

    has_sources, api = igraph_api()
    kr = args.ref_repeats
    rows = []
    checks = []
    results["refs"] = {"igraph_api": api, "igraph_has_sources": has_sources}
    for key, case in cases.items():
        ei, ej, ew = case.roadmap.edges()
        n = case.n
        exact = case.m is None
        # Graphs built outside the timed regions.
        G = nx.Graph()
        G.add_nodes_from(range(n))
        G.add_weighted_edges_from(zip(ei.tolist(), ej.tolist(), ew.tolist()), weight="weight")
        H = igraph.Graph(n, list(zip(ei.tolist(), ej.tolist())), directed=False, edge_attrs={"weight": ew.tolist()})
        roots_list = case.roots.tolist()

        t_sm = results[key]["smoothed"]["time_s"]
        t_un = results[key]["unsmoothed"]["time_s"]
        cprm_un = case.label(False).scores

        k_nx = None if exact else case.m_eff
        t_nx, nx_scores = best_of(
            lambda: nx.betweenness_centrality(G, k=k_nx, normalized=False, weight="weight", seed=args.nx_seed), kr)
        nx_arr = np.array([nx_scores[i] for i in range(n)])

        ig_runs = []
        if has_sources:
            ig_runs.append((f"sources=roots ({case.m_eff})",
                            lambda: H.betweenness(directed=False, weights="weight", sources=roots_list)))
        if exact:
            ig_runs.append(("full (sources=None)", lambda: H.betweenness(directed=False, weights="weight")))
        for label, fn in [(f"networkx betweenness_centrality(k={k_nx})", None)] + ig_runs:
            if fn is None:
                t = t_nx
            else:
                t, ig_scores = best_of(fn, args.repeats)
                ig_arr = np.asarray(ig_scores, dtype=np.float64)
                factor = float(np.sum(cprm_un) / np.sum(ig_arr)) if np.sum(ig_arr) else float("nan")
                # igraph compares path lengths with a relative tolerance (IGRAPH_SHORTEST_PATH_EPSILON,
                # 1e-10), so two paths within it count as a tie and split the credit; cprm and networkx
                # compare exactly. A handful of nodes may differ by such near-ties, nothing else.
                differ = np.abs(cprm_un - 2.0 * ig_arr) > 1e-6 * np.maximum(1.0, np.abs(cprm_un))
                k_diff = int(differ.sum())
                status = "equal" if k_diff == 0 else f"equal but {k_diff} nodes (near-ties)"
                if exact and k_diff:
                    # The same nodes differ between igraph and networkx (exact comparisons), i.e. the
                    # differences are igraph's tie rule, not cprm.
                    nx_differ = np.abs(nx_arr - ig_arr) > 1e-6 * np.maximum(1.0, np.abs(nx_arr))
                    assert np.array_equal(nx_differ, differ), "igraph differs from cprm elsewhere than from networkx"
                    status += ", the nodes where igraph != networkx"
                checks.append([case.name, f"igraph {label}", f"{factor:.6f}",
                               f"{np.max(np.abs(cprm_un - 2 * ig_arr)):.3g}", status])
                assert abs(factor - 2.0) < 1e-3 and k_diff <= max(5, n // 50), (
                    f"{case.name}: cprm unsmoothed != 2 x igraph {label} (sum ratio {factor}, {k_diff} nodes differ)")
            rows.append([case.name, label, f"{t:.4f}", f"{t_un:.4f}", f"{t / t_un:.1f}", f"{t_sm:.4f}",
                         f"{t / t_sm:.1f}", ok(t / t_un >= RATIO_TARGET) if fn is None else "-"])
            results["refs"].setdefault(key, []).append(
                {"reference": label, "time_s": t, "best_of": kr if fn is None else args.repeats,
                 "cprm_unsmoothed_s": t_un, "cprm_smoothed_s": t_sm, "ratio_unsmoothed": t / t_un,
                 "ratio_smoothed": t / t_sm})
        if exact:
            factor = float(np.sum(cprm_un) / np.sum(nx_arr))
            same = bool(np.allclose(cprm_un, 2.0 * nx_arr, rtol=1e-9, atol=1e-6))
            checks.append([case.name, "networkx exact (k=None)", f"{factor:.6f}",
                           f"{np.max(np.abs(cprm_un - 2 * nx_arr)):.3g}", "equal" if same else "DIFFER"])
            assert same, f"{case.name}: cprm unsmoothed exact != 2 x networkx exact (sum ratio {factor})"
        else:
            # networkx samples its own k sources and rescales by n / k; only its time is comparable.
            checks.append([case.name, f"networkx k={k_nx} (own sources, x n/k)",
                           f"{np.sum(cprm_un) * n / case.m_eff / np.sum(nx_arr):.3f} (sum, rescaled)", "-",
                           "not comparable"])
    results["refs"]["checks"] = checks
    emit(table(
        f"3. Reference libraries on the same graphs (networkx {nx.__version__} best of {kr}, igraph best of "
        f"{args.repeats}; target networkx / cprm unsmoothed >= {RATIO_TARGET:g}x)",
        ["case", "reference", "ref s", "cprm unsmoothed s", "ratio", "cprm smoothed s", "ratio (smoothed)",
         "target"],
        rows,
    ))
    emit(f"   {api}; sources= {'exists and is used' if has_sources else 'MISSING: full betweenness, exact case only'}.")
    emit("   Graphs (nx.Graph with 'weight', igraph.Graph(n, edges, edge_attrs={'weight': w})) are built")
    emit("   outside the timed region; cprm times are sections 1-2's best runs (its CSR is cached on the roadmap).")
    emit("   ratio = ref s / cprm s. networkx has no smoothing, so the target applies to the unsmoothed ratio.")
    emit()
    emit(table(
        "   correctness: cprm unsmoothed scores against the references",
        ["case", "reference", "sum(cprm) / sum(ref)", "max |cprm - 2 ref|", "cprm == 2 x ref"],
        checks,
    ))
    emit("   Both libraries count an undirected pair once (with sources=S, igraph sums pairs (s in S, t) and")
    emit("   halves them); cprm counts ordered (root, target) pairs, hence the factor 2 (asserted: exactly for")
    emit("   networkx; for igraph the sum ratio within 1e-3 and at most 2% of nodes off, because igraph treats")
    emit("   path lengths within IGRAPH_SHORTEST_PATH_EPSILON = 1e-10 (relative) as ties and splits the credit,")
    emit("   while cprm (one Dijkstra tree) and networkx compare lengths exactly).")
    emit()


# ------------------------------------------------------------------------ section 5
_NUMBA_DIJKSTRA = None


def numba_dijkstra():
    """A binary-heap Dijkstra in numba that also records each tree's settle order (an
    alternative measured in section 5, not cprm code): is scipy's Dijkstra the floor, and
    what does recording the order instead of ``argsort(dist)`` save?"""
    global _NUMBA_DIJKSTRA
    if _NUMBA_DIJKSTRA is not None:
        return _NUMBA_DIJKSTRA
    import numba

    @numba.njit(nogil=True)
    def trees(indptr, indices, data, roots):  # pragma: no cover - compiled
        n = indptr.size - 1
        m = roots.size
        pred = np.full((m, n), -1, np.int64)
        order = np.full((m, n), -1, np.int64)
        dist = np.empty(n)
        done = np.zeros(n, np.bool_)
        hk = np.empty(indices.size + 1)
        hv = np.empty(indices.size + 1, np.int64)
        for r in range(m):
            dist[:] = np.inf
            done[:] = False
            s = roots[r]
            dist[s] = 0.0
            hk[0], hv[0], size, c = 0.0, s, 1, 0
            while size > 0:
                d, u = hk[0], hv[0]
                size -= 1
                if size > 0:  # move the last entry to the top and sift it down
                    key, val, i = hk[size], hv[size], 0
                    while True:
                        child = 2 * i + 1
                        if child >= size:
                            break
                        if child + 1 < size and hk[child + 1] < hk[child]:
                            child += 1
                        if hk[child] < key:
                            hk[i], hv[i], i = hk[child], hv[child], child
                        else:
                            break
                    hk[i], hv[i] = key, val
                if done[u]:
                    continue
                done[u] = True
                order[r, c] = u
                c += 1
                for e in range(indptr[u], indptr[u + 1]):
                    w = indices[e]
                    nd = d + data[e]
                    if nd < dist[w]:
                        dist[w] = nd
                        pred[r, w] = u
                        i = size
                        size += 1
                        while i > 0:
                            p = (i - 1) >> 1
                            if hk[p] > nd:
                                hk[i], hv[i], i = hk[p], hv[p], p
                            else:
                                break
                        hk[i], hv[i] = nd, w
        return pred, order

    _NUMBA_DIJKSTRA = trees
    return trees


def section_phases(args, cases: dict[str, Case], results: dict) -> None:
    """tree_betweenness step by step (one Dijkstra batch), and measured alternatives."""
    k = args.repeats
    out = {}
    for key, case in cases.items():
        rm, roots = case.roadmap, case.roots
        g = rm.graph
        n = g.shape[0]
        assert len(roots) <= max(1, BATCH_ENTRIES // n), "replica handles a single Dijkstra batch only"
        rows: list[list[Any]] = []

        def row(name: str, t: float | None, note: str = "") -> None:
            rows.append([name, "-" if t is None else f"{t:.4f}", note])
            out.setdefault(key, []).append({"phase": name, "time_s": t, "note": note})

        t, (dist, pred) = best_of(
            lambda: csgraph.dijkstra(g, directed=True, indices=roots, return_predecessors=True), k)
        row("dijkstra (scipy csgraph, predecessors)", t, f"{len(roots)} x {g.nnz} directed arcs")
        t, _ = best_of(lambda: csgraph.dijkstra(g, directed=True, indices=roots), k)
        row("  alt: dijkstra without predecessors", t)
        nb = numba_dijkstra()
        ip, ix, r64 = g.indptr.astype(np.int64), g.indices.astype(np.int64), roots.astype(np.int64)
        nb(ip, ix, g.data, r64[:1])  # compile outside the timing
        t, (pred_nb, order_nb) = best_of(lambda: nb(ip, ix, g.data, r64), k)
        same = np.array_equal(pred_nb, np.where(pred < 0, -1, pred))
        row("  alt: numba binary-heap dijkstra + settle order", t,
            f"same trees as scipy: {'yes' if same else 'NO'}; makes the argsort below unnecessary")
        t, order = best_of(lambda: np.argsort(dist, axis=1, kind="stable"), k)
        row("argsort(dist) (settle order)", t, f"{dist.size} entries")
        t, (pred64, reach) = best_of(lambda: (pred.astype(np.int64), np.isfinite(dist)), k)
        row("pred.astype(int64), isfinite(dist)", t)
        t, sizes = best_of(lambda: subtree_sizes(pred64, order, reach), k)
        row("subtree_sizes (numba)", t)
        has_parent = pred >= 0
        t, unsm = best_of(lambda: np.where(has_parent, sizes - 1, 0).sum(axis=0), k)
        row("unsmoothed: where(...).sum(axis=0)", t)

        def gather():
            rows_, child = np.nonzero(has_parent)
            parent = pred[rows_, child]
            grand = pred[rows_, parent]
            inner = grand >= 0
            return rows_[inner], child[inner], parent[inner], grand[inner]

        t, (r_, child, parent, grand) = best_of(gather, k)
        row("smoothing: nonzero + parent/grandparent gathers", t, f"{child.size} tree (grand, child) pairs")
        t, keys = best_of(lambda: grand.astype(np.int64) * n + child, k)
        row("smoothing: pair keys", t)
        t, fresh = best_of(lambda: unique_ints(keys), k)
        row("smoothing: unique_ints(keys) (sort)", t, f"{fresh.size} distinct = {keys.size / fresh.size:.1f}x fewer")
        if n * n <= 200_000_000:
            def bitmap_unique():
                mark = np.zeros(n * n, dtype=bool)
                mark[keys] = True
                return np.flatnonzero(mark)

            t, fresh_b = best_of(bitmap_unique, k)
            assert np.array_equal(fresh_b, fresh)
            row("  alt: dense n*n bitmap dedupe", t, f"{n * n / 1e6:.0f} MB bitmap")
        a = rm.nodes.take(fresh // n, axis=0)
        b = rm.nodes.take(fresh % n, axis=0)

        def check():
            rm.checker.stats.reset()
            v = rm.checker.check_motions(a, b, endpoints_valid=True)
            return v, rm.checker.stats.motion_states_checked

        t, (valid, states) = best_of(check, k)
        row("smoothing: check_motions(distinct shortcuts)", t,
            f"{fresh.size} motions, {states} states, {states / t / 1e6:.1f} M states/s, {valid.mean():.3f} valid")
        t, look = best_of(lambda: valid[np.searchsorted(fresh, keys)], k)
        row("smoothing: searchsorted lookup of every key", t)
        if n * n <= 200_000_000:
            def dense_lookup():
                dense = np.zeros(n * n, dtype=bool)
                dense[fresh] = valid
                return dense[keys]

            t, look_d = best_of(dense_lookup, k)
            assert np.array_equal(look_d, look)
            row("  alt: dense n*n lookup table", t)
        blocked = ~look
        t, sm = best_of(lambda: np.bincount(parent[blocked], weights=sizes[r_[blocked], child[blocked]],
                                            minlength=n), k)
        row("smoothing: blocked gathers + bincount", t, f"{blocked.mean():.3f} of pairs blocked")
        # The replica must agree with betweenness().
        assert np.array_equal(unsm, case.label(False).scores), "replica (unsmoothed) differs from betweenness()"
        assert np.array_equal(sm, case.label(True).scores), "replica (smoothed) differs from betweenness()"
        # Alternative idea measured: all-pairs shortcut validity up front would check many more motions.
        i2, j2 = rm.index.pairs_within(2 * case.prm.build_.radius)
        row("  info: pairs within 2 r (an all-pairs shortcut table)", None, f"{len(i2)} pairs vs {fresh.size} needed")
        emit(table(
            f"5{'ab'[list(cases).index(key)]}. tree_betweenness step by step, {case.name} (best of {k}; "
            f"scores of the replica == betweenness(), smoothed and not)",
            ["step", "s", "note"], rows,
        ))
        emit()
    results["phases"] = out


# ------------------------------------------------------------------------ section 4
def section_dataset_serial(args, results: dict) -> None:
    """4a: the pieces of label_world, serially, in this (pinned) process."""
    job = LabelJob()
    k = args.serial_worlds
    cols = ["world", "sample", "connect", "shortest_paths", "accumulate", "smoothing", "rasterize", "other",
            "label_world"]
    acc = {c: [] for c in cols[1:]}
    motions, crit = [], []
    label_world(job, 0)  # warm (imports, numba cache)
    for idx in range(k):
        seed_world, seed_roadmap, seed_roots = world_seeds(job, idx)
        t0 = time.perf_counter()
        world = load_job_world(job, idx)
        checker = CollisionChecker.point_robot(world, CollisionConfig(resolution=job.resolution))
        prm = UniformPRM(checker, PRMConfig(n=job.n, seed=seed_roadmap,
                                            roadmap=RoadmapConfig(gamma_multiplier=job.gamma_multiplier))).build()
        lab = betweenness(prm.roadmap_, CriticalityConfig(job.roots, job.smoothing),
                          np.random.default_rng(seed_roots))
        t1 = time.perf_counter()
        world.rasterize(100)
        t2 = time.perf_counter()
        t_lw, res = best_of(lambda: label_world(job, idx), 1)
        assert np.array_equal(res["scores"], lab.scores), "replica of label_world differs"
        b, c = prm.build_.timings, lab.timings
        acc["sample"].append(b["sample"])
        acc["connect"].append(b["connect"])
        for key in ("shortest_paths", "accumulate", "smoothing"):
            acc[key].append(c[key])
        acc["rasterize"].append(t2 - t1)
        acc["other"].append((t2 - t0) - b["sample"] - b["connect"] - sum(c.values()) - (t2 - t1))
        acc["label_world"].append(t_lw)
        motions.append(lab.motions_checked)
        crit.append(float((lab.scores > 0).mean()))
    mean = {c: float(np.mean(v)) for c, v in acc.items()}
    total = mean["label_world"]
    rows = [["mean s"] + [f"{mean[c]:.4f}" for c in cols[1:]],
            ["share"] + [f"{mean[c] / total:.1%}" for c in cols[1:-1]] + ["100%"]]
    workers = os.cpu_count() or 1
    serial_est = total * job.n_worlds
    results["dataset_serial"] = {"worlds_timed": k, "mean_s": mean, "motions_checked_mean": float(np.mean(motions)),
                                 "critical_fraction_mean": float(np.mean(crit)),
                                 "serial_estimate_s": serial_est, "ideal_parallel_s": serial_est / workers}
    emit(table(
        f"4a. label_world pieces, default LabelJob (n={job.n}, roots={job.roots}, smoothing={job.smoothing}), "
        f"worlds 0..{k - 1}, serial on one pinned core",
        cols, rows,
    ))
    emit("   other = world generation, checker, root choice; label_world = the real call, timed separately.")
    emit(f"   mean motions checked {np.mean(motions):.0f}, mean fraction critical {np.mean(crit):.4f}.")
    emit(f"   => {job.n_worlds} worlds serially ~ {serial_est:.0f} s; ideal on {workers} workers ~ "
         f"{serial_est / workers:.0f} s (target {DATASET_TARGET_S:.0f} s).")
    emit()


def section_dataset(args, results: dict, affinity: set[int] | None) -> None:
    """4b: run_label_job on all cores."""
    if affinity is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, affinity)  # workers inherit the parent's affinity: undo the pinning
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    workers = os.cpu_count() or 1
    full = LabelJob()
    job = LabelJob(worlds=args.dataset_worlds) if args.dataset_worlds != full.worlds else full
    scale = full.n_worlds / job.n_worlds
    load0 = loadavg()
    with tempfile.TemporaryDirectory(prefix="cprm-bench-labels-") as tmp:
        out = os.path.join(tmp, "dataset")
        t0 = time.perf_counter()
        rep = run_label_job(job, out, executor="local", workers=workers, progress=args.progress)
        wall = time.perf_counter() - t0
        stats = label_stats(out)
        size = sum(os.path.getsize(os.path.join(out, f)) for f in os.listdir(out))
    est = wall * scale
    rate = rep.worlds_labelled / wall
    serial = results.get("dataset_serial", {}).get("mean_s", {}).get("label_world")
    eff = (serial * job.n_worlds / workers / wall) if serial else None
    rows = [[job.n_worlds, job.n, job.roots, job.smoothing, job.shard_size, workers, cpus, rep.shards_written,
             f"{wall:.1f}", f"{rep.seconds:.1f}", f"{rate:.2f}",
             f"{est:.0f}" + (" (extrapolated x%g)" % scale if scale != 1 else ""),
             f"{eff:.0%}" if eff else "-", ok(est <= DATASET_TARGET_S)]]
    results["dataset"] = {"worlds": job.n_worlds, "extrapolated": scale != 1, "scale": scale, "workers": workers,
                          "cpus": cpus, "wall_s": wall, "report_s": rep.seconds, "worlds_per_s": rate,
                          "full_size_estimate_s": est, "target_s": DATASET_TARGET_S, "parallel_efficiency": eff,
                          "bytes": size, "load_start": load0, "load_end": loadavg(),
                          "stats": {"worlds": stats.worlds, "samples": stats.samples,
                                    "critical_fraction": stats.critical_fraction, "quantiles": stats.quantiles,
                                    "critical_quantiles": stats.critical_quantiles}}
    emit(table(
        f"4b. run_label_job(LabelJob({'' if scale == 1 else f'worlds={job.n_worlds}'}), tmp, executor='local', "
        f"workers={workers}) on all cores (target full 1000-world job <= {DATASET_TARGET_S:.0f} s)",
        ["worlds", "n", "roots", "smoothing", "shard", "workers", "CPUs", "shards", "wall s", "report s",
         "worlds/s", "1000-world s", "par. eff.", "target"],
        rows,
    ))
    if scale != 1:
        emit(f"   QUICK RUN: {job.n_worlds} worlds labelled; the 1000-world time is wall x {scale:g} (linear; the")
        emit("   process-pool start-up is counted once per run, so this slightly overstates the full run).")
    else:
        emit("   Full-size run (the LabelJob() defaults), not extrapolated.")
    emit("   wall s = run_label_job call (prepare, pool start, labelling, shard writes); report s = its own timer.")
    emit("   par. eff. = 4a's serial label_world mean x worlds / workers / wall.")
    emit(f"   dataset on disk {size / 1e6:.1f} MB; load average {load0} -> {loadavg()}")
    q = stats.quantiles
    cq = stats.critical_quantiles
    emit(table(
        "   label_stats",
        ["worlds", "samples", "fraction critical (score > 0)"] + [f"all {k}" for k in q] + [f"critical {k}" for k in cq],
        [[stats.worlds, stats.samples, f"{stats.critical_fraction:.4f}"] + [f"{v:.4g}" for v in q.values()]
         + [f"{v:.4g}" for v in cq.values()]],
    ))
    emit()


def section_profile(args) -> None:
    import cProfile
    import pstats

    job = LabelJob()
    label_world(job, 0)
    pr = cProfile.Profile()
    pr.enable()
    for idx in range(3):
        label_world(job, idx)
    pr.disable()
    emit("cProfile of label_world for worlds 0..2 of the default LabelJob (tottime, top 20):")
    pstats.Stats(pr, stream=sys.stdout).sort_stats("tottime").print_stats(20)


# ---------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="100-world dataset (extrapolated), fewer repeats")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    ap.add_argument("--skip-dataset", action="store_true", help="skip section 4's run_label_job (4a still runs)")
    ap.add_argument("--repeats", type=int, help="best-of-k repeats for cprm and igraph (default 5, quick 3)")
    ap.add_argument("--ref-repeats", type=int, help="best-of-k for networkx (default 2, quick 1)")
    ap.add_argument("--sections", default="12345", help="which sections to run, e.g. 13")
    ap.add_argument("--world-seed", type=int, default=0, help="narrow2d world of sections 1-3, 5")
    ap.add_argument("--n1", type=int, default=1000, help="section 1 roadmap size (m = n)")
    ap.add_argument("--n2", type=int, default=10_000, help="section 2 roadmap size")
    ap.add_argument("--m2", type=int, default=100, help="section 2 roots")
    ap.add_argument("--nx-seed", type=int, default=0, help="networkx's seed for its k sources")
    ap.add_argument("--dataset-worlds", type=int, help="worlds for section 4 (default 1000, quick 100)")
    ap.add_argument("--serial-worlds", type=int, help="worlds timed serially in 4a (default 10, quick 5)")
    ap.add_argument("--progress", action="store_true", help="show run_label_job's progress bar")
    ap.add_argument("--profile", action="store_true", help="print a cProfile of label_world")
    ap.add_argument("--no-pin", action="store_true", help="do not pin sections 1-3 and 5 to one CPU")
    args = ap.parse_args(argv)
    args.repeats = args.repeats or (3 if args.quick else 5)
    args.ref_repeats = args.ref_repeats or (1 if args.quick else 2)
    args.dataset_worlds = args.dataset_worlds or (100 if args.quick else LabelJob().worlds)
    args.serial_worlds = args.serial_worlds or (5 if args.quick else 10)

    affinity = set(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    pinned = "not pinned" if args.no_pin else pin_one_cpu()
    import igraph
    import networkx
    import numba
    import scipy

    emit(f"cprm label benchmarks ({'quick' if args.quick else 'full'} run): python {platform.python_version()}, "
         f"numpy {np.__version__}, scipy {scipy.__version__}, numba {numba.__version__}, networkx "
         f"{networkx.__version__}, igraph {igraph.__version__}, {platform.processor() or platform.machine()}, "
         f"{os.cpu_count()} CPUs")
    emit(f"sections 1-3, 4a, 5: {pinned}, OMP/OPENBLAS/MKL threads = 1; section 4b: all cores; "
         f"load average {loadavg()}")
    emit()
    results: dict[str, Any] = {"quick": args.quick, "repeats": args.repeats, "ref_repeats": args.ref_repeats,
                               "pinned": pinned, "load_start": loadavg()}
    t0 = time.perf_counter()
    cases = make_cases(args) if any(s in args.sections for s in "1235") else {}
    if cases:
        cases["exact"].label(True)  # load numba's kernel once before anything is timed
    if "1" in args.sections or "3" in args.sections:
        section_cprm(args, cases, results, "exact", 1)
    if "2" in args.sections or "3" in args.sections:
        section_cprm(args, cases, results, "sampled", 2)
    if "3" in args.sections:
        section_refs(args, cases, results)
    if "4" in args.sections:
        section_dataset_serial(args, results)
        if args.skip_dataset:
            emit("4b. run_label_job skipped (--skip-dataset)")
            emit()
        else:
            section_dataset(args, results, None if args.no_pin else affinity)
            if not args.no_pin:
                pin_one_cpu()  # back on one core for section 5
    if "5" in args.sections:
        section_phases(args, cases, results)
    if args.profile:
        section_profile(args)
    results["total_s"] = time.perf_counter() - t0
    results["load_end"] = loadavg()
    emit(f"total benchmark time {results['total_s']:.1f} s (load average at the end {results['load_end']})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2, default=float)
        emit(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
