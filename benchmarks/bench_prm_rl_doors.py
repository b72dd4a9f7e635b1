"""Why uniform PRM-RL linked within r_n does worse as n grows: its door edges fail.

On the Critical PRM-RL bench floor (office seed 2000), the r_n baseline's success
falls from n = 400 to n = 2,400 while its kept edges grow twelvefold. This script
measures the cause in two parts:

1. **Edge tests by length.** Random candidate pairs within the policy's 5 m range
   among ``--nodes`` uniform nodes, each tested by the edge rule's 20 noisy trials
   (:func:`verify_edges`, without early stopping so every rate is exact).
   Pairs whose segment passes through one of the floor's doors are reported apart
   from the others, per length bin: how many, the share kept (20 of 20), and the
   per-trial arrival and collision rates. A door edge shorter than r_n's value at
   large n is what an r_n roadmap must rely on to leave a room. Then the short door
   pairs again, from the node itself with a uniform heading, facing the goal and
   facing away: whether the start heading is what fails them.
2. **Roadmaps** (``--roadmaps``): the r_n roadmap of each n, as the bench builds it.
   Its strongly connected components, and how many of the floor's doors are crossed
   by a kept edge in both directions; a door no edge crosses splits the roadmap.

Run: .venv/bin/python benchmarks/bench_prm_rl_doors.py [--nodes 1200] [--pairs 4000]
     [--roadmaps 400,1200] [--seed 0]   (--pairs 0 --roadmaps 2400: one more roadmap row)
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from scipy.sparse import csgraph
from threadpoolctl import threadpool_limits

from cprm.bench.floors import floor, make_planner
from cprm.nav.floors import FloorSet
from cprm.nav.policy import load_policy
from cprm.planners.critical_prm_rl import floor_radius
from cprm.planners.prm_rl import PRMRL, PRMRLConfig, verify_edges

BINS = (0.0, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0)


def crossed_doors(a: np.ndarray, b: np.ndarray, doors: np.ndarray, step: float = 0.02) -> np.ndarray:
    """``[pairs, doors]``: whether the segment ``a[k] -> b[k]`` passes through door
    rectangle ``(x0, y0, x1, y1)``, tested at points at most ``step`` metres apart
    (doors are a wall's thickness, 0.2 m, deep)."""
    out = np.zeros((len(a), len(doors)), dtype=bool)
    longest = float(np.linalg.norm(b - a, axis=1).max(initial=0.0))
    t = np.linspace(0.0, 1.0, int(np.ceil(longest / step)) + 2)
    for lo in range(0, len(a), 256):
        pa, pb = a[lo:lo + 256], b[lo:lo + 256]
        pts = pa[:, None, :] + t[None, :, None] * (pb - pa)[:, None, :]
        x, y = pts[..., 0, None], pts[..., 1, None]
        inside = (x >= doors[:, 0]) & (x <= doors[:, 2]) & (y >= doors[:, 1]) & (y <= doors[:, 3])
        out[lo:lo + 256] = inside.any(axis=1)
    return out


def edge_table(policy, world, floors: FloorSet, nodes: int, pairs: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    planner = PRMRL(world, policy, PRMRLConfig(n=nodes, seed=seed), floors)
    xy, _ = floors.sample_starts(rng, 0, nodes)
    i, j = planner._candidates(xy, xy)
    off = i != j
    i, j = i[off], j[off]
    pick = rng.choice(len(i), min(pairs, len(i)), replace=False)
    a, b = xy[i[pick]], xy[j[pick]]
    length = np.linalg.norm(b - a, axis=1)
    door = crossed_doors(a, b, np.asarray(world.doors)).any(axis=1)
    trials = PRMRLConfig.trials
    test = verify_edges(policy, floors, 0, a, b, trials, rng, policy.config, stop_early=False)
    assert test.collisions is not None
    print(f"{len(a)} candidate pairs among {nodes} uniform nodes, {trials} noisy trials each "
          f"({test.seconds:.0f} s); r_n: " +
          ", ".join(f"{floor_radius(floors, n, 5.0):.2f} m at n = {n}" for n in (400, 1200, 2400)))
    print("| length (m) | door pairs | kept | arrived | collided | other pairs | kept | arrived | collided |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        cells = []
        for group in (door, ~door):
            m = group & (length >= lo) & (length < hi)
            if not m.any():
                cells += [0, "—", "—", "—"]
                continue
            cells += [int(m.sum()), f"{np.mean(test.successes[m] == trials):.0%}",
                      f"{test.successes[m].mean() / trials:.0%}", f"{test.collisions[m].mean() / trials:.0%}"]
        print(f"| {lo:g}–{hi:g} | " + " | ".join(str(c) for c in cells) + " |")
    # does the start heading explain the short door failures? the same pairs, from the node itself
    short = np.flatnonzero(door & (length < 2.5))
    toward = np.arctan2(b[short, 1] - a[short, 1], b[short, 0] - a[short, 0])
    print(f"\nDoor pairs under 2.5 m ({len(short)}), {trials} trials each from the node itself, by start heading:")
    print("| start heading | kept | arrived | collided |")
    print("|---|---:|---:|---:|")
    for name, heading in (("uniform", np.full(len(short), np.nan)), ("towards the goal", toward),
                          ("away from the goal", toward + np.pi)):
        t = verify_edges(policy, floors, 0, a[short], b[short], trials, rng, policy.config, heading, jitter=False,
                         stop_early=False)
        assert t.collisions is not None
        print(f"| {name} | {np.mean(t.successes == trials):.0%} | {t.successes.mean() / trials:.0%} | "
              f"{t.collisions.mean() / trials:.0%} |")


def roadmap_table(policy, world, floors: FloorSet, ns: list[int], seed: int) -> None:
    doors = np.asarray(world.doors)
    print(f"\nr_n roadmaps (bench method prm-rl, seed {seed}); the floor has {len(doors)} doors")
    print("| n | r_n (m) | kept edges | strong components | largest | doors crossed both ways | one way | build (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for n in ns:
        planner = make_planner("prm-rl", world, policy, floors, n, seed)
        planner.build()
        rm, info = planner.roadmap_, planner.build_
        count, labels = csgraph.connected_components(rm.graph(), directed=True, connection="strong")
        hits = crossed_doors(rm.nodes[rm.src], rm.nodes[rm.dst], doors)
        # a door's two sides: which way an edge crosses it, by the sign along its thin axis
        centre = (doors[:, :2] + doors[:, 2:]) / 2
        axis = np.where((doors[:, 2] - doors[:, 0] < doors[:, 3] - doors[:, 1])[:, None], [1.0, 0.0], [0.0, 1.0])
        side = np.einsum("kdc,dc->kd", rm.nodes[rm.src][:, None, :] - centre[None], axis) > 0
        forward = (hits & side).any(axis=0)
        backward = (hits & ~side).any(axis=0)
        print(f"| {n} | {info.radius:.2f} | {rm.n_edges} | {count} | {np.bincount(labels).max()} | "
              f"{int((forward & backward).sum())} | {int((forward ^ backward).sum())} | {info.timings['build']:.0f} |",
              flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="office-ppo")
    parser.add_argument("--nodes", type=int, default=1200)
    parser.add_argument("--pairs", type=int, default=4000, help="0: skip the edge table.")
    parser.add_argument("--roadmaps", default="400,1200", help="Comma-separated n; empty: skip.")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    policy = load_policy(args.policy)
    world = floor(2000)
    print("PRM-RL door edges on the Critical PRM-RL bench floor (office seed 2000), "
          f"policy {args.policy}, one core")
    with threadpool_limits(1):
        floors = FloorSet([world], policy.config.robot.radius, PRMRLConfig.node_margin)
        if args.pairs:
            edge_table(policy, world, floors, args.nodes, args.pairs, args.seed)
        if args.roadmaps:
            roadmap_table(policy, world, floors, [int(n) for n in args.roadmaps.split(",")], args.seed)


if __name__ == "__main__":
    main()
