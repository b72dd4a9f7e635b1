"""Seeded generators of world families, with typed parameters.

A family is a parameter dataclass plus a function ``(rng, params) -> world`` (a box, wall
or grid world).
``generate_world(name, seed, params)`` is deterministic: the same seed and parameters
give the same world, so a dataset is reproducible from its manifest alone.

``narrow2d``
    The unit square crossed by 1 to ``max_walls`` vertical walls (perpendicular to x),
    each with one gap. Wall centres are at least ``min_spacing`` apart and lie in
    ``[margin, 1 - margin]``; the default query runs from the left strip to the right.
    Exact representation: the gap centres ``(x, y)``, sorted by x and padded with
    ``-1`` to ``max_walls`` rows, flattened to ``2 * max_walls`` numbers. With
    ``gap_max`` / ``thickness_max`` each wall draws its own gap width and thickness
    from a range (the training distributions span them). Each world records its
    passages (the slots through its walls) for coverage measures and the oracle.
``narrow3d``
    The same in the unit cube: slabs perpendicular to x, each with one square hole of
    side ``gap``. The default gap is wider than in 2D (0.05) because the chance of a
    uniform sample landing in a hole scales with its area, not its width. Exact
    representation: hole centres ``(x, y, z)``, padded to ``3 * max_walls`` numbers.
``narrow3d-rod``
    ``narrow3d`` sized for the SE(3) rod (:meth:`~cprm.robots.RigidBody.rod`, 0.22
    long, radius 0.015): 1-2 slabs 0.06 thick (2 cells of the 36³ grid) with holes of
    side 0.14 (5 cells), at least 0.36 apart and 0.25 from the ends, so the rod fits
    whole between slabs but passes a hole only turned towards the x axis (the hole's
    diagonal, 0.198, is shorter than the rod). Its query holds rod poses ``(x, y, z, qw, qx, qy, qz)`` lying along y in
    the end strips.
``voronoi2d``
    Oriented walls on the borders of a Voronoi diagram, one passage cut per border, in
    a :class:`~cprm.worlds.walls.WallWorld` (see :mod:`cprm.worlds.voronoi`).
``office``
    A procedural office floor plan, 20-60 m a side at 0.1 m cells, in a
    :class:`~cprm.worlds.grid.GridWorld` (metres, origin (0, 0)): corridors cut the
    floor into blocks, blocks are cut into rooms with doors 0.8-1.2 m wide, some large
    rooms hold cubicle rows; a floor is kept only when a disc of radius 0.3 m reaches
    every room (see :mod:`cprm.worlds.office`). It records its room, corridor and door
    rectangles. Saved as a ROS map (``.yaml`` + ``.pgm``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cprm.errors import CprmInputError
from cprm.worlds.box import BoxWorld, Passage, Query
from cprm.worlds.grid import GridWorld
from cprm.worlds.office import OfficeParams, office_world
from cprm.worlds.voronoi import VoronoiParams, voronoi_world
from cprm.worlds.walls import WallWorld

EXACT_PAD = -1.0
#: What a family generates.
GeneratedWorld = BoxWorld | WallWorld | GridWorld


@dataclass
class NarrowParams:
    """Parameters shared by the narrow-passage families (lengths in workspace units)."""

    #: Number of walls; 0 draws it uniformly from 1..max_walls.
    walls: int = 0
    #: Upper bound on walls, and the padded size of the exact representation.
    max_walls: int = 3
    #: Gap width (2D) or hole side (3D).
    gap: float = 0.02
    #: Wall thickness along x.
    thickness: float = 0.05
    #: Minimum distance between wall centres.
    min_spacing: float = 0.15
    #: Walls stay in [margin, 1 - margin] along x; start and goal lie outside that band.
    margin: float = 0.1
    #: Gap centres stay this far (plus half the gap) from the outer walls.
    gap_margin: float = 0.05
    #: When above ``gap``, each wall's gap is drawn uniformly from [gap, gap_max].
    gap_max: float = 0.0
    #: When above ``thickness``, each wall's thickness is drawn from [thickness, thickness_max].
    thickness_max: float = 0.0

    @property
    def widest_gap(self) -> float:
        return max(self.gap, self.gap_max)

    @property
    def thickest(self) -> float:
        return max(self.thickness, self.thickness_max)

    def check(self) -> None:
        """Reject parameter sets that cannot produce a valid world."""
        if not 1 <= self.max_walls <= 16:
            raise CprmInputError(f"param max_walls must be in 1..16, got {self.max_walls}")
        if not 0 <= self.walls <= self.max_walls:
            raise CprmInputError(f"param walls must be in 0..max_walls={self.max_walls}, got {self.walls}")
        for name in ("gap", "thickness", "min_spacing", "margin"):
            if not getattr(self, name) > 0:
                raise CprmInputError(f"param {name} must be positive, got {getattr(self, name)}")
        if not self.gap_margin >= 0:
            raise CprmInputError(f"param gap_margin must be non-negative, got {self.gap_margin}")
        for name, low in (("gap_max", self.gap), ("thickness_max", self.thickness)):
            value = getattr(self, name)
            if value != 0.0 and not value >= low:
                raise CprmInputError(f"param {name}={value} must be 0 (off) or at least {name[:-4]}={low}")
        if self.widest_gap + 2 * self.gap_margin >= 1:
            raise CprmInputError(f"param gap={self.widest_gap} with gap_margin={self.gap_margin} leaves no room for walls")
        if self.thickest >= self.min_spacing:
            raise CprmInputError(f"param thickness={self.thickest} must be below min_spacing={self.min_spacing}")
        # The default start sits at x = margin / 2; it clears the first wall's face
        # (at x >= margin - thickness / 2) only when margin > thickness.
        if self.margin <= self.thickest or self.margin >= 0.5:
            raise CprmInputError(
                f"param margin={self.margin} must lie between thickness={self.thickest} and 0.5"
            )
        band = 1 - 2 * self.margin
        need = (max(self.walls, 1) if self.walls else self.max_walls) - 1
        if need * self.min_spacing > band:
            raise CprmInputError(
                f"{need + 1} walls at min_spacing={self.min_spacing} do not fit in [{self.margin}, {1 - self.margin}]"
            )


def _narrow3d_defaults() -> NarrowParams:
    return NarrowParams(gap=0.05)


def _narrow3d_rod_defaults() -> NarrowParams:
    """Slabs for the rod (length 0.22, radius 0.015): holes of 0.14 (5 cells of the 36³
    grid), narrower than the rod is long even across their diagonal, in slabs 2 cells
    thick, far enough apart (and from the start and goal strips) for the whole rod to
    fit between them. (Narrower holes are passable but out of a uniform roadmap's reach
    at budgets a benchmark can afford: see docs/se3.md.)"""
    return NarrowParams(max_walls=2, gap=0.14, thickness=0.06, min_spacing=0.36, margin=0.25, gap_margin=0.05)


def _wall_positions(rng: np.random.Generator, p: NarrowParams) -> np.ndarray:
    """Wall centres with exact minimum spacing: uniform order statistics, then shifted."""
    k = p.walls or int(rng.integers(1, p.max_walls + 1))
    slack = (1 - 2 * p.margin) - (k - 1) * p.min_spacing
    u = np.sort(rng.uniform(0.0, slack, size=k))
    return p.margin + u + p.min_spacing * np.arange(k)


def _default_query(rng: np.random.Generator, p: NarrowParams, d: int) -> Query:
    lo, hi = 0.1, 0.9
    start = np.concatenate([[p.margin / 2], rng.uniform(lo, hi, d - 1)])
    goal = np.concatenate([[1 - p.margin / 2], rng.uniform(lo, hi, d - 1)])
    return Query(start, goal)


def _rod_query(rng: np.random.Generator, p: NarrowParams) -> Query:
    """Start and goal poses for the rod in the strips before the first slab and after
    the last: centred in the strip, lying along y (a quarter turn about z), where it
    clears the strip's faces whatever the slabs."""
    along_y = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])
    span = (0.2, 0.8)  # the rod's centre, so its ends (0.11 away) stay inside the cube
    start = np.concatenate([[p.margin / 2], rng.uniform(*span, 2), along_y])
    goal = np.concatenate([[1 - p.margin / 2], rng.uniform(*span, 2), along_y])
    return Query(start, goal)


def _narrow(rng: np.random.Generator, p: NarrowParams, d: int, name: str, rod: bool = False) -> BoxWorld:
    p.check()
    xs = _wall_positions(rng, p)
    reach = p.gap_margin + p.gap / 2
    centres = rng.uniform(reach, 1 - reach, size=(len(xs), d - 1))
    # Ranges draw after the centres, so worlds without them are those of earlier versions.
    gaps = rng.uniform(p.gap, p.gap_max, len(xs)) if p.gap_max > p.gap else np.full(len(xs), p.gap)
    thick = (rng.uniform(p.thickness, p.thickness_max, len(xs)) if p.thickness_max > p.thickness
             else np.full(len(xs), p.thickness))
    # A wider gap than the centre's range allowed for keeps gap_margin from the outer walls.
    centres = np.clip(centres, p.gap_margin + gaps[:, None] / 2, 1 - p.gap_margin - gaps[:, None] / 2)
    mins, maxs, passages = [], [], []
    for x, c, gap, th in zip(xs, centres, gaps, thick):
        half_gap, half_t = gap / 2, th / 2
        x0, x1 = x - half_t, x + half_t
        passages.append(Passage(np.concatenate([[x0], c - half_gap]), np.concatenate([[x1], c + half_gap])))
        if d == 2:
            (y,) = c
            mins += [[x0, 0.0], [x0, y + half_gap]]
            maxs += [[x1, y - half_gap], [x1, 1.0]]
        else:
            y, z = c
            mins += [[x0, 0.0, 0.0], [x0, y + half_gap, 0.0], [x0, y - half_gap, 0.0], [x0, y - half_gap, z + half_gap]]
            maxs += [[x1, y - half_gap, 1.0], [x1, 1.0, 1.0], [x1, y + half_gap, z - half_gap], [x1, y + half_gap, 1.0]]
    exact = np.full((p.max_walls, d), EXACT_PAD)
    exact[: len(xs)] = np.column_stack([xs, centres])
    return BoxWorld(
        bounds=np.array([[0.0, 1.0]] * d),
        mins=np.array(mins),
        maxs=np.array(maxs),
        family=name,
        params=dataclasses.asdict(p),
        exact=exact.ravel(),
        queries=[_rod_query(rng, p) if rod else _default_query(rng, p, d)],
        passages=passages,
    )


@dataclass(frozen=True)
class Family:
    """A registered world family."""

    name: str
    default_params: Callable[[], Any]
    build: Callable[[np.random.Generator, Any], GeneratedWorld]
    summary: str
    #: The world class it makes: ``"boxes"`` (:class:`BoxWorld`), ``"walls"``
    #: (:class:`WallWorld`) or ``"grid"`` (:class:`GridWorld`, saved as a ROS map).
    kind: str = "boxes"
    #: The robot its worlds are sized for (:data:`cprm.robots.ROBOTS`), whose poses its
    #: stored queries hold; ``"disc"`` (office floors) names the navigation experiment's
    #: disc robot, which is not one of :data:`~cprm.robots.ROBOTS`.
    robot: str = "point"


FAMILIES: dict[str, Family] = {
    "narrow2d": Family(
        "narrow2d", NarrowParams, lambda rng, p: _narrow(rng, p, 2, "narrow2d"),
        "unit square, 1-3 walls each with one gap",
    ),
    "narrow3d": Family(
        "narrow3d", _narrow3d_defaults, lambda rng, p: _narrow(rng, p, 3, "narrow3d"),
        "unit cube, 1-3 slabs each with one square hole",
    ),
    "narrow3d-rod": Family(
        "narrow3d-rod", _narrow3d_rod_defaults, lambda rng, p: _narrow(rng, p, 3, "narrow3d-rod", rod=True),
        "unit cube, 1-2 slabs with square holes narrower than the rod is long (SE(3) rod)",
        robot="rod",
    ),
    "voronoi2d": Family(
        "voronoi2d", VoronoiParams, voronoi_world,
        "unit square, walls on the borders of 8-12 Voronoi regions, one passage per border (oriented walls)",
        "walls", "l-shape",
    ),
    "office": Family(
        "office", OfficeParams, office_world,
        "office floor plan 20-60 m a side (0.1 m grid): corridors, rooms, doors, cubicles; every room reachable for a 0.3 m disc",
        "grid", "disc",
    ),
}


def get_family(name: str) -> Family:
    """The family called ``name``, or a clear error listing the known ones."""
    try:
        return FAMILIES[name]
    except KeyError:
        raise CprmInputError(f"unknown world family {name!r}; known: {', '.join(sorted(FAMILIES))}") from None


def make_params(family: str, overrides: dict[str, Any] | None = None) -> Any:
    """The family's default parameters with ``overrides`` applied and type-checked."""
    params = get_family(family).default_params()
    fields = {f.name: f for f in dataclasses.fields(params)}
    for key, value in (overrides or {}).items():
        if key not in fields:
            raise CprmInputError(f"unknown param {key!r} for family {family}; known: {', '.join(fields)}")
        kind = type(getattr(params, key))
        if isinstance(value, bool) or (kind is int and isinstance(value, float) and not value.is_integer()):
            raise CprmInputError(f"param {key}={value!r} is not a valid {kind.__name__}")
        try:
            if kind is int and isinstance(value, str):
                cast = int(value)
            elif kind is int and isinstance(value, float) and value.is_integer():
                cast = int(value)
            else:
                cast = kind(value)
        except (TypeError, ValueError):
            raise CprmInputError(f"param {key}={value!r} is not a valid {kind.__name__}") from None
        if isinstance(cast, float) and not np.isfinite(cast):
            raise CprmInputError(f"param {key}={value!r} must be finite")
        setattr(params, key, cast)
    return params


def parse_param_strings(items: list[str] | tuple[str, ...]) -> dict[str, str]:
    """Parse CLI ``key=value`` strings into a dict (values stay strings until typed)."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise CprmInputError(f"--param {item!r} must look like key=value")
        out[key.strip()] = value.strip()
    return out


def generate_world(family: str, seed: int, params: dict[str, Any] | None = None) -> GeneratedWorld:
    """Generate the world of ``family`` for ``seed`` (deterministic)."""
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise CprmInputError(f"seed must be a non-negative integer, got {seed!r}")
    fam = get_family(family)
    p = make_params(family, params)
    world = fam.build(np.random.default_rng(int(seed)), p)
    world.seed = int(seed)
    return world
