"""The ``voronoi2d`` family: the unit square cut into Voronoi regions by walls, one
passage per border (the SE(2) experiment of the paper, Sec. V-B, Fig. 5).

Sites are drawn uniformly (at least ``min_site_spacing`` apart, by rejection) and
mirrored across the four sides, so the Voronoi cells of the real sites are exactly
their cells clipped to the square; each ridge between two real sites is a border. A
border becomes a wall of thickness ``wall`` whose ends are pushed out by half that, so
walls meeting at a Voronoi vertex close the corner. A border at least
``gap + 2 * passage_margin`` long gets one passage of width ``gap``, centred uniformly
along it at least ``passage_margin`` from either end (room for a robot to turn in
front of it); shorter borders, and a ``closed_fraction`` of the long ones, stay closed.
A world whose regions are not all joined through passages is redrawn from the same
generator, so the family stays a deterministic function of the seed.

Defaults (``VoronoiParams``) are sized for the L-shaped robot of
:meth:`cprm.robots.RigidBody.l_shape` (arms 0.12 long, 0.02 wide). Any gap below the
arm length makes the L line an arm up with it and turn its corner through the slot.
``benchmarks/bench_voronoi_gaps.py`` measures which gaps the robot can cross in a
discretized C-space: in a 0.025 wall, 0.04 is closed even to the bare covering discs,
and 0.05 is open to them but not to the checked robot (discs grown by the sweep margin),
which crosses 0.055. The default gap is 0.07, wider than the paper-sized 0.05-0.06
the SE(2) issue suggested, because the checked L's arms are 0.030 wide, not 0.02 (disc
overreach plus sweep margin), and at 0.06 uniform roadmaps of 12,000 states bridged
too few passages for the uniform baseline to reach 90% in this machine's benchmark
time.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import Voronoi

from cprm.errors import CprmInputError
from cprm.worlds.walls import WallPassage, WallWorld, wall_from_segment

#: Tries at drawing a world whose regions are all joined before giving up.
MAX_REDRAWS = 200


@dataclass
class VoronoiParams:
    """Parameters of ``voronoi2d`` (lengths in workspace units)."""

    #: Number of sites (regions); 0 draws it uniformly from min_sites..max_sites.
    sites: int = 0
    min_sites: int = 8
    max_sites: int = 12
    #: Sites lie in [margin, 1 - margin]^2 and at least this far apart.
    margin: float = 0.1
    min_site_spacing: float = 0.2
    #: Wall thickness; with wall_max above it, each border draws from [wall, wall_max].
    wall: float = 0.025
    wall_max: float = 0.0
    #: Passage width; with gap_max above it, each passage draws from [gap, gap_max].
    gap: float = 0.07
    gap_max: float = 0.0
    #: Least distance from a passage to either end of its border.
    passage_margin: float = 0.06
    #: Fraction of the borders long enough for a passage that are nonetheless closed.
    closed_fraction: float = 0.0

    def check(self) -> None:
        if not 2 <= self.min_sites <= self.max_sites <= 64:
            raise CprmInputError(f"param min_sites..max_sites must satisfy 2 <= min <= max <= 64, "
                                 f"got {self.min_sites}..{self.max_sites}")
        if self.sites and not 2 <= self.sites <= 64:
            raise CprmInputError(f"param sites must be 0 (drawn) or in 2..64, got {self.sites}")
        for name in ("wall", "gap", "min_site_spacing", "margin"):
            if not getattr(self, name) > 0:
                raise CprmInputError(f"param {name} must be positive, got {getattr(self, name)}")
        if not self.margin < 0.5:
            raise CprmInputError(f"param margin must be below 0.5, got {self.margin}")
        if not self.passage_margin >= 0:
            raise CprmInputError(f"param passage_margin must be non-negative, got {self.passage_margin}")
        for name, low in (("gap_max", self.gap), ("wall_max", self.wall)):
            value = getattr(self, name)
            if value != 0.0 and not value >= low:
                raise CprmInputError(f"param {name}={value} must be 0 (off) or at least {name[:-4]}={low}")
        if not 0 <= self.closed_fraction < 1:
            raise CprmInputError(f"param closed_fraction must lie in [0, 1), got {self.closed_fraction}")


def _draw_sites(rng: np.random.Generator, p: VoronoiParams) -> np.ndarray:
    k = p.sites or int(rng.integers(p.min_sites, p.max_sites + 1))
    sites: list[np.ndarray] = []
    for _ in range(10_000):
        s = rng.uniform(p.margin, 1 - p.margin, 2)
        if all(np.hypot(*(s - t)) >= p.min_site_spacing for t in sites):
            sites.append(s)
            if len(sites) == k:
                return np.array(sites)
    raise CprmInputError(f"cannot place {k} sites {p.min_site_spacing} apart in [{p.margin}, {1 - p.margin}]^2; "
                         f"lower param sites or min_site_spacing")


def _borders(sites: np.ndarray) -> list[tuple[int, int, np.ndarray, np.ndarray]]:
    """Ridges between two real sites: (site i, site j, end p, end q)."""
    k = len(sites)
    mirrored = [sites, sites * [-1, 1], sites * [-1, 1] + [2, 0], sites * [1, -1], sites * [1, -1] + [0, 2]]
    vor = Voronoi(np.vstack(mirrored))
    out = []
    for (i, j), ridge in zip(vor.ridge_points, vor.ridge_vertices):
        if i < k and j < k and -1 not in ridge:
            p, q = vor.vertices[ridge[0]], vor.vertices[ridge[1]]
            if np.hypot(*(q - p)) > 1e-9:
                out.append((int(min(i, j)), int(max(i, j)), p, q))
    return out


def _connected(k: int, links: list[tuple[int, int]]) -> bool:
    """Whether the passages join all ``k`` regions."""
    pairs = np.array(links, dtype=np.intp).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(k, k)).tocsr()
    return connected_components(graph, directed=False)[0] == 1


def _try_world(rng: np.random.Generator, p: VoronoiParams) -> WallWorld | None:
    sites = _draw_sites(rng, p)
    borders = _borders(sites)
    n = len(borders)
    thick = rng.uniform(p.wall, p.wall_max, n) if p.wall_max > p.wall else np.full(n, p.wall)
    gaps = rng.uniform(p.gap, p.gap_max, n) if p.gap_max > p.gap else np.full(n, p.gap)
    where = rng.random(n)
    closed = rng.random(n) < p.closed_fraction
    centers, angles, half, passages, links = [], [], [], [], []
    for b, (i, j, a, c) in enumerate(borders):
        length = float(np.hypot(*(c - a)))
        u = (c - a) / length
        pieces = [(a, c)]
        room = length - gaps[b] - 2 * p.passage_margin
        if room >= 0 and not closed[b]:
            s = p.passage_margin + gaps[b] / 2 + where[b] * room
            pieces = [(a, a + u * (s - gaps[b] / 2)), (a + u * (s + gaps[b] / 2), c)]
            passages.append(WallPassage(a + u * s, u, float(gaps[b]), float(thick[b])))
            links.append((i, j))
        for k, (lo, hi) in enumerate(pieces):
            # Push out the ends at Voronoi vertices (to close corners), not at the gap.
            outer_lo = k == 0
            outer_hi = k == len(pieces) - 1
            ext_lo = thick[b] / 2 if outer_lo else 0.0
            ext_hi = thick[b] / 2 if outer_hi else 0.0
            lo2, hi2 = lo - u * ext_lo, hi + u * ext_hi
            centre, angle, h = wall_from_segment(lo2, hi2, float(thick[b]))
            centers.append(centre)
            angles.append(angle)
            half.append(h)
    if not _connected(len(sites), links):
        return None
    return WallWorld(
        bounds=np.array([[0.0, 1.0], [0.0, 1.0]]), centers=np.array(centers), angles=np.array(angles),
        half=np.array(half), family="voronoi2d", params=dataclasses.asdict(p), passages=passages,
        sites=sites, links=np.array(links, dtype=np.intp).reshape(-1, 2),
    )


def voronoi_world(rng: np.random.Generator, p: VoronoiParams) -> WallWorld:
    """One ``voronoi2d`` world (redrawn until every region is reachable)."""
    p.check()
    for _ in range(MAX_REDRAWS):
        world = _try_world(rng, p)
        if world is not None:
            return world
    raise CprmInputError(f"no voronoi2d world with all regions joined in {MAX_REDRAWS} draws; "
                         f"lower param closed_fraction or passage_margin (gap {p.gap}, margin {p.passage_margin})")

