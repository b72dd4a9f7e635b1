"""Critical PRM-RL against uniform PRM-RL on a held-out office floor (the paper's Sec. V-C).

One floor never trained on (office seed 2000 by default, a test floor of the policy)
and ``problems`` start/goal pairs in its largest region, at least ``min_distance``
apart (farther than one policy edge). For every method and budget n, one roadmap per
seed is built and answers every problem. Per (method, n): success rate over problems
and seeds, mean computation time (build plus the mean query), mean path cost of
successes, and the success of executing each returned path ``executions`` times with
the noisy policy (waypoint to waypoint). Then the time each method needs to reach a
success rate, interpolated on log time between budgets, and its ratio to uniform
PRM-RL, with a bootstrap interval of each ratio and the problems no method solves in
half its runs (:mod:`cprm.bench.curves`): near a curve's plateau one problem moves a
time-to-90% ratio a lot, and the interval says how much.

Methods (the same policy, 20/20 rollout rule, early-stopping edge tests and start/goal
linking within the policy's range for all):

- ``prm-rl``: uniform nodes linked within r_n (the PRM* radius of n nodes over the
  floor's free area, at most the policy's 5 m range);
- ``prm-rl-range``: uniform nodes linked as far as the policy reaches (5 m), PRM-RL's
  own rule: many more edge tests than ``prm-rl``, a better-connected roadmap;
- ``critical-prm-rl``: λ·log n nodes drawn by the model (office-prmrl-compact) from Γ·n
  candidates, at least ``separation`` apart (the planner's 1.5 m; 0: the paper's plain
  draw), and linked as far as the policy reaches, the rest within r_n;
- ``critical-prm-rl-sl``: the same with the SL model (office-prmrl-sl);
- ``critical-local-prm-rl``: the model's nodes linked within r_n only.

``benchmarks/bench_critical_prm_rl.py`` runs the full comparison, ``cprm demo --family
office`` a small one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cprm.bench.curves import bootstrap_ratios, hard_problems, interval_lines, paired_cost_lines, time_to
from cprm.errors import CprmInputError
from cprm.io import atomic_write_text
from cprm.worlds.grid import GridWorld

METHODS = ("prm-rl", "prm-rl-range", "critical-prm-rl", "critical-prm-rl-sl", "critical-local-prm-rl")
#: The uniform baselines the learned methods' times are compared with.
UNIFORM = ("prm-rl", "prm-rl-range")
#: The held-out floor's side (m) and clutter: the labelled floors' clutter (they are 20-25 m
#: a side), at their largest size. A larger side asks how the methods scale to a building
#: bigger than any trained on.
FLOOR_SIZE = 25.0
CLUTTER = 8.0


@dataclass
class FloorBenchConfig:
    """One comparison: the floor, the problems, the budgets and the methods."""

    floor_seed: int = 2000
    #: The office floor's side in metres (ignored with ``map``).
    floor_size: float = FLOOR_SIZE
    problems: int = 50
    min_distance: float = 8.0
    ns: tuple[int, ...] = (100, 200, 300, 400)
    seeds: tuple[int, ...] = (0,)
    methods: tuple[str, ...] = tuple(m for m in METHODS if m != "prm-rl-range")
    policy: str = "office-ppo"
    model: str = "office-prmrl-compact"
    sl_model: str = "office-prmrl-sl"
    executions: int = 5
    workers: int = 1
    #: Budgets run for ``prm-rl`` only, beyond ``ns`` (uniform needs more nodes to reach
    #: the success rates Critical PRM-RL reaches).
    uniform_ns: tuple[int, ...] = ()
    #: Budgets run for ``prm-rl-range`` only, beyond ``ns``.
    range_ns: tuple[int, ...] = ()
    #: A shipped real map (:data:`cprm.maps.MAPS`) to plan on instead of the office floor
    #: ``floor_seed`` (the physical-experiment analogue plans on ``tb3_office_raw``).
    map: str | None = None
    #: λ of the learned methods (``None``: each model's preset, 15 for the floor models).
    lam: float | None = None
    #: Metres between the learned methods' critical states (``CriticalPRMRLConfig.separation``).
    separation: float = dataclasses.field(default_factory=lambda: critical_default("separation"))
    #: Bootstrap resamples behind the report's intervals of the time ratios (0: none).
    bootstrap: int = 2000
    #: Success rates the report gives each method's time to (a hard map whose curves end
    #: below 50% needs lower ones).
    levels: tuple[float, ...] = (0.5, 0.75, 0.9)
    #: Success rates whose time ratios get bootstrap intervals.
    interval_levels: tuple[float, ...] = (0.75, 0.9)

    def __post_init__(self) -> None:
        for name in ("ns", "seeds", "methods", "uniform_ns", "range_ns", "levels", "interval_levels"):
            values = getattr(self, name)
            if not isinstance(values, (tuple, list)):
                raise CprmInputError(f"{name} must be a sequence, got {values!r}", field=name)
            setattr(self, name, tuple(values))
        unknown = sorted(set(self.methods) - set(METHODS))
        if unknown:
            raise CprmInputError(f"unknown method {unknown[0]!r}; methods: {', '.join(METHODS)}", field="methods")
        if not self.methods or len(set(self.methods)) < len(self.methods):
            # a repeated method would run and report every one of its runs twice
            raise CprmInputError(f"methods must be distinct and at least one, got {self.methods!r}", field="methods")
        for name, least in (("problems", 1), ("workers", 1), ("executions", 0), ("bootstrap", 0)):
            value = getattr(self, name)
            if not _integer(value) or value < least:
                raise CprmInputError(f"{name} must be an integer >= {least}, got {value!r}", field=name)
        if not _number(self.floor_size) or self.floor_size <= 0:
            raise CprmInputError(f"floor_size must be a side in metres > 0, got {self.floor_size!r}", field="floor_size")
        for name in ("ns", "seeds"):
            if not getattr(self, name):
                raise CprmInputError(f"{name} must not be empty", field=name)
        for name in ("ns", "uniform_ns", "range_ns"):
            values = getattr(self, name)
            if not all(_integer(v) and v >= 1 for v in values):
                raise CprmInputError(f"{name} must be node budgets (integers >= 1), got {values!r}", field=name)
        if not all(_integer(v) and v >= 0 for v in self.seeds) or len(set(self.seeds)) < len(self.seeds):
            # a repeated seed would count one roadmap twice and narrow the intervals
            raise CprmInputError(f"seeds must be distinct integers >= 0, got {self.seeds!r}", field="seeds")
        for name in ("levels", "interval_levels"):
            values = getattr(self, name)
            if (not values or not all(_number(v) and 0 < v <= 1 and abs(100 * v - round(100 * v)) < 1e-6
                                          for v in values)
                    or len({round(100 * v) for v in values}) < len(values)):
                # the report names and keys each level in whole percent, so each must be one
                raise CprmInputError(f"{name} must be distinct success rates in (0, 1] in whole percent, got "
                                     f"{values!r}", field=name)
        for name, extra, method in (("uniform_ns", self.uniform_ns, "prm-rl"),
                                    ("range_ns", self.range_ns, "prm-rl-range")):
            if extra and method not in self.methods:
                raise CprmInputError(f"{name} gives budgets to {method}, which is not among the methods", field=name)
        from cprm.planners.critical_prm_rl import CriticalPRMRLConfig

        CriticalPRMRLConfig(lam=self.lam, separation=self.separation)  # the planner's own checks, before any run
        if self.map is not None:
            from cprm.maps import map_path

            map_path(self.map)  # an unknown name fails here, before any run

    @property
    def models(self) -> tuple[str, ...]:
        """The models the methods use."""
        used = {model_field(m) for m in self.methods}
        return tuple(getattr(self, f) for f in ("model", "sl_model") if f in used)

    def digests(self) -> dict[str, str]:
        """SHA-256 of the policy's and each used model's file: a resumed report reuses runs
        only of the same weights, not merely of the same names."""
        import hashlib

        from cprm.learning.model import read_model_file
        from cprm.policies import read_policy_file

        out = {self.policy: hashlib.sha256(read_policy_file(self.policy)[1]).hexdigest()}
        out.update({m: hashlib.sha256(read_model_file(m)[1]).hexdigest() for m in self.models})
        return out

    @property
    def floor_name(self) -> str:
        return floor_name(self.floor_seed, self.map)


def rates(text: str) -> tuple[float, ...]:
    """Comma-separated success rates, as the bench scripts' ``--levels`` take them
    (argparse turns the ValueError of a non-number into a one-line usage error)."""
    return tuple(float(v) for v in text.split(","))


def integers(text: str) -> tuple[int, ...]:
    """Comma-separated integers (budgets, seeds) for the bench scripts; ``""`` is none
    (argparse turns the ValueError of a non-integer into a one-line usage error)."""
    return tuple(int(v) for v in text.split(",")) if text else ()


def run_script(parser: argparse.ArgumentParser, job: Callable[[argparse.Namespace], None],
               argv: list[str] | None = None) -> None:
    """Run a bench script's ``job`` on ``argv`` (default: the command line): bad input ends
    as one line on stderr and exit status 2, as in argparse's own errors, its config
    field named as the flag the user typed (``--levels``, not ``levels``) where the
    script has one."""
    args = parser.parse_args(argv)
    try:
        job(args)
    except CprmInputError as exc:
        flags = {a.dest: a.option_strings[0] for a in parser._actions if a.option_strings}
        parser.exit(2, f"{parser.prog}: error: {exc.with_flag(flags)}\n")


def _integer(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)


def critical_default(name: str) -> Any:
    """The default of :class:`~cprm.planners.critical_prm_rl.CriticalPRMRLConfig`'s field
    ``name`` (bench configs record it, so that a report says what it ran)."""
    from cprm.planners.critical_prm_rl import CriticalPRMRLConfig

    return CriticalPRMRLConfig.__dataclass_fields__[name].default


def model_field(method: str) -> str | None:
    """The config field naming the model a bench ``method`` plans with (``None``: uniform)."""
    if method in UNIFORM:
        return None
    return "sl_model" if method.endswith("-sl") else "model"


REPORT_SUFFIXES = (".txt", ".json", ".png")


def report_file(out: str | Path, suffix: str) -> Path:
    """The report ``out``'s file with ``suffix`` (one of :data:`REPORT_SUFFIXES`). Only
    those suffixes are replaced: ``Path.with_suffix`` would turn ``sep1.5`` into
    ``sep1.txt``, and two reports into one."""
    path = Path(out)
    base = path.with_suffix("") if path.suffix in REPORT_SUFFIXES else path
    return base.with_name(base.name + suffix)


def floor_name(seed: int, map_name: str | None = None) -> str:
    """How reports and errors name the bench's floor."""
    return f"map {map_name}" if map_name is not None else f"office seed {seed}"


def floor(seed: int, map_name: str | None = None, size: float = FLOOR_SIZE) -> GridWorld:
    """The bench's floor: office floor ``seed``, ``size`` m a side, or the shipped map ``map_name``."""
    if map_name is not None:
        from cprm.maps import load_map

        return load_map(map_name)
    from cprm.worlds import generate_world

    world = generate_world("office", seed, {"size_min": size, "size_max": size, "clutter": CLUTTER})
    assert isinstance(world, GridWorld)
    return world


def problems(seed: int, count: int, min_distance: float, map_name: str | None = None,
             size: float = FLOOR_SIZE) -> np.ndarray:
    """``count`` start/goal pairs ``[count, 2, 2]`` in the largest region of :func:`floor`."""
    from cprm.nav.floors import FloorSet

    fs = FloorSet([floor(seed, map_name, size)], 0.3, 0.1)
    labels, counts = np.unique(fs.free_region, return_counts=True)
    cells = fs.free_xy[fs.free_region == labels[counts.argmax()]]
    rng = np.random.default_rng(12345)
    a = cells[rng.integers(len(cells), size=(100 * count, 2))]
    far = np.flatnonzero(np.linalg.norm(a[:, 0] - a[:, 1], axis=1) >= min_distance)
    if len(far) < count:
        raise CprmInputError(f"{floor_name(seed, map_name)}: too few start/goal pairs {min_distance:g} m apart in its largest "
                             "region; lower min_distance", field="min_distance")
    return a[far[:count]]


def make_planner(method: str, world: GridWorld, policy: Any, floors: Any, n: int, seed: int,
                 model: str | None = None, lam: float | None = None, separation: float | None = None) -> Any:
    """One roadmap of a bench ``method`` (the rules in this module's docstring), unbuilt;
    ``model`` names the criticality model of a learned method, ``lam`` overrides its λ
    and ``separation`` the spacing of its critical states (``None``: the planner's)."""
    from cprm.learning.model import load_model
    from cprm.planners.critical_prm_rl import CriticalPRMRL, CriticalPRMRLConfig, floor_radius
    from cprm.planners.prm_rl import PRMRL, PRMRLConfig

    if method in UNIFORM:
        radius = floor_radius(floors, n, PRMRLConfig.max_edge_length) if method == "prm-rl" else None
        return PRMRL(world, policy, PRMRLConfig(n=n, seed=seed, radius=radius), floors)
    if model is None:
        raise CprmInputError(f"method {method} needs a criticality model", field="model")
    local = method == "critical-local-prm-rl"
    config = CriticalPRMRLConfig(n=n, seed=seed, lam=lam, critical_connection="radius" if local else "global",
                                 separation=critical_default("separation") if separation is None else separation)
    return CriticalPRMRL(world, policy, load_model(model), config, floors)


def run_one(method: str, n: int, seed: int, args: dict[str, Any],
            planner_for: Callable[[GridWorld, Any, Any], Any] | None = None) -> dict[str, Any]:
    """Build one roadmap and answer every problem with it. ``planner_for(world, policy,
    floors)`` makes the unbuilt planner instead of :func:`make_planner` (a bench of a
    planner this module does not name, such as the oracle's)."""
    import torch
    from threadpoolctl import threadpool_limits

    from cprm.nav.floors import FloorSet
    from cprm.nav.policy import load_policy
    from cprm.nav.rollout import execute_path
    from cprm.planners.prm_rl import PRMRLConfig

    torch.set_num_threads(1)
    size = args["floor_size"]
    world = floor(args["floor_seed"], args["map"], size)
    policy = load_policy(args["policy"])
    pairs = problems(args["floor_seed"], args["problems"], args["min_distance"], args["map"], size)
    with threadpool_limits(1):
        floors = FloorSet([world], policy.config.robot.radius, PRMRLConfig.node_margin)
        field = model_field(method)
        planner = (planner_for(world, policy, floors) if planner_for is not None else
                   make_planner(method, world, policy, floors, n, seed, args[field] if field else None, args["lam"],
                                args["separation"]))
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


def network_cost(models: list[str], world: GridWorld) -> list[str]:
    """Seconds per candidate of each model's network on one core (untrained weights: the
    cost does not depend on them)."""
    import torch

    from cprm.learning.model import CriticalityModel
    from cprm.learning.preset import load_preset
    from cprm.nav.floors import FloorSet

    torch.set_num_threads(1)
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


def cost_presets(cfg: FloorBenchConfig) -> list[str]:
    """The presets whose network cost a report prints: the model's, after the paper-size
    network's that it is the compact variant of."""
    from cprm.learning.preset import preset_names

    names = [cfg.model.removesuffix("-compact")] if cfg.model.endswith("-compact") else []
    return [n for n in (*names, cfg.model) if n in preset_names()]


def summarise(results: list[dict[str, Any]], methods: list[str],
              levels: tuple[float, ...] = FloorBenchConfig.levels) -> tuple[list[str], dict[str, Any]]:
    """The report's table (success, time and cost per method and budget) and each method's
    time to each of ``levels``, with its ratio to the uniform baselines'."""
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
    lines += ["", "| method | " + " | ".join(f"time to {r:.0%}" for r in levels) + " |",
              "|---|" + "---|" * len(levels)]
    reach = {m: {f"{r:.2f}": time_to(r, curves.get(m, [])) for r in levels} for m in methods}
    for method in methods:
        cells = []
        for key, t in reach[method].items():
            bases = [(u, reach[u][key]) for u in UNIFORM if u in reach and method not in UNIFORM]
            if t is None:
                cells.append("not reached")
            else:
                ratios = [f"{u}: not reached" if b is None else f"{b / t:.1f}x sooner than {u}" if b >= t
                          else f"{t / b:.1f}x later than {u}" for u, b in bases]
                cells.append(f"{t:.1f} s" + (f" ({', '.join(ratios)})" if ratios else ""))
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return lines, {"table": table, "time_to": reach}


def compared_pairs(methods: list[str]) -> list[tuple[str, str]]:
    """(method, baseline) pairs a report compares: every learned method against each
    uniform baseline, and the other learned methods against ``critical-prm-rl`` too
    (where the SL ablation should fall behind it)."""
    learned = [m for m in methods if m not in UNIFORM]
    pairs = [(m, u) for m in learned for u in UNIFORM if u in methods]
    if "critical-prm-rl" in methods:
        pairs += [(m, "critical-prm-rl") for m in learned if m != "critical-prm-rl"]
    return pairs


def confidence_lines(results: list[dict[str, Any]], methods: list[str], rounds: int,
                     summary: dict[str, Any], levels: tuple[float, ...] = FloorBenchConfig.interval_levels) -> list[str]:
    """The report's intervals of the time ratios, its path costs on the problems both
    methods of a pair solve, and its hard problems; the intervals and hard problems go
    into ``summary`` too (an infinite bound as ``null``)."""
    pairs = compared_pairs(methods)
    intervals = bootstrap_ratios(results, pairs, levels, rounds) if rounds and pairs else []
    costs = paired_cost_lines(results, pairs)
    hard = hard_problems(results, methods)
    summary["intervals"] = [{k: (v if not isinstance(v, float) or math.isfinite(v) else None)
                             for k, v in asdict(iv).items()} for iv in intervals]
    summary["hard_problems"] = hard
    lines = (interval_lines(intervals, rounds) if intervals else []) + costs
    if hard:
        problems = len(results[0]["problems"])
        lines += ["", f"Problems every method solves in under half its runs at its largest budget: "
                  f"{', '.join(map(str, hard))} ({len(hard)} of {problems})."]
    return lines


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


#: What a report from before a field existed ran with.
LEGACY = {"separation": 0.0, "floor_size": FLOOR_SIZE}
#: Config fields that change what any (method, n, seed) run measures.
RUN_FIELDS = ("floor_seed", "floor_size", "map", "problems", "min_distance", "policy", "executions")


def run_fields(method: str) -> tuple[str, ...]:
    """The config fields a run of ``method`` depends on: a uniform run does not depend on
    the models, λ or the spacing, so a report made with another model can lend its
    uniform runs."""
    field = model_field(method)
    return RUN_FIELDS if field is None else (*RUN_FIELDS, field, "lam", "separation")


#: What each run of a report holds, and each of its problems (:func:`run_one`).
RUN_KEYS = ("method", "n", "seed", "build_s", "link_radius", "critical", "predict_s", "problems")
PROBLEM_KEYS = ("success", "cost", "query_s", "executed")


def read_report(path: Path, field: str = "reuse") -> dict[str, Any]:
    """An earlier report's JSON, refused in one line, naming the file (and ``field``, the
    option that named it), unless it holds runs of this bench's shape (so a bad report
    fails before hours of new runs, not after them)."""
    try:
        old = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CprmInputError(f"{path}: not a floor-bench report ({exc})", field=field) from None
    if not isinstance(old, dict) or not isinstance(old.get("runs", []), list):
        raise CprmInputError(f"{path}: not a floor-bench report (no list of runs)", field=field)
    for key in ("config", "digests"):
        if not isinstance(old.get(key, {}), dict):
            raise CprmInputError(f"{path}: not a floor-bench report ({key} is not a table)", field=field)
    for k, r in enumerate(old.get("runs", [])):
        missing = [key for key in RUN_KEYS if not isinstance(r, dict) or key not in r]
        if not missing and not (isinstance(r["problems"], list)
                                and all(isinstance(p, dict) and set(PROBLEM_KEYS) <= p.keys() for p in r["problems"])):
            missing = [f"problems[].{key}" for key in PROBLEM_KEYS]
        if missing:
            raise CprmInputError(f"{path}: run {k} lacks {', '.join(missing)}", field=field)
        if not (isinstance(r["method"], str) and _integer(r["n"]) and _integer(r["seed"])):
            raise CprmInputError(f"{path}: run {k} needs a method name and integer n and seed, got "
                                 f"{r['method']!r}, {r['n']!r}, {r['seed']!r}", field=field)
    return old


def reusable_runs(old: dict[str, Any], path: Path, spec: dict[str, Any], digests: dict[str, str],
                  field: str = "reuse") -> dict[tuple[str, int, int], dict[str, Any]]:
    """Runs of ``old``, the report read from ``path``, whose method depends only on
    fields and weights it shares with ``spec`` (a report from before digests were
    recorded is matched by names; one from before ``lam`` was a field ran each model's
    preset λ, and one from before ``separation``, plain draws: :data:`LEGACY`)."""
    config, old_digests = old.get("config", {}), old.get("digests", {})

    def same(method: str) -> bool:
        if method not in METHODS:
            return False
        model = model_field(method)
        weights = [spec["policy"]] + ([spec[model]] if model else [])
        return (all(config.get(k, LEGACY.get(k)) == spec[k] for k in run_fields(method))
                and all(old_digests.get(w, digests.get(w)) == digests.get(w) for w in weights))

    runs = {(r["method"], r["n"], r["seed"]): r for r in old.get("runs", []) if same(r["method"])}
    for (method, n, seed), r in runs.items():
        if len(r["problems"]) != spec["problems"]:
            raise CprmInputError(f"{path}: run {method} n={n} seed={seed} answers {len(r['problems'])} problems, "
                                 f"not {spec['problems']}", field=field)
    return runs


def _why_none_lent(old: dict[str, Any], spec: dict[str, Any]) -> str:
    """What keeps the report ``old``, which lends no run, apart from this one, for its
    error; and which of its methods this run leaves out (its uniform runs are usually what
    a report made with another model has to lend)."""
    config = old.get("config", {})
    fields = dict.fromkeys(k for m in spec["methods"] for k in run_fields(m))  # in order, once each
    why = next((f"its {key} is {config.get(key, LEGACY.get(key))!r}, this run's {spec[key]!r}" for key in fields
                if config.get(key, LEGACY.get(key)) != spec[key]),
               "none of its runs matches this run's methods, budgets, seeds, models or weights")
    left_out = sorted({r["method"] for r in old.get("runs", [])} - set(spec["methods"]))
    return why + (f"; it holds runs of {', '.join(left_out)}, which this run's methods leave out" if left_out else "")


def run_floor_bench(cfg: FloorBenchConfig, out: str | Path, resume: bool = False,
                    reuse: tuple[str | Path, ...] = ()) -> str:
    """Run the comparison, write ``out`` + ``.txt``/``.json``/``.png``; return the report text.
    ``resume`` reuses the runs of an earlier report there made with the same floor,
    problems and models, and runs only the missing (method, n, seed); ``reuse`` names
    other reports (``.json``) whose runs count by the same rule (``out``'s win). Each
    run is saved to ``out.json`` as it ends, so ``resume`` picks up after a crash."""
    spec = asdict(cfg)
    path = Path(out)
    extra = {"prm-rl": cfg.uniform_ns, "prm-rl-range": cfg.range_ns}
    budgets = {m: sorted(set(cfg.ns) | set(extra.get(m, ()))) for m in cfg.methods}
    tasks = [(m, n, s) for m in cfg.methods for n in budgets[m] for s in cfg.seeds]
    digests = cfg.digests()
    done: dict[tuple[str, int, int], dict[str, Any]] = {}
    lent: list[Path] = []
    for other in map(Path, reuse):
        if not other.exists():
            raise CprmInputError(f"{other}: no such report to reuse runs from", field="reuse")
        old = read_report(other)
        runs = {k: r for k, r in reusable_runs(old, other, spec, digests).items() if k in tasks}
        if not runs:
            raise CprmInputError(f"{other}: lends no runs to this report ({_why_none_lent(old, spec)})", field="reuse")
        done.update(runs)
        lent.append(other)
    previous = report_file(path, ".json")
    if resume and previous.exists():
        done.update(reusable_runs(read_report(previous, "resume"), previous, spec, digests, field="resume"))
    todo = [t for t in tasks if t not in done]
    reused_count = len(tasks) - len(todo)
    path.parent.mkdir(parents=True, exist_ok=True)

    def keep(run: dict[str, Any]) -> None:
        done[(run["method"], run["n"], run["seed"])] = run
        partial = {"config": spec, "digests": digests, "runs": [done[t] for t in tasks if t in done]}
        atomic_write_text(report_file(path, ".json"), json.dumps(partial, indent=1) + "\n")  # a kill mid-save keeps the last

    t0 = time.perf_counter()
    if cfg.workers == 1 or len(todo) <= 1:
        for m, n, s in todo:
            keep(run_one(m, n, s, spec))
    else:
        from concurrent.futures import as_completed

        from cprm.processes import process_pool

        failure: BaseException | None = None
        with process_pool(cfg.workers) as pool:
            futures = [pool.submit(run_one, m, n, s, spec) for m, n, s in todo]
            for future in as_completed(futures):
                if future.cancelled():
                    continue
                if future.exception() is None:
                    keep(future.result())
                elif failure is None:
                    # the runs under way or already queued finish and are saved; the rest never start
                    failure = future.exception()
                    for queued in futures:
                        queued.cancel()
        if failure is not None:
            raise failure
    wall = time.perf_counter() - t0
    results = [done[t] for t in tasks]
    seeds = ",".join(map(str, cfg.seeds))
    where = (cfg.floor_name if cfg.map is not None
             else f"{cfg.floor_name} ({cfg.floor_size:g} m, clutter {CLUTTER:g})")
    title = (f"{where}, {cfg.problems} problems >= {cfg.min_distance:g} m apart, seeds {seeds}, policy {cfg.policy}")
    lines, summary = summarise(results, list(cfg.methods), cfg.levels)
    lines += confidence_lines(results, list(cfg.methods), cfg.bootstrap, summary, cfg.interval_levels)
    cost = network_cost(cost_presets(cfg), floor(cfg.floor_seed, cfg.map, cfg.floor_size))
    sources = " and ".join([*(report_file(r, "").name for r in lent), *(["the previous report"] if resume else [])])
    reused = f", {reused_count} runs reused from {sources}" if reused_count else ""
    models = f"models {' / '.join(cfg.models)}" if cfg.models else "no model"
    if cfg.lam is not None and cfg.models:
        models += f" at λ = {cfg.lam:g}"
    if cfg.separation and cfg.models:
        models += f", critical states >= {cfg.separation:g} m apart"
    text = "\n".join([f"Critical PRM-RL bench: {title}; {models}; "
                      f"paths executed {cfg.executions}x; {wall:.0f} s wall on {cfg.workers} worker(s){reused}", "",
                      *lines, "", *cost]) + "\n"
    report_file(path, ".txt").write_text(text)
    report = {"config": spec, "digests": digests, "runs": results, **summary}
    atomic_write_text(report_file(path, ".json"), json.dumps(report, indent=1) + "\n")
    plot(report_file(path, ".png"), summary["table"], list(cfg.methods), title)
    return text
