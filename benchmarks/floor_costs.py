"""Path costs of a floor-bench report on the problems both methods of a pair solve
(the table that reports print since it was added), for reports made before it. Runs
nothing: it reads the report's runs.

Run: .venv/bin/python benchmarks/floor_costs.py benchmarks/results/critical-prm-rl-near/near.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cprm.bench.curves import paired_cost_lines
from cprm.bench.floors import compared_pairs, read_report, run_script


def job(args: argparse.Namespace) -> None:
    report = read_report(Path(args.report), field="report")
    methods = list(dict.fromkeys(r["method"] for r in report["runs"]))
    lines = paired_cost_lines(report["runs"], compared_pairs(methods))
    print("\n".join([f"{args.report}:", *(lines or ["", "no pair of methods solves a problem in common"])]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("report", help="A floor-bench report (.json).")
    run_script(parser, job)


if __name__ == "__main__":
    main()
