"""How Critical PRM-RL's critical nodes spread over the held-out bench floor: the plain
proportional draw (Algorithm 1) against draws at least ``separation`` apart, and
uniform nodes as the reference, for the same k and the same predicted candidates.

Per (n, draw): the median distance from each drawn node to its nearest other, the
pairs within the policy's 5 m range (each a global link's candidate edge between two
critical nodes), the mean predicted criticality of the drawn nodes, and what drawing
took. The prediction itself is the same for every draw and is not counted.

Run: .venv/bin/python benchmarks/bench_critical_spacing.py [--ns 200,300] [--separations 0,1,1.5,2]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch
from scipy.spatial import cKDTree

from cprm.bench.floors import floor
from cprm.learning.model import load_model
from cprm.nav.floors import FloorSet
from cprm.planners.critical import critical_count
from cprm.planners.prm_rl import PRMRLConfig
from cprm.planners.selection import draw_separated


def spread(points: np.ndarray, reach: float) -> tuple[float, int]:
    """Median nearest-neighbour distance and the pairs within ``reach``."""
    tree = cKDTree(points)
    d, _ = tree.query(points, 2)
    return float(np.median(d[:, 1])), len(tree.query_pairs(reach))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--floor-seed", type=int, default=2000)
    parser.add_argument("--model", default="office-prmrl-compact")
    parser.add_argument("--ns", default="200,300")
    parser.add_argument("--separations", default="0,1,1.5,2")
    parser.add_argument("--seeds", type=int, default=3, help="Candidate draws per n (seeds 0..seeds-1).")
    a = parser.parse_args()
    torch.set_num_threads(1)
    world = floor(a.floor_seed)
    floors = FloorSet([world], 0.3, PRMRLConfig.node_margin)
    model = load_model(a.model)
    preset = model.preset.planner
    inputs = model.condition(world)
    reach = PRMRLConfig.max_edge_length
    print(f"office seed {a.floor_seed}, model {a.model} (Γ = {preset.gamma:g}, λ = {preset.lam:g}), means over "
          f"{a.seeds} candidate draws; pairs within {reach:g} m\n")
    print("| n | k | draw | median nearest (m) | pairs within reach | mean criticality | draw (ms) |")
    print("|---|---|---|---|---|---|---|")
    for n in (int(v) for v in a.ns.split(",")):
        k = critical_count(n, preset.lam)
        rows: dict[str, list[tuple[float, float, float, float]]] = {}
        for seed in range(a.seeds):
            rng = np.random.default_rng(seed)
            candidates, _ = floors.sample_starts(rng, 0, math.ceil(preset.gamma * n))
            scores = model.predict(world, candidates, inputs=inputs)
            uniform, _ = floors.sample_starts(rng, 0, k)
            rows.setdefault("uniform", []).append((*spread(uniform, reach), float("nan"), float("nan")))
            for sep in (float(v) for v in a.separations.split(",")):
                t0 = time.perf_counter()
                chosen = draw_separated(scores, candidates, k, sep, np.random.default_rng([seed, 1]))
                ms = (time.perf_counter() - t0) * 1e3
                name = "plain (Algorithm 1)" if sep == 0 else f"≥ {sep:g} m apart"
                rows.setdefault(name, []).append((*spread(candidates[chosen], reach), float(scores[chosen].mean()), ms))
        for name, vals in rows.items():
            m = np.mean(vals, axis=0)
            crit = "—" if math.isnan(m[2]) else f"{m[2]:.0f}"
            ms = "—" if math.isnan(m[3]) else f"{m[3]:.1f}"
            print(f"| {n} | {k} | {name} | {m[0]:.2f} | {m[1]:.0f} | {crit} | {ms} |")


if __name__ == "__main__":
    main()
