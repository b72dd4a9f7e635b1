"""Navigation simulator throughput and the lidar's two ray casters, in one run.

Throughput: robot-steps per second of :class:`cprm.nav.sim.NavSim` at B robots (lidar,
clearance, dynamics, noise and resets included; no policy), on one core, on a
procedural office floor (0.1 m cells) and on the real office map ``tb3_office_raw``
(0.05 m cells). Target: >= 20,000 robot-steps/s at B = 256.

Lidar error: sphere tracing on the distance field against the exact grid traversal
(Amanatides-Woo), over the rays of 2,000 random free poses per floor.

Run: .venv/bin/python benchmarks/bench_nav_sim.py [--batch 256] [--steps 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from cprm.maps import load_map
from cprm.nav.config import NavConfig
from cprm.nav.floors import FloorSet
from cprm.nav.sim import NavSim
from cprm.worlds import generate_world

TARGET = 20_000


def throughput(floors: FloorSet, batch: int, steps: int, exact: bool) -> float:
    cfg = NavConfig()
    cfg.lidar.exact = exact
    sim = NavSim(floors, cfg, batch, np.random.default_rng(0))
    sim.sample_episodes(np.arange(batch), 1.0, 10.0)
    rng = np.random.default_rng(1)
    actions = np.column_stack([rng.uniform(0.3, 1.0, batch), rng.uniform(-0.5, 0.5, batch)])
    sim.step(actions)  # compile (cached on disk after the first run)
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(steps):
            done = sim.step(actions).done
            if done.any():
                sim.sample_episodes(np.flatnonzero(done), 1.0, 10.0)
        best = max(best, batch * steps / (time.perf_counter() - t0))
    return best


def lidar_error(floors: FloorSet, poses: int) -> tuple[float, float, float, float]:
    sim = NavSim(floors, NavConfig(), poses, np.random.default_rng(2))
    sim.sample_episodes(np.arange(poses), 1.0, 10.0)
    cfg = sim.config.lidar
    exact = floors.lidar(sim.pose, sim.floor, sim.angles, cfg.max_range, True)
    traced = floors.lidar(sim.pose, sim.floor, sim.angles, cfg.max_range, False)
    err = traced - exact
    return float(np.mean(np.abs(err))), float(np.quantile(np.abs(err), 0.99)), float(np.abs(err).max()), \
        float(np.mean(np.abs(err) > 0.5))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    floors = {"office seed 0 (0.1 m cells)": generate_world("office", 0),
              "tb3_office_raw (0.05 m cells)": load_map("tb3_office_raw")}
    print(f"NavSim on one core, B = {args.batch}, {NavConfig().lidar.rays} rays over {NavConfig().lidar.fov_deg:g} deg, "
          f"range {NavConfig().lidar.max_range:g} m; target {TARGET:,} robot-steps/s")
    print("| floor | lidar | robot-steps/s | vs target |")
    print("|---|---|---|---|")
    with threadpool_limits(1):
        for name, world in floors.items():
            fs = FloorSet([world], NavConfig().robot.radius)
            for exact in (True, False):
                rate = throughput(fs, args.batch, args.steps, exact)
                print(f"| {name} | {'exact (Amanatides-Woo)' if exact else 'sphere-traced'} | {rate:,.0f} | "
                      f"{rate / TARGET:.2f}x |")
        print()
        print("Sphere tracing against the exact traversal, 2,000 random free poses x 64 rays per floor:")
        print("| floor | mean abs error (m) | 99th pct (m) | max (m) | rays off by > 0.5 m |")
        print("|---|---|---|---|---|")
        for name, world in floors.items():
            fs = FloorSet([world], NavConfig().robot.radius)
            mean, p99, worst, big = lidar_error(fs, 2000)
            print(f"| {name} | {mean:.4f} | {p99:.4f} | {worst:.2f} | {big:.2%} |")


if __name__ == "__main__":
    main()
