"""What a floor-bench report's runs cost beyond its table, for reports made before the
bench printed it. Runs nothing: it reads the report's runs.

- path costs on the problems both methods of a pair solve (the table reports print
  since it was added);
- edge tests per roadmap: the mean candidate pairs, kept edges and build time per
  candidate pair of each method and budget;
- executed success pooled over every returned path of a method.

Run: .venv/bin/python benchmarks/floor_costs.py benchmarks/results/critical-prm-rl-near/near.json
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from cprm.bench.curves import paired_cost_lines
from cprm.bench.floors import compared_pairs, read_report, run_script


def edge_test_lines(runs: list[dict[str, Any]], methods: list[str]) -> list[str]:
    """Mean candidate pairs, kept edges and build seconds per candidate pair, per method
    and budget (over the roadmap seeds)."""
    lines = ["", "Edge tests per roadmap (means over the roadmap seeds):", "",
             "| method | n | candidate pairs | kept edges | build (s) | build per pair (ms) |", "|---|---|---|---|---|---|"]
    for method in methods:
        for n in sorted({r["n"] for r in runs if r["method"] == method}):
            rs = [r for r in runs if r["method"] == method and r["n"] == n and "candidates" in r]
            if rs:
                pairs, kept, build = (float(np.mean([r[k] for r in rs])) for k in ("candidates", "edges", "build_s"))
                lines.append(f"| {method} | {n} | {pairs:.0f} | {kept:.0f} | {build:.1f} | {1000 * build / pairs:.1f} |")
    return lines


def executed_lines(runs: list[dict[str, Any]], methods: list[str]) -> list[str]:
    """Executed success pooled over every returned path of each method (each path's
    rate over its executions, averaged over paths)."""
    lines = ["", "Executed success pooled over all budgets:", "", "| method | returned paths | executed |", "|---|---|---|"]
    for method in methods:
        rates = [p["executed"] for r in runs if r["method"] == method for p in r["problems"] if p["executed"] is not None]
        if rates:
            lines.append(f"| {method} | {len(rates)} | {np.mean(rates):.1%} |")
    return lines


def job(args: argparse.Namespace) -> None:
    report = read_report(Path(args.report), field="report")
    runs = report["runs"]
    methods = list(dict.fromkeys(r["method"] for r in runs))
    costs = paired_cost_lines(runs, compared_pairs(methods)) or ["", "no pair of methods solves a problem in common"]
    print("\n".join([f"{args.report}:", *costs, *edge_test_lines(runs, methods), *executed_lines(runs, methods)]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("report", help="A floor-bench report (.json).")
    run_script(parser, job)


if __name__ == "__main__":
    main()
