"""The benchmark of the paper's Fig. 4: every method on the same held-out problems.

A bench preset (``cprm/presets/bench/*.toml``) names the world family, the models, the
number of problems and each method's sweep: sample budgets n for the roadmap methods,
time budgets for OMPL. For every sweep point every method solves every problem once
(build the roadmap, answer the problem's query) and the run's computation time,
success and cost are recorded; :mod:`cprm.bench_stats` turns the runs into
``results.json`` and ``summary.json``.

* **Held-out problems.** World k is ``generate_world(family, seed_k)`` with seeds drawn
  from a stream of their own (``SeedSequence([TEST_STREAM, seed])``); any seed that
  generated a training world of a model in use is skipped, so no test world was seen
  in training. ``worlds=DIR`` uses the box-world files there and all their queries.
* **Comparable times.** Runs are single-threaded (``torch.set_num_threads(1)``, and
  ``threadpoolctl`` limits numpy's and scipy's BLAS/OpenMP pools to one thread); each
  method first solves problem 0 once untimed, so JIT compilation and lazy imports are
  not charged to the first run. The roadmap methods' time is ``timings["total"]`` of
  the plan (sampling, prediction with features, connection, search).
* **OMPL's budget sweep.** OMPL's PRM and PRM* stop at the first exact solution. One
  run per problem at the largest budget gives every smaller budget b too: the run
  succeeds within b iff it solved by time b, and then costs its solve time, else b.
* **Sweeps stop early** at the first point whose success rate reaches ``stop_at``.
* Every path found is checked by :func:`cprm.validation.validate_path` at a tenth of
  the planner's resolution (outside the timing); ``runs.json`` records each run and
  whether its path was valid.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from cprm.bench.example import choose_budgets, example_figure
from cprm.bench.passages import bridging, coverage
from cprm.bench.preset import BenchPreset
from cprm.bench.problems import Problem, held_out_problems, problems_from_folder, training_world_seeds
from cprm.bench.stats import PHASES, RunRecord, aggregate, headline_table, summarize
from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.io import atomic_write_text, make_output_dir, write_json
from cprm.learning.features import check_world
from cprm.learning.model import CriticalityModel, load_model
from cprm.planners.base import PRMConfig
from cprm.planners.registry import LEARNED, METHODS, OMPL_METHODS, POLICY_METHODS, ROADMAP_METHODS, config_class, make
from cprm.provenance import code_state, load_average, provenance
from cprm.validation import validate_path


@dataclass
class Outcome:
    success: bool
    time_s: float
    cost: float
    path: np.ndarray
    timings: dict[str, float]
    coverage: float | None = None
    bridging: float | None = None


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """Timed code runs single-threaded: torch's pool and the BLAS/OpenMP pools of numpy
    and scipy, restored afterwards."""
    torch_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        torch.set_num_threads(torch_threads)


def method_config(method: str, n: int, seed: int, overrides: dict[str, Any]) -> PRMConfig:
    """The config of one run: the method's own config class, the preset's overrides."""
    try:
        return config_class(method)(n=n, seed=seed, **overrides)
    except TypeError as exc:
        raise CprmInputError(f"[configs.{method}]: {exc}") from None


def run_roadmap(method: str, checker: CollisionChecker, problem: Problem, config: PRMConfig,
                model: CriticalityModel | None) -> Outcome:
    """Build ``method`` on a freshly prepared world and solve one problem.

    The world's lazy collision structures are dropped first, so every run pays for its
    own world preparation, as a planner facing a new world does. Coverage and bridging
    (:mod:`cprm.bench.passages`) are measured after the timing.
    """
    checker.world.clear_caches()
    planner = make(method, checker, config, model)
    r = planner.plan(problem.start, problem.goal)
    critical = getattr(planner, "critical_", None)
    cover = None if critical is None else coverage(checker.world, r.roadmap.nodes[critical])
    return Outcome(r.success, r.timings["total"], r.cost, r.path, r.timings, cover, bridging(checker.world, r.roadmap))


def run_seed(seed: int, problem: int, point: int, method: int, repeat: int = 0) -> int:
    """A run's seed, a pure function of where it sits in the benchmark (a first run of a
    problem has the seed it had before runs were repeated)."""
    key = [seed, problem, point, method] + ([repeat] if repeat else [])
    return int(np.random.SeedSequence(key).generate_state(1)[0])


def run_slots(problems: int, repeats: int) -> list[tuple[int, int]]:
    """``(repeat, problem)`` of each run at a sweep point; slot ``r * problems + k`` is
    the ``r``-th run of problem ``k``, so the first ``problems`` slots are the runs of
    an unrepeated benchmark."""
    return [(r, k) for r in range(repeats) for k in range(problems)]


def slot_labels(labels: list[str], repeats: int) -> list[str]:
    """Labels of the run slots: a problem's own for its first run, then ``label #r``."""
    return [label if r == 0 else f"{label} #{r}" for r in range(repeats) for label in labels]




def _check_methods(methods: list[str], preset: BenchPreset) -> list[str]:
    if not methods:
        raise CprmInputError("no methods to benchmark")
    unknown = [m for m in methods if m not in METHODS or m in POLICY_METHODS]
    if unknown:
        known = [m for m in METHODS if m not in POLICY_METHODS]
        raise CprmInputError(f"unknown method {unknown[0]!r}; methods: {', '.join(known)}", field="methods")
    repeated = sorted({m for m in methods if methods.count(m) > 1})
    if repeated:
        raise CprmInputError(f"method {repeated[0]!r} is listed twice")
    missing = [m for m in methods if m in ROADMAP_METHODS and m not in preset.sweeps]
    if missing:
        raise CprmInputError(f"bench preset {preset.name} has no sweep for method {missing[0]!r}")
    no_model = [m for m in methods if m in LEARNED and m not in preset.models]
    if no_model:
        raise CprmInputError(f"bench preset {preset.name} names no model for method {no_model[0]!r} (add it to [models])")
    return methods


@dataclass
class BenchResult:
    results: dict[str, Any]
    summary: dict[str, Any]
    runs: list[dict[str, Any]]
    skipped: dict[str, str]
    files: list[Path]
    table: str


def run_benchmark(
    preset: BenchPreset,
    out: str | Path,
    methods: list[str] | None = None,
    problems: int | None = None,
    seed: int = 0,
    worlds: str | Path | None = None,
    sweep_override: list[int] | None = None,
    progress: Callable[[str], None] = print,
    repeats: int = 1,
) -> BenchResult:
    """Run the benchmark and write results.json, summary.json, runs.json, ompl.log and plots
    (with the Fig. 2 example on problem 0 when a learned method ran on generated worlds).

    ``repeats`` runs every method ``repeats`` times on each problem, with other run
    seeds; each run counts as one in the success rates and mean times (``results.json``
    then holds ``problems * repeats`` runs per point), which narrows the estimate of a
    time to a success level that one run per problem leaves uncertain.
    """
    if not (isinstance(repeats, int) and repeats >= 1):
        raise CprmInputError(f"repeats must be a positive integer, got {repeats!r}", field="repeats")
    from cprm.bench.ompl_log import write_ompl_log
    from cprm.bench.plots import plot_benchmark
    from cprm.planners.ompl import OMPL_MISSING, ompl_available

    out_dir = Path(out)
    methods = _check_methods(list(methods or [m for m in METHODS if m in preset.sweeps or m in OMPL_METHODS]), preset)
    skipped: dict[str, str] = {}
    if not ompl_available():
        for m in [m for m in methods if m in OMPL_METHODS]:
            skipped[m] = OMPL_MISSING
            progress(f"skipping {m}: {OMPL_MISSING}")
        methods = [m for m in methods if m not in OMPL_METHODS]
        if not methods:
            raise CprmInputError(f"nothing left to benchmark: {OMPL_MISSING}")
    loaded: dict[str, CriticalityModel] = {}
    for name in {preset.models[m] for m in methods if m in LEARNED}:
        loaded[name] = load_model(name)
    models = {m: loaded[preset.models[m]] for m in methods if m in LEARNED}
    if worlds is not None:
        probs = problems_from_folder(worlds)[: problems or None]
    else:
        probs = held_out_problems(preset.family, problems or preset.problems, seed, preset.params,
                                  training_world_seeds(list(models.values())), preset.robot)
    sweeps = {m: list(sweep_override or preset.sweeps[m]) for m in methods if m in ROADMAP_METHODS}
    checkers = _check_problems(probs, models, sweeps, preset)
    slots = run_slots(len(probs), repeats)
    make_output_dir(out_dir)
    records: list[RunRecord] = []
    runs: list[dict[str, Any]] = []
    ompl_runs: dict[str, list[dict[str, Any]]] = {}
    t_bench = time.perf_counter()
    load_at_start, code_at_start = load_average(), code_state()
    with one_thread():
        for method in methods:
            mi = METHODS.index(method)  # a method's run seeds do not depend on which others run
            t_method = time.perf_counter()
            if method in OMPL_METHODS:
                _run_ompl(method, mi, probs, checkers, slots, preset.ompl_budgets, seed, records, runs, ompl_runs)
            else:
                model = models.get(method)
                overrides = preset.configs.get(method, {})
                warm = method_config(method, sweeps[method][0], run_seed(seed, 0, 0, mi), overrides)
                run_roadmap(method, checkers[0], probs[0], warm, model)  # untimed: JIT, lazy imports
                for pi, n in enumerate(sweeps[method]):
                    ok = 0
                    for slot, (rep, k) in enumerate(slots):
                        cfg = method_config(method, n, run_seed(seed, k, pi, mi, rep), overrides)
                        o = run_roadmap(method, checkers[k], probs[k], cfg, model)
                        _record(method, n, slot, o, probs[k], checkers[k], records, runs, k, rep)
                        ok += o.success
                    if ok >= preset.stop_at * len(slots):
                        break
            progress(f"{method:15s} done in {time.perf_counter() - t_method:7.1f} s")
        run_provenance = provenance(load_at_start, code_at_start)  # the thread limits the runs ran under
    results = aggregate(records, len(slots), run_provenance)
    summary = summarize(results)
    files = [write_json(out_dir / "results.json", results), write_json(out_dir / "summary.json", summary)]
    meta = {"preset": dataclasses.asdict(preset), "seed": seed, "methods": methods, "skipped": skipped,
            "problems": slot_labels([p.label for p in probs], repeats), "repeats": repeats,
            "wall_s": time.perf_counter() - t_bench,
            "models": {m: {"name": preset.models[m], "preset": mod.preset.name, "parameters": mod.parameters,
                           "runtime": mod.runtime, "precision": mod.precision,
                           "trained_on": (mod.info.get("dataset") or {}).get("params")} for m, mod in models.items()},
            "runs": runs}
    shown = next((m for m in ("critical", *LEARNED, "critical-oracle") if m in results["methods"]), None)
    choice = choose_budgets(results, shown) if shown else None
    meta["example"] = choice.rule if shown and choice else None
    meta["configs"] = {m: preset.configs.get(m, {}) for m in methods if m in ROADMAP_METHODS}
    files.append(write_json(out_dir / "runs.json", meta))
    log_planners: dict[str, list[dict[str, Any]]] = {}
    for r in runs:
        if r["method"] in ROADMAP_METHODS:
            log_planners.setdefault(f"{r['method']}_n{r['n']}", []).append(
                {"time": r["time_s"], "solved": r["success"], "solution length": r["cost"],
                 "solution segments": r["segments"]})
    log_planners.update(ompl_runs)
    if log_planners:
        limit = max(preset.ompl_budgets) if ompl_runs else max(r["time_s"] for r in runs)
        files.append(write_ompl_log(out_dir / "ompl.log", f"cprm_{preset.name}", log_planners, limit, seed=seed,
                                    setup=f"cprm bench --preset {preset.name}: {len(probs)} problems"
                                          + (f", {repeats} runs each" if repeats > 1 else "")))
    files += plot_benchmark(results, out_dir)
    if shown and choice:
        with one_thread():  # the example is timed under the runs' conditions
            files.append(example_figure(probs[0], shown, models.get(shown), choice, preset.configs, out_dir,
                                        robot=preset.robot))
    table = headline_table(results, summary)
    atomic_write_text(out_dir / "headline.md", table + "\n")
    files.append(out_dir / "headline.md")
    invalid = sum(1 for r in runs if r["success"] and not r["valid"])
    if invalid:
        progress(f"warning: {invalid} returned paths failed independent validation (see runs.json)")
    return BenchResult(results, summary, runs, skipped, files, table)


def _check_problems(probs: list[Problem], models: dict[str, CriticalityModel], sweeps: dict[str, list[int]],
                    preset: BenchPreset) -> list[CollisionChecker]:
    """Refuse, before any timed run, what some run would refuse later: a model that does
    not fit a world, a stored query in collision, a budget n <= λ·log n."""
    checkers = []
    for p in probs:
        try:
            checker = CollisionChecker.for_robot(p.world, preset.robot)
            checker.check_free(p.start, "start")
            checker.check_free(p.goal, "goal")
            for model in models.values():
                check_world(model.spec, p.world)
        except CprmInputError as exc:
            raise CprmInputError(f"{p.label}: {exc}") from None
        checkers.append(checker)
    for m, values in sweeps.items():
        overrides = preset.configs.get(m, {})
        for n in values:  # every budget with the method's own constants (λ: n > λ·log n)
            make(m, checkers[0], method_config(m, n, 0, overrides), models.get(m))
        for p, checker in zip(probs, checkers):
            try:  # every world fits the smallest budget (the oracle needs passages and n above its states)
                make(m, checker, method_config(m, min(values), 0, overrides), models.get(m))
            except CprmInputError as exc:
                raise CprmInputError(f"{p.label}: {exc}") from None
    return checkers


def _record(method: str, sweep: float, slot: int, o: Outcome, prob: Problem, checker: CollisionChecker,
            records: list[RunRecord], runs: list[dict[str, Any]], problem: int, repeat: int) -> None:
    """Record run ``slot`` (:func:`run_slots`), the ``repeat``-th run of ``problem``."""
    valid = True
    if o.success:
        valid = validate_path(prob.world, checker.space, o.path, resolution=checker.resolution / 10,
                              robot=checker.robot).valid
    cost = o.cost if o.success else math.inf
    phases = {key: float(o.timings[key]) for key in PHASES if key in o.timings}
    records.append(RunRecord(method, sweep, slot, bool(o.success), float(o.time_s), float(cost), phases or None,
                             o.coverage, o.bridging))
    runs.append({"method": method, "n": sweep, "problem": slot, "of_problem": problem, "repeat": repeat,
                 "success": bool(o.success), "time_s": float(o.time_s),
                 "cost": float(cost) if o.success else None, "valid": bool(valid),
                 "segments": max(len(o.path) - 1, 0) if o.success else None,
                 "timings": {key: float(v) for key, v in o.timings.items()},
                 "coverage": o.coverage, "bridging": o.bridging})


def _run_ompl(method: str, mi: int, probs: list[Problem], checkers: list[CollisionChecker],
              slots: list[tuple[int, int]], budgets: list[float], seed: int, records: list[RunRecord],
              runs: list[dict[str, Any]], ompl_runs: dict[str, list[dict[str, Any]]]) -> None:
    from cprm.planners.ompl import OMPLConfig

    limit = max(budgets)
    make(method, checkers[0], OMPLConfig(time_limit=min(limit, 0.05), seed=1)).plan(probs[0].start, probs[0].goal)
    ompl_runs[method] = []
    for slot, (rep, k) in enumerate(slots):
        prob, checker = probs[k], checkers[k]
        checker.world.clear_caches()
        cfg = OMPLConfig(time_limit=limit, seed=1 + run_seed(seed, k, 0, mi, rep) % (2**31 - 2))
        r = make(method, checker, cfg).plan(prob.start, prob.goal)
        ompl_runs[method].append(r.to_run())
        t = r.timings["total"]
        for b in budgets:
            solved = r.success and t <= b
            o = Outcome(solved, t if solved else b, r.cost if solved else math.inf, r.path if solved else r.path[:0],
                        {"total": t if solved else b})
            _record(method, b, slot, o, prob, checker, records, runs, k, rep)




