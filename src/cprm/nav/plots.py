"""Figures of floors with a PRM-RL roadmap, a path, and the traces of executed runs."""

from __future__ import annotations

import os

import numpy as np

from cprm.nav.evaluation import DistanceResult
from cprm.nav.floors import FloatArray
from cprm.plots import draw_path, draw_roadmap, draw_world, plt
from cprm.spaces import BoxSpace
from cprm.worlds.grid import GridWorld


def plot_floor_plan(path_png: str | os.PathLike, world: GridWorld, nodes: FloatArray, edges: np.ndarray,
                    path: FloatArray, start: FloatArray, goal: FloatArray, title: str = "",
                    traces: list[FloatArray] | None = None, reached: np.ndarray | None = None,
                    highlight: np.ndarray | None = None) -> None:
    """The floor, the roadmap (directed edges drawn as lines), the path, the nodes
    ``highlight`` indexes (critical states) as red stars, and optionally rollout traces:
    green runs arrived, orange ones did not (a cross where they ended)."""
    space = BoxSpace(world.bounds)
    w, h = (world.bounds[:, 1] - world.bounds[:, 0])
    fig, ax = plt.subplots(figsize=(8, max(3.0, 8 * h / w)), layout="constrained")
    draw_world(ax, world)
    note = draw_roadmap(ax, space, np.asarray(nodes).reshape(-1, 2), np.asarray(edges, dtype=np.intp).reshape(-1, 2))
    draw_path(ax, space, np.asarray(path).reshape(-1, 2), np.asarray(start)[:2], np.asarray(goal)[:2])
    if highlight is not None and len(highlight):
        crit = np.asarray(nodes).reshape(-1, 2)[np.asarray(highlight, dtype=np.intp)]
        ax.plot(crit[:, 0], crit[:, 1], "*", color="tab:red", ms=9, zorder=7, label=f"critical ({len(crit)})")
    if traces:
        ok = np.ones(len(traces), dtype=bool) if reached is None else np.asarray(reached)
        for t, good in zip(traces, ok):
            ax.plot(t[:, 0], t[:, 1], "-", color="tab:green" if good else "tab:orange", lw=0.8, alpha=0.7, zorder=5)
            if not good:
                ax.plot(t[-1, 0], t[-1, 1], "x", color="tab:orange", ms=6, zorder=6)
    ax.set_title(title + note, fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    fig.savefig(path_png, dpi=120)
    plt.close(fig)


def plot_evaluation(path_png: str | os.PathLike, results: list[DistanceResult], title: str = "") -> None:
    """Success and collision rate, and time to goal, against goal distance."""
    d = [r.distance for r in results]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    a.plot(d, [r.success for r in results], "o-", label="success")
    a.plot(d, [r.collision for r in results], "s-", label="collision")
    a.plot(d, [r.timeout for r in results], "^-", label="timeout")
    a.set_xlabel("goal distance (m)")
    a.set_ylabel("rate")
    a.set_ylim(-0.02, 1.02)
    a.legend()
    a.grid(alpha=0.3)
    b.plot(d, [r.time_to_goal for r in results], "o-")
    b.set_xlabel("goal distance (m)")
    b.set_ylabel("time to goal (s), successful runs")
    b.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path_png, dpi=120)
    plt.close(fig)
