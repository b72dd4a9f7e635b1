"""The compiled SE(3) rod checks against the generic ball-by-ball path, in one run.

States: poses placed and tested in one compiled pass (a bounding ball around the rod
clears most poses at once) against placing all nine spheres in numpy and testing
them. Motions: slerp and tests inside one compiled loop, each motion stopping at its
first hit, against interpolating every raked state in numpy. Same answers (checked
here); the ratio is what the rod's roadmaps gain.

Run: .venv/bin/python benchmarks/bench_rod_checks.py [--states 200000] [--motions 5000]
"""

from __future__ import annotations

import argparse

import numpy as np

import harness
from cprm.collision import CollisionChecker
from cprm.worlds import generate_world


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=200_000)
    parser.add_argument("--motions", type=int, default=5_000)
    args = parser.parse_args()
    world = generate_world("narrow3d-rod", 1)
    fast = CollisionChecker.for_robot(world, "rod")
    slow = CollisionChecker.for_robot(world, "rod")
    slow._rigid3 = False  # the generic path every other body takes
    rng = np.random.default_rng(0)
    poses = fast.space.sample_uniform(args.states, rng)
    a = poses[fast.check_states(poses)][: args.motions]
    b = a[rng.permutation(len(a))]
    b[:, :3] = a[:, :3] + 0.3 * (b[:, :3] - a[:, :3])  # about a PRM* radius long
    fast.check_motions(a[:8], b[:8])  # compile (cached on disk after the first run)
    rows = []
    for what, run in (("states", lambda c: c.check_states(poses)), ("motions", lambda c: c.check_motions(a, b))):
        t_fast, ok_fast = harness.best_of(lambda: run(fast), 3)
        t_slow, ok_slow = harness.best_of(lambda: run(slow), 3)
        assert np.array_equal(ok_fast, ok_slow), what
        count = len(poses) if what == "states" else len(a)
        rows.append([what, count, f"{t_slow * 1e3:.1f}", f"{t_fast * 1e3:.1f}", f"{t_slow / t_fast:.1f}x"])
    harness.emit(f"load average {harness.loadavg()}")
    harness.emit(harness.table("rod checks in narrow3d-rod seed 1 (best of 3)",
                               ["check", "count", "generic ms", "compiled ms", "speed-up"], rows))


if __name__ == "__main__":
    main()
