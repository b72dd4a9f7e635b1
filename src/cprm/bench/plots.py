"""Benchmark figures like the paper's Fig. 4, drawn from ``results.json`` data only
(so ``cprm plot-bench`` can redraw a finished run without planning again).

Matplotlib Agg backend, no display needed. Each method keeps one colour and marker in
every figure; the paper's three (critical blue, uniform red, critical-local orange)
match its figure.
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cprm.bench.stats import validate_results  # noqa: E402
from cprm.io import atomic_write, make_output_dir  # noqa: E402

METHOD_STYLES: dict[str, tuple[str, str]] = {
    "critical": ("tab:blue", "o"),
    "uniform": ("tab:red", "s"),
    "critical-local": ("tab:orange", "^"),
    "hybrid": ("tab:green", "D"),
    "critical-exact": ("tab:purple", "v"),
    "critical-paper": ("tab:cyan", "<"),
    "critical-oracle": ("black", "*"),
    "ompl-prm": ("tab:brown", "P"),
    "ompl-prmstar": ("tab:pink", "X"),
}
_FALLBACK_COLORS = ("tab:gray", "tab:olive", "tab:cyan", "black", "darkgoldenrod", "teal")
_FALLBACK_MARKERS = ("<", ">", "*", "h", "p", "d")


def method_style(name: str) -> tuple[str, str]:
    """Colour and marker of a method; unknown names get a stable pick from a checksum
    of the name (not ``hash``, which changes between processes).

    >>> method_style("critical")
    ('tab:blue', 'o')
    >>> method_style("my-planner") == method_style("my-planner")
    True
    """
    if name in METHOD_STYLES:
        return METHOD_STYLES[name]
    code = zlib.crc32(name.encode("utf-8"))
    return _FALLBACK_COLORS[code % len(_FALLBACK_COLORS)], _FALLBACK_MARKERS[code % len(_FALLBACK_MARKERS)]


def _save(fig: Any, path: Path) -> None:
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))


def _success_figure(results: Mapping[str, Any]) -> Any:
    """Success rate against mean time, with the Wilson 95% interval as a band."""
    fig, ax = plt.subplots(figsize=(7, 5))
    for name, points in results["methods"].items():
        color, marker = method_style(name)
        t = [p["mean_time_s"] for p in points]
        ax.plot(t, [p["success_rate"] for p in points], "-", color=color, marker=marker, ms=5, label=name)
        ax.fill_between(t, [p["success_ci95"][0] for p in points], [p["success_ci95"][1] for p in points],
                        color=color, alpha=0.15, lw=0)
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("mean computation time per problem (s)")
    ax.set_ylabel("success rate (band: Wilson 95% interval)")
    ax.set_title(f"Success rate vs computation time ({results['problems']} problems)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def _cost_figure(results: Mapping[str, Any]) -> Any:
    """Mean normalized cost over successes against mean time; points without
    successes have no cost and are left out."""
    fig, ax = plt.subplots(figsize=(7, 5))
    drawn = 0
    for name, points in results["methods"].items():
        solved = [p for p in points if p["mean_normalized_cost"] is not None]
        if not solved:
            continue
        color, marker = method_style(name)
        ax.plot([p["mean_time_s"] for p in solved], [p["mean_normalized_cost"] for p in solved], "-",
                color=color, marker=marker, ms=5, label=name)
        drawn += 1
    if drawn:
        ax.set_xscale("log")
        ax.legend(fontsize=8, loc="best")
    else:
        ax.text(0.5, 0.5, "no successful runs", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("mean computation time per problem (s)")
    ax.set_ylabel("mean cost / best cost found on the problem")
    ax.set_title(f"Normalized path cost vs computation time ({results['problems']} problems, successes only)",
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def plot_benchmark(results: Mapping[str, Any], out_dir: str | os.PathLike) -> list[Path]:
    """Write ``success_vs_time.png`` and ``cost_vs_time.png`` into ``out_dir`` (created
    if needed) and return their paths. ``results`` is checked first, so a bad file fails
    with the name of its bad field rather than a matplotlib error."""
    validate_results(results)
    folder = make_output_dir(out_dir)
    written = []
    for filename, draw in (("success_vs_time.png", _success_figure), ("cost_vs_time.png", _cost_figure)):
        fig = draw(results)
        try:
            _save(fig, folder / filename)
        finally:
            plt.close(fig)
        written.append(folder / filename)
    return written
