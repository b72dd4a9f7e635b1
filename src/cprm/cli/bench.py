"""``cprm bench``, ``bench-merge``, ``plot-bench`` and ``demo``: the paper's comparison on held-out worlds."""

from __future__ import annotations

import time
from pathlib import Path

import click

from cprm.cli.app import command
from cprm.errors import CprmInputError
from cprm.io import atomic_write_text

#: The benchmarks of `cprm demo --full`.
FULL = ("narrow2d", "narrow2d-hard", "narrow3d", "narrow3d-hard")


def _int_list(text: str | None, what: str) -> list[int] | None:
    if text is None:
        return None
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CprmInputError(f"{what} {text!r} must be comma-separated integers, e.g. 20,50,100") from None
    if not values or any(v < 2 for v in values) or sorted(values) != values:
        raise CprmInputError(f"{what} {text!r} must be ascending integers >= 2")
    return values


def _report(folders: list[tuple[str, Path]], command: str, out: Path, wall_s: float) -> Path:
    """A Markdown report: where the numbers come from, then each benchmark's tables and plots."""
    import json

    from cprm.bench.stats import headline_table, load_run, phase_table

    first, _ = load_run(folders[0][1])
    prov = first["provenance"]
    code, machine, load = prov["code"], prov["machine"], prov["load_average"]
    lines = [
        "# cprm benchmark report", "",
        f"Command: `{command}` ({wall_s:.0f} s wall time).", "",
        f"Code: cprm {code['cprm']}, commit {code['commit'] or 'unknown'}"
        f"{' (with uncommitted changes)' if code['dirty'] else ''}, source digest {code['source']}.", "",
        f"Machine: {machine['cpu']}, {machine['cores']} cores, {machine['platform']}, Python {machine['python']}; "
        f"load average {load['start']} at the start, {load['end']} at the end of the first benchmark; "
        f"threads {prov['threads']}; libraries {prov['libraries']}.", "",
        "Time to a success level is the mean computation time per problem (world preparation, sampling, "
        "prediction, connection and the query), failures included, at which the success rate first reaches "
        "the level, interpolated in log time between sweep points; speedup = uniform's time / the method's. "
        "For the OMPL planners the sweep value n is a time budget in seconds, not a sample count.", "",
    ]
    for name, folder in folders:
        results, summary = load_run(folder)
        meta = json.loads((folder / "runs.json").read_text())
        preset = meta["preset"]
        rel = folder.relative_to(out) if folder != out else Path(".")
        runs_each = meta.get("repeats", 1)
        shown = (f"{results['problems']} problems" if runs_each == 1
                 else f"{results['problems'] // runs_each} problems × {runs_each} runs")
        lines += [f"## {name}: {shown}", "",
                  f"Family {preset['family']} with parameters {preset['params'] or 'the defaults'}; benchmark seed "
                  f"{meta['seed']}; {meta['wall_s']:.0f} s.", ""]
        lines += [f"* {m}: model {v['name']} ({v['parameters']:,} weights, {v['runtime']} {v['precision']}; trained on "
                  f"{v['trained_on']})" for m, v in meta["models"].items()]
        lines += [f"* sweep of {m}: {preset['sweeps'].get(m, preset['ompl_budgets'])}"
                  + (f", config {meta['configs'][m]}" if meta["configs"].get(m) else "") for m in meta["methods"]]
        lines += ["", headline_table(results, summary), "",
                  "Where the time goes at each method's first sweep point reaching 90% (or its last):", "",
                  phase_table(results), ""]
        if meta.get("example"):
            lines += [f"Example figure: {meta['example']}.", ""]
        for png in ("success_vs_time.png", "cost_vs_time.png", "example.png"):
            if (folder / png).exists():
                lines.append(f"![{png}]({(rel / png).as_posix()})")
        lines.append("")
    path = out / "report.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def _bench(preset_name: str, out: Path, methods: list[str] | None, problems: int | None, seed: int,
           worlds: str | None, n: list[int] | None, repeats: int = 1) -> None:
    from cprm.bench.preset import load_bench_preset
    from cprm.bench.runner import run_benchmark

    result = run_benchmark(load_bench_preset(preset_name), out, methods=methods, problems=problems, seed=seed,
                           worlds=worlds, sweep_override=n, progress=click.echo, repeats=repeats)
    click.echo(result.table)


@command()
@click.option("--preset", "preset_name", default="narrow2d", show_default=True, help="Bench preset name or .toml file.")
@click.option("--problems", type=int, default=None, help="Number of held-out problems (default: the preset's).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--out", required=True, type=click.Path(file_okay=False))
@click.option("--worlds", type=str, default=None, help="Use the box-world files (and their queries) in this folder.")
@click.option("--methods", type=str, default=None, help="Comma-separated subset of the methods.")
@click.option("--n", "n_sweep", type=str, default=None, help="Sample budgets for every roadmap method, e.g. 20,50,100.")
@click.option("--repeats", type=int, default=1, show_default=True,
              help="Runs per problem and sweep point, each with its own seed; every run counts in the rates.")
def bench(preset_name: str, problems: int | None, seed: int, out: str, worlds: str | None, methods: str | None,
          n_sweep: str | None, repeats: int) -> None:
    """Benchmark uniform, hybrid, Critical PRM variants and OMPL on the same held-out problems."""
    if problems is not None and problems < 1:
        raise CprmInputError(f"--problems must be >= 1, got {problems}")
    if repeats < 1:
        raise CprmInputError(f"--repeats must be >= 1, got {repeats}")
    chosen = [m.strip() for m in methods.split(",") if m.strip()] if methods else None
    _bench(preset_name, Path(out), chosen, problems, seed, worlds, _int_list(n_sweep, "--n"), repeats)
    click.echo(f"wrote {out}/results.json, summary.json, runs.json, ompl.log, headline.md and plots")


@command("plot-bench")
@click.argument("run_dir", type=str)
@click.option("--out", type=click.Path(file_okay=False), default=None, help="Where the plots go (default: RUN_DIR).")
def plot_bench(run_dir: str, out: str | None) -> None:
    """Draw success and cost against time from a benchmark folder's results.json."""
    from cprm.bench.plots import plot_benchmark
    from cprm.bench.stats import headline_table, load_run

    results, summary = load_run(run_dir)
    for path in plot_benchmark(results, out or run_dir):
        click.echo(f"wrote {path}")
    click.echo(headline_table(results, summary))


@command("bench-merge")
@click.argument("run_dirs", nargs=-1, required=True)
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Folder for the merged benchmark.")
def bench_merge(run_dirs: tuple[str, ...], out: str) -> None:
    """Merge benchmark folders run on the same problems (methods split across processes)
    into one: costs normalized over all methods, speedups against the uniform PRM of any.
    FOLDER:m1,m2 takes only those methods from a folder."""
    from cprm.bench.merge import write_merged

    files, table = write_merged(list(run_dirs), out)
    click.echo(f"wrote {', '.join(p.name for p in files)} to {out}")
    click.echo(table)


@command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="runs/demo", show_default=True)
@click.option("--full", is_flag=True, help="The paper-size benchmarks: 2D and 3D, default and hard, 50 problems each.")
@click.option("--problems", type=int, default=None, help="Override the number of problems.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--family", type=click.Choice(["narrow", "office"]), default="narrow", show_default=True,
              help="narrow: the 2D/3D narrow-passage worlds; office: Critical PRM-RL against uniform PRM-RL on a "
                   "held-out floor plan with the shipped policy and models.")
def demo(out_dir: str, full: bool, problems: int | None, seed: int, family: str) -> None:
    """The main job: Critical PRM against the baselines on held-out worlds, with the shipped models."""
    if problems is not None and problems < 1:
        raise CprmInputError(f"--problems must be >= 1, got {problems}")
    out = Path(out_dir)
    if family == "office":
        return _office_demo(out, full, problems, seed)
    t0 = time.perf_counter()
    if full:
        folders = [(name, out / name) for name in FULL]
        for name, folder in folders:
            click.echo(f"== {name} ==")
            _bench(name, folder, None, problems, seed, None, None)
    else:
        folders = [("hard 2D worlds (demo)", out)]
        _bench("demo", out, None, problems, seed, None, None)
    command = "cprm demo" + (" --full" if full else "") + (f" --problems {problems}" if problems else "")
    wall = time.perf_counter() - t0
    report = _report(folders, command, out, wall)
    click.echo(f"\ndemo took {wall:.0f} s")
    click.echo(f"\nreport: {report}")
    click.echo(f"files:  {out}/ (results.json, summary.json, runs.json, ompl.log, *.png)")


def _office_demo(out: Path, full: bool, problems: int | None, seed: int) -> None:
    """``cprm demo --family office``: 10 problems, two budgets, PRM-RL against Critical
    PRM-RL (``--full``: the bench's 50 problems, four budgets and four methods)."""
    from cprm.bench.floors import FloorBenchConfig, run_floor_bench
    from cprm.labels.run import available_cpus

    workers = min(2, available_cpus())
    if full:
        cfg = FloorBenchConfig(problems=problems or 50, seeds=(seed,), workers=workers)
    else:
        cfg = FloorBenchConfig(problems=problems or 10, ns=(100, 200), seeds=(seed,),
                               methods=("prm-rl", "critical-prm-rl"), workers=workers)
    t0 = time.perf_counter()
    text = run_floor_bench(cfg, out / "office")
    click.echo(text)
    click.echo(f"demo took {time.perf_counter() - t0:.0f} s")
    click.echo(f"files:  {out}/office.txt, office.json, office.png")
