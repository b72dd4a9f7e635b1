"""The physical-experiment analogue (the paper's robot experiment): Critical PRM-RL with
the office-prmrl-physical-compact model (an 8 m image, two training floors) against
uniform PRM-RL on a real SLAM map never trained on, tb3_office_raw.

Two parts:

1. success and cost against computation time over ``--problems`` problems, as
   bench_critical_prm_rl.py measures them (see :mod:`cprm.bench.floors`; paths
   executed 5 times each; ``--resume`` reuses matching runs);
2. the paper's execution comparison: the same ``--pairs`` long-range problems planned on
   one uniform and one critical roadmap, each path executed ``--executions`` times (see
   :mod:`cprm.bench.execution`).

Writes benchmarks/results/physical-analogue.{txt,json,png} and
benchmarks/results/physical-analogue-execution.{txt,json,png}.

Run: .venv/bin/python benchmarks/bench_physical_analogue.py [--ns 100,200,300] [--seeds 0,1,2] [--workers 2]
         [--uniform-ns 400,600] [--uniform-n 400 --critical-n 200] [--resume] [--reuse other.json]
         [--model office-prmrl-physical] [--policy office-ppo-geodesic-near] [--separation 0]
"""

from __future__ import annotations

import argparse

from cprm.bench.execution import ExecutionComparisonConfig, run_execution_comparison
from cprm.bench.floors import FloorBenchConfig, integers, rates, run_floor_bench, run_script


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="tb3_office_raw")
    parser.add_argument("--model", default="office-prmrl-physical-compact")
    parser.add_argument("--policy", default=FloorBenchConfig.policy, help="The shipped policy every method plans with.")
    parser.add_argument("--problems", type=int, default=50)
    parser.add_argument("--min-distance", type=float, default=6.0)
    parser.add_argument("--methods", default="prm-rl,prm-rl-range,critical-prm-rl")
    parser.add_argument("--ns", type=integers, default=(100, 200, 300))
    parser.add_argument("--seeds", type=integers, default=(0,),
                        help="Roadmap seeds: one roadmap per method, budget and seed.")
    parser.add_argument("--uniform-ns", type=integers, default=(400, 600), help="Extra budgets for prm-rl only.")
    parser.add_argument("--range-ns", type=integers, default=(), help="Extra budgets for prm-rl-range only.")
    parser.add_argument("--separation", type=float, default=FloorBenchConfig().separation,
                        help="Metres between critical states (0: the paper's plain draw).")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--levels", type=rates, default=FloorBenchConfig.levels,
                        help="Success rates to report each method's time to, e.g. 0.3,0.4,0.5.")
    parser.add_argument("--interval-levels", type=rates, default=FloorBenchConfig.interval_levels,
                        help="Success rates whose time ratios get bootstrap intervals.")
    parser.add_argument("--resume", action="store_true", help="Reuse the runs of the report already at --out.")
    parser.add_argument("--reuse", default="", help="Comma-separated other reports (.json) whose matching runs count "
                        "(a report made with another --model lends its uniform runs).")
    parser.add_argument("--uniform", default="prm-rl", help="The execution comparison's uniform rule (or prm-rl-range).")
    parser.add_argument("--uniform-n", type=int, default=200, help="The execution comparison's uniform roadmap.")
    parser.add_argument("--critical-n", type=int, default=200, help="The execution comparison's critical roadmap.")
    parser.add_argument("--pairs", type=int, default=6)
    parser.add_argument("--executions", type=int, default=20)
    parser.add_argument("--skip-curves", action="store_true", help="Run only the execution comparison.")
    parser.add_argument("--skip-execution", action="store_true", help="Run only the curves.")
    parser.add_argument("--out", default="benchmarks/results/physical-analogue")
    run_script(parser, bench)


def bench(a: argparse.Namespace) -> None:
    if not a.skip_curves:
        cfg = FloorBenchConfig(problems=a.problems, min_distance=a.min_distance, ns=a.ns, seeds=a.seeds,
                               methods=tuple(a.methods.split(",")), model=a.model, policy=a.policy, executions=5,
                               workers=a.workers,
                               uniform_ns=a.uniform_ns, range_ns=a.range_ns, map=a.map, separation=a.separation,
                               levels=a.levels, interval_levels=a.interval_levels)
        print(run_floor_bench(cfg, a.out, resume=a.resume, reuse=tuple(p for p in a.reuse.split(",") if p)))
    if not a.skip_execution:  # always run afresh (one build of each roadmap)
        comparison = ExecutionComparisonConfig(map=a.map, uniform=a.uniform, uniform_n=a.uniform_n,
                                               critical_n=a.critical_n, pairs=a.pairs, min_distance=a.min_distance,
                                               executions=a.executions, model=a.model, policy=a.policy,
                                               separation=a.separation)
        print(run_execution_comparison(comparison, f"{a.out}-execution"))


if __name__ == "__main__":
    main()
