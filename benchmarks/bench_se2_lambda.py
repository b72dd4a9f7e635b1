"""How many critical states the SE(2) compact model should draw: λ on tuning problems.

Critical PRM draws round(λ·log n) critical states. In SE(2) one state rarely bridges a
passage on its own (the L must turn while it crosses), so a larger λ may pay for its
extra global links. This sweeps λ and n for ``critical`` and ``critical-local`` with
the compact model and its field selection, on held-out problems of **bench seed 2**:
their worlds come from another seed stream than the benchmark's (seed 0), so choosing
λ here does not tune on the 50 benchmark problems.

For each (method, λ, n) it prints the success rate, the mean computation time (the
planner's own ``total``, one thread), passage coverage and bridging, as ``cprm bench``
measures them. Uniform PRM runs beside them on the same problems, as the reference
for the times.

``--refines`` compares rounds of the field selection's clearance refinement
(:func:`cprm.planners.selection.refine_by_clearance`) at each λ.

Run: .venv/bin/python benchmarks/bench_se2_lambda.py [--problems 12] [--repeats 1] [--lams 5,10,15,20] [--refines 0,1]
[--methods ...]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import harness
from cprm.bench.runner import method_config, one_thread, run_roadmap, run_seed
from cprm.collision import CollisionChecker
from cprm.planners.registry import METHODS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=int, default=12)
    ap.add_argument("--seed", type=int, default=2, help="bench seed of the tuning problems (the benchmark uses 0)")
    ap.add_argument("--lams", default="5,10,15,20")
    ap.add_argument("--sizes", default="1000,2000,3000,4000")
    ap.add_argument("--uniform", default="4000,8000,12000,16000")
    ap.add_argument("--model", default="voronoi2d-se2-compact")
    ap.add_argument("--methods", default="uniform,critical,critical-local")
    ap.add_argument("--repeats", type=int, default=1, help="runs per problem and point, each with its own seed")
    ap.add_argument("--refines", default=None,
                    help="rounds of clearance refinement of the field selection to compare (default: the model's)")
    args = ap.parse_args()
    preset, model, problems = harness.se2_tuning_problems(args.problems, args.seed, args.model)
    checkers = [CollisionChecker.for_robot(p.world, preset.robot) for p in problems]
    methods = args.methods.split(",")
    field = model.preset.planner.field
    refines = [int(v) for v in args.refines.split(",")] if args.refines else [field.refine]
    plan: list[tuple[str, float | None, int | None, list[int]]] = []
    if "uniform" in methods:
        plan.append(("uniform", None, None, [int(v) for v in args.uniform.split(",")]))
    for method in [m for m in ("critical", "critical-local") if m in methods]:
        plan += [(method, float(lam), refine, [int(v) for v in args.sizes.split(",")])
                 for lam in args.lams.split(",") for refine in refines]
    rows = []
    with one_thread():
        for method, lam, refine, sizes in plan:
            overrides = dict(preset.configs.get(method, {}))
            if lam is not None:
                overrides["lam"] = lam
                overrides["field"] = dataclasses.replace(field, refine=refine)
            mi = METHODS.index(method)
            used = model if lam is not None else None
            run_roadmap(method, checkers[0], problems[0], method_config(method, sizes[0], 0, overrides), used)  # warm-up
            for pi, n in enumerate(sizes):
                outs = [run_roadmap(method, c, p, method_config(method, n, run_seed(args.seed, k, pi, mi, r), overrides),
                                    used)
                        for r in range(args.repeats) for k, (p, c) in enumerate(zip(problems, checkers))]
                cover = [o.coverage for o in outs if o.coverage is not None]
                rows.append([method, "-" if lam is None else f"{lam:g}", "-" if refine is None else refine, n,
                             f"{np.mean([o.success for o in outs]):.0%}", f"{np.mean([o.time_s for o in outs]):.2f}",
                             f"{np.mean(cover):.2f}" if cover else "-", f"{np.mean([o.bridging for o in outs]):.2f}"])
                print("  ".join(str(c) for c in rows[-1]), flush=True)
    print(harness.table(f"λ on {args.problems} tuning problems (bench seed {args.seed}), {args.repeats} run(s) each, "
                        f"model {args.model}",
                        ["method", "λ", "refine", "n", "success", "mean s", "coverage", "bridging"], rows))


if __name__ == "__main__":
    main()
