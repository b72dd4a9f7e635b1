"""One benchmark from several runs on the same problems.

A benchmark's methods are often run as separate ``cprm bench`` processes, one core
each, to halve the wall time. Their ``results.json`` files cannot be compared
directly: each normalizes path costs by the best cost *its own* methods found, and
each computes the speedup only against a uniform PRM it ran itself. Merging rebuilds
the per-run records from every folder's ``runs.json`` and aggregates them together,
so costs are normalized by the best found by any method, and the headline table's
speedups come from one summary.

The folders must hold the same problems (the same labels, in order), and no method may
come from two of them. ``FOLDER:m1,m2`` takes only those methods from a folder (to
leave out a method that another folder ran again).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from cprm.bench.stats import PHASES, RunRecord, aggregate, headline_table, read_json, summarize
from cprm.errors import CprmInputError
from cprm.io import atomic_write_text, make_output_dir, write_json


def _records(runs: list[dict[str, Any]], source: Path) -> list[RunRecord]:
    out = []
    for i, r in enumerate(runs):
        try:
            phases = {k: float(v) for k, v in (r.get("timings") or {}).items() if k in PHASES}
            cost = float(r["cost"]) if r["success"] else math.inf
            out.append(RunRecord(str(r["method"]), float(r["n"]), int(r["problem"]), bool(r["success"]),
                                 float(r["time_s"]), cost, phases or None, r.get("coverage"), r.get("bridging")))
        except (KeyError, TypeError, ValueError) as exc:
            raise CprmInputError(f"{source}: runs[{i}] is not a benchmark run record ({exc})") from None
    return out


def _folder_spec(spec: str | os.PathLike) -> tuple[Path, list[str] | None]:
    """``FOLDER`` or ``FOLDER:m1,m2`` (a folder whose own name has a colon is taken whole)."""
    text = os.fspath(spec)
    if Path(text).is_dir() or ":" not in text:
        return Path(text), None
    folder, _, methods = text.rpartition(":")
    chosen = [m for m in methods.split(",") if m]
    if not chosen:
        raise CprmInputError(f"{text}: name the methods to take after the colon, e.g. {folder}:uniform,hybrid")
    return Path(folder), chosen


def merge_runs(folders: list[str | os.PathLike]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``results.json`` and ``summary.json`` contents of the runs in ``folders`` together
    (each ``FOLDER`` or ``FOLDER:m1,m2``)."""
    if len(folders) < 2:
        raise CprmInputError("merging needs at least two benchmark run folders")
    records: list[RunRecord] = []
    problems: list[str] | None = None
    owner: dict[str, Path] = {}
    sources = []
    for spec in folders:
        root, chosen = _folder_spec(spec)
        path = root / "runs.json"
        meta = read_json(path)
        if not isinstance(meta, dict) or not isinstance(meta.get("runs"), list) or not isinstance(
                meta.get("problems"), list):
            raise CprmInputError(f"{path}: not a benchmark runs.json (needs 'problems' and 'runs' lists)")
        if problems is None:
            problems = meta["problems"]
        elif meta["problems"] != problems:
            raise CprmInputError(f"{path}: its problems differ from those of {folders[0]} (same preset, seed and "
                                 f"--problems needed)")
        ran = list(meta.get("methods", []))
        missing = [m for m in chosen or [] if m not in ran]
        if missing:
            raise CprmInputError(f"{path}: method {missing[0]!r} was not run there (it ran {', '.join(ran)})")
        methods = chosen or ran
        for method in methods:
            if method in owner:
                raise CprmInputError(f"method {method!r} is in both {owner[method]} and {root}")
            owner[method] = root
        records += [r for r in _records(meta["runs"], path) if r.method in methods]
        results_path = root / "results.json"
        prov = read_json(results_path).get("provenance", {}) if results_path.is_file() else {}
        sources.append({"folder": str(root), "methods": methods, "provenance": prov})
    assert problems is not None
    results = aggregate(records, len(problems), {"merged_from": sources})
    return results, summarize(results)


def write_merged(folders: list[str | os.PathLike], out: str | os.PathLike) -> tuple[list[Path], str]:
    """Merge ``folders`` into ``out``: results, summary, headline and plots; returns the
    files written and the headline table."""
    from cprm.bench.plots import plot_benchmark

    results, summary = merge_runs(folders)
    out_dir = Path(out)
    make_output_dir(out_dir)
    files = [write_json(out_dir / "results.json", results), write_json(out_dir / "summary.json", summary)]
    files += plot_benchmark(results, out_dir)
    table = headline_table(results, summary)
    atomic_write_text(out_dir / "headline.md", table + "\n")
    files.append(out_dir / "headline.md")
    return files, table
