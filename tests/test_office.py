"""Tests for the ``office`` floor-plan family and the shipped ROS maps (``cprm.maps``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from cli_runner import run
from cprm.errors import CprmInputError
from cprm.maps import HELD_OUT_MAPS, MAPS, TRAIN_MAPS, load_map, map_path
from cprm.worlds import GridWorld, generate_world, load_ros_map, make_params, save_ros_map
from cprm.worlds.families import FAMILIES
from cprm.worlds.office import OfficeParams, free_for_disc, office_world

RADIUS = 0.3
seeds = st.integers(0, 2**32 - 1)


def cell_rect(world: GridWorld, rect: tuple[float, float, float, float]) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = (int(round(v / world.resolution)) for v in rect)
    return x0, y0, x1, y1


def disc_free_by_shifts(blocked: np.ndarray, res: float, radius: float) -> np.ndarray:
    """Cells whose centre is farther than ``radius`` from every blocked cell (as a square),
    written independently of the library: OR together the blocked grid shifted by every
    offset whose square comes within ``radius`` of a cell centre."""
    k = int(math.ceil(radius / res)) + 1
    padded = np.pad(blocked, k, constant_values=True)
    hit = np.zeros_like(blocked)
    nx, ny = blocked.shape
    for dx in range(-k, k + 1):
        for dy in range(-k, k + 1):
            gx, gy = max(abs(dx) - 0.5, 0.0) * res, max(abs(dy) - 0.5, 0.0) * res
            if gx * gx + gy * gy <= radius * radius:
                hit |= padded[k + dx:k + dx + nx, k + dy:k + dy + ny]
    return ~hit


def test_same_seed_same_floor_different_seeds_differ() -> None:
    a, b, c = generate_world("office", 5), generate_world("office", 5), generate_world("office", 6)
    assert isinstance(a, GridWorld)
    np.testing.assert_array_equal(a.cells, b.cells)
    assert a.rooms == b.rooms and a.doors == b.doors
    assert a.cells.shape != c.cells.shape or not np.array_equal(a.cells, c.cells)
    assert (a.family, a.name, a.seed) == ("office", "office", 5)


@settings(max_examples=6, deadline=None)
@given(seed=seeds)
def test_floor_size_resolution_and_values(seed: int) -> None:
    w = generate_world("office", seed)
    assert isinstance(w, GridWorld) and w.dim == 2 and w.units == "m"
    assert w.resolution == 0.1
    np.testing.assert_array_equal(w.origin, [0.0, 0.0])
    sides = w.bounds[:, 1] - w.bounds[:, 0]
    assert np.all(sides >= 20.0 - 1e-9) and np.all(sides <= 60.0 + 1e-9), sides
    assert set(np.unique(w.cells).tolist()) == {0, 100}
    # The outer ring is wall; rooms and corridors are free rectangles inside it.
    assert w.blocked[[0, -1], :].all() and w.blocked[:, [0, -1]].all()
    for rect in w.rooms + w.corridors:
        x0, y0, x1, y1 = cell_rect(w, rect)
        assert 0 < x0 < x1 < w.shape[0] and 0 < y0 < y1 < w.shape[1]
    for rect in w.rooms:
        x0, y0, x1, y1 = cell_rect(w, rect)
        assert min(x1 - x0, y1 - y0) >= 30  # room_min 3 m


@settings(max_examples=6, deadline=None)
@given(seed=seeds)
def test_every_room_reachable_for_the_disc(seed: int) -> None:
    w = generate_world("office", seed)
    assert isinstance(w, GridWorld)
    free = disc_free_by_shifts(w.blocked, w.resolution, RADIUS)
    np.testing.assert_array_equal(free, free_for_disc(w.blocked, w.resolution, RADIUS))
    # The exact set lies inside the looser "centre distance - half a cell > r" set.
    assert not (free & ~(w.distance_field - w.resolution / 2 > RADIUS)).any()
    labels, _ = ndimage.label(free)
    regions = [cell_rect(w, r) for r in w.rooms + w.corridors]
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    main = int(np.argmax(sizes))  # the largest component must touch every room and corridor
    for x0, y0, x1, y1 in regions:
        assert (labels[x0:x1, y0:y1] == main).any(), (x0, y0, x1, y1)
    assert len(w.rooms) >= 2 and len(w.corridors) >= 1


def door_measure(w: GridWorld, rect: tuple[float, float, float, float]) -> tuple[int, int, int, int, int]:
    """(axis along the door, across start, across end, along start, along end) of a door, in cells."""
    x0, y0, x1, y1 = cell_rect(w, rect)
    if x1 - x0 >= y1 - y0:  # opening runs along x, wall thickness along y
        return 0, y0, y1, x0, x1
    return 1, x0, x1, y0, y1


@settings(max_examples=6, deadline=None)
@given(seed=seeds)
def test_door_widths_and_every_room_has_a_door(seed: int) -> None:
    p = OfficeParams()
    w = generate_world("office", seed)
    assert isinstance(w, GridWorld) and len(w.doors) == len(w.door_links)
    free = ~w.blocked
    measured = []
    for rect in w.doors:
        k, a0, a1, b0, b1 = door_measure(w, rect)
        assert a1 - a0 == 2  # through one 0.2 m wall
        mid = (a0 + a1) // 2
        line = free[:, mid] if k == 0 else free[mid, :]
        assert line[b0:b1].all()
        # Walk from the door's centre along the wall to the jambs: the opening's width.
        c = (b0 + b1) // 2
        lo = c
        while line[lo - 1]:
            lo -= 1
        hi = c
        while line[hi]:
            hi += 1
        width = (hi - lo) * w.resolution
        assert p.door_min - 1e-9 <= width <= p.door_max + 1e-9, width
        measured.append((k, a0, a1, b0, b1))
    for rx0, ry0, rx1, ry1 in (cell_rect(w, r) for r in w.rooms):
        touching = 0
        for k, a0, a1, b0, b1 in measured:
            if k == 0:  # door spans x in [b0, b1), wall in y: touches a room's bottom or top edge
                touching += rx0 <= b0 and b1 <= rx1 and (a1 == ry0 or a0 == ry1)
            else:
                touching += ry0 <= b0 and b1 <= ry1 and (a1 == rx0 or a0 == rx1)
        assert touching >= 1


def test_ros_round_trip(tmp_path: Path) -> None:
    w = generate_world("office", 11, {"size_max": 30.0})
    assert isinstance(w, GridWorld)
    save_ros_map(w, tmp_path / "floor.yaml")
    assert (tmp_path / "floor.pgm").is_file()
    back = load_ros_map(tmp_path / "floor.yaml")
    np.testing.assert_array_equal(back.blocked, w.blocked)
    assert back.resolution == pytest.approx(w.resolution)
    np.testing.assert_allclose(back.origin, w.origin)


def test_params_override_and_type_check() -> None:
    p = make_params("office", {"size_max": "30", "max_attempts": "5", "door_min": 0.9})
    assert (p.size_max, p.max_attempts, p.door_min) == (30.0, 5, 0.9)
    w = generate_world("office", 2, {"size_min": 20, "size_max": 25})
    assert isinstance(w, GridWorld) and np.all(w.bounds[:, 1] <= 25.0 + 1e-9)
    assert FAMILIES["office"].kind == "grid"


@pytest.mark.parametrize(
    "overrides, needle",
    [({"door_min": 1.3}, "door_min"), ({"size_min": 0.0}, "size_min"), ({"size_min": -5.0}, "size_min"),
     ({"door_min": 0.7}, "door_min"), ({"robot_radius": 0.5}, "2 * robot_radius"), ({"resolution": 0.0}, "resolution"),
     ({"room_max": 5.0}, "room_max"), ({"cubicle_probability": 1.5}, "cubicle_probability"),
     ({"max_attempts": 0}, "max_attempts"), ({"partition": 0.01}, "partition"), ({"size_max": 2000.0}, "size_max")],
)
def test_bad_params_one_line_error(overrides: dict[str, float], needle: str) -> None:
    with pytest.raises(CprmInputError) as info:
        generate_world("office", 0, overrides)
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_gives_up_after_max_attempts(monkeypatch: pytest.MonkeyPatch) -> None:
    import cprm.worlds.office as office

    calls = []
    monkeypatch.setattr(office, "_reachable", lambda *a: calls.append(1) and False)
    with pytest.raises(CprmInputError, match="max_attempts"):
        office_world(np.random.default_rng(0), OfficeParams(max_attempts=3, size_max=25.0))
    assert len(calls) == 3


@pytest.mark.parametrize("name", MAPS)
def test_shipped_maps_load(name: str) -> None:
    w = load_map(name)
    assert isinstance(w, GridWorld) and w.dim == 2 and w.resolution == pytest.approx(0.05)
    assert w.units == "m" and w.name == name
    assert 0.03 < float((w.cells == 0).mean()) < 0.99 and w.blocked.any()
    assert map_path(name).with_suffix(".pgm").is_file()


def test_map_set_and_unknown_name() -> None:
    assert set(TRAIN_MAPS) | set(HELD_OUT_MAPS) == set(MAPS) and not set(TRAIN_MAPS) & set(HELD_OUT_MAPS)
    folder = map_path(MAPS[0]).parent
    assert (folder / "README.md").is_file() and (folder / "LICENSE-APACHE-2.0").is_file()
    with pytest.raises(CprmInputError) as info:
        load_map("warehouse")
    assert "warehouse" in str(info.value) and all(n in str(info.value) for n in MAPS)


def test_cli_generate_office_yaml_and_show(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "floor.yaml"
    code, stdout, err = run(["world", "generate", "--family", "office", "--seed", "3", "--out", out], capsys)
    assert code == 0, err
    assert "floor.yaml" in stdout and (tmp_path / "floor.pgm").is_file()
    w = generate_world("office", 3)
    assert isinstance(w, GridWorld)
    np.testing.assert_array_equal(load_ros_map(out).blocked, w.blocked)
    code, stdout, err = run(["world", "show", out, "--out", tmp_path / "floor.png"], capsys)
    assert code == 0, err
    assert (tmp_path / "floor.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_office_needs_yaml(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["world", "generate", "--family", "office", "--out", tmp_path / "floor.json"], capsys)
    assert code == 2 and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and "floor.json" in err and ".yaml" in err
    assert not (tmp_path / "floor.json").exists()
    code, _, err = run(["world", "generate", "--family", "narrow2d", "--out", tmp_path / "w.yaml"], capsys)
    assert code == 2 and ".json" in err


@settings(max_examples=4, deadline=None)
@given(seed=seeds)
def test_clutter_keeps_every_room_reachable(seed: int) -> None:
    plain = generate_world("office", seed)
    w = generate_world("office", seed, {"clutter": 8.0})
    assert isinstance(w, GridWorld) and isinstance(plain, GridWorld)
    assert len(w.clutter) > 0 and plain.clutter == ()
    assert w.blocked.sum() > plain.blocked.sum()
    # every object keeps a ring wider than the robot to everything else blocked
    for rect in w.clutter:
        x0, y0, x1, y1 = cell_rect(w, rect)
        others = w.blocked.copy()
        others[x0:x1, y0:y1] = False
        gap = ndimage.distance_transform_edt(~others)[x0:x1, y0:y1].min() * w.resolution
        assert gap > 2 * RADIUS + 0.2 - 1e-9
        assert 0.1 - 1e-9 <= (x1 - x0) * w.resolution <= 0.5 + 1e-9
    labels, _ = ndimage.label(free_for_disc(w.blocked, w.resolution, RADIUS))
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    main = int(np.argmax(sizes))
    for x0, y0, x1, y1 in (cell_rect(w, r) for r in w.rooms + w.corridors):
        assert (labels[x0:x1, y0:y1] == main).any()
    again = generate_world("office", seed, {"clutter": 8.0})
    np.testing.assert_array_equal(again.blocked, w.blocked)
