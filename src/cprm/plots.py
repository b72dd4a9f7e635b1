"""Figures of worlds, roadmaps and paths (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import Collection, LineCollection, PolyCollection  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from cprm.robots import RigidBody  # noqa: E402
from cprm.spaces import FloatArray, SE2Space, SE3Space, StateSpace  # noqa: E402
from cprm.worlds.base import World  # noqa: E402
from cprm.worlds.box import BoxWorld  # noqa: E402
from cprm.worlds.grid import GridWorld  # noqa: E402
from cprm.worlds.walls import WallWorld  # noqa: E402

if TYPE_CHECKING:
    from cprm.collision import CollisionChecker

#: Beyond this many edges, a deterministic subset is drawn (the title says so).
MAX_DRAWN_EDGES = 60_000
#: Robot miniatures drawn along a path, evenly spaced in the space's metric.
PATH_MINIATURES = 20
#: The most critical poses drawn as robot outlines (more would hide the walls).
TOP_POSES = 150
#: Outline scale of the least and of the most critical pose drawn.
MIN_SCALE, MAX_SCALE = 0.35, 1.0
#: Planes drawn, as pairs of workspace axes: x-y (2D worlds, and the projection 3D worlds
#: are drawn in) and x-z (the second panel of a 3D plan, where a rod's pitch shows).
XY, XZ = (0, 1), (0, 2)
#: The pose spaces whose bodies are drawn, by workspace and state dimension.
POSE_SPACES: dict[tuple[int, int], type[StateSpace]] = {(2, 3): SE2Space, (3, 7): SE3Space}


def draw_world(ax: Any, world: World, plane: tuple[int, int] = XY) -> None:
    """Obstacles in grey over the workspace bounds (2D, or the projection of 3D onto
    ``plane``)."""
    i, j = plane
    (x0, x1), (y0, y1) = world.bounds[i], world.bounds[j]
    if isinstance(world, BoxWorld):
        for lo, hi in zip(world.mins, world.maxs):
            alpha = 0.5 if world.dim == 3 else 1.0
            ax.add_patch(Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], color="0.35", alpha=alpha, lw=0))
    elif isinstance(world, WallWorld):
        ax.add_collection(PolyCollection(list(world.corners()), facecolors="0.35", edgecolors="none"))
    elif isinstance(world, GridWorld):
        blocked = world.blocked if world.dim == 2 else world.blocked.mean(axis=3 - i - j)
        # free cells stay transparent, so whatever is drawn under the walls shows
        ax.imshow(np.ma.masked_equal(blocked.T.astype(float), 0.0), origin="lower", extent=(x0, x1, y0, y1),
                  cmap="Greys", vmin=0, vmax=1.4, interpolation="nearest")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    unit = f" ({world.units})" if world.units else ""
    ax.set_xlabel(f"{'xyz'[i]}{unit}")
    ax.set_ylabel(f"{'xyz'[j]}{unit}")
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, color="k", lw=1))


def draw_roadmap(ax: Any, space: StateSpace, nodes: FloatArray, edges: np.ndarray, plane: tuple[int, int] = XY) -> str:
    """Edges as thin lines and nodes as dots (positions only); returns a note on subsampling."""
    pos = space.position(nodes)[:, list(plane)]
    note = ""
    if len(edges) > MAX_DRAWN_EDGES:
        keep = np.random.default_rng(0).choice(len(edges), MAX_DRAWN_EDGES, replace=False)
        note = f" (showing {MAX_DRAWN_EDGES} of {len(edges)} edges)"
        edges = edges[keep]
    if len(edges):
        ax.add_collection(LineCollection(pos[edges], colors="tab:blue", linewidths=0.3, alpha=0.35))
    ax.scatter(pos[:, 0], pos[:, 1], s=2, c="tab:blue", lw=0)
    return note


def draw_highlight(ax: Any, space: StateSpace, nodes: FloatArray, highlight: np.ndarray | None,
                   plane: tuple[int, int] = XY) -> None:
    """Chosen nodes (critical states) as large gold discs."""
    hi = np.asarray([] if highlight is None else highlight, dtype=np.intp)
    if hi.size:
        pos = space.position(nodes[hi])[:, list(plane)]
        ax.scatter(pos[:, 0], pos[:, 1], s=60, c="gold", edgecolors="k", lw=0.8, zorder=5, label=f"critical ({hi.size})")


def path_poses(space: StateSpace, path: FloatArray, count: int = PATH_MINIATURES) -> FloatArray:
    """``count`` states evenly spaced along a piecewise-geodesic path (its ends included),
    so miniatures are as dense on long edges as on short ones."""
    if len(path) < 2:
        return path
    lengths = space.distance(path[:-1], path[1:])
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    if cum[-1] <= 0:
        return path[:1]
    at = np.linspace(0.0, cum[-1], count)
    seg = np.clip(np.searchsorted(cum, at, side="right") - 1, 0, len(lengths) - 1)
    t = np.clip((at - cum[seg]) / np.where(lengths[seg] > 0, lengths[seg], 1.0), 0.0, 1.0)
    return space.interpolate(path[seg], path[seg + 1], t)


def shows_body(space: StateSpace, robot: RigidBody) -> bool:
    """Whether figures draw ``robot``'s shape in ``space``: an outline in SE(2), a capsule
    in SE(3) (where its orientation, which a dot hides, is what the states are about)."""
    return (isinstance(space, SE2Space) and robot.outline is not None) or (
        isinstance(space, SE3Space) and robot.capsule_radius is not None)


def points_per_unit(ax: Any) -> float:
    """Typographic points per data unit of an equal-aspect axes as laid out now, so a line
    can be drawn about as wide as a length in the world (the final layout may resize the
    axes a little)."""
    box = ax.get_window_extent()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    return float(min(box.width / abs(x1 - x0), box.height / abs(y1 - y0)) * 72 / ax.figure.dpi)


def draw_bodies(ax: Any, space: StateSpace, robot: RigidBody, states: FloatArray, color: Any = None,
                edge: str = "k", edge_width: float = 0.8, scale: float | np.ndarray = 1.0,
                plane: tuple[int, int] = XY, **style: Any) -> Collection:
    """The robot placed at each state and scaled by ``scale`` about its reference point, as
    one collection (``style`` may colour it by ``array`` and ``cmap``): an SE(2) outline
    as a polygon edged ``edge``, ``edge_width`` points wide; an SE(3) rod as its axis
    projected onto ``plane``, a round-capped line as wide as the rod, which is the
    capsule's exact projection. Call it after :func:`draw_world`, which sets the scale."""
    x = np.asarray(states).reshape(-1, space.dim)
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (len(x),))[:, None, None]
    axes = list(plane)
    radius = robot.capsule_radius
    parts = robot.world_outlines(space, x) if radius is None else np.stack(robot.world_axes(space, x), axis=1)[..., axes]
    ref = space.position(x)[:, None, axes]
    placed = list(ref + s * (parts - ref))
    if radius is None:
        bodies: Collection = PolyCollection(placed, facecolors=color, edgecolors=edge, linewidths=edge_width, **style)
    else:
        bodies = LineCollection(placed, colors=color, linewidths=2 * radius * points_per_unit(ax) * s.ravel(),
                                capstyle="round", **style)
    ax.add_collection(bodies)
    return bodies


def draw_path(ax: Any, space: StateSpace, path: FloatArray, start: FloatArray, goal: FloatArray,
              robot: RigidBody | None = None, plane: tuple[int, int] = XY) -> None:
    """The path in red, the start as a green disc and the goal as a red star, projected onto
    ``plane``. A body :func:`shows_body` draws is also drawn at start, goal and evenly along
    the path: its orientation, which the trace hides, is what the plan is about."""
    axes = list(plane)
    if len(path):
        p = space.position(path)[:, axes]
        ax.plot(p[:, 0], p[:, 1], "-", color="tab:red", lw=2)
    if robot is not None and shows_body(space, robot):
        if len(path):
            draw_bodies(ax, space, robot, path_poses(space, path), "tab:red", "darkred", 0.5, plane=plane, alpha=0.3,
                        zorder=4)
        draw_bodies(ax, space, robot, start, "tab:green", plane=plane, zorder=6)
        draw_bodies(ax, space, robot, goal, "tab:red", plane=plane, zorder=6)
    s, g = space.position(start[None])[0, axes], space.position(goal[None])[0, axes]
    ax.plot(s[0], s[1], "o", color="tab:green", ms=9, mec="k", label="start", zorder=7)
    ax.plot(g[0], g[1], "*", color="tab:red", ms=13, mec="k", label="goal", zorder=7)


def plot_plan(
    path_png: str | os.PathLike,
    world: World,
    space: StateSpace,
    nodes: FloatArray,
    edges: np.ndarray,
    path: FloatArray,
    start: FloatArray,
    goal: FloatArray,
    title: str = "",
    highlight: np.ndarray | None = None,
    robot: RigidBody | None = None,
) -> None:
    """Write a figure of the world, the roadmap, the path, start and goal; ``highlight``
    names nodes to draw large (Critical PRM's critical states); a ``robot`` that
    :func:`shows_body` draws is drawn along the path (:func:`draw_path`). A 3D world gets
    an x-y and an x-z projection side by side: one alone hides a height or a tilt."""
    planes = [XY, XZ] if world.dim == 3 else [XY]
    fig, axes = plt.subplots(1, len(planes), figsize=(7 * len(planes), 7), squeeze=False, layout="constrained")
    edge_pairs = np.asarray(edges, dtype=np.intp).reshape(-1, 2)
    for ax, plane in zip(axes[0], planes):
        draw_world(ax, world, plane)
        note = draw_roadmap(ax, space, nodes, edge_pairs, plane)
        draw_highlight(ax, space, nodes, highlight, plane)
        draw_path(ax, space, np.asarray(path), np.asarray(start), np.asarray(goal), robot, plane)
        if world.dim == 3:
            ax.set_title(f"{'xyz'[plane[0]]}-{'xyz'[plane[1]]} projection", fontsize=10)
    fig.suptitle(title + ("\n" + note.strip() if note else ""), fontsize=10)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.savefig(path_png, dpi=120)
    plt.close(fig)


def draw_pose_scores(fig: Any, ax: Any, space: StateSpace, robot: RigidBody, states: FloatArray,
                     scores: np.ndarray, label: str, top: int = TOP_POSES) -> None:
    """The ``top`` highest-scoring poses (score > 0) as robot miniatures (:func:`draw_bodies`:
    SE(2) outlines, SE(3) rods in the x-y projection), scaled about their reference point
    and coloured by log(1 + score), over the rest as grey dots: criticality depends on the
    orientation, which a dot cannot show (the paper's Fig. 5b/c, and Fig. 6 for the rod)."""
    x = np.asarray(states)
    logc = np.log1p(np.maximum(np.asarray(scores, dtype=np.float64), 0.0))
    positive = np.flatnonzero(logc > 0)
    shown = positive[np.argsort(logc[positive], kind="stable")][-top:]  # ascending: the most critical on top
    rest = np.setdiff1d(np.arange(len(x)), shown)
    pos = space.position(x)
    ax.scatter(pos[rest, 0], pos[rest, 1], s=3, c="0.6", lw=0, label=f"not drawn ({rest.size})")
    if not shown.size:
        return
    vals = logc[shown]
    scale = MIN_SCALE + (MAX_SCALE - MIN_SCALE) * vals / vals.max()
    bodies = draw_bodies(ax, space, robot, x[shown], edge_width=0.2, scale=scale, array=vals, cmap="plasma", zorder=4)
    fig.colorbar(bodies, ax=ax, fraction=0.046, pad=0.04, label=f"{label}log(1 + criticality)")
    # The legend's marker takes the colour of the median pose drawn, as in draw_labels.
    ax.scatter([], [], s=40, marker="s", color=bodies.to_rgba(np.median(vals, keepdims=True))[0], lw=0.3,
               edgecolors="k", label=f"top {shown.size} of {positive.size} critical")


def draw_labels(fig: Any, ax: Any, world: World, states: FloatArray, scores: np.ndarray,
                robot: RigidBody | None = None) -> None:
    """Samples sized and coloured by log criticality; score-0 samples as small grey dots.
    Poses of a ``robot`` that :func:`shows_body` draws (SE(2) with an outline, SE(3) rods)
    are drawn as that body (:func:`draw_pose_scores`)."""
    draw_world(ax, world)
    kind = POSE_SPACES.get((world.dim, np.asarray(states).shape[1]))
    space = None if kind is None else kind(world.bounds)
    if space is not None and robot is not None and shows_body(space, robot):
        draw_pose_scores(fig, ax, space, robot, states, scores, "")
        ax.legend(loc="upper right", fontsize=8)
        return
    pos = np.asarray(states)[:, :2]
    logc = np.log1p(np.asarray(scores, dtype=np.float64))
    zero = logc <= 0
    ax.scatter(pos[zero, 0], pos[zero, 1], s=3, c="0.6", lw=0, label=f"score 0 ({zero.sum()})")
    order = np.argsort(logc[~zero])
    crit = pos[~zero][order]
    vals = logc[~zero][order]
    if len(vals):
        size = 8 + 80 * vals / vals.max()
        sc = ax.scatter(crit[:, 0], crit[:, 1], s=size, c=vals, cmap="plasma", lw=0.3, edgecolors="k")
        fig.colorbar(sc, ax=ax, fraction=0.046, pad=0.04, label="log(1 + criticality)")
        # The legend's marker takes the colour of the median critical state, as drawn.
        median = sc.cmap(sc.norm(float(np.median(vals))))
        ax.scatter([], [], s=40, color=median, lw=0.3, edgecolors="k", label=f"critical ({len(vals)})")
    ax.legend(loc="upper right", fontsize=8)


def plot_labels(
    path_png: str | os.PathLike,
    world: World,
    states: FloatArray,
    scores: np.ndarray,
    title: str = "",
    robot: RigidBody | None = None,
) -> None:
    """Samples sized and coloured by log criticality over the world (the paper's Fig. 3c;
    Fig. 5b for SE(2) poses of a ``robot`` with an outline, Fig. 6 for SE(3) rods).

    Non-critical samples (score 0) are small grey dots, so the few critical ones stand out.
    """
    fig, ax = plt.subplots(figsize=(7, 7), layout="constrained")
    draw_labels(fig, ax, world, states, scores, robot)
    if world.dim == 3:
        title += "\n(x-y projection)"
    ax.set_title(title, fontsize=10)
    fig.savefig(path_png, dpi=120)
    plt.close(fig)


def plot_criticality_map(
    path_png: str | os.PathLike,
    world: World,
    predict: Any,
    states: FloatArray,
    scores: np.ndarray,
    title: str = "",
    resolution: int = 200,
    z: float | None = None,
) -> None:
    """Predicted criticality over a dense grid of positions (the paper's Fig. 3d), beside
    the ground-truth labels. ``predict(states) -> float[N]``; 3D worlds are shown as the
    x-y slice at height ``z`` (default: the middle)."""
    b = world.bounds
    xs = np.linspace(b[0, 0], b[0, 1], resolution + 1)[:-1] + (b[0, 1] - b[0, 0]) / (2 * resolution)
    ys = np.linspace(b[1, 0], b[1, 1], resolution + 1)[:-1] + (b[1, 1] - b[1, 0]) / (2 * resolution)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    if world.dim == 3:
        z = float(b[2].mean()) if z is None else z
        grid = np.column_stack([grid, np.full(len(grid), z)])
    pred = np.log1p(np.asarray(predict(grid), dtype=np.float64)).reshape(resolution, resolution)
    pred[world.points_collide(grid).reshape(resolution, resolution)] = np.nan
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 6), layout="constrained")
    im = left.imshow(pred.T, origin="lower", extent=(b[0, 0], b[0, 1], b[1, 0], b[1, 1]), cmap="plasma",
                     interpolation="nearest")
    draw_world(left, world)
    fig.colorbar(im, ax=left, fraction=0.046, pad=0.04, label="predicted log(1 + criticality)")
    left.set_title("prediction" + (f" (slice z = {z:.3f})" if world.dim == 3 else ""), fontsize=10)
    draw_labels(fig, right, world, states, scores)
    right.set_title("labels" + (" (x-y projection)" if world.dim == 3 else ""), fontsize=10)
    fig.suptitle(title, fontsize=11)
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def plot_pose_criticality(
    path_png: str | os.PathLike,
    world: World,
    checker: CollisionChecker,
    predict: Callable[[FloatArray], np.ndarray],
    states: FloatArray,
    scores: np.ndarray,
    title: str = "",
    samples: int = 4000,
    seed: int = 0,
) -> None:
    """Predicted criticality of uniform free poses of ``checker``'s robot, beside the
    ground-truth labels (the paper's Fig. 5b/c; Fig. 6 for the SE(3) rod). A map over
    positions cannot show criticality that depends on the orientation, so the most
    critical poses are drawn as robot miniatures instead (:func:`draw_pose_scores`)."""
    poses = checker.space.sample_uniform(samples, np.random.default_rng(seed))
    poses = poses[checker.check_states(poses)]
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 6), layout="constrained")
    draw_world(left, world)
    draw_pose_scores(fig, left, checker.space, checker.robot, poses, np.asarray(predict(poses)), "predicted ")
    left.legend(loc="upper right", fontsize=8)
    projection = " (x-y projection)" if world.dim == 3 else ""
    left.set_title(f"prediction at {len(poses)} uniform free poses{projection}", fontsize=10)
    draw_labels(fig, right, world, states, scores, checker.robot)
    right.set_title(f"labels{projection}", fontsize=10)
    fig.suptitle(title, fontsize=11)
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def plot_roadmap_panels(path_png: str | os.PathLike, world: World, space: StateSpace,
                        panels: list[dict[str, Any]], title: str = "") -> None:
    """Roadmaps side by side in one world (the paper's Fig. 2).

    Each panel dict holds ``title``, ``nodes``, ``edges`` (int[E, 2]), ``path``, ``start``,
    ``goal`` and optionally ``highlight`` (node indices drawn large, e.g. critical states).
    """
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 7.6), squeeze=False, layout="constrained")
    for ax, p in zip(axes[0], panels):
        draw_world(ax, world)
        note = draw_roadmap(ax, space, p["nodes"], np.asarray(p["edges"], dtype=np.intp).reshape(-1, 2))
        draw_highlight(ax, space, p["nodes"], p.get("highlight"))
        draw_path(ax, space, np.asarray(p["path"]), np.asarray(p["start"]), np.asarray(p["goal"]))
        ax.set_title(p["title"] + ("\n" + note.strip() if note else ""), fontsize=10)
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(title + (" (x-y projection)" if world.dim == 3 else ""), fontsize=10)
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def plot_world(path_png: str | os.PathLike, world: World, title: str = "") -> None:
    """The world alone: its obstacles and stored queries (``cprm world show``)."""
    fig, ax = plt.subplots(figsize=(7, 7), layout="constrained")
    draw_world(ax, world)
    for k, q in enumerate(getattr(world, "queries", [])):
        ax.plot(*q.start[:2], "o", color="tab:green", ms=8, mec="k", label="start" if k == 0 else None)
        ax.plot(*q.goal[:2], "*", color="tab:red", ms=12, mec="k", label="goal" if k == 0 else None)
        ax.annotate(str(k), q.start[:2], textcoords="offset points", xytext=(5, 5), fontsize=8)
    if getattr(world, "queries", []):
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title + ("\n(x-y projection)" if world.dim == 3 else ""), fontsize=10)
    fig.savefig(path_png, dpi=120)
    plt.close(fig)
