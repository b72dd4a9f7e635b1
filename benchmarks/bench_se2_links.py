"""Where the time of Critical PRM's global links goes in SE(2).

Builds ``critical`` with the compact SE(2) model on held-out problems (bench seed 2,
apart from the benchmark's) and re-checks the links from its critical states to every
other state, split by what decides them:

* the share rejected by the exact segment tests before any pose is placed
  (:meth:`cprm.collision.CollisionChecker.surely_collide`: the segment the L's
  reference point sweeps, then chords of its arm tips' paths), and its time; and the
  share the reference segment alone rejects, and its time
  (:meth:`cprm.worlds.walls.WallWorld.segments_near`);
* the rest, checked pose by pose: how many are free, and the time and poses spent on
  all of them and on the free ones alone (a free motion is checked along its whole
  length), stepped by clearance (the default) and by fixed steps of the resolution
  (``CollisionConfig(trace=False)``), with the ratio of the two times.

Run: .venv/bin/python benchmarks/bench_se2_links.py [--n 3000] [--problems 3]
"""

from __future__ import annotations

import argparse
import time

import harness
from cprm.bench.runner import method_config, one_thread
from cprm.collision import CollisionChecker, CollisionConfig
from cprm.planners.registry import make


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=3000)
    ap.add_argument("--problems", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    preset, model, problems = harness.se2_tuning_problems(args.problems, args.seed)
    rows = []
    with one_thread():
        for k, problem in enumerate(problems):
            checker = CollisionChecker.for_robot(problem.world, preset.robot)
            planner = make("critical", checker, method_config("critical", args.n, k, {}), model)
            roadmap = planner.plan(problem.start, problem.goal).roadmap
            c = len(planner.critical_)
            i, j = planner._critical_pairs(roadmap, c)  # the links the build checked
            a, b = roadmap.nodes[i], roadmap.nodes[j]
            lengths = checker.space.distance(a, b)
            t0 = time.perf_counter()
            hit = checker.surely_collide(a, b, lengths)
            t_segment = time.perf_counter() - t0
            problem.world.segments_near(a[:1, :2], b[:1, :2], checker.reference_disc)  # compiled before timing
            t0 = time.perf_counter()
            reference = problem.world.segments_near(a[:, :2], b[:, :2], checker.reference_disc)
            t_reference = time.perf_counter() - t0
            a, b = a[~hit], b[~hit]
            fixed = CollisionChecker.for_robot(problem.world, preset.robot, CollisionConfig(trace=False))
            row: list[object] = [k, c, len(i), f"{reference.mean():.0%}", f"{t_reference:.3f}", f"{hit.mean():.0%}",
                                 f"{t_segment:.3f}", len(a)]
            times = []
            for check in (checker, fixed):
                check.prepare()
                check.stats.reset()
                t0 = time.perf_counter()
                free = check.check_motions(a, b, endpoints_valid=True)
                t_rest = time.perf_counter() - t0
                poses_rest = check.stats.motion_states_checked
                check.stats.reset()
                t0 = time.perf_counter()
                check.check_motions(a[free], b[free], endpoints_valid=True)
                t_free = time.perf_counter() - t0
                times.append(t_rest)
                row += [int(free.sum()), f"{t_rest:.2f}", poses_rest, f"{t_free:.2f}", check.stats.motion_states_checked]
            rows.append([*row, f"{times[1] / times[0]:.1f}"])
    columns = ["free", "left s", "left poses", "free s", "free poses"]
    print(harness.table(f"global links of critical at n = {args.n}, bench seed {args.seed} "
                        f"(stepped by clearance | fixed steps)",
                        ["problem", "critical", "links", "segment-rejected", "segment s", "pretest-rejected", "pretest s",
                         "left",
                         *columns,
                         *(f"{c} (fixed)" for c in columns), "fixed/traced"], rows))


if __name__ == "__main__":
    main()
