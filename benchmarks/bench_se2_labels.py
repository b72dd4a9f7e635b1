"""Where SE(2) criticality labels lie: at the passages, or spread over the regions.

Labels one voronoi2d world per seed with the L robot at several roadmap sizes (the
labeller's own pure function, :func:`cprm.labels.job.label_world`, with the datasets'
parameters) and reports, for each size:

* the share of states within ``--reach`` of a passage's slot (the area they cover);
* the share of the label mass (sum of scores) on those states: how much more than
  that area share the labels concentrate at the passages;
* the share of those states among the ``--top`` highest-scored (about λ·log n states,
  what Critical PRM draws), and the passage coverage of those top states as the
  benchmark measures it (:func:`cprm.bench.passages.coverage`: a state within
  ``max(width, depth / 2)`` of the slot).

Why: a model can only learn to put critical states at passages if the labels put
them there, and a sparse SE(2) roadmap crosses few passages, so its shortest paths
(and their betweenness) stay inside the regions.

Run: .venv/bin/python benchmarks/bench_se2_labels.py [--sizes 4000,8000,12000] [--worlds 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import harness  # noqa: F401  (one BLAS thread; import before numpy)
from cprm.bench.passages import coverage
from cprm.labels.job import LabelJob, label_world, load_job_world
from cprm.learning.preset import load_preset


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="4000,8000,12000")
    ap.add_argument("--worlds", type=int, default=3)
    ap.add_argument("--roots", type=int, default=1000)
    ap.add_argument("--reach", type=float, default=0.03)
    ap.add_argument("--top", type=int, default=40)
    args = ap.parse_args()
    d = load_preset("voronoi2d-se2-compact").dataset
    print(f"family {d.family} {d.params}, robot {d.robot}, {args.roots} roots, reach {args.reach}, top {args.top}")
    print(f"{'n':>6} {'world':>5} {'passages':>8} {'area near':>9} {'mass near':>9} {'top near':>8} "
          f"{'top covers':>10} {'seconds':>7}")
    for n in [int(s) for s in args.sizes.split(",")]:
        job = LabelJob(family=d.family, params=d.params, worlds=args.worlds, n=n, roots=args.roots, seed=d.seed,
                       robot=d.robot)
        rows = []
        for index in range(args.worlds):
            t0 = time.perf_counter()
            out = label_world(job, index)
            sec = time.perf_counter() - t0
            world = load_job_world(job, index)  # the world the labeller drew
            pos, scores = out["states"][:, :2], out["scores"]
            dist = np.stack([p.distance(pos) for p in world.passages])
            near = dist.min(axis=0) <= args.reach
            top = np.argsort(-scores, kind="stable")[: args.top]
            covers = coverage(world, out["states"][top])
            assert covers is not None  # voronoi2d worlds record their passages
            row = (near.mean(), scores[near].sum() / scores.sum(), near[top].mean(), covers)
            rows.append(row)
            print(f"{n:6d} {index:5d} {len(world.passages):8d} {row[0]:9.3f} {row[1]:9.3f} {row[2]:8.2f} "
                  f"{row[3]:10.2f} {sec:7.1f}")
        mean = np.mean(rows, axis=0)
        print(f"{n:6d} {'mean':>5} {'':8} {mean[0]:9.3f} {mean[1]:9.3f} {mean[2]:8.2f} {mean[3]:10.2f}")


if __name__ == "__main__":
    main()
