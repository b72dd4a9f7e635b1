"""PRM-RL roadmap builds: how many rollouts, how fast, and what the roadmap holds.

Every candidate edge (endpoints within ``max_edge_length`` in one region) times 20 noisy
trials is rolled out as one batched simulation with one policy call a step. Reported per
floor: nodes, candidate and kept directed edges, rollouts, robot-steps, build time and
robot-steps per second (simulation plus batched policy inference, one core), and one
query on the built roadmap with its path executed 20 times. Then the same candidate
pairs tested with and without the early-stopping rule (what it saves, and that it
keeps as many edges). The roadmap's strongly
connected components say how far its directed edges join it up: a query whose start
and goal link into different ones fails.

Run: .venv/bin/python benchmarks/bench_prm_rl.py [--policy office-ppo] [--n 300] [--office-seed 2000] [--no-map]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from scipy.sparse import csgraph
from threadpoolctl import threadpool_limits

from cprm.maps import load_map
from cprm.nav.policy import load_policy
from cprm.nav.rollout import execute_path
from cprm.planners.prm_rl import HEADINGS, PRMRL, PRMRLConfig, verify_edges
from cprm.worlds import generate_world


def far_pair(planner: PRMRL, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A start and goal in the floor's largest region, about as far apart as it allows."""
    fs = planner.floors
    labels, counts = np.unique(fs.free_region, return_counts=True)
    cells = fs.free_xy[fs.free_region == labels[counts.argmax()]]
    a = cells[rng.integers(len(cells), size=200)]
    d = np.linalg.norm(a[:, None] - a[None], axis=-1)
    i, j = np.unravel_index(d.argmax(), d.shape)
    return a[i], a[j]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="office-ppo")
    parser.add_argument("--n", type=int, default=300)
    parser.add_argument("--office-seed", type=int, default=2000, help="A test floor of the office-ppo preset.")
    parser.add_argument("--no-map", action="store_true", help="Only the office floor, not tb3_office_raw as well.")
    parser.add_argument("--headings", choices=HEADINGS, default="uniform", help="Start headings of an edge's trials.")
    args = parser.parse_args()
    policy = load_policy(args.policy)
    torch.set_num_threads(1)
    floors = {f"office seed {args.office_seed}": generate_world("office", args.office_seed, {"size_max": 30.0})}
    if not args.no_map:
        floors["tb3_office_raw"] = load_map("tb3_office_raw")
    print(f"PRM-RL with policy {args.policy}, n = {args.n}, edges up to 5 m, 20 noisy trials each "
          f"({args.headings} headings), one core")
    print("| floor | size (m) | nodes | candidates | edges kept | strong components (largest) | rollouts | "
          "robot-steps | build (s) | robot-steps/s | query | executed 20x |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    with threadpool_limits(1):
        for name, world in floors.items():
            planner = PRMRL(world, policy, PRMRLConfig(n=args.n, seed=0, headings=args.headings)).build()
            rm, info = planner.roadmap_, planner.build_
            assert rm is not None and info is not None
            steps = planner.stats["build_robot_steps"]
            parts, label = csgraph.connected_components(rm.graph(), directed=True, connection="strong")
            largest = int(np.bincount(label).max())
            secs = info.timings["connect"]
            s, g = far_pair(planner, np.random.default_rng(1))
            res = planner.plan(s, g)
            if res.success:
                ex = execute_path(policy, planner.floors, 0, res.path, 20, np.random.default_rng(2))
                query = f"{np.linalg.norm(g - s):.1f} m apart: cost {res.cost:.1f} m, {len(res.path)} waypoints"
                run = f"{ex.reached.sum()}/20"
            else:
                query, run = f"{np.linalg.norm(g - s):.1f} m apart: no path", "-"
            size = "x".join(f"{v:.1f}" for v in world.bounds[:, 1] - world.bounds[:, 0])
            print(f"| {name} | {size} | {rm.n_nodes} | {rm.candidates:,} | {rm.n_edges:,} | {parts} ({largest}) | "
                  f"{planner.stats['build_rollouts']:,} | {steps:,} | {secs:.1f} | {steps / secs:,.0f} | "
                  f"{query} | {run} |")
        # What the early-stopping edge test saves: the same candidates of the first floor,
        # every trial run to its end against one screening trial then stop-at-first-failure.
        name, world = next(iter(floors.items()))
        planner = PRMRL(world, policy, PRMRLConfig(n=args.n, seed=0, headings=args.headings))
        nodes, _ = planner.floors.sample_starts(np.random.default_rng(0), 0, min(args.n, 150))
        i, j = np.nonzero((np.linalg.norm(nodes[:, None] - nodes[None], axis=-1) <= 5.0) & ~np.eye(len(nodes), dtype=bool))
        region = planner.floors.region(nodes, 0)
        same = region[i] == region[j]
        i, j = i[same], j[same]
        print(f"\nEdge tests on {name}, {len(nodes)} nodes, {len(i):,} candidate pairs x 20 trials:")
        print("| test | kept | rollouts started | robot-steps | seconds |")
        print("|---|---:|---:|---:|---:|")
        for label, early in (("every trial to its end", False), ("screen 1, then stop at the first failure", True)):
            t = verify_edges(policy, planner.floors, 0, nodes[i], nodes[j], 20, np.random.default_rng(3), policy.config,
                             stop_early=early, spread=args.headings == "spread")
            print(f"| {label} | {int(t.kept(20).sum()):,} | {t.rollouts:,} | {t.robot_steps:,} | {t.seconds:.1f} |")


if __name__ == "__main__":
    main()
