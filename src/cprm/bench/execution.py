"""The physical-experiment analogue: the same start and goal, executed many times from a
uniform PRM-RL and from a Critical PRM-RL roadmap (the paper's robot experiment).

The paper ran a Fetch on waypoints of a uniform PRM and of a Critical PRM through a
SLAM-mapped building; one long trajectory, repeated five times, arrived 40% of the time
from the uniform roadmap and 100% from the critical one, which it credits to the
critical roadmap's fewer, more spread-out waypoints. Here the building is a real SLAM
map never trained on (``tb3_office_raw`` by default), the robot the simulated disc with
the shipped policy and its noise model, and the criticality model the physical preset's
(an 8 m image, two training floors). One roadmap of each kind answers the same
``pairs`` long-range problems; each returned path is executed ``executions`` times,
waypoint to waypoint. ``benchmarks/bench_physical_analogue.py`` runs it.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cprm.bench.floors import UNIFORM, critical_default, report_file
from cprm.errors import CprmInputError


@dataclass
class ExecutionComparisonConfig:
    """The building, the two roadmaps' budgets, the problems and the repetitions."""

    map: str = "tb3_office_raw"
    #: The uniform roadmap's edge rule: ``prm-rl`` (within r_n, as the floor bench's
    #: baseline) or ``prm-rl-range`` (as far as the policy reaches, PRM-RL's own rule).
    uniform: str = "prm-rl"
    uniform_n: int = 200
    critical_n: int = 200
    pairs: int = 6
    min_distance: float = 8.0
    executions: int = 20
    seed: int = 0
    policy: str = "office-ppo"
    model: str = "office-prmrl-physical-compact"
    #: Metres between the critical roadmap's critical states.
    separation: float = dataclasses.field(default_factory=lambda: critical_default("separation"))

    def __post_init__(self) -> None:
        for name in ("uniform_n", "critical_n", "pairs", "executions"):
            if getattr(self, name) < 1:
                raise CprmInputError(f"{name} must be >= 1, got {getattr(self, name)}", field=name)
        if self.uniform not in UNIFORM:
            raise CprmInputError(f"uniform must be one of {', '.join(UNIFORM)}, got {self.uniform!r}", field="uniform")
        from cprm.maps import map_path

        map_path(self.map)


def compare_executions(cfg: ExecutionComparisonConfig) -> dict[str, Any]:
    """Build both roadmaps, plan every pair on each and execute each path; the report
    (JSON-ready, traces included for the figure)."""
    import torch
    from threadpoolctl import threadpool_limits

    from cprm.bench.floors import floor, make_planner, problems
    from cprm.nav.floors import FloorSet
    from cprm.nav.policy import load_policy
    from cprm.nav.rollout import execute_path
    from cprm.planners.prm_rl import PRMRLConfig

    torch.set_num_threads(1)
    world = floor(0, cfg.map)
    policy = load_policy(cfg.policy)
    pairs = problems(0, cfg.pairs, cfg.min_distance, cfg.map)
    floors = FloorSet([world], policy.config.robot.radius, PRMRLConfig.node_margin)
    kinds = [cfg.uniform, "critical-prm-rl"]
    report: dict[str, Any] = {"config": asdict(cfg), "kinds": kinds, "pairs": pairs.tolist(), "roadmaps": {}}
    with threadpool_limits(1):
        for k, kind in enumerate(kinds):
            n = cfg.uniform_n if kind in UNIFORM else cfg.critical_n
            planner = make_planner(kind, world, policy, floors, n, cfg.seed, cfg.model, separation=cfg.separation)
            planner.build()
            build_s = planner.build_.timings["build"]  # as the floor bench counts it
            runs = []
            for i, (s, g) in enumerate(pairs):
                r = planner.plan(s, g)
                run: dict[str, Any] = {"success": bool(r.success), "query_s": r.timings["query"]}
                if r.success:
                    rng = np.random.default_rng([cfg.seed, i, k])
                    ex = execute_path(policy, floors, 0, r.path, cfg.executions, rng)
                    run.update(path=r.path[:, :2].tolist(), cost=float(r.cost), arrived=int(ex.reached.sum()),
                               collided=int(ex.collided.sum()), seconds=float(ex.seconds[ex.reached].mean())
                               if ex.reached.any() else None,
                               traces=[t[:, :2].round(3).tolist() for t in ex.traces],
                               reached=ex.reached.tolist())
                runs.append(run)
            report["roadmaps"][kind] = {"n": planner.config.n, "build_s": build_s, "radius": planner.build_.radius,
                                        "critical": int(len(getattr(planner, "critical_", []))),
                                        "edges": planner.roadmap_.n_edges, "runs": runs}
    return report


def summary_lines(report: dict[str, Any]) -> list[str]:
    """The per-pair table and the totals of a report."""
    cfg, kinds = report["config"], report["kinds"]
    k = cfg["executions"]
    heads = " | ".join(f"{kind}: waypoints, cost (m), arrived" for kind in kinds)
    lines = [f"| pair | distance (m) | {heads} |", "|---|---|" + "---|" * len(kinds)]
    totals = {kind: [0, 0] for kind in kinds}
    for i, (s, g) in enumerate(report["pairs"]):
        cells = []
        for kind in kinds:
            run = report["roadmaps"][kind]["runs"][i]
            totals[kind][1] += k
            if not run["success"]:
                cells.append("no path")
                continue
            totals[kind][0] += run["arrived"]
            cells.append(f"{len(run['path'])}, {run['cost']:.1f}, {run['arrived']}/{k}")
        lines.append(f"| {i} | {np.linalg.norm(np.subtract(g, s)):.1f} | " + " | ".join(cells) + " |")
    lines.append("")
    for kind in kinds:
        rm = report["roadmaps"][kind]
        got, of = totals[kind]
        solved = sum(r["success"] for r in rm["runs"])
        lines.append(f"{kind}: n={rm['n']} ({rm['critical']} critical), links within {rm['radius']:.2f} m, "
                     f"{rm['edges']} edges, built in "
                     f"{rm['build_s']:.1f} s; {solved}/{len(rm['runs'])} pairs planned; {got}/{of} executions "
                     f"arrived ({got / of:.0%}, a pair without a path counting as {k} failures)")
    return lines


def plot_comparison(path_png: str | Path, report: dict[str, Any]) -> None:
    """Two panels like the paper's robot figure: each roadmap's executed runs over the map,
    one colour per pair, planned waypoints as stars, failed runs ending in a cross."""
    from cprm.bench.floors import floor
    from cprm.plots import draw_world, plt

    world = floor(0, report["config"]["map"])
    free = np.argwhere(~world.blocked)  # the map's known part: most SLAM maps are mostly unknown
    lo = world.origin + world.resolution * free.min(axis=0) - 0.5
    hi = world.origin + world.resolution * (free.max(axis=0) + 1) + 0.5
    fig, axes = plt.subplots(1, len(report["kinds"]), figsize=(11, 6.5), layout="constrained")
    colours = plt.get_cmap("tab10")
    for ax, kind in zip(axes, report["kinds"]):
        draw_world(ax, world)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        rm = report["roadmaps"][kind]
        got = 0
        for i, run in enumerate(rm["runs"]):
            if not run["success"]:
                continue
            c = colours(i % 10)
            got += run["arrived"]
            for trace, ok in zip(run["traces"], run["reached"]):
                t = np.asarray(trace)
                ax.plot(t[:, 0], t[:, 1], "-", color=c, lw=0.6, alpha=0.5)
                if not ok:
                    ax.plot(t[-1, 0], t[-1, 1], "x", color="black", ms=5, zorder=6)
            p = np.asarray(run["path"])
            ax.plot(p[:, 0], p[:, 1], "*", color=c, mec="black", mew=0.4, ms=9, zorder=7)
        of = len(rm["runs"]) * report["config"]["executions"]
        ax.set_title(f"{kind}, n={rm['n']}: {got}/{of} runs arrived", fontsize=10)
    fig.suptitle(f"map {report['config']['map']}: the same {len(report['pairs'])} problems, each path executed "
                 f"{report['config']['executions']}x with the noisy policy (stars: planned waypoints)", fontsize=10)
    fig.savefig(path_png, dpi=120)
    plt.close(fig)


def run_execution_comparison(cfg: ExecutionComparisonConfig, out: str | Path) -> str:
    """Run the comparison, write ``out`` + ``.txt``/``.json``/``.png``; return the text."""
    t0 = time.perf_counter()
    report = compare_executions(cfg)
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "\n".join([f"Execution comparison on map {cfg.map}: {cfg.pairs} problems >= {cfg.min_distance:g} m apart, "
                      f"policy {cfg.policy}, model {cfg.model}, each path executed {cfg.executions}x; "
                      f"{time.perf_counter() - t0:.0f} s wall, one core", "", *summary_lines(report)]) + "\n"
    report_file(path, ".txt").write_text(text)
    report_file(path, ".json").write_text(json.dumps(report) + "\n")
    plot_comparison(report_file(path, ".png"), report)
    return text
