"""What choosing critical states could gain in SE(2), and how precise they must be.

An oracle finds, for every passage of a held-out voronoi2d world, a chain of L poses
that crosses it: the shortest path through a dense local roadmap (20,000 poses in a
0.32 square about the passage, all headings), shortcut greedily, so that only the
poses where the L must change course are left. That search is not timed: it is the
bound, not a planner. The chains are then used as Critical PRM's critical states
(linked to every state, as the learned ones are), with n uniform states:

* ``chains``: the chains' poses themselves;
* ``on the lattice``: each pose moved to the nearest pose of the shipped model's
  selection lattice (the positions and headings the ``field`` selection predicts at),
  free ones kept: the precision a lattice peak has;
* ``lattice, refined``: those lattice poses refined by clearance as the selection
  refines its peaks (:func:`cprm.planners.selection.refine_by_clearance`, the shipped
  preset's rounds);
* ``critical`` and ``critical, unrefined``: the shipped model's own critical states,
  with and without that refinement (the reference in this run).

Success and mean build-and-query time per method and n, on problems of bench seed 2
(apart from the benchmark's), one run each.

Run: .venv/bin/python benchmarks/bench_se2_oracle.py [--problems 20] [--n 250,500,1000,2000]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np
from scipy.sparse import csgraph

import harness
from cprm.bench.runner import method_config, one_thread
from cprm.collision import CollisionChecker
from cprm.planners.critical import OraclePRM
from cprm.planners.registry import make
from cprm.planners.selection import refine_by_clearance
from cprm.roadmap import Roadmap
from cprm.worlds.walls import WallPassage

#: The local roadmap of the oracle: poses, half-side of its square, connection radius,
#: and how far from the wall (along its normal) a pose counts as on one side.
SAMPLES, HALF, RADIUS, SIDE = 20_000, 0.16, 0.045, 0.12


def crossing_chain(checker: CollisionChecker, passage: WallPassage, rng: np.random.Generator) -> np.ndarray | None:
    """Poses of a shortest crossing of ``passage``, shortcut greedily (``None`` if the
    local roadmap finds none)."""
    along = passage.along
    normal = np.array([-along[1], along[0]])
    s, t = rng.uniform(-HALF, HALF, (2, SAMPLES))
    poses = np.column_stack([passage.centre + s[:, None] * along + t[:, None] * normal,
                             rng.uniform(-np.pi, np.pi, SAMPLES)])
    inside = np.all((poses[:, :2] > checker.world.bounds[:, 0]) & (poses[:, :2] < checker.world.bounds[:, 1]), axis=1)
    poses, t = poses[inside], t[inside]
    free = checker.check_states(poses)
    poses, t = poses[free], t[free]
    local = Roadmap(checker, poses)
    local.connect_pairs(*local.index.pairs_within(RADIUS))
    near, far = np.flatnonzero(t < -SIDE), np.flatnonzero(t > SIDE)
    if len(near) == 0 or len(far) == 0:
        return None
    dist, pred, _ = csgraph.dijkstra(local.graph, directed=True, indices=near, return_predecessors=True, min_only=True)
    end = int(far[np.argmin(dist[far])])
    if not math.isfinite(dist[end]):
        return None
    chain = [end]
    while pred[chain[-1]] >= 0:
        chain.append(int(pred[chain[-1]]))
    path = poses[chain[::-1]]
    kept, at = [0], 0
    while at < len(path) - 1:  # the farthest pose still reachable in one motion
        ahead = np.arange(len(path) - 1, at, -1)
        ok = checker.check_motions(np.repeat(path[at : at + 1], len(ahead), axis=0), path[ahead], endpoints_valid=True)
        at = int(ahead[np.argmax(ok)])
        kept.append(at)
    return path[kept]


def on_lattice(states: np.ndarray, checker: CollisionChecker, cells: int, stride: int, headings: int) -> np.ndarray:
    """Each pose moved to the nearest pose of the field selection's lattice (cell
    centres of every ``stride``-th cell, ``headings`` headings), free ones kept."""
    lo, hi = checker.world.bounds[:, 0], checker.world.bounds[:, 1]
    size = (hi - lo) / cells
    first = lo + (stride // 2 + 0.5) * size
    out = states.copy()
    top = (np.arange(stride // 2, cells, stride).size - 1)
    out[:, :2] = first + np.clip(np.rint((states[:, :2] - first) / (stride * size)), 0, top) * stride * size
    step = 2 * np.pi / headings
    out[:, 2] = -np.pi + (np.floor((states[:, 2] + np.pi) / step) % headings + 0.5) * step
    return out[checker.check_states(out)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--n", default="250,500,1000,2000")
    args = ap.parse_args()
    budgets = [int(x) for x in args.n.split(",")]
    preset, model, problems = harness.se2_tuning_problems(args.problems, args.seed)
    field = model.preset.planner.field
    cells, step = model.spec.grid_cells, 2 * np.pi / field.headings
    methods = ["chains", "on the lattice", "lattice, refined", "critical", "critical, unrefined"]
    results: dict[tuple[str, int], list[tuple[bool, float]]] = {(m, n): [] for m in methods for n in budgets}
    found = passages = states = 0
    with one_thread():
        for k, problem in enumerate(problems):
            checker = CollisionChecker.for_robot(problem.world, preset.robot)
            rng = np.random.default_rng(k)
            chains = [crossing_chain(checker, p, rng) for p in problem.world.passages]
            found += sum(c is not None for c in chains)
            passages += len(chains)
            exact = np.vstack([c for c in chains if c is not None] or [np.zeros((0, 3))])
            states += len(exact)
            lattice = on_lattice(exact, checker, cells, field.stride, field.headings)
            position_step = field.stride * (checker.world.bounds[:, 1] - checker.world.bounds[:, 0]) / cells
            refined = refine_by_clearance(checker, lattice, position_step, step, max(field.refine, 1),
                                          field.refine_candidates, np.random.default_rng(k))
            placed = {"chains": exact, "on the lattice": lattice, "lattice, refined": refined}
            for n in budgets:
                config = method_config("critical", n, k, {})
                for name in methods:
                    checker.world.clear_caches()
                    if name in placed:
                        planner = OraclePRM(checker, config, states=placed[name])
                    else:
                        overrides = {} if name == "critical" else {"field": dataclasses.replace(field, refine=0)}
                        planner = make("critical", checker, method_config("critical", n, k, overrides), model)
                    r = planner.plan(problem.start, problem.goal)
                    results[(name, n)].append((r.success, r.timings["total"]))
    rows = [[name, n, f"{np.mean([s for s, _ in results[(name, n)]]):.0%}",
             f"{np.mean([t for _, t in results[(name, n)]]):.3f}"] for name in methods for n in budgets]
    print(harness.table(f"SE(2) oracle on {args.problems} problems of bench seed {args.seed}: {found} of {passages} "
                        f"passages crossed, {states / max(len(problems), 1):.0f} chain poses a world "
                        f"(lattice: {field.stride} of {cells} cells, {field.headings} headings; "
                        f"refined: {max(field.refine, 1)} round(s))",
                        ["critical states", "n", "success", "mean time (s)"], rows))


if __name__ == "__main__":
    main()
