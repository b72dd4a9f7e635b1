"""Procedural office floors (family ``office``), as occupancy grids in metres.

The recipe is a two-level binary space partition, so that every floor has the
structure the navigation experiment of Ichter et al. (2020, Sec. V-C) relies on:
rooms joined by doors, narrower than the corridors between them.

1. **Outline.** Each side is drawn in ``[size_min, size_max]``; the grid starts fully
   occupied and everything below is *carved* free, so whatever is not a room, corridor
   or door is wall. The outer ring stays solid (``wall_thickness``).
2. **Blocks and corridors.** While a region is longer than two rooms can fill
   (``2 * room_max + wall_thickness``) it is cut across its long side by a corridor
   (width in ``[corridor_min, corridor_max]``) with a wall on each side. A corridor runs
   the whole width of the region it cuts and through the wall at its ends, so it opens
   into the corridor that cut the parent region: corridors form one connected tree.
3. **Rooms.** Each block is cut into rooms by walls, again along the long side: always
   while a side exceeds ``room_max``, and with ``room_split_probability`` while both
   halves can keep ``room_min``; a block can instead stay one open hall
   (``hall_probability``). Rooms therefore vary in size and shape.
4. **Doors.** Every room cut has one door through the dividing wall, between a room on
   each side, so each room has a door to its sibling and a block's rooms are connected;
   rooms on a corridor get a door to it (``corridor_door_probability``, at least one
   per block). Widths lie in ``[door_min, door_max]``, at least ``wall_thickness``
   from the room's corners so every door has two jambs.
5. **Cubicles.** A room large enough for a row of two cubicles becomes a cubicle block
   with ``cubicle_probability``: double rows of cubicles (side in ``[desk_min,
   desk_max]``) back to back on a one-cell spine, one-cell side partitions, a desk
   (``desk_depth``) against the spine, and aisles (``[aisle_min, aisle_max]``) around
   and between the rows, so the room stays connected and its doors free.
6. **Reachability.** A floor is kept only if the disc robot (``robot_radius``) can reach
   every room and corridor: the cells whose centre is farther than the radius from
   every occupied cell (an exact disc-against-squares test, :func:`free_for_disc`) are
   labelled 4-connected, and one label must appear in every room and every corridor.
   Otherwise the floor is redrawn from the same generator, up to ``max_attempts``.

7. **Clutter** (``clutter`` objects per 100 m², none by default): small rectangles
   (chairs, bins, posts) scattered over the rooms, each only where the distance field
   keeps a ring wider than the robot around it, so no way is closed and the floor stays
   reachable. The navigation policy trains among them because real maps are full of
   such things.

The returned :class:`~cprm.worlds.grid.GridWorld` (origin ``(0, 0)``, cells 0 free /
100 occupied, ``units = "m"``) records ``rooms``, ``corridors`` and ``doors`` as
rectangles ``(x0, y0, x1, y1)`` in metres, ``door_links`` (the two rooms each door
joins, ``-1`` for a corridor), ``cubicle_rooms`` (indices into ``rooms``) and
``clutter`` (the small objects of step 7), for sampling starts and goals room by room.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from cprm.errors import CprmInputError
from cprm.worlds.grid import GridWorld

#: A rectangle of cells ``(x0, y0, x1, y1)``, half-open.
CellRect = tuple[int, int, int, int]
#: Most cells a side may have (a 60 m side at 0.1 m has 600).
MAX_SIDE_CELLS = 10_000


@dataclass
class OfficeParams:
    """Parameters of the ``office`` family. Lengths in metres; ranges are ``*_min`` /
    ``*_max`` pairs drawn uniformly in whole cells."""

    #: Cell side.
    resolution: float = 0.1
    #: Each side of the floor (drawn independently), outer walls included.
    size_min: float = 20.0
    size_max: float = 60.0
    #: Thickness of outer, corridor and room walls.
    wall_thickness: float = 0.2
    #: Corridor width, drawn per corridor.
    corridor_min: float = 1.6
    corridor_max: float = 2.4
    #: Door width (along its wall), drawn per door.
    door_min: float = 0.8
    door_max: float = 1.2
    #: Room sides (walls excluded): never below ``room_min``; above ``room_max`` a room is cut.
    room_min: float = 3.0
    room_max: float = 8.0
    #: Chance that a room no longer than ``room_max`` is cut again anyway (while both halves fit).
    room_split_probability: float = 0.3
    #: Chance that a block stays one open hall instead of being cut into rooms.
    hall_probability: float = 0.15
    #: Chance that a room on a corridor gets a door to it (each block gets at least one).
    corridor_door_probability: float = 0.6
    #: Chance that a room large enough for a row of two cubicles becomes a cubicle block.
    cubicle_probability: float = 0.35
    #: Cubicle side (its width along the row and its depth from the spine), drawn per room.
    desk_min: float = 1.5
    desk_max: float = 2.5
    #: Depth of the desk, an occupied strip against the spine across the cubicle.
    desk_depth: float = 0.7
    #: Thickness of the cubicle spine and side partitions.
    partition: float = 0.1
    #: Aisle width around and between cubicle rows, drawn per room.
    aisle_min: float = 1.0
    aisle_max: float = 1.2
    #: Clutter (chairs, bins, posts): objects per 100 m² of room floor (0: none), each a
    #: rectangle with sides in ``[clutter_min, clutter_max]``, placed only where it keeps
    #: ``2 * robot_radius + 0.2`` m from walls, furniture and other clutter, so it never
    #: closes a way through; real maps are full of such small things.
    clutter: float = 0.0
    clutter_min: float = 0.1
    clutter_max: float = 0.5
    #: Radius of the disc robot that must reach every room.
    robot_radius: float = 0.3
    #: Floors drawn before giving up when none has every room reachable.
    max_attempts: int = 20

    def check(self) -> None:
        """Reject parameters that cannot give a valid floor (one-line CprmInputError)."""
        _cells(self)


@dataclass(frozen=True)
class _Cells:
    """The parameters in whole cells (ranges as inclusive integer bounds)."""

    size: tuple[int, int]
    wall: int
    corridor: tuple[int, int]
    door: tuple[int, int]
    room: tuple[int, int]
    desk: tuple[int, int]
    desk_depth: int
    partition: int
    aisle: tuple[int, int]


def _cells(p: OfficeParams) -> _Cells:
    """Validate ``p`` and convert it to cells."""
    if not (math.isfinite(p.resolution) and p.resolution > 0):
        raise CprmInputError(f"param resolution must be positive, got {p.resolution}")
    res = p.resolution
    lengths = ("size_min", "size_max", "wall_thickness", "corridor_min", "corridor_max", "door_min", "door_max",
               "room_min", "room_max", "desk_min", "desk_max", "desk_depth", "partition", "aisle_min", "aisle_max",
               "clutter_min", "clutter_max")
    for name in lengths:
        value = getattr(p, name)
        if not (math.isfinite(value) and value > 0):
            raise CprmInputError(f"param {name} must be positive, got {value}")
    if not (math.isfinite(p.clutter) and p.clutter >= 0):
        raise CprmInputError(f"param clutter must be a non-negative number, got {p.clutter}")
    if p.clutter_min > p.clutter_max:
        raise CprmInputError(f"param clutter_min ({p.clutter_min}) exceeds clutter_max ({p.clutter_max})")
    for name in ("room_split_probability", "hall_probability", "corridor_door_probability", "cubicle_probability"):
        value = getattr(p, name)
        if not 0.0 <= value <= 1.0:
            raise CprmInputError(f"param {name} must lie in [0, 1], got {value}")
    if not (math.isfinite(p.robot_radius) and p.robot_radius >= 0):
        raise CprmInputError(f"param robot_radius must be non-negative, got {p.robot_radius}")
    if p.max_attempts < 1:
        raise CprmInputError(f"param max_attempts must be >= 1, got {p.max_attempts}")

    def span(stem: str) -> tuple[int, int]:
        lo, hi = getattr(p, f"{stem}_min"), getattr(p, f"{stem}_max")
        if lo > hi:
            raise CprmInputError(f"param {stem}_min={lo} must not exceed {stem}_max={hi}")
        a, b = math.ceil(lo / res - 1e-9), math.floor(hi / res + 1e-9)
        if a > b:
            raise CprmInputError(f"params {stem}_min={lo}, {stem}_max={hi} hold no whole number of {res} m cells")
        return a, b

    def thick(name: str) -> int:
        n = round(getattr(p, name) / res)
        if n < 1:
            raise CprmInputError(f"param {name}={getattr(p, name)} is thinner than one cell (resolution {res})")
        return n

    c = _Cells(span("size"), thick("wall_thickness"), span("corridor"), span("door"), span("room"), span("desk"),
               thick("desk_depth"), thick("partition"), span("aisle"))
    if c.size[1] > MAX_SIDE_CELLS:
        raise CprmInputError(f"param size_max={p.size_max} gives {c.size[1]} cells a side at resolution {res}; "
                             f"at most {MAX_SIDE_CELLS}")
    # Doors, corridors and aisles must let the disc through with a cell to spare each side.
    need = 2 * p.robot_radius + 2 * res
    for stem in ("door", "corridor", "aisle"):
        if getattr(p, f"{stem}_min") < need - 1e-9:
            raise CprmInputError(f"param {stem}_min={getattr(p, f'{stem}_min')} is narrower than "
                                 f"2 * robot_radius + 2 cells = {need:g}")
    if c.room[0] < c.door[1] + 2 * c.wall:
        raise CprmInputError(f"param room_min={p.room_min} must be at least door_max + 2 * wall_thickness = "
                             f"{p.door_max + 2 * p.wall_thickness:g}")
    if c.room[1] < 2 * c.room[0] + c.wall:
        raise CprmInputError(f"param room_max={p.room_max} must be at least 2 * room_min + wall_thickness = "
                             f"{2 * p.room_min + p.wall_thickness:g} (so an oversized room can be cut)")
    if c.size[0] < c.room[0] + 2 * c.wall:
        raise CprmInputError(f"param size_min={p.size_min} must be at least room_min + 2 * wall_thickness = "
                             f"{p.room_min + 2 * p.wall_thickness:g}")
    if c.desk_depth >= c.desk[0]:
        raise CprmInputError(f"param desk_depth={p.desk_depth} must be below desk_min={p.desk_min}")
    if c.partition >= c.desk[0]:
        raise CprmInputError(f"param partition={p.partition} must be below desk_min={p.desk_min}")
    return c


def free_for_disc(blocked: NDArray[np.bool_], resolution: float, radius: float) -> NDArray[np.bool_]:
    """Cells where a disc of ``radius`` centred at the cell centre touches no blocked cell.

    Exact for square cells: a blocked cell at offset ``(dx, dy)`` is within the disc when
    ``resolution * |(max(|dx| - 1/2, 0), max(|dy| - 1/2, 0))| <= radius`` (touching
    counts), so the blocked set is dilated by exactly those offsets. Cells outside the
    grid count as blocked.
    """
    k = math.ceil(radius / resolution + 0.5)
    gap = np.maximum(np.abs(np.arange(-k, k + 1)) - 0.5, 0.0) * resolution
    disc = gap[:, None] ** 2 + gap[None, :] ** 2 <= radius * radius
    return ~ndimage.binary_dilation(blocked, structure=disc, border_value=1)


def _reachable(blocked: NDArray[np.bool_], regions: list[CellRect], resolution: float, radius: float) -> bool:
    """Whether one 4-connected component of the disc's free cells meets every region."""
    labels, _ = ndimage.label(free_for_disc(blocked, resolution, radius))
    common: set[int] | None = None
    for x0, y0, x1, y1 in regions:
        present = set(np.unique(labels[x0:x1, y0:y1]).tolist()) - {0}
        common = present if common is None else common & present
        if not common:
            return False
    return True


def _longer_axis(rng: np.random.Generator, r: CellRect) -> int:
    lx, ly = r[2] - r[0], r[3] - r[1]
    return 0 if lx > ly else 1 if ly > lx else int(rng.integers(2))


def _cut(r: CellRect, k: int, lo_end: int, hi_start: int) -> tuple[CellRect, CellRect]:
    """``r`` cut across axis ``k``: the part below ``lo_end`` and the part from ``hi_start``."""
    if k == 0:
        return (r[0], r[1], lo_end, r[3]), (hi_start, r[1], r[2], r[3])
    return (r[0], r[1], r[2], lo_end), (r[0], hi_start, r[2], r[3])


class _Floor:
    """One draw of the recipe, in cells."""

    def __init__(self, rng: np.random.Generator, p: OfficeParams, c: _Cells):
        self.rng, self.p, self.c = rng, p, c
        nx, ny = (int(rng.integers(c.size[0], c.size[1] + 1)) for _ in range(2))
        self.shape = (nx, ny)
        w = c.wall
        self.interior: CellRect = (w, w, nx - w, ny - w)
        self.rooms: list[CellRect] = []
        self.corridors: list[CellRect] = []
        self.doors: list[CellRect] = []
        self.door_links: list[tuple[int, int]] = []
        self.cubicle_rooms: list[int] = []
        self.furniture: list[CellRect] = []
        self.clutter: list[CellRect] = []

    # -- 2. blocks and corridors -----------------------------------------------------
    def blocks(self) -> list[tuple[CellRect, tuple[bool, bool, bool, bool]]]:
        """Regions between corridors, each with which of its sides (x-lo, y-lo, x-hi,
        y-hi) face a corridor across one wall; the corridors go to ``self.corridors``."""
        c, w, rng = self.c, self.c.wall, self.rng
        longest = 2 * c.room[1] + w
        out = []
        stack: list[tuple[CellRect, tuple[bool, bool, bool, bool]]] = [(self.interior, (False,) * 4)]
        while stack:
            r, faces = stack.pop()
            k = _longer_axis(rng, r)
            lo, hi = r[k], r[k + 2]
            width = int(rng.integers(c.corridor[0], c.corridor[1] + 1)) if hi - lo > longest else 0
            first, last = lo + c.room[0], hi - c.room[0] - 2 * w - width
            if not width or first > last:
                out.append((r, faces))
                continue
            s = int(rng.integers(first, last + 1))  # first cell of the wall before the corridor
            j = 1 - k
            ends = (max(r[j] - w, self.interior[j]), min(r[j + 2] + w, self.interior[j + 2]))
            band = (s + w, s + w + width)
            self.corridors.append((band[0], ends[0], band[1], ends[1]) if k == 0 else (ends[0], band[0], ends[1], band[1]))
            a, b = _cut(r, k, s, s + 2 * w + width)
            fa, fb = list(faces), list(faces)
            fa[k + 2], fb[k] = True, True
            stack += [(b, (fb[0], fb[1], fb[2], fb[3])), (a, (fa[0], fa[1], fa[2], fa[3]))]
        return out

    # -- 3. rooms, and 4. the doors between them ----------------------------------------
    def split_rooms(self, r: CellRect) -> list[int]:
        """Cut ``r`` into rooms (appended to ``self.rooms``), one door per cut; their ids."""
        c, w, rng = self.c, self.c.wall, self.rng
        k = _longer_axis(rng, r)
        lo, hi = r[k], r[k + 2]
        fits = hi - lo >= 2 * c.room[0] + w
        if not fits or (hi - lo <= c.room[1] and rng.random() >= self.p.room_split_probability):
            self.rooms.append(r)
            return [len(self.rooms) - 1]
        s = int(rng.integers(lo + c.room[0], hi - c.room[0] - w + 1))
        a, b = _cut(r, k, s, s + w)
        left, right = self.split_rooms(a), self.split_rooms(b)
        j = 1 - k
        pairs = []
        for i in left:
            if self.rooms[i][k + 2] != s:
                continue
            for m in right:
                if self.rooms[m][k] != s + w:
                    continue
                span = (max(self.rooms[i][j], self.rooms[m][j]), min(self.rooms[i][j + 2], self.rooms[m][j + 2]))
                if span[1] - span[0] >= c.door[0] + 2 * w:
                    pairs.append((i, m, span))
        if pairs:  # none only when both sides are cut up unluckily; the reachability test decides
            i, m, span = pairs[int(rng.integers(len(pairs)))]
            self.add_door(k, (s, s + w), span, (i, m))
        return left + right

    def add_door(self, k: int, across: tuple[int, int], span: tuple[int, int], link: tuple[int, int]) -> None:
        """A door through the wall occupying ``across`` along axis ``k``, placed within
        ``span`` along the other axis, ``wall`` cells from its ends."""
        c, w, rng = self.c, self.c.wall, self.rng
        width = int(rng.integers(c.door[0], min(c.door[1], span[1] - span[0] - 2 * w) + 1))
        start = int(rng.integers(span[0] + w, span[1] - w - width + 1))
        along = (start, start + width)
        self.doors.append((across[0], along[0], across[1], along[1]) if k == 0 else (along[0], across[0], along[1], across[1]))
        self.door_links.append(link)

    def corridor_doors(self, block: CellRect, faces: tuple[bool, bool, bool, bool], ids: list[int]) -> None:
        """Doors from the block's rooms on a corridor side to that corridor."""
        w, rng = self.c.wall, self.rng
        sides = [(i, side) for i in ids for side in range(4) if faces[side] and self.rooms[i][side] == block[side]]
        chosen = [t for t in sides if rng.random() < self.p.corridor_door_probability]
        if sides and not chosen:
            chosen = [sides[int(rng.integers(len(sides)))]]
        for i, side in chosen:
            k, room = side % 2, self.rooms[i]
            edge = room[side]
            across = (edge - w, edge) if side < 2 else (edge, edge + w)
            self.add_door(k, across, (room[1 - k], room[3 - k]), (i, -1))

    # -- 5. cubicles ---------------------------------------------------------------------
    def cubicles(self, i: int) -> None:
        """Fill room ``i`` with cubicle rows if it is large enough (and the draw says so)."""
        c, rng, room = self.c, self.rng, self.rooms[i]
        if _cubicle_rows(room, c.desk[0], c.desk[0], c.aisle[0], c.partition) is None:
            return
        if rng.random() >= self.p.cubicle_probability:
            return
        depth, width, aisle = (int(rng.integers(lo, hi + 1)) for lo, hi in (c.desk, c.desk, c.aisle))
        layout = _cubicle_rows(room, depth, width, aisle, c.partition)
        if layout is None:  # the draw is too big for this room; the smallest one fits
            depth, width, aisle = c.desk[0], c.desk[0], c.aisle[0]
            layout = _cubicle_rows(room, depth, width, aisle, c.partition)
            assert layout is not None
        self.cubicle_rooms.append(i)
        self.furniture += _cubicle_rects(room, layout, depth, width, aisle, c.partition, c.desk_depth)

    # -- 1. and 6. -------------------------------------------------------------------------
    def draw(self) -> NDArray[np.bool_]:
        """Draw the layout and return the blocked cells."""
        for block, faces in self.blocks():
            if self.rng.random() < self.p.hall_probability:
                self.rooms.append(block)
                ids = [len(self.rooms) - 1]
            else:
                ids = self.split_rooms(block)
            self.corridor_doors(block, faces, ids)
        for i in range(len(self.rooms)):
            self.cubicles(i)
        blocked = np.ones(self.shape, dtype=bool)
        for x0, y0, x1, y1 in self.rooms + self.corridors + self.doors:
            blocked[x0:x1, y0:y1] = False
        for x0, y0, x1, y1 in self.furniture:
            blocked[x0:x1, y0:y1] = True
        self.scatter_clutter(blocked)
        return blocked

    def scatter_clutter(self, blocked: NDArray[np.bool_]) -> None:
        """Place clutter objects in the rooms, in place, each where the distance field
        says it keeps a ring wider than the robot around it (so no way is closed)."""
        p, rng, res = self.p, self.rng, self.p.resolution
        if p.clutter <= 0:
            return
        area = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in self.rooms) * res * res
        count = int(rng.poisson(p.clutter * area / 100.0))
        keep = (2 * p.robot_radius + 0.2) / res
        lo, hi = max(1, round(p.clutter_min / res)), max(1, round(p.clutter_max / res))
        field = ndimage.distance_transform_edt(~blocked)
        for _ in range(count):
            x0, y0, x1, y1 = self.rooms[int(rng.integers(len(self.rooms)))]
            w, h = (int(rng.integers(lo, hi + 1)) for _ in range(2))
            if x1 - x0 <= w or y1 - y0 <= h:
                continue
            ax, ay = int(rng.integers(x0, x1 - w)), int(rng.integers(y0, y1 - h))
            if field[ax:ax + w, ay:ay + h].min() <= keep:
                continue
            blocked[ax:ax + w, ay:ay + h] = True
            self.clutter.append((ax, ay, ax + w, ay + h))
            # the field near the new object: the distance to its nearest cell, where smaller
            r = int(math.ceil(keep)) + 1
            wx0, wy0 = max(ax - r, 0), max(ay - r, 0)
            wx1, wy1 = min(ax + w + r, blocked.shape[0]), min(ay + h + r, blocked.shape[1])
            gx = np.maximum(np.maximum(ax - np.arange(wx0, wx1), np.arange(wx0, wx1) - (ax + w - 1)), 0)
            gy = np.maximum(np.maximum(ay - np.arange(wy0, wy1), np.arange(wy0, wy1) - (ay + h - 1)), 0)
            near = np.sqrt(gx[:, None] ** 2 + gy[None, :] ** 2)
            field[wx0:wx1, wy0:wy1] = np.minimum(field[wx0:wx1, wy0:wy1], near)


def _cubicle_rows(room: CellRect, depth: int, width: int, aisle: int, part: int) -> tuple[int, int, int] | None:
    """``(axis along the rows, rows, cubicles per row side)`` for a room, or None when
    not even one row of two cubicles fits inside a ring of aisle. ``rows`` counts double
    rows (two cubicles back to back on a spine); ``-1`` means one single row."""
    lengths = (room[2] - room[0], room[3] - room[1])
    u = 0 if lengths[0] >= lengths[1] else 1  # rows along the longer side
    lu, lv = lengths[u], lengths[1 - u]
    per_row = (lu - 2 * aisle - part) // width
    if per_row < 2:
        return None
    doubles = (lv - aisle) // (2 * depth + part + aisle)
    if doubles >= 1:
        return u, int(doubles), int(per_row)
    return (u, -1, int(per_row)) if lv - 2 * aisle >= depth + part else None


def _cubicle_rects(room: CellRect, layout: tuple[int, int, int], depth: int, width: int, aisle: int, part: int,
                   desk: int) -> list[CellRect]:
    """The occupied rectangles (spines, partitions, desks) of a cubicle layout, centred in the room."""
    u, rows, per_row = layout
    v = 1 - u
    lu, lv = room[u + 2] - room[u], room[v + 2] - room[v]
    row_depth = depth + part if rows < 0 else 2 * depth + part
    n_rows = max(rows, 1)
    used_v = n_rows * row_depth + (n_rows - 1) * aisle
    used_u = per_row * width + part
    u0 = room[u] + (lu - used_u) // 2
    v_start = room[v] + (lv - used_v) // 2
    out: list[tuple[int, int, int, int]] = []  # (u0, v0, u1, v1) then swapped to (x, y)
    for row in range(n_rows):
        v0 = v_start + row * (row_depth + aisle)
        spine = v0 + depth
        out.append((u0, spine, u0 + used_u, spine + part))
        for q in range(per_row + 1):
            out.append((u0 + q * width, v0, u0 + q * width + part, v0 + row_depth))
        for q in range(per_row):
            a, b = u0 + q * width + part, u0 + (q + 1) * width
            out.append((a, spine - desk, b, spine))
            if rows > 0:
                out.append((a, spine + part, b, spine + part + desk))
    if u == 0:
        return out
    return [(r[1], r[0], r[3], r[2]) for r in out]


def office_world(rng: np.random.Generator, params: OfficeParams) -> GridWorld:
    """An office floor drawn with ``rng`` (see the module docstring for the recipe).

    Raises :class:`~cprm.errors.CprmInputError` for bad ``params``, or when
    ``params.max_attempts`` floors in a row leave some room out of the disc's reach.
    """
    c = _cells(params)
    res = params.resolution
    for _ in range(params.max_attempts):
        floor = _Floor(rng, params, c)
        blocked = floor.draw()
        if not _reachable(blocked, floor.rooms + floor.corridors, res, params.robot_radius):
            continue
        world = GridWorld(np.where(blocked, 100, 0).astype(np.int8), res, origin=(0.0, 0.0), units="m")

        def metres(rects: list[CellRect]) -> tuple[tuple[float, float, float, float], ...]:
            return tuple((round(x0 * res, 9), round(y0 * res, 9), round(x1 * res, 9), round(y1 * res, 9))
                         for x0, y0, x1, y1 in rects)

        world.name = world.family = "office"
        world.params = dataclasses.asdict(params)
        world.rooms = metres(floor.rooms)
        world.corridors = metres(floor.corridors)
        world.doors = metres(floor.doors)
        world.door_links = tuple(floor.door_links)
        world.cubicle_rooms = tuple(floor.cubicle_rooms)
        world.clutter = metres(floor.clutter)
        return world
    raise CprmInputError(
        f"office: none of {params.max_attempts} floors (max_attempts) let a disc of robot_radius={params.robot_radius} "
        "reach every room; widen door_min or lower robot_radius"
    )
