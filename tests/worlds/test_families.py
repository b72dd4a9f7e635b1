"""Tests for cprm.worlds.families: the seeded narrow2d / narrow3d generators and their params."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.errors import CprmInputError
from cprm.worlds.box import BoxWorld
from cprm.worlds.families import (
    EXACT_PAD,
    FAMILIES,
    NarrowParams,
    generate_world,
    get_family,
    make_params,
    parse_param_strings,
)

SEEDS = range(200)


def walls_of(world: BoxWorld) -> np.ndarray:
    """The valid rows of the exact representation: one (x, y[, z]) gap centre per wall."""
    d = world.dim
    rows = world.exact.reshape(-1, d)
    real = ~np.all(rows == EXACT_PAD, axis=1)
    # Padding is a suffix: real rows first, then only -1 rows.
    assert np.all(real[: real.sum()]) and not np.any(real[real.sum():])
    return rows[real]


def check_world(world: BoxWorld, p: NarrowParams) -> None:
    """Every structural promise the narrow families make, checked on one world."""
    d = world.dim
    np.testing.assert_array_equal(world.bounds, [[0.0, 1.0]] * d)
    assert world.exact.shape == (d * p.max_walls,)
    walls = walls_of(world)
    k = len(walls)
    if p.walls:
        assert k == p.walls
    else:
        assert 1 <= k <= p.max_walls
    assert world.n_boxes == (2 if d == 2 else 4) * k
    assert np.all(world.exact.reshape(-1, d)[k:] == -1.0)

    xs = walls[:, 0]
    assert np.all(np.diff(xs) > 0), "walls are sorted by x"
    assert np.all(np.diff(xs) >= p.min_spacing - 1e-12)
    assert np.all(xs >= p.margin - 1e-12) and np.all(xs <= 1 - p.margin + 1e-12)
    half_gap, half_t = p.gap / 2, p.thickness / 2
    lo_c, hi_c = p.gap_margin + half_gap, 1 - p.gap_margin - half_gap
    assert np.all(walls[:, 1:] >= lo_c - 1e-12) and np.all(walls[:, 1:] <= hi_c + 1e-12)

    # Every box is a piece of some wall: its x-extent is [x - t/2, x + t/2].
    for lo, hi in zip(world.mins, world.maxs):
        assert np.any(np.isclose(lo[0], xs - half_t) & np.isclose(hi[0], xs + half_t))

    rng = np.random.default_rng(k)
    for row in walls:
        x, c = row[0], row[1:]
        # The gap centre is free, and so is the whole gap slightly inside its edges.
        centre = row[None]
        assert not world.points_collide(centre)[0]
        inner = 0.49 * p.gap
        offsets = rng.uniform(-inner, inner, size=(200, d - 1))
        ts = rng.uniform(-0.999 * half_t, 0.999 * half_t, size=(200, 1))
        in_gap = np.column_stack([x + ts, c + offsets])
        assert not world.points_collide(in_gap).any()
        # Inside the wall but outside the gap: collides. Sample the cross-section
        # uniformly and keep points clearly outside the gap (in any coordinate).
        cross = rng.uniform(0.0, 1.0, size=(2000, d - 1))
        outside = np.any(np.abs(cross - c) > half_gap * 1.01, axis=1)
        pts = np.column_stack([x + rng.uniform(-0.999 * half_t, 0.999 * half_t, size=(2000, 1)), cross])[outside]
        assert len(pts) > 1000
        assert world.points_collide(pts).all()
        # Just past the gap edges (along each cross axis) collides too.
        for axis in range(d - 1):
            for sign in (-1, 1):
                edge = row.copy()
                edge[1 + axis] += sign * (half_gap + 1e-6)
                assert world.points_collide(edge[None])[0]
        # In 3D the hole is square: its corners (just inside) are free, the points
        # just outside the corner diagonally collide.
        if d == 3:
            for sy in (-1, 1):
                for sz in (-1, 1):
                    corner = row + np.array([0.0, sy, sz]) * (half_gap - 1e-6)
                    assert not world.points_collide(corner[None])[0]
                    beyond = row + np.array([0.0, sy, sz]) * (half_gap + 1e-6)
                    assert world.points_collide(beyond[None])[0]

    # A line at the height of no gap (chosen away from all gaps) crosses every wall.
    assert len(world.queries) == 1
    q = world.queries[0]
    assert q.start.shape == q.goal.shape == (d,)
    first_face = xs.min() - half_t
    last_face = xs.max() + half_t
    assert q.start[0] < first_face, "start lies left of every wall"
    assert q.goal[0] > last_face, "goal lies right of every wall"
    assert not world.points_collide(np.stack([q.start, q.goal])).any()
    assert np.all((q.start >= 0) & (q.start <= 1) & (q.goal >= 0) & (q.goal <= 1))


def _gap_hole_measure(world: BoxWorld, row: np.ndarray, p: NarrowParams) -> np.ndarray:
    """Measured extent of the free opening along each cross axis, by bisection on collisions."""
    widths = []
    for axis in range(world.dim - 1):
        ends = []
        for sign in (-1, 1):
            inside, outside = 0.0, p.gap  # free at 0, blocked at gap from the centre
            for _ in range(50):
                mid = (inside + outside) / 2
                pt = row.copy()
                pt[1 + axis] += sign * mid
                if world.points_collide(pt[None])[0]:
                    outside = mid
                else:
                    inside = mid
            ends.append(inside)
        widths.append(sum(ends))
    return np.array(widths)


# -- structure over many seeds -----------------------------------------------------------


@pytest.mark.parametrize("family", ["narrow2d", "narrow3d"])
def test_structure_over_many_seeds(family: str) -> None:
    p = make_params(family)
    counts = set()
    for seed in SEEDS:
        w = generate_world(family, seed)
        check_world(w, p)
        counts.add(len(walls_of(w)))
    assert counts == {1, 2, 3}, "every wall count 1..max_walls occurs"


@pytest.mark.parametrize("family", ["narrow2d", "narrow3d"])
@pytest.mark.parametrize("walls", [1, 2, 3])
def test_fixed_wall_count(family: str, walls: int) -> None:
    p = make_params(family, {"walls": walls})
    for seed in range(30):
        w = generate_world(family, seed, {"walls": walls})
        check_world(w, p)
        assert len(walls_of(w)) == walls


@settings(max_examples=60, deadline=None)
@given(
    family=st.sampled_from(["narrow2d", "narrow3d"]),
    seed=st.integers(0, 2**32),
    max_walls=st.integers(1, 5),
    gap=st.floats(0.005, 0.2),
    thickness=st.floats(0.01, 0.05),
    data=st.data(),
)
def test_structure_for_random_params(family, seed, max_walls, gap, thickness, data) -> None:
    walls = data.draw(st.integers(0, max_walls))
    params = dict(max_walls=max_walls, walls=walls, gap=gap, thickness=thickness, min_spacing=0.12, margin=0.08)
    w = generate_world(family, seed, params)
    check_world(w, make_params(family, params))
    assert w.params == dataclasses.asdict(make_params(family, params))


@pytest.mark.parametrize("family", ["narrow2d", "narrow3d"])
@pytest.mark.parametrize("gap", [0.01, 0.05, 0.13])
def test_gap_width_measured(family: str, gap: float) -> None:
    p = make_params(family, {"gap": gap})
    for seed in range(5):
        w = generate_world(family, seed, {"gap": gap})
        for row in walls_of(w):
            widths = _gap_hole_measure(w, row.copy(), p)
            # Each opening is exactly `gap` across (a square of side gap in 3D).
            np.testing.assert_allclose(widths, gap, rtol=0, atol=1e-9)


def test_narrow3d_hole_is_square_and_area_matches() -> None:
    gap = 0.1
    w = generate_world("narrow3d", 4, {"gap": gap, "walls": 1})
    x, y, z = walls_of(w)[0]
    # Fraction of the wall's mid-plane that is free equals the hole area gap^2.
    rng = np.random.default_rng(0)
    yz = rng.uniform(0, 1, size=(200_000, 2))
    pts = np.column_stack([np.full(len(yz), x), yz])
    free = ~w.points_collide(pts)
    assert free.mean() == pytest.approx(gap * gap, rel=0.1)
    inside_square = np.all(np.abs(yz - [y, z]) < gap / 2, axis=1)
    np.testing.assert_array_equal(free, inside_square)


def test_exact_vector_layout() -> None:
    for family, d in (("narrow2d", 2), ("narrow3d", 3)):
        for max_walls in (1, 3, 5):
            w = generate_world(family, 2, {"walls": 1, "max_walls": max_walls, "min_spacing": 0.1})
            assert w.exact.shape == (d * max_walls,)
            assert np.all(w.exact[d:] == -1.0)
            assert np.all(w.exact[:d] >= 0)


# -- determinism -------------------------------------------------------------------------


@pytest.mark.parametrize("family", ["narrow2d", "narrow3d"])
def test_same_seed_same_world(family: str) -> None:
    for seed in (0, 1, 99, 2**31):
        a = generate_world(family, seed, {"gap": 0.03})
        np.random.seed(seed + 1)  # global state must not matter
        b = generate_world(family, seed, {"gap": 0.03})
        np.testing.assert_array_equal(a.mins, b.mins)
        np.testing.assert_array_equal(a.maxs, b.maxs)
        np.testing.assert_array_equal(a.exact, b.exact)
        np.testing.assert_array_equal(a.queries[0].start, b.queries[0].start)
        np.testing.assert_array_equal(a.queries[0].goal, b.queries[0].goal)
        assert a.params == b.params and a.seed == b.seed == seed and a.family == b.family == family


@pytest.mark.parametrize("family", ["narrow2d", "narrow3d"])
def test_different_seeds_differ(family: str) -> None:
    exacts = {tuple(generate_world(family, s).exact) for s in range(50)}
    assert len(exacts) == 50
    a, b = generate_world(family, 10), generate_world(family, 11)
    assert not np.array_equal(a.queries[0].start, b.queries[0].start)


def test_params_change_the_world() -> None:
    a = generate_world("narrow2d", 3)
    b = generate_world("narrow2d", 3, {"gap": 0.01})
    assert not np.array_equal(a.mins, b.mins) or not np.array_equal(a.maxs, b.maxs)


# -- parameters ---------------------------------------------------------------------------


def test_defaults() -> None:
    p2, p3 = make_params("narrow2d"), make_params("narrow3d")
    assert isinstance(p2, NarrowParams) and isinstance(p3, NarrowParams)
    assert p2.gap == 0.02 and p3.gap == 0.05
    assert p2.max_walls == p3.max_walls == 3 and p2.walls == 0
    assert generate_world("narrow2d", 0).params == dataclasses.asdict(NarrowParams())
    assert set(FAMILIES) >= {"narrow2d", "narrow3d"}


def test_make_params_overrides() -> None:
    p = make_params("narrow2d", {"gap": 0.01, "walls": 3})
    assert p.gap == 0.01 and p.walls == 3
    assert isinstance(p.walls, int) and isinstance(p.gap, float)
    p = make_params("narrow3d", {"gap": 1, "walls": 2.0, "margin": "0.2"})
    assert p.gap == 1.0 and isinstance(p.gap, float)
    assert p.walls == 2 and isinstance(p.walls, int)
    assert p.margin == 0.2


def test_overrides_reach_the_world() -> None:
    w = generate_world("narrow2d", 8, {"gap": 0.01, "walls": 3})
    assert w.params["gap"] == 0.01 and w.params["walls"] == 3
    assert len(walls_of(w)) == 3
    for row in walls_of(w):
        np.testing.assert_allclose(_gap_hole_measure(w, row.copy(), make_params("narrow2d", {"gap": 0.01})), 0.01, atol=1e-9)


def test_parse_param_strings() -> None:
    assert parse_param_strings(["gap=0.01", " walls = 3 "]) == {"gap": "0.01", "walls": "3"}
    assert parse_param_strings([]) == {}
    assert parse_param_strings(["gap=0.1", "gap=0.2"]) == {"gap": "0.2"}
    parsed = parse_param_strings(("gap=0.01", "walls=3"))
    p = make_params("narrow2d", parsed)
    assert p.gap == 0.01 and p.walls == 3 and isinstance(p.walls, int)
    w = generate_world("narrow2d", 1, parsed)
    assert w.params["gap"] == 0.01 and w.params["walls"] == 3 and len(walls_of(w)) == 3


@pytest.mark.parametrize("item", ["gap", "gap=", "=0.1", " = ", "", "walls 3"])
def test_parse_param_strings_rejects(item: str) -> None:
    with pytest.raises(CprmInputError, match="key=value") as info:
        parse_param_strings(["gap=0.1", item])
    assert repr(item) in str(info.value)


BAD_PARAMS = [
    ({"gapp": 0.1}, r"unknown param 'gapp' for family narrow2d; known: walls, max_walls, gap"),
    ({"gap": "wide"}, r"param gap='wide' is not a valid float"),
    ({"walls": "two"}, r"param walls='two' is not a valid int"),
    ({"walls": "2.5"}, r"param walls='2.5' is not a valid int"),
    ({"walls": 2.5}, r"param walls=2.5 is not a valid int"),
    ({"walls": True}, r"param walls=True is not a valid int"),
    ({"gap": None}, r"param gap=None is not a valid float"),
    ({"gap": [0.1]}, r"param gap=\[0.1\] is not a valid float"),
    ({"gap": "nan"}, r"param gap='nan' must be finite"),
    ({"gap": float("inf")}, r"param gap=inf must be finite"),
    ({"walls": 4}, r"param walls must be in 0..max_walls=3, got 4"),
    ({"walls": -1}, r"param walls must be in 0..max_walls=3, got -1"),
    ({"max_walls": 0}, r"param max_walls must be in 1..16, got 0"),
    ({"max_walls": 17}, r"param max_walls must be in 1..16"),
    ({"gap": 0}, r"param gap must be positive"),
    ({"gap": -0.1}, r"param gap must be positive"),
    ({"thickness": 0}, r"param thickness must be positive"),
    ({"min_spacing": -1}, r"param min_spacing must be positive"),
    ({"gap_margin": -0.1}, r"param gap_margin must be non-negative"),
    ({"gap": 0.95}, r"param gap=0.95 with gap_margin=0.05 leaves no room"),
    ({"thickness": 0.2}, r"param thickness=0.2 must be below min_spacing=0.15"),
    ({"margin": 0.6}, r"param margin=0.6 must lie between thickness=0.05 and 0.5"),
    ({"margin": 0.04}, r"param margin=0.04 must lie between thickness=0.05 and 0.5"),
    ({"min_spacing": 0.5}, r"3 walls at min_spacing=0.5 do not fit in \[0.1, 0.9\]"),
    ({"walls": 2, "min_spacing": 0.9}, r"2 walls at min_spacing=0.9 do not fit"),
    ({"max_walls": 10}, r"10 walls at min_spacing=0.15 do not fit"),
]


@pytest.mark.parametrize("overrides,message", BAD_PARAMS, ids=[str(o) for o, _ in BAD_PARAMS])
def test_bad_params(overrides: dict, message: str) -> None:
    with pytest.raises(CprmInputError, match=message):
        generate_world("narrow2d", 0, overrides)


def test_bad_params_from_strings() -> None:
    with pytest.raises(CprmInputError, match=r"param walls must be in 0..max_walls=3, got 4"):
        generate_world("narrow3d", 0, parse_param_strings(["walls=4"]))
    with pytest.raises(CprmInputError, match=r"param gap='x' is not a valid float"):
        generate_world("narrow3d", 0, parse_param_strings(["gap=x"]))


def test_spacing_that_just_fits() -> None:
    # 3 walls at spacing 0.4 need 0.8 = the whole band [0.1, 0.9]: walls at 0.1, 0.5, 0.9.
    w = generate_world("narrow2d", 5, {"walls": 3, "min_spacing": 0.4})
    np.testing.assert_allclose(walls_of(w)[:, 0], [0.1, 0.5, 0.9], atol=1e-12)


def test_margin_keeps_default_start_out_of_walls() -> None:
    # The tightest accepted margin still leaves start and goal outside every wall.
    p = dict(margin=0.051, thickness=0.05, min_spacing=0.1)
    for seed in range(200):
        check_world(generate_world("narrow2d", seed, p), make_params("narrow2d", p))


@pytest.mark.parametrize("seed", [-1, 1.5, "3", None])
def test_bad_seed(seed) -> None:
    with pytest.raises(CprmInputError, match="seed must be a non-negative integer"):
        generate_world("narrow2d", seed)


def test_numpy_integer_seed_ok() -> None:
    w = generate_world("narrow2d", np.int64(4))
    assert w.seed == 4 and isinstance(w.seed, int)
    np.testing.assert_array_equal(w.exact, generate_world("narrow2d", 4).exact)


def test_unknown_family() -> None:
    with pytest.raises(CprmInputError, match=r"unknown world family 'narrow4d'; known: narrow2d, narrow3d"):
        generate_world("narrow4d", 0)
    with pytest.raises(CprmInputError, match="unknown world family"):
        make_params("maze", {})
    assert get_family("narrow3d").name == "narrow3d"


def test_make_params_returns_fresh_objects() -> None:
    a = make_params("narrow2d", {"gap": 0.01})
    b = make_params("narrow2d")
    assert b.gap == 0.02 and a is not b


@pytest.mark.parametrize("family", ["narrow2d", "narrow3d"])
def test_passages_are_the_free_slots_through_the_walls(family: str) -> None:
    world = generate_world(family, 11, {"walls": 3})
    assert len(world.passages) == 3
    rng = np.random.default_rng(0)
    for p in world.passages:
        inside = p.lo + rng.random((200, world.dim)) * (p.hi - p.lo)
        assert not world.points_collide(inside).any()  # the slot is free
        # ... and it is a slot: just beyond it across the passage axis lies the wall.
        beyond = inside.copy()
        beyond[:, 1] = p.hi[1] + 1e-3
        assert world.points_collide(beyond).all()
        assert p.width == pytest.approx(world.params["gap"])


def test_gap_and_thickness_ranges_draw_per_wall_and_keep_old_worlds() -> None:
    old = generate_world("narrow2d", 5)
    same = generate_world("narrow2d", 5, {"gap_max": 0.0})
    np.testing.assert_array_equal(old.mins, same.mins)
    widths, thick = [], []
    for seed in range(40):
        w = generate_world("narrow2d", seed, {"gap": 0.01, "gap_max": 0.03, "thickness": 0.03, "thickness_max": 0.07})
        widths += [p.width for p in w.passages]
        thick += [p.hi[0] - p.lo[0] for p in w.passages]
    assert 0.01 <= min(widths) < 0.013 and 0.027 < max(widths) <= 0.03
    assert 0.03 <= min(thick) < 0.035 and 0.065 < max(thick) <= 0.07
    with pytest.raises(CprmInputError, match="gap_max=0.005 must be 0"):
        generate_world("narrow2d", 0, {"gap": 0.01, "gap_max": 0.005})
