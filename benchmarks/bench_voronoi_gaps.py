"""Which gaps the L robot can cross: connectivity of a discretized C-space.

One straight wall of the given thickness crosses a 0.5 × 0.5 box with one gap in its
middle. Every cell of an (x, y, θ) grid over the box (``--step`` in position, one
degree in θ, θ periodic) is tested with the collision checker's own state test, so
the robot is the one the planners check: the L's covering discs grown by the sweep
margin at the resolution of unit-square worlds, and the bare discs. The gap is
passable when a free cell below the wall and one above it lie in the same
6-connected component (``scipy.ndimage.label``). A discretized C-space can close
passages narrower than a cell or bridge ones thinner than a cell, so the step is
reported beside the verdict.

Run: .venv/bin/python benchmarks/bench_voronoi_gaps.py [--gaps 0.03,0.05,0.055,0.06] [--wall 0.025]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import harness  # noqa: F401  (one BLAS thread; import before numpy)
from cprm.collision import DEFAULT_RESOLUTION_FRACTION, CollisionChecker, CollisionConfig
from cprm.worlds.walls import WallWorld

LO, HI = 0.25, 0.75
UNIT_RESOLUTION = DEFAULT_RESOLUTION_FRACTION  # of a unit-square world's side


def gap_world(gap: float, wall: float) -> WallWorld:
    left = (0.5 - gap / 2 - LO) / 2
    return WallWorld(np.array([[LO, HI], [LO, HI]]),
                     centers=[[LO + left, 0.5], [HI - left, 0.5]], angles=[0.0, 0.0],
                     half=[[left, wall / 2], [left, wall / 2]])


def passable(gap: float, wall: float, step: float, margin: bool) -> tuple[bool, float, float]:
    """(connected, free fraction, seconds) for one gap."""
    # The resolution of unit-square worlds (the box here is smaller, so its default is
    # finer); the discrete sweep has no margin, so its states are the bare discs.
    config = CollisionConfig(resolution=UNIT_RESOLUTION, sweep="conservative" if margin else "discrete")
    checker = CollisionChecker.for_robot(gap_world(gap, wall), "l-shape", config)
    xs = np.arange(LO + step / 2, HI, step)
    th = np.deg2rad(np.arange(-180, 180, 1.0))
    free = np.zeros((len(xs), len(xs), len(th)), dtype=bool)
    g = np.stack(np.meshgrid(xs, th, indexing="ij"), -1).reshape(-1, 2)
    t0 = time.perf_counter()
    for i, x in enumerate(xs):
        states = np.column_stack([np.full(len(g), x), g[:, 0], g[:, 1]])
        free[i] = checker.check_states(states).reshape(len(xs), len(th))
    # theta is periodic: label the cells, then join the components that meet across
    # the seam between theta = 179 and -180 degrees.
    labels, count = ndimage.label(free)
    a, b = labels[:, :, -1].ravel(), labels[:, :, 0].ravel()
    seam = (a > 0) & (b > 0)
    graph = coo_matrix((np.ones(int(seam.sum())), (a[seam], b[seam])), shape=(count + 1, count + 1)).tocsr()
    _, component = connected_components(graph, directed=False)
    below = component[np.unique(labels[:, xs < 0.5 - wall][labels[:, xs < 0.5 - wall] > 0])]
    above = component[np.unique(labels[:, xs > 0.5 + wall][labels[:, xs > 0.5 + wall] > 0])]
    return bool(np.intersect1d(below, above).size), float(free.mean()), time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gaps", default="0.03,0.04,0.05,0.055,0.06,0.07")
    ap.add_argument("--wall", type=float, default=0.025)
    ap.add_argument("--step", type=float, default=0.002)
    args = ap.parse_args()
    margin = CollisionChecker.for_robot(gap_world(0.05, args.wall), "l-shape",
                                        CollisionConfig(resolution=UNIT_RESOLUTION)).sweep_margin
    print(f"wall {args.wall}, position step {args.step}, 1 degree in theta, sweep margin {margin:.4f}")
    for gap in [float(g) for g in args.gaps.split(",")]:
        for margin in (True, False):
            ok, frac, sec = passable(gap, args.wall, args.step, margin)
            robot = "checked (discs + sweep margin)" if margin else "bare covering discs"
            print(f"gap {gap:.3f}  {robot:31s} passable={ok!s:5s}  free {frac:.3f}  ({sec:.1f} s)")


if __name__ == "__main__":
    main()
