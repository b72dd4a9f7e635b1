"""Shared helpers of the benchmark scripts: one-core timing and plain-text tables.

Import this before numpy: it sets the BLAS/OpenMP thread counts to 1, so timings
measure one core.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"


def best_of(fn: Callable[[], Any], k: int) -> tuple[float, Any]:
    """Best wall time of ``k`` calls of ``fn`` and the result of that fastest call."""
    best, out = math.inf, None
    for _ in range(k):
        t0 = time.perf_counter()
        res = fn()
        t = time.perf_counter() - t0
        if t < best:
            best, out = t, res
    return best, out


def table(title: str, header: list[str], rows: list[list[Any]]) -> str:
    """A plain-text table, right-aligned columns."""
    cells = [[str(h) for h in header]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    line = "  ".join("-" * w for w in widths)
    out = [title, line, "  ".join(h.rjust(w) for h, w in zip(cells[0], widths)), line]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells[1:]]
    out.append(line)
    return "\n".join(out)


def emit(text: str = "") -> None:
    print(text, flush=True)


def pin_one_cpu() -> str:
    """Pin this process to its last allowed CPU; returns a line for the report."""
    if not hasattr(os, "sched_setaffinity"):
        return "not pinned (no sched_setaffinity)"
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[-1]})
    return f"pinned to CPU {cpus[-1]} (of {len(cpus)} available)"


def loadavg() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"


def ok(flag: bool) -> str:
    return "ok" if flag else "MISS"


def se2_tuning_problems(count: int, seed: int, model_name: str | None = None) -> tuple[Any, Any, list[Any]]:
    """The ``voronoi2d-se2`` bench preset, a model (by default the one its ``critical``
    uses) and ``count`` of its held-out problems under bench ``seed`` (the SE(2)
    scripts use seeds apart from the benchmark's 0), skipping the model's training
    worlds."""
    from cprm.bench.preset import load_bench_preset
    from cprm.bench.problems import held_out_problems, training_world_seeds
    from cprm.learning.model import load_model

    preset = load_bench_preset("voronoi2d-se2")
    model = load_model(model_name or preset.models["critical"])
    problems = held_out_problems(preset.family, count, seed, preset.params, training_world_seeds([model]),
                                 preset.robot)
    return preset, model, problems
