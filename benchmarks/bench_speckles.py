"""Speckles on the shipped maps, and what the navigation policies' collisions hit.

Per map: its free area, and its blocked components (8-connected) of at most 4 cells
and of 5-20 cells per m² of free floor. Then, per policy, evaluation episodes on each
test map (the office-ppo preset's test split, the episodes `cprm eval-policy` draws
for the same seed) and, for every collision, the size of the obstacle component the
robot hit (the blocked cell nearest its centre): how many collisions a speckle
explains.

Run: .venv/bin/python benchmarks/bench_speckles.py [--policy office-ppo --policy office-ppo-geodesic]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import ndimage

from cprm.maps import MAPS, load_map
from cprm.nav.evaluation import run_episodes
from cprm.nav.floors import FloorSet
from cprm.nav.policy import load_policy
from cprm.nav.posts import obstacle_sizes, speckle_density
from cprm.nav.training import load_policy_preset
from cprm.worlds.grid import GridWorld

SIZE_BINS = ((1, 4), (5, 20), (21, 100), (101, None))


def hit_sizes(world: GridWorld, sizes: np.ndarray, labels: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Cell count of the obstacle component nearest each pose's centre."""
    _, (ii, jj) = ndimage.distance_transform_edt(~world.blocked, return_indices=True)
    cell = np.clip(np.floor((poses[:, :2] - world.origin) / world.resolution).astype(int), 0, np.array(world.shape) - 1)
    near = labels[ii[cell[:, 0], cell[:, 1]], jj[cell[:, 0], cell[:, 1]]]
    return sizes[near - 1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", action="append", default=None, help="policies (repeatable)")
    ap.add_argument("--distances", default="1,2.5,5")
    ap.add_argument("--episodes", type=int, default=200)
    args = ap.parse_args()
    print("| map | free (m²) | components ≤ 4 cells per m² | 5-20 cells per m² |")
    print("|---|---:|---:|---:|")
    for name in MAPS:
        w = load_map(name)
        free = float((~w.blocked).sum()) * w.resolution ** 2
        print(f"| {name} | {free:.0f} | {speckle_density(w):.2f} | {speckle_density(w, 20, min_cells=5):.2f} |")
    spec = load_policy_preset("office-ppo").test
    dists = [float(d) for d in args.distances.split(",")]
    print("\ncollisions on the test maps, by the size of the obstacle hit (cells):")
    heads = " | ".join(f"{lo}-{hi}" if hi else f"> {lo - 1}" for lo, hi in SIZE_BINS)
    print(f"| policy | map | episodes | collisions | {heads} |")
    print("|---|---|---:|---:|" + "---:|" * len(SIZE_BINS))
    for policy_name in args.policy or ["office-ppo", "office-ppo-geodesic"]:
        nav = load_policy(policy_name)
        for name in spec.maps:
            w = load_map(name)
            labels, sizes = obstacle_sizes(w)
            ep = run_episodes(nav, FloorSet([w], nav.config.robot.radius), dists, args.episodes, 0, nav.config,
                              record=True)
            assert ep.result.traces is not None
            ends = np.array([t[-1] for t, c in zip(ep.result.traces, ep.result.collided, strict=True) if c])
            hit = hit_sizes(w, sizes, labels, ends.reshape(-1, 3))
            cells = " | ".join(f"{((hit >= lo) & (hit <= (hi or hit.max(initial=0)))).sum()}" for lo, hi in SIZE_BINS)
            print(f"| {policy_name} | {name} | {len(ep.which)} | {len(ends)} | {cells} |")


if __name__ == "__main__":
    main()
