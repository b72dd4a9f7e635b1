"""Critical PRM-RL against uniform PRM-RL on a held-out office floor (the paper's Sec. V-C).

One floor never trained on (office seed 2000 by default, the policy's test floor) and
``--problems`` start/goal pairs in its largest region, at least ``--min-distance`` apart
(farther than one policy edge). For every method and budget n, ``--seeds`` roadmaps are
built; each answers every problem. Per (method, n): success rate over problems and
seeds, mean computation time (build plus the mean query), mean path cost of successes,
and the success of executing each returned path ``--executions`` times with the noisy
policy (waypoint to waypoint). Then the time each method needs to reach a success rate,
interpolated on log time between budgets, and its ratio to uniform PRM-RL.

Methods (all with the same policy, 20/20 rollout rule, early-stopping edge tests and
start/goal linking within the policy's range):

- ``prm-rl``: uniform nodes linked within r_n (the PRM* radius of n nodes over the
  floor's free area, at most the policy's 5 m range);
- ``critical-prm-rl``: λ·log n nodes drawn by the model (default office-prmrl-compact)
  from Γ·n candidates and linked as far as the policy reaches, the rest within r_n;
- ``critical-prm-rl-sl``: the same with the SL model (office-prmrl-sl);
- ``critical-local-prm-rl``: the model's nodes linked within r_n only.

It also prints what the paper's network and the compact one cost per candidate.

Run: .venv/bin/python benchmarks/bench_critical_prm_rl.py [--ns 70,100,150,200] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

METHODS = ("prm-rl", "critical-prm-rl", "critical-prm-rl-sl", "critical-local-prm-rl")
PARAMS = {"size_min": 25.0, "size_max": 25.0, "clutter": 8.0}


def floor(seed: int):
    from cprm.worlds import generate_world

    return generate_world("office", seed, PARAMS)


def problems(seed: int, count: int, min_distance: float) -> np.ndarray:
    """``count`` start/goal pairs ``[count, 2, 2]`` in the floor's largest region."""
    from cprm.nav.floors import FloorSet

    fs = FloorSet([floor(seed)], 0.3, 0.1)
    labels, counts = np.unique(fs.free_region, return_counts=True)
    cells = fs.free_xy[fs.free_region == labels[counts.argmax()]]
    rng = np.random.default_rng(12345)
    out = []
    while len(out) < count:
        a, b = cells[rng.integers(len(cells), size=2)]
        if np.linalg.norm(a - b) >= min_distance:
            out.append((a, b))
    return np.array(out)


def run_one(method: str, n: int, seed: int, args: dict[str, Any]) -> dict[str, Any]:
    """Build one roadmap and answer every problem with it."""
    import torch
    from threadpoolctl import threadpool_limits

    from cprm.learning.model import load_model
    from cprm.nav.policy import load_policy
    from cprm.nav.rollout import execute_path
    from cprm.planners.critical_prm_rl import CriticalPRMRL, CriticalPRMRLConfig, floor_radius
    from cprm.planners.prm_rl import PRMRL, PRMRLConfig

    torch.set_num_threads(1)
    world = floor(args["floor_seed"])
    policy = load_policy(args["policy"])
    pairs = problems(args["floor_seed"], args["problems"], args["min_distance"])
    with threadpool_limits(1):
        planner: PRMRL
        if method == "prm-rl":
            planner = PRMRL(world, policy, PRMRLConfig(n=n, seed=seed))
            planner.config.radius = floor_radius(planner.floors, n, planner.config.max_edge_length)
        else:
            model = load_model(args["sl_model"] if method.endswith("-sl") else args["model"])
            connection = "radius" if method == "critical-local-prm-rl" else "global"
            planner = CriticalPRMRL(world, policy, model, CriticalPRMRLConfig(n=n, seed=seed,
                                                                              critical_connection=connection))
        planner.build()
        assert planner.build_ is not None and planner.roadmap_ is not None
        build_s = planner.build_.timings["build"]
        rng = np.random.default_rng(seed)
        rows = []
        for s, g in pairs:
            r = planner.plan(s, g)
            executed = None
            if r.success:
                executed = execute_path(policy, planner.floors, 0, r.path, args["executions"], rng).success_rate
            rows.append({"success": bool(r.success), "cost": float(r.cost) if r.success else None,
                         "query_s": r.timings["query"], "executed": executed})
    return {"method": method, "n": n, "seed": seed, "build_s": build_s, "link_radius": planner.build_.radius,
            "critical": int(len(getattr(planner, "critical_", []))), "edges": planner.roadmap_.n_edges,
            "candidates": planner.roadmap_.candidates, "predict_s": planner.build_.timings.get("predict", 0.0),
            "problems": rows}


def time_to(rate: float, points: list[tuple[float, float]]) -> float | None:
    """Computation time at which a success curve (time, success) first reaches ``rate``,
    interpolated linearly in log time between budgets."""
    pts = sorted(points)
    if not pts:
        return None
    if pts[0][1] >= rate:
        return pts[0][0]
    for (t0, s0), (t1, s1) in zip(pts, pts[1:]):
        if s0 < rate <= s1:
            f = (rate - s0) / (s1 - s0)
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
    return None


def network_cost(models: list[str]) -> list[str]:
    """Seconds per candidate of each model's network on one core (untrained weights: the
    cost does not depend on them)."""
    import torch

    from cprm.learning.model import CriticalityModel
    from cprm.learning.preset import load_preset

    torch.set_num_threads(1)
    world = floor(2000)
    from cprm.nav.floors import FloorSet

    xy, _ = FloorSet([world], 0.3, 0.1).sample_starts(np.random.default_rng(0), 0, 1000)
    out = []
    for name in models:
        model = CriticalityModel.untrained(load_preset(name))
        model.predict(world, xy[:50])
        t: dict[str, float] = {}
        model.predict(world, xy, timings=t)
        out.append(f"{name}: {t['network'] / len(xy) * 1e3:.2f} ms a candidate (network), "
                   f"{t['features'] / len(xy) * 1e6:.0f} µs (features), one core")
    return out


def summarise(results: list[dict[str, Any]], methods: list[str]) -> tuple[list[str], dict[str, Any]]:
    lines = ["| method | n | critical | r_n (m) | success | executed | mean time (s) | build (s) | predict (s) | "
             "query (s) | mean cost (m) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    curves: dict[str, list[tuple[float, float]]] = {}
    table = []
    for method in methods:
        for n in sorted({r["n"] for r in results if r["method"] == method}):
            runs = [r for r in results if r["method"] == method and r["n"] == n]
            probs = [p for r in runs for p in r["problems"]]
            success = float(np.mean([p["success"] for p in probs]))
            query = float(np.mean([p["query_s"] for p in probs]))
            build = float(np.mean([r["build_s"] for r in runs]))
            predict = float(np.mean([r["predict_s"] for r in runs]))
            executed = [p["executed"] for p in probs if p["executed"] is not None]
            costs = [p["cost"] for p in probs if p["success"]]
            mean_t = build + query
            curves.setdefault(method, []).append((mean_t, success))
            row = {"method": method, "n": n, "critical": runs[0]["critical"], "radius": runs[0]["link_radius"],
                   "success": success, "executed": float(np.mean(executed)) if executed else None,
                   "time_s": mean_t, "build_s": build, "predict_s": predict, "query_s": query,
                   "cost": float(np.mean(costs)) if costs else None}
            table.append(row)
            lines.append(f"| {method} | {n} | {row['critical']} | {row['radius']:.2f} | {success:.0%} | "
                         f"{'-' if row['executed'] is None else format(row['executed'], '.0%')} | {mean_t:.1f} | "
                         f"{build:.1f} | {predict:.1f} | {query:.2f} | "
                         f"{'-' if row['cost'] is None else format(row['cost'], '.1f')} |")
    lines += ["", "| method | " + " | ".join(f"time to {r:.0%}" for r in (0.5, 0.75, 0.9)) + " |",
              "|---|---|---|---|"]
    reach: dict[str, dict[str, float | None]] = {}
    for method in methods:
        reach[method] = {f"{r:.2f}": time_to(r, curves.get(method, [])) for r in (0.5, 0.75, 0.9)}
        cells = []
        for key, t in reach[method].items():
            base = reach.get("prm-rl", {}).get(key)
            if t is None:
                cells.append("not reached")
            elif method != "prm-rl" and base is not None:
                cells.append(f"{t:.1f} s ({base / t:.1f}x sooner than prm-rl)")
            else:
                cells.append(f"{t:.1f} s")
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return lines, {"table": table, "time_to": reach}


def plot(path: Path, table: list[dict[str, Any]], methods: list[str], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    for m in methods:
        rows = sorted((r for r in table if r["method"] == m), key=lambda r: r["time_s"])
        t = [r["time_s"] for r in rows]
        a.plot(t, [r["success"] for r in rows], "o-", label=m)
        b.plot([r["time_s"] for r in rows if r["cost"] is not None], [r["cost"] for r in rows if r["cost"] is not None],
               "o-", label=m)
    for ax, label in ((a, "success rate"), (b, "mean path cost of successes (m)")):
        ax.set_xscale("log")
        ax.set_xlabel("computation time (s, build + query, one core)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    a.set_ylim(-0.02, 1.02)
    a.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--floor-seed", type=int, default=2000)
    parser.add_argument("--problems", type=int, default=50)
    parser.add_argument("--min-distance", type=float, default=8.0)
    parser.add_argument("--ns", default="70,100,150,200")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--policy", default="office-ppo")
    parser.add_argument("--model", default="office-prmrl-compact")
    parser.add_argument("--sl-model", default="office-prmrl-sl")
    parser.add_argument("--executions", type=int, default=5)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default="benchmarks/results/critical-prm-rl")
    args = parser.parse_args()
    methods = args.methods.split(",")
    unknown = sorted(set(methods) - set(METHODS))
    if unknown:
        parser.error(f"unknown method {unknown[0]}; methods: {', '.join(METHODS)}")
    spec = vars(args)
    tasks = [(m, int(n), int(s)) for m in methods for n in args.ns.split(",") for s in args.seeds.split(",")]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        results = list(pool.map(run_one, *zip(*tasks), [spec] * len(tasks)))
    wall = time.perf_counter() - t0
    title = (f"office seed {args.floor_seed} ({PARAMS['size_min']:g} m, clutter {PARAMS['clutter']:g}), "
             f"{args.problems} problems >= {args.min_distance:g} m apart, seeds {args.seeds}, policy {args.policy}")
    lines, summary = summarise(results, methods)
    cost = network_cost(["office-prmrl", "office-prmrl-compact"])
    text = "\n".join([f"Critical PRM-RL bench: {title}; models {args.model} / {args.sl_model}; "
                      f"paths executed {args.executions}x; {wall:.0f} s wall on {args.workers} worker(s)", "",
                      *lines, "", *cost]) + "\n"
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".txt").write_text(text)
    out.with_suffix(".json").write_text(json.dumps({"args": spec, "runs": results, **summary}, indent=1) + "\n")
    plot(out.with_suffix(".png"), summary["table"], methods, title)


if __name__ == "__main__":
    main()
