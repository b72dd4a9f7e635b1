"""How a roadmap meets a world's narrow passages: coverage by critical states, and bridging.

Both measures need a world that records its passages (the narrow-passage families do)
and are ``None`` otherwise.

* **coverage**: the fraction of passages with a critical state in the passage or at its
  mouth, that is, within half the passage's depth (or its width, if larger) of the slot.
* **bridging**: the fraction of passages that some roadmap edge crosses: the edge
  passes the passage's mid-plane inside the slot. A roadmap path through a passage
  needs such an edge, so an unbridged passage is one the roadmap cannot use.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from cprm.roadmap import Roadmap
from cprm.worlds.base import World
from cprm.worlds.box import BoxWorld, Passage
from cprm.worlds.walls import WallPassage, WallWorld


def _passages(world: World) -> list[Passage] | list[WallPassage]:
    return world.passages if isinstance(world, (BoxWorld, WallWorld)) else []


def coverage(world: World, critical: NDArray[np.float64]) -> float | None:
    """Fraction of passages with a critical state (positions ``critical[:, :d]``) within
    ``max(width, depth / 2)`` of the slot."""
    passages = _passages(world)
    if not passages:
        return None
    pos = np.asarray(critical, dtype=np.float64)[:, : world.dim]
    if len(pos) == 0:
        return 0.0
    return float(np.mean([bool((p.distance(pos) <= max(p.width, p.depth / 2)).any()) for p in passages]))


def crossing_edges(passage: Passage | WallPassage, a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which segments ``a[i] -> b[i]`` cross the passage's mid-plane inside the slot."""
    if isinstance(passage, WallPassage):  # the mid-line t = 0 within |s| <= gap / 2
        sa, ta = passage.local(a)
        sb, tb = passage.local(b)
        crosses = (ta * tb <= 0) & (ta != tb)
        u = np.where(crosses, ta / np.where(crosses, ta - tb, 1.0), 0.0)
        return crosses & (np.abs(sa + u * (sb - sa)) <= passage.gap / 2)
    ax = passage.axis
    mid = passage.centre[ax]
    da = a[:, ax] - mid
    db = b[:, ax] - mid
    crosses = (da * db <= 0) & (da != db)
    idx = np.flatnonzero(crosses)
    t = da[idx] / (da[idx] - db[idx])
    point = a[idx] + t[:, None] * (b[idx] - a[idx])
    across = [k for k in range(a.shape[1]) if k != ax]
    inside = np.all((point[:, across] >= passage.lo[across]) & (point[:, across] <= passage.hi[across]), axis=1)
    out = np.zeros(len(a), dtype=bool)
    out[idx[inside]] = True
    return out


def bridging(world: World, roadmap: Roadmap) -> float | None:
    """Fraction of passages crossed by at least one roadmap edge."""
    passages = _passages(world)
    if not passages:
        return None
    i, j, _ = roadmap.edges()
    pos = roadmap.space.position(roadmap.nodes)
    a, b = pos[i], pos[j]
    return float(np.mean([bool(crossing_edges(p, a, b).any()) for p in passages]))
