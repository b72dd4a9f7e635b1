"""How hard the narrow3d-rod holes are for uniform PRM: success and build time against
the hole side, at a few budgets, on the same seeded worlds.

The rod (0.22 long, radius 0.015) passes a hole only turned towards the x axis, so the
fraction of SE(3) that threads a hole shrinks fast with the hole: the measurement
behind the family's default hole (0.14) and the training range (0.14-0.22). Each row
plans the stored query of ``--worlds`` narrow3d-rod worlds (seeds 0..) with a uniform
PRM of n rods, start and goal linked globally, as the benchmark does.

Run: .venv/bin/python benchmarks/bench_rod_holes.py [--gaps 0.10,0.12,0.14,0.16] [--n 1000,2000] [--worlds 8]
"""

from __future__ import annotations

import argparse
import time

import harness
from cprm.collision import CollisionChecker
from cprm.planners.base import PRMConfig
from cprm.planners.registry import make
from cprm.worlds import generate_world


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gaps", default="0.10,0.12,0.14,0.16")
    parser.add_argument("--n", default="1000,2000")
    parser.add_argument("--worlds", type=int, default=8)
    args = parser.parse_args()
    harness.emit(f"load average {harness.loadavg()}")
    harness.emit(f"{'hole':>6} {'n':>6} {'solved':>8} {'build+query s':>14}")
    for gap in (float(g) for g in args.gaps.split(",")):
        for n in (int(v) for v in args.n.split(",")):
            solved, seconds = 0, 0.0
            for seed in range(args.worlds):
                world = generate_world("narrow3d-rod", seed, {"gap": gap})
                checker = CollisionChecker.for_robot(world, "rod")
                q = world.queries[0]
                t0 = time.perf_counter()
                result = make("uniform", checker, PRMConfig(n=n, seed=seed, query_connection="global")).plan(q.start, q.goal)
                seconds += time.perf_counter() - t0
                solved += bool(result.success)
            harness.emit(f"{gap:>6.3f} {n:>6d} {solved:>4d}/{args.worlds:<3d} {seconds / args.worlds:>14.2f}")


if __name__ == "__main__":
    main()
