#!/usr/bin/env python
"""Single-core benchmarks of cprm's roadmap construction and motion checking.

Run from the repository root::

    .venv/bin/python benchmarks/bench_roadmap.py            # full run (a few minutes)
    .venv/bin/python benchmarks/bench_roadmap.py --quick    # short run (well under a minute)
    .venv/bin/python benchmarks/bench_roadmap.py --json out.json

Sections
--------
1. Roadmap build on ``narrow2d`` worlds: cprm ``UniformPRM.build`` (sample + connect)
   against a plain numpy reference of the same job written here (uniform rejection
   sampling, ``cKDTree.query_pairs(r)``, every edge's interior states generated at once
   with ``np.repeat``, point-in-box test against all boxes, per-edge reduction). Both
   run on the same samples and radius and must give the identical edge set.
2. Motion-checking rate of ``CollisionChecker.check_motions`` in interpolated states
   per second (``stats.motion_states_checked / time``), on roadmap candidate edges and
   on long random motions.
3. Growth of the build time with n and the fitted exponent of ``time ~ n^a``.
4. OMPL ``PRMstar`` (if ``ompl`` imports) with cprm's checker as its Python validity
   callback, against cprm ``UniformPRM``, on the worlds' default queries.

Every timing is ``time.perf_counter`` best-of-k on one core: BLAS/OpenMP threads are
set to 1 before numpy is imported and the process is pinned to one CPU (``--no-pin``
turns the pinning off).
"""

from __future__ import annotations

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any

import numpy as np  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

import harness  # noqa: F401  (first: one BLAS/OpenMP thread, before numpy loads)
from cprm.collision import CollisionChecker, CollisionConfig  # noqa: E402
from cprm.planners.base import PRMConfig  # noqa: E402
from cprm.planners.uniform import UniformPRM
from cprm.roadmap import prm_star_radius  # noqa: E402
from cprm.worlds.box import BoxWorld  # noqa: E402
from cprm.worlds.families import generate_world  # noqa: E402
from harness import best_of, emit, pin_one_cpu, table

BUILD_TARGET_S = 0.25
RATE_TARGET = 10e6
EXPONENT_TARGET = 1.25


# ----------------------------------------------------------------------------- utils



def pair_key_set(i: np.ndarray, j: np.ndarray, n: int) -> np.ndarray:
    lo, hi = np.minimum(i, j).astype(np.int64), np.maximum(i, j).astype(np.int64)
    return np.sort(lo * n + hi)



# ------------------------------------------------------------- the numpy reference
def ref_sample(world: BoxWorld, n: int, seed: int, margin: float = 0.0) -> tuple[np.ndarray, float]:
    """Uniform rejection sampling of ``n`` free points (clearance ``margin``); returns them
    and the acceptance.

    The first batch is ``1.2 n`` candidates drawn as ``lo + (hi - lo) * rng.random``,
    like cprm's sampler, so with the same seed the samples agree whenever the first
    batch holds ``n`` free points (always, for narrow2d's ~90% free space).
    """
    rng = np.random.default_rng(seed)
    lo, hi = world.bounds[:, 0], world.bounds[:, 1]
    found, have, attempts, acc = [], 0, 0, 1.0
    while have < n:
        want = n - have
        m = int(min(max(1.2 * want / max(acc, 1e-3), 64), 4 * want + 10_000))
        cand = lo + (hi - lo) * rng.random((m, world.dim))
        free = ~ref_points_collide(world, cand, margin)
        attempts += m
        found.append(cand[free])
        have += int(free.sum())
        acc = max(have, 1) / attempts
    return np.concatenate(found)[:n], have / attempts


def ref_points_collide(world: BoxWorld, p: np.ndarray, radius: float = 0.0) -> np.ndarray:
    """Ball of ``radius`` (a point for 0) touching any closed box, tested against all boxes
    at once, or sticking out of the bounds (cprm's ``spheres_collide`` semantics)."""
    if radius == 0.0:
        hit = np.all((p[:, None, :] >= world.mins[None]) & (p[:, None, :] <= world.maxs[None]), axis=2).any(axis=1)
    else:
        gap = np.maximum(np.maximum(world.mins[None] - p[:, None, :], p[:, None, :] - world.maxs[None]), 0.0)
        hit = (np.einsum("nbk,nbk->nb", gap, gap) <= radius * radius).any(axis=1)
    out = np.any((p < world.bounds[:, 0] + radius) | (p > world.bounds[:, 1] - radius), axis=1)
    return hit | out


def ref_connect(world: BoxWorld, nodes: np.ndarray, radius: float, resolution: float, margin: float = 0.0) -> np.ndarray:
    """Every pair within ``radius``, its interior states checked at ``resolution`` as balls of
    ``margin`` (cprm's conservative sweep; 0 = plain points); returns valid pairs ``[E, 2]``.

    Like cprm's roadmap, the endpoints are taken as valid (they are sampled free nodes)."""
    pairs = cKDTree(nodes).query_pairs(radius, output_type="ndarray")
    a, b = nodes[pairs[:, 0]], nodes[pairs[:, 1]]
    d = b - a
    seg = np.maximum(np.ceil(np.sqrt(np.einsum("ij,ij->i", d, d)) / resolution).astype(np.intp), 1)
    inner = seg - 1  # interior states per edge
    edge = np.repeat(np.arange(len(pairs)), inner)
    starts = np.cumsum(inner) - inner
    j = np.arange(edge.size) - np.repeat(starts, inner) + 1  # 1..seg-1 within each edge
    t = j * (1.0 / seg)[edge]
    pts = t[:, None] * d[edge] + a[edge]
    hit = ref_points_collide(world, pts, margin)
    bad = np.bincount(edge[hit], minlength=len(pairs)) > 0
    return pairs[~bad]


def ref_build(world: BoxWorld, n: int, seed: int, resolution: float, margin: float, gamma_multiplier: float = 1.1):
    nodes, acc = ref_sample(world, n, seed, margin)
    vol = float(np.prod(world.bounds[:, 1] - world.bounds[:, 0]))
    radius = prm_star_radius(n, world.dim, vol * acc, gamma_multiplier)
    return nodes, radius, ref_connect(world, nodes, radius, resolution, margin)


# ------------------------------------------------------------------------ sections
HAS_SWEEP = "sweep" in getattr(CollisionConfig, "__dataclass_fields__", {})


def sweep_modes() -> list[str | None]:
    """Motion-check modes to benchmark: the default first, then the others cprm offers."""
    if not HAS_SWEEP:
        return [None]
    default = CollisionConfig().sweep
    return [default] + [m for m in ("conservative", "discrete") if m != default]


def mode_name(sweep: str | None) -> str:
    if sweep is None:
        return "default"
    return f"{sweep}{' (default)' if sweep == CollisionConfig().sweep else ''}"


def make_checker(world: BoxWorld, sweep: str | None = None) -> CollisionChecker:
    config = CollisionConfig(sweep=sweep) if sweep is not None else CollisionConfig()
    return CollisionChecker.point_robot(world, config)


def segments(checker: CollisionChecker, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Segments a motion is split into, per the documented rule ``max(1, ceil(L / resolution))``."""
    lengths = checker.space.distance(a, b)
    return np.maximum(np.ceil(lengths / checker.resolution).astype(np.intp), 1)


def checker_margin(checker: CollisionChecker) -> float:
    """Radius the checker grows interior motion states by (0 for plain point checks)."""
    return float(getattr(checker, "sweep_margin", 0.0))


def cprm_build(world: BoxWorld, n: int, seed: int = 0, sweep: str | None = None) -> UniformPRM:
    return UniformPRM(make_checker(world, sweep), PRMConfig(n=n, seed=seed)).build()


def section_build(args, results: dict) -> None:
    n, k = args.n, args.repeats
    res = make_checker(generate_world("narrow2d", 0)).resolution
    rows = []
    for sweep in sweep_modes():
        for ws in args.build_seeds:
            world = generate_world("narrow2d", ws)
            t_cprm, prm = best_of(lambda: cprm_build(world, n, sweep=sweep), k)
            rm = prm.roadmap_
            radius = prm.build_.radius
            margin = checker_margin(prm.checker)
            # Reference, end to end (its own sampling and radius) ...
            t_ref_all, (ref_nodes, ref_radius, _) = best_of(lambda: ref_build(world, n, 0, res, margin), min(k, 3))
            # ... and its connect step alone on cprm's samples and radius (the edge-set check).
            t_ref_conn, ref_pairs = best_of(lambda: ref_connect(world, rm.nodes, radius, res, margin), min(k, 3))
            same_samples = ref_nodes.shape == rm.nodes.shape and np.array_equal(ref_nodes, rm.nodes)
            if same_samples:
                assert math.isclose(ref_radius, radius, rel_tol=1e-12), (ref_radius, radius)
            ei, ej, _ = rm.edges()
            k_cprm = pair_key_set(ei, ej, rm.n_nodes)
            k_ref = pair_key_set(ref_pairs[:, 0], ref_pairs[:, 1], rm.n_nodes)
            assert k_cprm.size == k_ref.size, f"{sweep} seed {ws}: cprm {k_cprm.size} edges, reference {k_ref.size}"
            assert np.array_equal(k_cprm, k_ref), f"{sweep} seed {ws}: edge sets differ"
            tm = prm.build_.timings
            rows.append(
                [mode_name(sweep), f"{margin:g}", ws, world.n_boxes, n, f"{radius:.5f}", rm.n_edges,
                 f"{tm['sample']:.4f}", f"{tm['connect']:.4f}", f"{t_cprm:.3f}", f"{t_ref_all:.3f}",
                 f"{t_ref_conn:.3f}", f"{t_ref_all / t_cprm:.2f}", "yes" if same_samples else "no", "identical",
                 "ok" if t_cprm <= BUILD_TARGET_S else "MISS"]
            )
            results["build"].append(
                {"sweep": sweep, "margin": margin, "world_seed": ws, "boxes": world.n_boxes, "n": n,
                 "radius": radius, "edges": rm.n_edges, "cprm_s": t_cprm, "cprm_sample_s": tm["sample"],
                 "cprm_connect_s": tm["connect"], "ref_s": t_ref_all, "ref_connect_s": t_ref_conn,
                 "ratio_ref_over_cprm": t_ref_all / t_cprm, "same_samples": bool(same_samples),
                 "edge_sets_identical": True, "target_s": BUILD_TARGET_S}
            )
    emit(table(
        f"1. Roadmap build, narrow2d, n = {n} uniform samples, PRM* radius, resolution {res} "
        f"(best of {k}; target cprm <= {BUILD_TARGET_S} s)",
        ["sweep", "margin", "world", "boxes", "n", "r_n", "edges", "cprm sample s", "cprm connect s", "cprm s",
         "ref s", "ref connect s", "ratio ref/cprm", "same samples", "edge sets", "target"],
        rows,
    ))
    emit("   cprm s = best UniformPRM.build (sample + connect columns are that run's build_.timings); the reference")
    emit(f"   is timed best of {min(k, 3)}.")
    emit("   ref s = numpy reference end to end (own sampling and radius); ref connect s = its connect step alone on")
    emit("   cprm's samples and radius, whose edge set is compared with cprm's;")
    emit("   margin = clearance every checked state needs (cprm's sweep_margin, used for samples and interior")
    emit("   motion states alike; 0 = plain points, as OMPL). The reference applies the same margin.")
    emit()


def random_free_motions(checker: CollisionChecker, m: int, length: float, rng: np.random.Generator):
    """``m`` motions of exactly ``length`` with both endpoints free and in bounds."""
    a_out, b_out, have = [], [], 0
    lo, hi = checker.world.bounds[:, 0], checker.world.bounds[:, 1]
    while have < m:
        a = lo + (hi - lo) * rng.random((2 * m, 2))
        th = rng.uniform(0, 2 * math.pi, 2 * m)
        b = a + length * np.column_stack([np.cos(th), np.sin(th)])
        keep = np.all((b >= lo) & (b <= hi), axis=1)
        a, b = a[keep], b[keep]
        keep = checker.check_states(a) & checker.check_states(b)
        a_out.append(a[keep])
        b_out.append(b[keep])
        have += int(keep.sum())
    return np.concatenate(a_out)[:m], np.concatenate(b_out)[:m]


def section_rate(args, results: dict) -> None:
    k = args.repeats
    world = generate_world("narrow2d", args.build_seeds[0])
    prm = cprm_build(world, args.n)
    rm = prm.roadmap_
    res = prm.checker.resolution
    i, j = rm.index.pairs_within(prm.build_.radius)
    rng = np.random.default_rng(123)
    empty = BoxWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), np.zeros((0, 2)), np.zeros((0, 2)))
    la, lb = random_free_motions(make_checker(world), args.long_motions, 0.2, rng)
    ea, eb = random_free_motions(make_checker(empty), args.long_motions, 0.2, rng)
    rows = []
    for sweep in sweep_modes():
        workloads = [
            (f"roadmap candidate edges (n={args.n})", make_checker(world, sweep), rm.nodes[i], rm.nodes[j]),
            ("random motions, length 0.2", make_checker(world, sweep), la, lb),
            ("random motions, length 0.2, empty world", make_checker(empty, sweep), ea, eb),
        ]
        for name, ch, a, b in workloads:
            def run() -> tuple[np.ndarray, int]:
                ch.stats.reset()
                ok = ch.check_motions(a, b, endpoints_valid=True)
                return ok, ch.stats.motion_states_checked

            t, (ok, states) = best_of(run, k)
            seg = segments(ch, a, b)
            width = np.where(seg <= 16, seg, 1 << np.ceil(np.log2(seg)).astype(np.intp))
            interior = int((seg - 1).sum())
            useful = int((seg - 1)[ok].sum())
            pad = float((width - 1).sum()) / max(interior, 1)
            rate = states / t
            rows.append([mode_name(sweep), name, len(a), f"{ok.mean():.3f}", f"{seg.mean():.1f}", states, interior,
                         f"{pad:.2f}", f"{t:.4f}", f"{len(a) / t / 1e6:.2f}", f"{rate / 1e6:.1f}",
                         f"{useful / t / 1e6:.1f}", "ok" if rate >= RATE_TARGET else "MISS"])
            results["rate"].append({"sweep": sweep, "workload": name, "motions": len(a),
                                    "valid_fraction": float(ok.mean()), "mean_segments": float(seg.mean()),
                                    "states_checked": int(states), "interior_states": interior,
                                    "padding_factor": pad, "time_s": t, "states_per_s": rate,
                                    "useful_states_per_s": useful / t, "target_states_per_s": RATE_TARGET})
    emit(table(
        f"2. Motion checking, CollisionChecker.check_motions(endpoints_valid=True), narrow2d world "
        f"{args.build_seeds[0]}, resolution {res} (best of {k}; target >= {RATE_TARGET / 1e6:.0f} M states/s)",
        ["sweep", "workload", "motions", "valid frac", "mean segs", "states checked", "interior states",
         "pad factor", "time s", "M motions/s", "M states/s", "M useful/s", "target"],
        rows,
    ))
    emit("   states checked = stats.motion_states_checked (counts bucket padding; early exit skips the rest);")
    emit("   M states/s = states checked / time (the target's measure); pad factor = padded bucket slots /")
    emit("   interior states; M useful/s = interior states of the motions found valid / time.")
    emit()


def section_growth(args, results: dict) -> None:
    world = generate_world("narrow2d", args.build_seeds[0])
    rows, ns, ts = [], [], []
    for n in args.growth_n:
        k = args.repeats if n <= 20_000 else max(2, args.repeats // 2)
        t, prm = best_of(lambda: cprm_build(world, n), k)
        rm = prm.roadmap_
        ns.append(n)
        ts.append(t)
        rows.append([n, f"{prm.build_.radius:.5f}", rm.n_edges, f"{rm.n_edges / n:.1f}", k, f"{t:.4f}",
                     f"{t / rm.n_edges * 1e9:.0f}"])
        results["growth"]["points"].append({"n": n, "radius": prm.build_.radius, "edges": rm.n_edges, "time_s": t})
    a, c = np.polyfit(np.log(ns), np.log(ts), 1)
    # n log n is what PRM*'s r_n implies (edges per node ~ log n); show its local exponent too.
    nlogn = np.polyfit(np.log(ns), np.log(np.array(ns) * np.log(ns)), 1)[0]
    results["growth"].update({"exponent": float(a), "nlogn_exponent_same_range": float(nlogn),
                              "target_exponent": EXPONENT_TARGET})
    emit(table(
        f"3. Growth of cprm build time, narrow2d world {args.build_seeds[0]}",
        ["n", "r_n", "edges", "edges/node", "best of", "build s", "ns/edge"],
        rows,
    ))
    emit(f"   least-squares fit log t = a log n + c: a = {a:.3f} (target a <= {EXPONENT_TARGET}: "
         f"{'ok' if a <= EXPONENT_TARGET else 'MISS'}); pure n log n over the same n gives a = {nlogn:.3f}")
    emit()


# ----------------------------------------------------------------------------- OMPL
def section_ompl(args, results: dict) -> None:
    try:
        import ompl  # noqa: F401
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except Exception as exc:  # pragma: no cover - depends on the environment
        emit(f"4. OMPL comparison skipped: import ompl failed ({exc!r})")
        results["ompl"] = {"skipped": repr(exc)}
        return
    ou.setLogLevel(ou.LOG_ERROR)
    seeded = "not seeded"
    try:
        ou.RNG.setSeed(args.ompl_seed)
        seeded = f"RNG.setSeed({args.ompl_seed})"
    except Exception as exc:  # pragma: no cover
        seeded = f"seed failed: {exc!r}"
    res = make_checker(generate_world("narrow2d", 0)).resolution

    def solve_ompl(world: BoxWorld, budget: float, validity: str) -> dict:
        checker = make_checker(world)
        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        bounds.setLow(0.0)
        bounds.setHigh(1.0)
        space.setBounds(bounds)
        space.setLongestValidSegmentFraction(res / space.getMaximumExtent())
        ss = og.SimpleSetup(space)
        calls = [0]
        if validity == "cprm":  # cprm's scalar per-state path
            def valid(s) -> bool:
                calls[0] += 1
                return checker.is_valid((s[0], s[1]))
        else:  # cprm's batched API fed one state at a time (what a naive adapter does)
            buf = np.empty((1, 2))

            def valid(s) -> bool:
                calls[0] += 1
                buf[0, 0] = s[0]
                buf[0, 1] = s[1]
                return bool(checker.check_states(buf)[0])

        ss.setStateValidityChecker(valid)
        q = world.queries[0]
        start, goal = space.allocState(), space.allocState()
        start[0], start[1] = float(q.start[0]), float(q.start[1])
        goal[0], goal[1] = float(q.goal[0]), float(q.goal[1])
        ss.setStartAndGoalStates(start, goal)
        si = ss.getSpaceInformation()
        # PRMstar keeps improving until the budget runs out unless the objective is
        # satisfied: an infinite cost threshold makes it stop at its first solution.
        obj = ob.PathLengthOptimizationObjective(si)
        obj.setCostThreshold(obj.infiniteCost())
        ss.setOptimizationObjective(obj)
        planner = og.PRMstar(si)
        ss.setPlanner(planner)
        ss.setup()
        t0 = time.perf_counter()
        status = ss.solve(ob.timedPlannerTerminationCondition(budget))
        t = time.perf_counter() - t0
        ok = status.getStatus() == ob.PlannerStatus.EXACT_SOLUTION
        path_ok = None
        if ok:
            path = ss.getSolutionPath()
            pts = np.array([[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())])
            path_ok = bool(make_checker(world).check_motions(pts[:-1], pts[1:]).all())
        return {"time_s": t, "success": bool(ok), "path_valid": path_ok, "validity_calls": calls[0],
                "milestones": planner.milestoneCount(), "edges": planner.edgeCount()}

    def solve_cprm(world: BoxWorld, n: int) -> dict:
        checker = make_checker(world)
        q = world.queries[0]
        t0 = time.perf_counter()
        try:
            r = UniformPRM(checker, PRMConfig(n=n, seed=world.seed or 0)).plan(q.start, q.goal)
        except Exception as exc:  # e.g. a query state cprm rejects
            return {"time_s": time.perf_counter() - t0, "success": False, "path_valid": None, "error": repr(exc)}
        t = time.perf_counter() - t0
        path_ok = bool(checker.check_motions(r.path[:-1], r.path[1:]).all()) if r.success else None
        return {"time_s": t, "success": bool(r.success), "path_valid": path_ok}

    planners: list[tuple[str, Callable[[BoxWorld], dict]]] = []
    for budget in args.ompl_budgets:
        planners.append((f"OMPL PRMstar, cprm is_valid, budget {budget:g} s",
                         lambda w, b=budget: solve_ompl(w, b, "cprm")))
    if args.ompl_control:
        b0 = min(args.ompl_budgets)
        planners.append((f"OMPL PRMstar, cprm check_states on 1 state, budget {b0:g} s",
                         lambda w, b=b0: solve_ompl(w, b, "batch-of-one")))
    for n in args.cprm_n:
        planners.append((f"cprm UniformPRM n={n} (build + query)", lambda w, n=n: solve_cprm(w, n)))

    worlds = [generate_world("narrow2d", s) for s in args.ompl_seeds]
    rows, out = [], []
    for name, fn in planners:
        runs = [fn(w) for w in worlds]
        succ = [r for r in runs if r["success"]]
        times = np.array([r["time_s"] for r in runs])
        st = np.array([r["time_s"] for r in succ])
        med_solved = float(np.median(st)) if succ else float("nan")
        bad_paths = sum(1 for r in succ if not r["path_valid"])
        calls = [r["validity_calls"] for r in runs if "validity_calls" in r]
        rows.append([name, f"{len(succ)}/{len(runs)}", f"{np.median(times):.3f}", f"{med_solved:.3f}" if succ else "-",
                     f"{times.max():.3f}", bad_paths,
                     f"{np.sum(calls) / times.sum() / 1e3:.0f}" if calls else "-"])
        out.append({"planner": name, "runs": [dict(r, world_seed=w.seed) for r, w in zip(runs, worlds)],
                    "success_rate": len(succ) / len(runs), "median_time_s": float(np.median(times)),
                    "median_time_success_s": med_solved if succ else None})
    results["ompl"] = {"seeded": seeded, "worlds": list(args.ompl_seeds), "planners": out}
    emit(table(
        f"4. OMPL PRMstar vs cprm UniformPRM, narrow2d worlds {args.ompl_seeds[0]}..{args.ompl_seeds[-1]} "
        f"default query, resolution {res} (one run per world; OMPL {seeded})",
        ["planner", "success", "median s", "median s (solved)", "max s", "invalid paths", "k checks/s"],
        rows,
    ))
    emit("   OMPL stops at its first exact solution (infinite cost threshold) or at the budget; its time is")
    emit("   ss.solve() wall time. cprm's time is plan() end to end (sample, connect, query, Dijkstra).")
    emit(f"   Every planner uses cprm's default state validity (sweep {sweep_modes()[0]}, margin "
         f"{checker_margin(make_checker(worlds[0])):g}); OMPL checks motions")
    emit("   with its DiscreteMotionValidator at the same step. Solution paths are re-checked with cprm's")
    emit("   check_motions at the same resolution. k checks/s = validity callbacks per second of solve time.")
    emit()


# ------------------------------------------------------------------------- profile
def section_profile(args) -> None:
    import cProfile
    import pstats

    world = generate_world("narrow2d", args.build_seeds[0])
    cprm_build(world, args.n)  # warm
    pr = cProfile.Profile()
    pr.enable()
    cprm_build(world, args.n)
    pr.disable()
    emit(f"cProfile of one cprm build, n = {args.n} (tottime, top 15):")
    pstats.Stats(pr, stream=sys.stdout).sort_stats("tottime").print_stats(15)

    # Phase breakdown of the same build, timed by hand (best of k each).
    from cprm.neighbors import NeighborIndex

    k = args.repeats
    prm = cprm_build(world, args.n)
    ch, nodes, r = prm.checker, prm.roadmap_.nodes, prm.build_.radius
    phases = []
    t, _ = best_of(lambda: UniformPRM(ch, PRMConfig(n=args.n)).build(), k)
    phases.append(["whole build", f"{t:.4f}"])
    from cprm.samplers import UniformSampler
    t, _ = best_of(lambda: UniformSampler(ch).sample(args.n, np.random.default_rng(0)), k)
    phases.append(["sample (UniformSampler)", f"{t:.4f}"])
    t, idx = best_of(lambda: NeighborIndex(ch.space, nodes), k)
    phases.append(["KD-tree build", f"{t:.4f}"])
    t, (i, j) = best_of(lambda: idx.pairs_within(r), k)
    phases.append([f"pairs_within(r) -> {len(i)} pairs", f"{t:.4f}"])
    a, b = nodes[i], nodes[j]
    t, _ = best_of(lambda: (nodes.take(i, axis=0), nodes.take(j, axis=0)), k)
    phases.append(["gather endpoints", f"{t:.4f}"])
    t, _ = best_of(lambda: ch.check_motions(a, b, endpoints_valid=True), k)
    phases.append(["check_motions", f"{t:.4f}"])
    t, _ = best_of(lambda: segments(ch, a, b), k)
    phases.append(["  in it: segment counts (distance, ceil)", f"{t:.4f}"])
    pts = a + 0.5 * (b - a)
    reps = max(1, int(round(ch.stats.motion_states_checked / max(ch.stats.motions_checked, 1))))
    flat = np.repeat(pts, reps, axis=0)
    t, _ = best_of(lambda: ch._valid(flat), k)
    phases.append([f"  in it: ~ _valid on {len(flat)} states (as many as it checks)", f"{t:.4f}"])
    t, _ = best_of(lambda: ch.space.distance(a, b), k)
    phases.append(["edge weights (distance)", f"{t:.4f}"])
    emit(table(f"cprm build phases, n = {args.n} (best of {k})", ["phase", "s"], phases))


# ---------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a short run (well under a minute)")
    ap.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    ap.add_argument("--repeats", type=int, help="best-of-k repeats (default 5, quick 2)")
    ap.add_argument("--n", type=int, default=20_000, help="roadmap samples for sections 1-2")
    ap.add_argument("--sections", default="1234", help="which sections to run, e.g. 13")
    ap.add_argument("--profile", action="store_true", help="print a cProfile of one cprm build")
    ap.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    ap.add_argument("--no-ompl-control", dest="ompl_control", action="store_false",
                    help="skip the OMPL run that feeds check_states one state at a time")
    ap.add_argument("--ompl-seed", type=int, default=1)
    args = ap.parse_args(argv)

    if args.quick:
        args.repeats = args.repeats or 2
        args.build_seeds = [0]
        args.long_motions = 50_000
        args.growth_n = [1_000, 2_000, 5_000, 10_000, 20_000]
        args.ompl_seeds = list(range(3))
        args.ompl_budgets = [1.0]
        args.cprm_n = [2_000, 5_000]
    else:
        args.repeats = args.repeats or 5
        args.build_seeds = [0, 1, 2]
        args.long_motions = 200_000
        args.growth_n = [1_000, 2_000, 5_000, 10_000, 20_000, 50_000, 100_000]
        args.ompl_seeds = list(range(10))
        args.ompl_budgets = [1.0, 5.0]
        args.cprm_n = [2_000, 5_000]

    pinned = "not pinned" if args.no_pin else pin_one_cpu()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"
    import scipy

    emit(f"cprm roadmap benchmarks ({'quick' if args.quick else 'full'} run): python {platform.python_version()}, "
         f"numpy {np.__version__}, scipy {scipy.__version__}, {platform.processor() or platform.machine()}, "
         f"{pinned}, OMP/OPENBLAS/MKL threads = 1, {os.cpu_count()} CPUs, load average {load}")
    emit()
    results: dict[str, Any] = {"quick": args.quick, "repeats": args.repeats, "pinned": pinned, "load_start": load,
                               "build": [], "rate": [], "growth": {"points": []}}
    t0 = time.perf_counter()
    if "1" in args.sections:
        section_build(args, results)
    if "2" in args.sections:
        section_rate(args, results)
    if "3" in args.sections:
        section_growth(args, results)
    if "4" in args.sections:
        section_ompl(args, results)
    if args.profile:
        section_profile(args)
    results["total_s"] = time.perf_counter() - t0
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"
    results["load_end"] = load
    emit(f"total benchmark time {results['total_s']:.1f} s (load average at the end {load})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)
        emit(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
