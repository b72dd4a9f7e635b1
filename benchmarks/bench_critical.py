"""Critical PRM's costs, against the targets of the speed issue, measured in one run.

1. Prediction per state, features included, one thread: 10^4 uniform states in one
   world (target <= 1 µs per state in 2D, <= 5 µs in 3D), for the compact default and
   the paper's network; and the field selection's one call over the model's grid.
2. The global links at n = 1000: k·n motions from the critical states to all states,
   checked exactly (target <= 5 ms), beside the same motions through the fixed-step
   conservative sweep.
3. A whole Critical PRM build at n = 20 in 2D (world preparation, selection, sampling,
   connection; target <= 2 ms; n = 50 in 3D, where λ = 10 needs n > 10·ln n) and at
   n = 1000 against a uniform PRM build at n = 1000 in the same run (target <= 2x).

Each figure is the median of repeated runs on held-out worlds (benchmark seed 0).
Run: .venv/bin/python benchmarks/bench_critical.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

import harness  # noqa: F401  (one BLAS thread; import before numpy)
from cprm.bench.problems import held_out_problems
from cprm.collision import CollisionChecker, CollisionConfig
from cprm.learning.features import distinct_cell_patches
from cprm.learning.model import load_model
from cprm.planners import CriticalConfig, PRMConfig, make
from cprm.planners.selection import cell_centres
from cprm.samplers import UniformSampler
from harness import emit, loadavg, ok, table


def median_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def prediction(repeats: int) -> list[list[str]]:
    rows = []
    for name, family, target_us in (("narrow2d-local", "narrow2d", 1.0), ("narrow2d-local-paper", "narrow2d", 1.0),
                                    ("narrow3d-local", "narrow3d", 5.0), ("narrow3d-local-paper", "narrow3d", 5.0)):
        model = load_model(name)
        world = held_out_problems(family, 1, 0, {}, set())[0].world
        inputs = model.condition(world)
        x = np.random.default_rng(0).random((10_000, world.dim))
        ms = median_ms(lambda: model.predict(world, x, inputs=inputs), repeats)
        checker = CollisionChecker.point_robot(world)
        stride = model.preset.planner.field.stride
        centres, index, _ = cell_centres(checker, model.spec.grid_cells, stride)
        free = checker.check_states(centres)
        cells = tuple(a[free] for a in index)
        field_ms = median_ms(lambda: model.predict_cells(world, inputs, cells, centres[free]), repeats)
        patches, inverse, _ = distinct_cell_patches(inputs, cells)
        us = 1e3 * ms / len(x)
        rows.append([name, f"{model.parameters:,}", model.runtime, f"{ms:.2f}", f"{us:.3f}", ok(us <= target_us),
                     f"{int(free.sum()):,}", f"{len(inverse):,}", f"{len(patches):,}", f"{field_ms:.2f}"])
    return rows


def global_links(repeats: int) -> list[list[str]]:
    rows = []
    for family in ("narrow2d", "narrow3d"):
        world = held_out_problems(family, 1, 0, {}, set())[0].world
        for sweep in ("exact", "conservative"):
            checker = CollisionChecker.point_robot(world, CollisionConfig(sweep=sweep))
            nodes = UniformSampler(checker).sample(1000, np.random.default_rng(0)).states
            k = round(2 * np.log(1000)) if family == "narrow2d" else round(10 * np.log(1000))
            a, b = np.repeat(nodes[:k], 1000, axis=0), np.tile(nodes, (k, 1))
            ms = median_ms(lambda: checker.check_motions(a, b, endpoints_valid=True), repeats)
            rows.append([family, sweep, f"{k} x 1000", f"{ms:.2f}", ok(ms <= 5.0) if sweep == "exact" else "-"])
    return rows


def builds(repeats: int, problems: int) -> list[list[str]]:
    rows = []
    for family, name, small_n in (("narrow2d", "narrow2d-local", 20), ("narrow3d", "narrow3d-local", 50)):
        model = load_model(name)
        probs = held_out_problems(family, problems, 0, {}, set())

        def build(method: str, n: int) -> float:
            times = []
            for rep in range(repeats):
                for k, p in enumerate(probs):
                    p.world.clear_caches()
                    checker = CollisionChecker.point_robot(p.world)
                    cfg = (CriticalConfig if method == "critical" else PRMConfig)(n=n, seed=rep * 1000 + k)
                    planner = make(method, checker, cfg, model if method == "critical" else None)
                    t0 = time.perf_counter()
                    planner.build()
                    times.append(time.perf_counter() - t0)
            return 1e3 * statistics.median(times)

        build("critical", small_n)  # warm-up (numba, lazy imports)
        small = build("critical", small_n)
        crit, uni = build("critical", 1000), build("uniform", 1000)
        rows.append([family, small_n, f"{small:.2f}", ok(small <= 2.0) if family == "narrow2d" else "-", f"{crit:.2f}",
                     f"{uni:.2f}", f"{crit / uni:.2f}", ok(crit / uni <= 2.0)])
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and problems")
    args = ap.parse_args()
    torch.set_num_threads(1)
    repeats = 5 if args.quick else 20
    emit(f"cprm Critical PRM costs: torch {torch.__version__}, 1 thread; load average {loadavg()}")
    emit(table(f"1. Prediction, features included (median of {repeats})",
               ["model", "weights", "runtime", "10^4 states ms", "µs per state", "target", "field cells",
                "non-empty", "distinct", "field call ms"], prediction(repeats)))
    emit()
    emit(table(f"2. Global links at n = 1000 (median of {repeats}; target <= 5 ms exact)",
               ["family", "sweep", "motions", "ms", "target"], global_links(repeats)))
    emit()
    emit(table(f"3. Builds (median over {3 if args.quick else 10} held-out worlds x {max(repeats // 5, 1)} seeds)",
               ["family", "small n", "critical build ms", "target <= 2", "critical n=1000 ms", "uniform n=1000 ms", "ratio",
                "target <= 2"], builds(max(repeats // 5, 1), 3 if args.quick else 10)))
    emit(f"load average at the end {loadavg()}")


if __name__ == "__main__":
    main()
