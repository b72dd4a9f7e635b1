"""SE(2) roadmap builds with motions stepped by clearance against fixed steps.

The same runs as the ``voronoi2d-se2`` benchmark's (its configs, run seeds of its
shape) on held-out problems of bench seed 2, apart from the benchmark's: uniform at
n = 16,000 and critical at n = 3000, each built with the default checker (motions
among walls stepped by the clearance field) and with ``CollisionConfig(trace=False)``
(fixed steps of the resolution). Prints per-phase means, successes and the ratio of
the mean times; both checkers give every method the same guarantee.

Run: .venv/bin/python benchmarks/bench_se2_trace.py [--problems 5]
"""

from __future__ import annotations

import argparse

import harness
from cprm.bench.runner import method_config, one_thread, run_roadmap, run_seed
from cprm.collision import CollisionChecker, CollisionConfig

PHASES = ("prepare", "sample", "predict", "connect", "query")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=int, default=5)
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    preset, model, problems = harness.se2_tuning_problems(args.problems, args.seed)
    rows = []
    with one_thread():
        for mi, (method, n) in enumerate((("uniform", 16000), ("critical", 3000))):
            learned = model if method == "critical" else None
            overrides = preset.configs.get(method, {})
            warm = CollisionChecker.for_robot(problems[0].world, preset.robot)
            run_roadmap(method, warm, problems[0], method_config(method, 500, 0, overrides), learned)  # JIT
            means = []
            for trace in (True, False):
                total, wins, phases = 0.0, 0, dict.fromkeys(PHASES, 0.0)
                for k, problem in enumerate(problems):
                    checker = CollisionChecker.for_robot(problem.world, preset.robot, CollisionConfig(trace=trace))
                    cfg = method_config(method, n, run_seed(args.seed, k, 0, mi), overrides)
                    o = run_roadmap(method, checker, problem, cfg, learned)
                    total += o.time_s
                    wins += o.success
                    for p in PHASES:
                        phases[p] += o.timings.get(p, 0.0)
                count = len(problems)
                means.append(total / count)
                rows.append([method, n, "clearance" if trace else "fixed", f"{wins}/{count}",
                             f"{total / count:.2f}", *(f"{phases[p] / count:.3f}" for p in PHASES)])
            rows[-1].append(f"{means[1] / means[0]:.2f}")
            rows[-2].append("")
    print(harness.table(f"SE(2) builds, motions stepped by clearance or by fixed steps (bench seed {args.seed}, "
                        f"{args.problems} problems; means per problem in s)",
                        ["method", "n", "steps", "solved", "total", *PHASES, "fixed/clearance"], rows))


if __name__ == "__main__":
    main()
