"""How much sooner Critical PRM-RL could reach a success rate with perfect criticality:
labels of the held-out floor itself in place of the network's prediction.

Is the 5x the paper reports for Critical PRM-RL (issue 14) out of reach because the
network generalises imperfectly to a floor it never saw, or because of the floor and
the method? The oracle answers the first part (:mod:`cprm.bench.oracle`). It labels
the bench floor itself as the training floors were labelled: ``--label-roadmaps``
PRM-RL roadmaps of ``--label-n`` nodes (200, the training floors'), policy betweenness
with smoothing, every node a root, with roadmap seeds (1000 and up) apart from the
bench's. A candidate's criticality is then estimated from its ``--neighbours`` nearest
labelled nodes. The labelling is not timed: it is the bound, not a planner.

Three methods are then run in one sitting, so their times compare (``--reuse`` takes
the first two from an earlier report of this bench instead):

* ``prm-rl-range``: uniform nodes linked as far as the policy reaches (5 m);
* ``critical-prm-rl``: the shipped ``--model``;
* ``critical-prm-rl-oracle``: the same planner (Γ, λ, spacing, links) drawing from the
  oracle's criticality.

All three use the same policy, floor, 50 problems and roadmap seeds. Each (method, n,
seed) is one run of :func:`cprm.bench.floors.run_one`. The report gives success and
time per budget, each method's time to 75% and 90% (interpolated in log time), and the
bootstrap intervals of the ratios (:mod:`cprm.bench.curves`).

Run: .venv/bin/python benchmarks/bench_critical_prm_rl_oracle.py [--floor-seed 2000] [--ns 65,70,85,100,150]
         [--seeds 0,1,2] [--workers 2] [--label-roadmaps 6] [--label-n 200] [--reuse R.json]
         [--out benchmarks/results/critical-prm-rl-near/oracle]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from cprm.bench.floors import (
    FloorBenchConfig,
    confidence_lines,
    floor,
    integers,
    make_planner,
    read_report,
    report_file,
    reusable_runs,
    run_one,
    run_script,
    summarise,
)
from cprm.bench.oracle import LABEL_NODES, LabelOracle, label_roadmap
from cprm.bench.runner import one_thread
from cprm.errors import CprmInputError
from cprm.io import atomic_write_text
from cprm.nav.floors import FloorSet
from cprm.nav.policy import load_policy
from cprm.planners.prm_rl import PRMRLConfig
from cprm.processes import process_pool

ORACLE = "critical-prm-rl-oracle"
#: Roadmap seeds of the labelling, apart from the bench's (0 and up).
LABEL_SEED = 1000


def label_one(floor_seed: int, floor_size: float, policy_name: str, roadmap_seed: int, n: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """One labelled roadmap of the bench floor, on one thread."""
    with one_thread():
        return label_roadmap(floor(floor_seed, None, floor_size), load_policy(policy_name), roadmap_seed, n)


def run_oracle_one(method: str, n: int, seed: int, spec: dict[str, Any], oracle: tuple[np.ndarray, np.ndarray, int]
                   ) -> dict[str, Any]:
    """One bench run; the oracle's runs build the learned method's planner around
    :class:`LabelOracle` instead of the model."""
    if method != ORACLE:
        return run_one(method, n, seed, spec)
    from cprm.learning.model import load_model
    from cprm.planners.critical_prm_rl import CriticalPRMRL, CriticalPRMRLConfig

    states, scores, neighbours = oracle
    model = LabelOracle(load_model(spec["model"]), states, scores, neighbours)
    config = CriticalPRMRLConfig(n=n, seed=seed, lam=spec["lam"], separation=spec["separation"])
    return run_one(method, n, seed, spec,
                   lambda world, policy, fs: CriticalPRMRL(world, policy, model, config, fs, name=ORACLE))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--floor-seed", type=int, default=2000)
    parser.add_argument("--floor-size", type=float, default=FloorBenchConfig.floor_size)
    parser.add_argument("--ns", type=integers, default=(65, 70, 85, 100, 150))
    parser.add_argument("--seeds", type=integers, default=(0, 1, 2))
    parser.add_argument("--policy", default="office-ppo-geodesic-near")
    parser.add_argument("--model", default="office-prmrl-near-compact")
    parser.add_argument("--label-roadmaps", type=int, default=6, help="Roadmaps labelled on the bench floor.")
    parser.add_argument("--label-n", type=int, default=LABEL_NODES,
                        help="Nodes of each labelled roadmap (the training floors': 200).")
    parser.add_argument("--neighbours", type=int, default=8, help="Labelled nodes averaged for a candidate.")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--bootstrap", type=int, default=FloorBenchConfig.bootstrap)
    parser.add_argument("--reuse", default="",
                        help="An earlier report (.json) of this bench whose uniform and learned runs count.")
    parser.add_argument("--out", default="benchmarks/results/critical-prm-rl-near/oracle")
    run_script(parser, bench)


def bench(a: argparse.Namespace) -> None:
    for name in ("label_roadmaps", "label_n"):
        if getattr(a, name) < 1:
            raise CprmInputError(f"{name} must be at least 1, got {getattr(a, name)}", field=name)
    methods = ("prm-rl-range", "critical-prm-rl", ORACLE)
    cfg = FloorBenchConfig(floor_seed=a.floor_seed, floor_size=a.floor_size, ns=a.ns, seeds=a.seeds,
                           methods=methods[:2], policy=a.policy, model=a.model, workers=a.workers,
                           bootstrap=a.bootstrap)
    spec, digests = asdict(cfg), cfg.digests()
    world, policy = floor(a.floor_seed, None, a.floor_size), load_policy(a.policy)
    fs = FloorSet([world], policy.config.robot.radius, PRMRLConfig.node_margin)
    for n in cfg.ns:  # a budget the planner refuses fails here, not after minutes of labelling
        make_planner("critical-prm-rl", world, policy, fs, n, 0, a.model)

    tasks = [(m, n, s) for m in methods for n in cfg.ns for s in cfg.seeds]
    done: dict[tuple[str, int, int], dict[str, Any]] = {}
    if a.reuse:  # the oracle's own runs depend on its labels, so only the other two methods' count
        done = {k: r for k, r in reusable_runs(read_report(Path(a.reuse)), Path(a.reuse), spec, digests).items()
                if k in tasks and k[0] != ORACLE}
        if not done:
            raise CprmInputError(f"{a.reuse}: lends no runs to this report", field="reuse")
    todo = [t for t in tasks if t not in done]
    t0 = time.perf_counter()
    with process_pool(a.workers) as pool:
        seeds = [LABEL_SEED + k for k in range(a.label_roadmaps)]
        labelled = list(pool.map(label_one, *zip(*[(a.floor_seed, a.floor_size, a.policy, s, a.label_n)
                                                   for s in seeds])))
        label_s = time.perf_counter() - t0
        oracle = (np.vstack([s for s, _ in labelled]), np.concatenate([c for _, c in labelled]), a.neighbours)
        t1 = time.perf_counter()
        for t, run in zip(todo, pool.map(run_oracle_one, *zip(*[(m, n, s, spec, oracle) for m, n, s in todo]))):
            done[t] = run
        bench_s = time.perf_counter() - t1
    runs = [done[t] for t in tasks]
    lines, summary = summarise(runs, list(methods), (0.5, 0.75, 0.9))
    lines += confidence_lines(runs, list(methods), a.bootstrap, summary, (0.75, 0.9))
    share = float(np.mean(oracle[1] > 0))
    head = (f"Critical PRM-RL with oracle labels: office seed {a.floor_seed} ({a.floor_size:g} m), "
            f"{cfg.problems} problems >= {cfg.min_distance:g} m apart, seeds {','.join(map(str, cfg.seeds))}, "
            f"policy {a.policy}, model {a.model}, critical states >= {cfg.separation:g} m apart; oracle: "
            f"{a.label_roadmaps} labelled {a.label_n}-node roadmaps of this floor ({len(oracle[1])} nodes, "
            f"{100 * share:.0f}% with some betweenness; {label_s:.0f} s, not timed), {a.neighbours} nearest "
            f"labels a candidate; runs {bench_s:.0f} s wall on {a.workers} workers"
            + (f", {len(tasks) - len(todo)} runs reused from {Path(a.reuse).stem}" if len(todo) < len(tasks) else ""))
    text = "\n".join([head, "", *lines]) + "\n"
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    report_file(out, ".txt").write_text(text)
    atomic_write_text(report_file(out, ".json"),
                      json.dumps({"config": spec, "digests": digests,
                                  "oracle": {"label_roadmaps": a.label_roadmaps, "label_n": a.label_n,
                                             "neighbours": a.neighbours, "label_s": label_s},
                                  "runs": runs, **summary}, indent=1) + "\n")
    print(text)


if __name__ == "__main__":
    main()
