#!/usr/bin/env python3
"""Mutation check, run by hand: break one behaviour at a time and make sure the tests
written for it notice.

Each mutation names a file, an exact source snippet (found exactly once), its
replacement, the behaviour it breaks and the test node ids that must catch it. For each
one the repository is copied to a temporary folder (the files ``git ls-files`` lists,
tracked and untracked-but-not-ignored, plus ``tests/data``), the snippet is replaced in
the copy, and the listed tests run there::

    PYTHONPATH=<copy>/src:<copy>/tests python -m pytest -x -q -p no:cacheprovider <tests>

from the copy, so the copy's code is imported, never the installed package. Tests that
fail: CAUGHT. Tests that pass: MISSED. Before the mutations, the same tests run once on an
unmutated copy and must pass (else a CAUGHT would mean nothing).

Usage::

    python scripts/mutation_check.py             # every mutation; exit 1 if any is missed
    python scripts/mutation_check.py --list      # the mutations, and whether each snippet is found once
    python scripts/mutation_check.py --only hybrid

Standard library only.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ("tests/data",)


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str
    old: str
    new: str
    #: The behaviour it breaks, in one line.
    breaks: str
    tests: tuple[str, ...]


CRIT = "tests/planners/test_critical.py::"
REWARDS = "tests/planners/test_hybrid_rewards.py::"
ROBOTS = "tests/test_robots.py::"
SMOOTH = "tests/labels/test_smoothing_default.py::test_labels_are_smoothed_unless_no_smoothing"
TIME = "tests/bench/test_time_basis.py::"
NAV = "tests/nav/"

MUTATIONS: tuple[Mutation, ...] = (
    Mutation(
        "critical-r_n-of-all-n", "src/cprm/planners/critical.py",
        "prm_star_radius(max(cfg.n - k, 2), space.manifold_dim",
        "prm_star_radius(max(cfg.n, 2), space.manifold_dim",
        "Critical PRM's r_n is the PRM* radius of all n samples, not of the n - k uniform ones",
        (CRIT + "test_r_n_is_the_prm_star_radius_of_the_n_minus_k_uniform_states",),
    ),
    Mutation(
        "critical-gamma-n-halved", "src/cprm/planners/critical.py",
        "math.ceil(self.gamma * self.config.n)",
        "math.ceil(self.gamma * self.config.n / 2)",
        "Critical PRM predicts ceil(Γn / 2) candidates instead of ceil(Γn)",
        (CRIT + "test_exactly_ceil_gamma_n_candidates_are_predicted",),
    ),
    Mutation(
        "draw-top-k", "src/cprm/planners/selection.py",
        "keys = rng.standard_exponential(len(p)) / p",
        "keys = -p",
        "critical states are the k highest predictions, not drawn in proportion to them",
        (CRIT + "test_the_draw_follows_the_prediction_not_top_k_log_or_uniform",),
    ),
    Mutation(
        "draw-log-weighted", "src/cprm/planners/selection.py",
        "p = np.maximum(w, 0.0) + floor",
        "p = np.log1p(np.maximum(w, 0.0)) + floor",
        "critical states are drawn in proportion to log(1 + prediction)",
        (CRIT + "test_the_draw_follows_the_prediction_not_top_k_log_or_uniform",),
    ),
    Mutation(
        "k-log10", "src/cprm/planners/critical.py",
        "k = int(round(lam * math.log(n))) if n > 1 else 0",
        "k = int(round(lam * math.log10(n))) if n > 1 else 0",
        "k = round(λ·log10 n) critical states instead of round(λ·ln n)",
        (CRIT + "test_k_is_round_lambda_ln_n",),
    ),
    Mutation(
        "k-floor", "src/cprm/planners/critical.py",
        "k = int(round(lam * math.log(n))) if n > 1 else 0",
        "k = int(math.floor(lam * math.log(n))) if n > 1 else 0",
        "k = floor(λ·ln n) critical states instead of round(λ·ln n)",
        (CRIT + "test_k_is_round_lambda_ln_n",),
    ),
    Mutation(
        "hybrid-merge-reward-0", "src/cprm/planners/hybrid.py",
        "rewards[t] = 1.0",
        "rewards[t] = 0.0",
        "Hybrid PRM rewards a new component or a merge with 0 instead of 1",
        (REWARDS + "test_new_components_and_merges_earn_one",
         REWARDS + "test_a_merge_of_two_earns_one_even_when_every_motion_is_free"),
    ),
    Mutation(
        "hybrid-merge-as-visibility", "src/cprm/planners/hybrid.py",
        "if len(roots) == 1:",
        "if len(roots) >= 1:",
        "Hybrid PRM gives a merging node the visibility reward, not 1",
        (REWARDS + "test_new_components_and_merges_earn_one",
         REWARDS + "test_a_merge_of_two_earns_one_even_when_every_motion_is_free"),
    ),
    Mutation(
        "hybrid-visibility-sign", "src/cprm/planners/hybrid.py",
        "math.exp(-4.0 * (hits[t] / tries[t]) ** 2)",
        "math.exp(4.0 * (hits[t] / tries[t]) ** 2)",
        "Hybrid PRM's visibility reward is exp(+4 v^2): seeing everything pays most",
        (REWARDS + "test_seeing_more_earns_less",),
    ),
    Mutation(
        "hybrid-visibility-blocked-fraction", "src/cprm/planners/hybrid.py",
        "math.exp(-4.0 * (hits[t] / tries[t]) ** 2)",
        "math.exp(-4.0 * ((tries[t] - hits[t]) / tries[t]) ** 2)",
        "Hybrid PRM's v is the fraction of blocked motions, not of free ones",
        (REWARDS + "test_seeing_more_earns_less",),
    ),
    Mutation(
        "hybrid-exp3-result-dropped", "src/cprm/planners/hybrid.py",
        "weights = exp3_update(weights, p0, slot_arm, rewards, cfg.lambda_h)",
        "exp3_update(weights, p0, slot_arm, rewards, cfg.lambda_h)",
        "Hybrid PRM's build computes the Exp3 update but never applies it",
        (REWARDS + "test_exp3_updates_chain_through_a_real_build",),
    ),
    Mutation(
        "hybrid-exp3-skipped", "src/cprm/planners/hybrid.py",
        "weights = exp3_update(weights, p0, slot_arm, rewards, cfg.lambda_h)",
        "pass  # no Exp3 update",
        "Hybrid PRM's build never updates the bandit's weights",
        (REWARDS + "test_exp3_updates_chain_through_a_real_build",),
    ),
    Mutation(
        "lipschitz-1", "src/cprm/spaces.py",
        "return math.sqrt(1.0 + (lever_arm / weight) ** 2)",
        "return 1.0",
        "a rotating body's Lipschitz bound ignores its lever arm (conservative margins too small)",
        (ROBOTS + "test_conservative_sweep_rejects_the_motion",),
    ),
    Mutation(
        "lipschitz-no-translation", "src/cprm/spaces.py",
        "return math.sqrt(1.0 + (lever_arm / weight) ** 2)",
        "return max(lever_arm / weight, 1.0)",
        "the Lipschitz bound drops the translation term of sqrt(1 + (rho / w)^2)",
        (ROBOTS + "test_se2_lipschitz_bound_formula",),
    ),
    Mutation(
        "labels-always-smoothed", "src/cprm/labels/job.py",
        "CriticalityConfig(job.roots, job.smoothing)",
        "CriticalityConfig(job.roots, True)",
        "label_world ignores the job's smoothing flag (always smooths)",
        (SMOOTH,),
    ),
    Mutation(
        "labels-never-smoothed", "src/cprm/labels/job.py",
        "CriticalityConfig(job.roots, job.smoothing)",
        "CriticalityConfig(job.roots, False)",
        "label_world ignores the job's smoothing flag (never smooths)",
        (SMOOTH,),
    ),
    Mutation(
        "cli-label-default-unsmoothed", "src/cprm/cli/labels.py",
        "flag_value=False, default=True,",
        "flag_value=False, default=False,",
        "cprm label writes unsmoothed labels without --no-smoothing",
        (SMOOTH,),
    ),
    Mutation(
        "bench-mean-time-over-wins", "src/cprm/bench/stats.py",
        '"mean_time_s": statistics.fmean(times),',
        '"mean_time_s": statistics.fmean([float(r.time_s) for r in wins] or times),',
        "a sweep point's mean time is over successful runs only (failures are not charged)",
        ("tests/bench/test_stats.py::test_coverage_bridging_and_phases_are_means_over_the_runs",
         TIME + "test_mean_time_is_over_all_runs_failures_included",
         TIME + "test_time_to_success_reads_the_all_runs_curve"),
    ),
    Mutation(
        "bench-ignores-stop-at", "src/cprm/bench/runner.py",
        "if ok >= preset.stop_at * len(probs):\n                        break",
        "if ok >= preset.stop_at * len(probs):\n                        pass",
        "the bench sweep runs every point even after one reaches stop_at",
        (TIME + "test_sweep_stops_at_the_first_point_reaching_stop_at",),
    ),
    Mutation(
        "bench-time-is-query-only", "src/cprm/bench/runner.py",
        'return Outcome(r.success, r.timings["total"], r.cost',
        'return Outcome(r.success, r.timings["query"], r.cost',
        "a roadmap run's time is its query alone (prediction and building are not charged)",
        (TIME + "test_run_time_charges_prediction",),
    ),
    Mutation(
        "prm-rl-keeps-19-of-20", "src/cprm/planners/prm_rl.py",
        "return self.successes == trials",
        "return self.successes >= trials - 1",
        "PRM-RL keeps an edge that failed one of its 20 rollouts",
        (NAV + "test_prm_rl.py::test_edge_is_kept_exactly_when_every_trial_succeeds",),
    ),
    Mutation(
        "lidar-jumps-past-walls", "src/cprm/nav/kernels.py",
        "jump = field[base + i * nyf + j] / r - _SQRT2",
        "jump = field[base + i * nyf + j] / r",
        "the exact lidar skips open space by the field without its lower-bound slack",
        (NAV + "test_sim.py::test_exact_lidar_matches_a_fine_march",),
    ),
    Mutation(
        "sim-collides-at-half-radius", "src/cprm/nav/sim.py",
        "collided = clear < r.radius",
        "collided = clear < 0.5 * r.radius",
        "the simulator lets the disc overlap walls by half its radius",
        (NAV + "test_sim.py::test_collision_goal_and_timeout",),
    ),
)


def _default_python() -> str:
    venv = ROOT / ".venv" / "bin" / "python"
    return str(venv) if venv.exists() else sys.executable


def repo_files(root: Path) -> list[str]:
    """Tracked and untracked-but-not-ignored files (that still exist)."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=root,
                         check=True, capture_output=True).stdout.decode()
    return sorted({p for p in out.split("\0") if p and (root / p).is_file()})


def copy_repo(root: Path, dest: Path) -> None:
    for rel in repo_files(root):
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, target)
    for rel in DATA:
        if (root / rel).is_dir():
            shutil.copytree(root / rel, dest / rel, dirs_exist_ok=True)


def occurrences(root: Path, m: Mutation) -> int:
    path = root / m.path
    return path.read_text(encoding="utf-8").count(m.old) if path.is_file() else -1


def apply(copy: Path, m: Mutation) -> None:
    """Replace the snippet in the copy; fail loudly unless it occurs exactly once."""
    path = copy / m.path
    if not path.is_file():
        raise SystemExit(f"mutation {m.name}: {m.path} does not exist")
    text = path.read_text(encoding="utf-8")
    count = text.count(m.old)
    if count != 1:
        raise SystemExit(f"mutation {m.name}: the snippet occurs {count} times in {m.path} (must be exactly once):\n"
                         f"    {m.old!r}\nupdate the snippet in scripts/mutation_check.py to match the code")
    path.write_text(text.replace(m.old, m.new, 1), encoding="utf-8")


def _env(copy: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{copy / 'src'}{os.pathsep}{copy / 'tests'}"
    return env


def check_imports_copy(python: str, copy: Path) -> None:
    """Refuse to go on if ``import cprm`` would not load the copy's code."""
    out = subprocess.run([python, "-c", "import cprm; print(cprm.__file__)"], cwd=copy, env=_env(copy),
                         capture_output=True, text=True)
    where = Path(out.stdout.strip() or "?").resolve()
    if out.returncode != 0 or copy.resolve() not in where.parents:
        raise SystemExit(f"import cprm in the copy loads {where}, not the copy's src ({out.stderr.strip()})")


def run_tests(python: str, copy: Path, tests: tuple[str, ...], timeout: float) -> tuple[int | None, str]:
    """pytest's exit status (None on timeout) and its output."""
    cmd = [python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    try:
        out = subprocess.run(cmd, cwd=copy, env=_env(copy), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        text = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        return None, text
    return out.returncode, out.stdout + out.stderr


def verdict(code: int | None) -> str:
    """pytest exit 1 (tests failed) or a timeout: CAUGHT; 0: MISSED; anything else
    (collection or usage error, no tests collected): ERROR."""
    if code is None:
        return "CAUGHT (timeout)"
    return {0: "MISSED", 1: "CAUGHT"}.get(code, f"ERROR (pytest exit {code})")


def _tail(text: str, lines: int = 25) -> str:
    return "\n".join("    " + line for line in text.rstrip().splitlines()[-lines:])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", action="append", default=[], metavar="SUBSTRING",
                    help="run the mutations whose name, file or description contains this (repeatable)")
    ap.add_argument("--list", action="store_true", help="list the mutations and whether each snippet is found once")
    ap.add_argument("--python", default=_default_python(), help="interpreter that runs pytest (default: the venv's)")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per pytest run (default 600)")
    ap.add_argument("--no-baseline", action="store_true", help="skip the run of the tests on the unmutated copy")
    ap.add_argument("--keep", action="store_true", help="keep the temporary copies (their paths are printed)")
    ap.add_argument("-v", "--verbose", action="store_true", help="print pytest's output tail for every mutation")
    args = ap.parse_args(argv)

    chosen = [m for m in MUTATIONS
              if not args.only or any(s in f"{m.name} {m.path} {m.breaks}" for s in args.only)]
    if not chosen:
        print(f"no mutation matches {args.only}", file=sys.stderr)
        return 2
    if args.list:
        for m in chosen:
            found = occurrences(ROOT, m)
            state = "ok" if found == 1 else ("file missing" if found < 0 else f"SNIPPET FOUND {found}x")
            print(f"{m.name:36s} {m.path:34s} [{state}]\n    breaks: {m.breaks}")
            for t in m.tests:
                print(f"    test:   {t}")
        return 0 if all(occurrences(ROOT, m) == 1 for m in chosen) else 1

    for m in chosen:  # every snippet first, so a stale one fails before any test runs
        found = occurrences(ROOT, m)
        if found != 1:
            raise SystemExit(f"mutation {m.name}: the snippet occurs {max(found, 0)} times in {m.path} "
                             f"(must be exactly once): {m.old!r}")

    rows: list[tuple[str, str, float, str]] = []
    tmp = tempfile.mkdtemp(prefix="cprm-mutation-")
    try:
        if not args.no_baseline:
            copy = Path(tmp) / "baseline"
            copy_repo(ROOT, copy)
            check_imports_copy(args.python, copy)
            tests = tuple(dict.fromkeys(t for m in chosen for t in m.tests))
            t0 = time.perf_counter()
            code, out = run_tests(args.python, copy, tests, args.timeout)
            print(f"baseline: {len(tests)} tests on the unmutated code: exit {code} in {time.perf_counter() - t0:.1f} s",
                  flush=True)
            if code != 0:
                print(_tail(out), file=sys.stderr)
                print("the tests must pass on the unmutated code before mutations mean anything", file=sys.stderr)
                return 1
            if not args.keep:
                shutil.rmtree(copy)
        for k, m in enumerate(chosen):
            copy = Path(tmp) / f"{k:02d}-{m.name}"
            copy_repo(ROOT, copy)
            check_imports_copy(args.python, copy)
            apply(copy, m)
            t0 = time.perf_counter()
            code, out = run_tests(args.python, copy, m.tests, args.timeout)
            seconds = time.perf_counter() - t0
            result = verdict(code)
            rows.append((m.name, result, seconds, m.breaks))
            print(f"[{k + 1}/{len(chosen)}] {m.name}: {result} ({seconds:.1f} s)" + (f"  {copy}" if args.keep else ""),
                  flush=True)
            if args.verbose or not result.startswith("CAUGHT"):
                print(_tail(out))
            if not args.keep:
                shutil.rmtree(copy)
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)

    width = max(len(r[0]) for r in rows)
    print()
    print(f"{'mutation':{width}s}  {'result':16s}  {'time':>7s}  breaks")
    print(f"{'-' * width}  {'-' * 16}  {'-' * 7}  {'-' * 40}")
    for name, result, seconds, breaks in rows:
        print(f"{name:{width}s}  {result:16s}  {seconds:6.1f}s  {breaks}")
    bad = [r for r in rows if not r[1].startswith("CAUGHT")]
    print(f"\n{len(rows) - len(bad)} of {len(rows)} mutations caught" + (f"; not caught: {', '.join(r[0] for r in bad)}"
                                                                          if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
