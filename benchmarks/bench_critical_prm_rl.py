"""Critical PRM-RL against uniform PRM-RL, the SL ablation and critical-local on a held-out
office floor (the paper's Sec. V-C); see :mod:`cprm.bench.floors` for what is measured.

Writes benchmarks/results/critical-prm-rl.{txt,json,png}.

Run: .venv/bin/python benchmarks/bench_critical_prm_rl.py [--ns 100,200,300,400] [--workers 2]
         [--uniform-ns 600,800,1200] [--methods prm-rl-range --range-ns 500] [--resume]
         [--reuse benchmarks/results/prm-rl-seeds.json] [--model office-prmrl] [--lam 10]
         [--separation 1.5] [--bootstrap 2000]

A report made with another --model, --lam or --separation still lends its uniform runs
(--reuse).
"""

from __future__ import annotations

import argparse

from cprm.bench.floors import FloorBenchConfig, integers, rates, run_floor_bench, run_script


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--floor-seed", type=int, default=2000)
    parser.add_argument("--floor-size", type=float, default=FloorBenchConfig.floor_size,
                        help="The office floor's side in metres (the training floors are 20-25 m).")
    parser.add_argument("--problems", type=int, default=50)
    parser.add_argument("--min-distance", type=float, default=8.0)
    parser.add_argument("--ns", type=integers, default=FloorBenchConfig.ns)
    parser.add_argument("--seeds", type=integers, default=FloorBenchConfig.seeds)
    parser.add_argument("--methods", default=",".join(FloorBenchConfig.methods),
                        help="Of prm-rl, prm-rl-range, critical-prm-rl, critical-prm-rl-sl, critical-local-prm-rl.")
    parser.add_argument("--policy", default="office-ppo")
    parser.add_argument("--model", default="office-prmrl-compact")
    parser.add_argument("--sl-model", default="office-prmrl-sl")
    parser.add_argument("--lam", type=float, default=None, help="λ of the learned methods (default: each model's).")
    parser.add_argument("--separation", type=float, default=FloorBenchConfig().separation,
                        help="Metres between the learned methods' critical states (0: the paper's plain draw).")
    parser.add_argument("--executions", type=int, default=5)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--uniform-ns", type=integers, default=(), help="Extra budgets for prm-rl only, e.g. 600,800,1200.")
    parser.add_argument("--range-ns", type=integers, default=(), help="Extra budgets for prm-rl-range only.")
    parser.add_argument("--bootstrap", type=int, default=FloorBenchConfig.bootstrap,
                        help="Bootstrap resamples behind the intervals of the time ratios (0: none).")
    parser.add_argument("--levels", type=rates, default=FloorBenchConfig.levels,
                        help="Success rates to report each method's time to, e.g. 0.3,0.4,0.5.")
    parser.add_argument("--interval-levels", type=rates, default=FloorBenchConfig.interval_levels,
                        help="Success rates whose time ratios get bootstrap intervals.")
    parser.add_argument("--resume", action="store_true", help="Reuse the runs of the report already at --out.")
    parser.add_argument("--reuse", default="", help="Comma-separated other reports (.json) whose matching runs count.")
    parser.add_argument("--out", default="benchmarks/results/critical-prm-rl")
    run_script(parser, bench)


def bench(a: argparse.Namespace) -> None:
    cfg = FloorBenchConfig(floor_seed=a.floor_seed, floor_size=a.floor_size, problems=a.problems,
                           min_distance=a.min_distance, ns=a.ns, seeds=a.seeds, methods=tuple(a.methods.split(",")),
                           policy=a.policy, model=a.model, sl_model=a.sl_model, executions=a.executions,
                           workers=a.workers, uniform_ns=a.uniform_ns, range_ns=a.range_ns, lam=a.lam,
                           separation=a.separation, bootstrap=a.bootstrap, levels=a.levels,
                           interval_levels=a.interval_levels)
    print(run_floor_bench(cfg, a.out, resume=a.resume, reuse=tuple(p for p in a.reuse.split(",") if p)))


if __name__ == "__main__":
    main()
