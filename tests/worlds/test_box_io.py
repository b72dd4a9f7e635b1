"""Tests for cprm.worlds.box_io (the box-world JSON format) and BoxWorld.rasterize."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.errors import CprmInputError
from cprm.worlds.box import BoxWorld, Query
from cprm.worlds.box_io import (
    FORMAT,
    VERSION,
    box_world_from_dict,
    box_world_to_dict,
    load_box_world,
    save_box_world,
)
from cprm.worlds.families import generate_world


def assert_same_world(a: BoxWorld, b: BoxWorld) -> None:
    assert a.bounds.dtype == b.bounds.dtype == np.float64
    np.testing.assert_array_equal(a.bounds, b.bounds)
    np.testing.assert_array_equal(a.mins, b.mins)
    np.testing.assert_array_equal(a.maxs, b.maxs)
    assert a.mins.shape == b.mins.shape
    assert a.family == b.family
    assert a.seed == b.seed
    assert a.params == b.params
    if a.exact is None:
        assert b.exact is None
    else:
        assert b.exact is not None
        np.testing.assert_array_equal(a.exact, b.exact)
    assert len(a.queries) == len(b.queries)
    for qa, qb in zip(a.queries, b.queries):
        np.testing.assert_array_equal(qa.start, qb.start)
        np.testing.assert_array_equal(qa.goal, qb.goal)


def round_trip(world: BoxWorld, tmp: Path, name: str = "w.json") -> BoxWorld:
    path = tmp / name
    save_box_world(world, path)
    assert not (tmp / (name + ".tmp")).exists(), "atomic save must not leave its temp file"
    return load_box_world(path)


def valid_doc() -> dict:
    return {
        "format": FORMAT,
        "version": VERSION,
        "bounds": [[0, 1], [0, 2]],
        "boxes": [{"min": [0.2, 0.5], "max": [0.4, 1.5]}],
        "family": "hand",
        "seed": 7,
        "params": {"gap": 0.02},
        "exact": [0.3, 1.0],
        "queries": [{"start": [0.1, 0.1], "goal": [0.9, 1.9]}],
    }


def write_doc(tmp: Path, doc, name: str = "bad.json") -> Path:
    path = tmp / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


# -- round trips -----------------------------------------------------------------------


@pytest.mark.parametrize("family", ["narrow2d", "narrow3d"])
@pytest.mark.parametrize("seed", [0, 1, 17, 123456])
def test_generated_world_round_trip(tmp_path: Path, family: str, seed: int) -> None:
    world = generate_world(family, seed)
    back = round_trip(world, tmp_path)
    assert_same_world(world, back)
    assert back.family == family and back.seed == seed
    assert back.dim == (2 if family == "narrow2d" else 3)
    # Same obstacles means same answers to collision queries.
    pts = np.random.default_rng(seed).uniform(0, 1, size=(2000, world.dim))
    np.testing.assert_array_equal(world.points_collide(pts), back.points_collide(pts))


def test_round_trip_with_overridden_params(tmp_path: Path) -> None:
    world = generate_world("narrow2d", 5, {"gap": 0.01, "walls": 3})
    back = round_trip(world, tmp_path)
    assert_same_world(world, back)
    assert back.params["gap"] == 0.01 and back.params["walls"] == 3
    assert isinstance(back.params["walls"], int)


def test_saved_file_header(tmp_path: Path) -> None:
    world = generate_world("narrow2d", 3)
    path = tmp_path / "w.json"
    save_box_world(world, path)
    data = json.loads(path.read_text())
    assert data["format"] == "cprm-box-world"
    assert data["version"] == 1
    assert set(data) == {"format", "version", "bounds", "boxes", "family", "seed", "params", "exact", "queries", "passages"}
    back = load_box_world(path)
    assert len(back.passages) == len(world.passages) == np.sum(world.exact != -1) // 2
    for a, b in zip(back.passages, world.passages):
        np.testing.assert_array_equal(a.lo, b.lo)
        np.testing.assert_array_equal(a.hi, b.hi)
    assert data["bounds"] == [[0.0, 1.0], [0.0, 1.0]]
    assert len(data["boxes"]) == world.n_boxes
    assert all(set(b) == {"min", "max"} for b in data["boxes"])


def test_minimal_world_omits_optional_fields(tmp_path: Path) -> None:
    world = BoxWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), np.zeros((0, 2)), np.zeros((0, 2)))
    data = box_world_to_dict(world)
    assert set(data) == {"format", "version", "bounds", "boxes"}
    assert data["boxes"] == []
    back = round_trip(world, tmp_path)
    assert_same_world(world, back)
    assert back.n_boxes == 0 and back.exact is None and back.queries == [] and back.params == {}


def test_hand_written_document_loads() -> None:
    w = box_world_from_dict(valid_doc(), "hand.json")
    np.testing.assert_array_equal(w.bounds, [[0, 1], [0, 2]])
    np.testing.assert_array_equal(w.mins, [[0.2, 0.5]])
    np.testing.assert_array_equal(w.maxs, [[0.4, 1.5]])
    assert (w.family, w.seed, w.params) == ("hand", 7, {"gap": 0.02})
    np.testing.assert_array_equal(w.exact, [0.3, 1.0])
    np.testing.assert_array_equal(w.queries[0].start, [0.1, 0.1])
    np.testing.assert_array_equal(w.queries[0].goal, [0.9, 1.9])
    assert w.points_collide(np.array([[0.3, 1.0], [0.1, 0.1], [0.5, 1.0]])).tolist() == [True, False, False]


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@st.composite
def box_worlds(draw) -> BoxWorld:
    d = draw(st.sampled_from([2, 3]))
    lo = np.array(draw(st.lists(finite, min_size=d, max_size=d)))
    ext = np.array(draw(st.lists(st.floats(min_value=1e-3, max_value=1e3), min_size=d, max_size=d)))
    hi = lo + ext
    hi = np.where(hi > lo, hi, np.nextafter(lo, np.inf))
    bounds = np.column_stack([lo, hi])
    k = draw(st.integers(0, 6))
    a = np.array(draw(st.lists(finite, min_size=k * d, max_size=k * d))).reshape(k, d)
    b = np.array(draw(st.lists(finite, min_size=k * d, max_size=k * d))).reshape(k, d)
    family = draw(st.none() | st.text(max_size=10))
    seed = draw(st.none() | st.integers(0, 2**63))
    params = draw(st.dictionaries(st.text(min_size=1, max_size=5), st.integers(-5, 5) | finite | st.text(max_size=4), max_size=3))
    exact = draw(st.none() | st.lists(finite, max_size=9).map(np.array))
    nq = draw(st.integers(0, 3))
    queries = [
        Query(np.array(draw(st.lists(finite, min_size=d, max_size=d))), np.array(draw(st.lists(finite, min_size=d, max_size=d))))
        for _ in range(nq)
    ]
    return BoxWorld(bounds, np.minimum(a, b), np.maximum(a, b), family=family, seed=seed, params=params,
                    exact=exact, queries=queries)


@settings(max_examples=80, deadline=None)
@given(world=box_worlds())
def test_random_box_world_round_trip(world: BoxWorld) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        back = round_trip(world, Path(tmp))
    assert_same_world(world, back)


@settings(max_examples=80, deadline=None)
@given(world=box_worlds())
def test_random_box_world_dict_round_trip(world: BoxWorld) -> None:
    data = json.loads(json.dumps(box_world_to_dict(world)))
    assert_same_world(world, box_world_from_dict(data))


# -- rejected documents ----------------------------------------------------------------


def _without(key: str) -> dict:
    d = valid_doc()
    del d[key]
    return d


def _with(**changes) -> dict:
    d = valid_doc()
    d.update(changes)
    return d


BAD_DOCS = {
    "wrong format": (_with(format="cprm-grid"), "format"),
    "missing format": (_without("format"), "format"),
    "unknown version": (_with(version=2), "version"),
    "version as string": (_with(version="1"), "version"),
    "version as bool": (_with(version=True), "version"),
    "missing version": (_without("version"), "version"),
    "missing bounds": (_without("bounds"), "bounds"),
    "bounds lo == hi": (_with(bounds=[[0, 1], [2, 2]]), "bounds"),
    "bounds lo > hi": (_with(bounds=[[1, 0], [0, 2]]), "bounds"),
    "one axis of bounds": (_with(bounds=[[0, 1]]), "bounds"),
    "four axes of bounds": (_with(bounds=[[0, 1]] * 4), "bounds"),
    "bounds pair of three": (_with(bounds=[[0, 1, 2], [0, 1]]), "bounds[0]"),
    "bounds not numbers": (_with(bounds=[["a", 1], [0, 1]]), "bounds[0]"),
    "bounds with NaN": (_with(bounds=[[0, float("nan")], [0, 1]]), "bounds[0]"),
    "box min > max": (_with(boxes=[{"min": [0.5, 0.5], "max": [0.4, 0.6]}]), "boxes[0]"),
    "second box min > max": (_with(boxes=[{"min": [0, 0], "max": [1, 1]}, {"min": [0, 0.9], "max": [1, 0.1]}]), "boxes[1]"),
    "box of wrong dimension": (_with(boxes=[{"min": [0.1, 0.1, 0.1], "max": [0.2, 0.2, 0.2]}]), "boxes[0].min"),
    "box max of wrong dimension": (_with(boxes=[{"min": [0.1, 0.1], "max": [0.2]}]), "boxes[0].max"),
    "box non-numeric": (_with(boxes=[{"min": [0.1, "x"], "max": [0.2, 0.2]}]), "boxes[0].min"),
    "box with a bool": (_with(boxes=[{"min": [0.1, 0.1], "max": [True, 0.2]}]), "boxes[0].max"),
    "box with null": (_with(boxes=[{"min": None, "max": [0.2, 0.2]}]), "boxes[0].min"),
    "box with infinity": (_with(boxes=[{"min": [0.1, 0.1], "max": [float("inf"), 0.2]}]), "boxes[0].max"),
    "box missing max": (_with(boxes=[{"min": [0.1, 0.1]}]), "boxes[0]"),
    "box extra key": (_with(boxes=[{"min": [0.1, 0.1], "max": [0.2, 0.2], "colour": 1}]), "boxes[0]"),
    "boxes not a list": (_with(boxes={"min": [0, 0], "max": [1, 1]}), "boxes"),
    "missing boxes": (_without("boxes"), "boxes"),
    "unknown top-level key": (_with(boxs=[]), "boxs"),
    "query of wrong dimension": (_with(queries=[{"start": [0.1, 0.1, 0.1], "goal": [0.9, 0.9, 0.9]}]), "queries[0].start"),
    "query start/goal dims differ": (_with(queries=[{"start": [0.1, 0.1], "goal": [0.9, 0.9, 0.9]}]), "queries[0].goal"),
    "query non-numeric": (_with(queries=[{"start": [0.1, "a"], "goal": [0.9, 0.9]}]), "queries[0].start"),
    "query missing goal": (_with(queries=[{"start": [0.1, 0.1]}]), "queries[0]"),
    "queries not a list": (_with(queries={"start": [0.1, 0.1], "goal": [0.9, 0.9]}), "queries"),
    "seed negative": (_with(seed=-1), "seed"),
    "seed float": (_with(seed=1.5), "seed"),
    "family not a string": (_with(family=3), "family"),
    "params not an object": (_with(params=[1, 2]), "params"),
    "exact non-numeric": (_with(exact=[0.1, "x"]), "exact"),
}


@pytest.mark.parametrize("case", sorted(BAD_DOCS))
def test_bad_document_names_file_and_field(tmp_path: Path, case: str) -> None:
    doc, field_name = BAD_DOCS[case]
    path = write_doc(tmp_path, doc, "bad_world.json")
    with pytest.raises(CprmInputError) as info:
        load_box_world(path)
    msg = str(info.value)
    assert str(path) in msg, msg
    assert field_name in msg, msg
    assert "\n" not in msg


def test_params_with_non_finite_value_rejected(tmp_path: Path) -> None:
    path = write_doc(tmp_path, json.dumps(_with(params={"gap": float("inf")})), "p.json")
    with pytest.raises(CprmInputError, match=r"params\.gap"):
        load_box_world(path)


def test_huge_integer_rejected_cleanly(tmp_path: Path) -> None:
    doc = json.dumps(valid_doc()).replace("[0.2, 0.5]", "[0.2, 1" + "0" * 400 + "]")
    path = write_doc(tmp_path, doc, "huge.json")
    with pytest.raises(CprmInputError, match=r"boxes\[0\]\.min"):
        load_box_world(path)


@pytest.mark.parametrize(
    "text",
    ["", "not json at all", "{\"format\": \"cprm-box-world\",", "[1, 2, 3]", "42", "null"],
    ids=["empty", "prose", "truncated", "list", "number", "null"],
)
def test_not_a_json_object(tmp_path: Path, text: str) -> None:
    path = write_doc(tmp_path, text, "garbage.json")
    with pytest.raises(CprmInputError) as info:
        load_box_world(path)
    assert str(path) in str(info.value)
    assert "JSON" in str(info.value)


def test_binary_file_rejected(tmp_path: Path) -> None:
    path = tmp_path / "image.json"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xcd\xff\xfe")
    with pytest.raises(CprmInputError) as info:
        load_box_world(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nowhere" / "w.json"
    with pytest.raises(CprmInputError) as info:
        load_box_world(path)
    assert str(path) in str(info.value)
    assert "cannot read" in str(info.value)


def test_directory_instead_of_file(tmp_path: Path) -> None:
    with pytest.raises(CprmInputError) as info:
        load_box_world(tmp_path)
    assert str(tmp_path) in str(info.value)


def test_dict_source_defaults_to_placeholder() -> None:
    with pytest.raises(CprmInputError, match=r"^<dict>: .*'format'"):
        box_world_from_dict({"format": "x"})
    with pytest.raises(CprmInputError, match="top level must be a JSON object"):
        box_world_from_dict([1])


# -- rasterize -------------------------------------------------------------------------


def small_world() -> BoxWorld:
    """[0, 4] x [0, 2] with two boxes; hand-computed occupancies below."""
    return BoxWorld(
        np.array([[0.0, 4.0], [0.0, 2.0]]),
        mins=np.array([[0.6, 0.2], [2.5, 1.0]]),
        maxs=np.array([[1.4, 1.1], [3.9, 1.6]]),
    )


def test_rasterize_4x2() -> None:
    # Unit cells; centres x in {0.5, 1.5, 2.5, 3.5}, y in {0.5, 1.5}.
    # Box 0 [0.6, 1.4] x [0.2, 1.1] holds no centre x (0.5 < 0.6, 1.5 > 1.4) -> nothing.
    # Box 1 [2.5, 3.9] x [1.0, 1.6] holds x 2.5 (closed edge), 3.5 and y 1.5.
    g = small_world().rasterize((4, 2))
    expected = np.zeros((4, 2), dtype=bool)
    expected[2, 1] = expected[3, 1] = True
    np.testing.assert_array_equal(g.blocked, expected)
    assert g.resolution == 1.0
    np.testing.assert_array_equal(g.bounds, small_world().bounds)


def test_rasterize_8x4() -> None:
    # Cells of 0.5; centres x in {0.25, 0.75, ..., 3.75}, y in {0.25, 0.75, 1.25, 1.75}.
    # Box 0: x centres 0.75, 1.25 (ix 1, 2); y centres 0.25, 0.75 (iy 0, 1).
    # Box 1: x centres 2.75, 3.25, 3.75 (ix 5, 6, 7); y centre 1.25 (iy 2).
    g = small_world().rasterize((8, 4))
    expected = np.zeros((8, 4), dtype=bool)
    expected[1:3, 0:2] = True
    expected[5:8, 2] = True
    np.testing.assert_array_equal(g.blocked, expected)
    np.testing.assert_array_equal(g.cells, np.where(expected, 100, 0))
    assert g.resolution == 0.5
    np.testing.assert_array_equal(g.bounds, small_world().bounds)


def test_rasterize_2x1() -> None:
    # Cells of 2; centres (1, 1) and (3, 1). Box 0 holds (1, 1); box 1 holds (3, 1) (y on its edge).
    g = small_world().rasterize((2, 1))
    np.testing.assert_array_equal(g.blocked, [[True], [True]])
    # Move box 1 up off y = 1 and only cell 0 stays occupied.
    w = small_world()
    w2 = BoxWorld(w.bounds, w.mins + [[0, 0], [0, 0.01]], w.maxs)
    np.testing.assert_array_equal(w2.rasterize((2, 1)).blocked, [[True], [False]])
    np.testing.assert_array_equal(g.bounds, small_world().bounds)


def test_rasterize_3d_and_scalar_cells() -> None:
    w = BoxWorld(np.array([[0.0, 1.0]] * 3), mins=np.array([[0.0, 0.3, 0.6]]), maxs=np.array([[0.3, 0.7, 1.0]]))
    g = w.rasterize(4)  # centres 0.125, 0.375, 0.625, 0.875 on every axis
    # x [0, 0.3] -> ix 0; y [0.3, 0.7] -> iy 1, 2; z [0.6, 1] -> iz 2, 3.
    expected = np.zeros((4, 4, 4), dtype=bool)
    expected[0, 1:3, 2:4] = True
    np.testing.assert_array_equal(g.blocked, expected)
    np.testing.assert_array_equal(g.bounds, w.bounds)


def test_rasterize_offset_bounds() -> None:
    w = BoxWorld(np.array([[-1.0, 1.0], [10.0, 11.0]]), mins=np.array([[-0.5, 10.0]]), maxs=np.array([[0.1, 10.4]]))
    g = w.rasterize((4, 2))  # cells 0.5; x centres -0.75 -0.25 0.25 0.75; y 10.25 10.75
    expected = np.zeros((4, 2), dtype=bool)
    expected[1, 0] = True
    np.testing.assert_array_equal(g.blocked, expected)
    np.testing.assert_array_equal(g.bounds, w.bounds)
    np.testing.assert_array_equal(g.origin, [-1.0, 10.0])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), cells=st.sampled_from([8, 16, 50, 64]))
def test_rasterize_matches_point_test_at_centres(seed: int, cells: int) -> None:
    w = generate_world("narrow2d", seed)
    g = w.rasterize(cells)
    centres = g.cell_centers().reshape(-1, 2)
    inside = np.zeros(len(centres), dtype=bool)
    for lo, hi in zip(w.mins, w.maxs):
        inside |= np.all((centres >= lo) & (centres <= hi), axis=1)
    np.testing.assert_array_equal(g.blocked.ravel(), inside)
    np.testing.assert_array_equal(w.occupancy(cells), g.blocked)
    np.testing.assert_allclose(g.bounds, w.bounds, rtol=0, atol=1e-12)


def test_rasterize_rejects_bad_cells() -> None:
    with pytest.raises(CprmInputError, match="square"):
        small_world().rasterize((4, 4))
    with pytest.raises(CprmInputError, match="positive"):
        small_world().rasterize((0, 0))
    with pytest.raises(CprmInputError, match="2 positive"):
        small_world().rasterize((4, 2, 1))
