"""Tests for cprm.worlds.grid_io: Nav2 map yaml/image files and cprm-grid .npz files."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from cprm.errors import CprmInputError
from cprm.maps import map_path
from cprm.worlds.grid import GridWorld
from cprm.worlds.grid_io import (
    load_grid,
    load_grid_npz,
    load_ros_map,
    save_grid_npz,
    save_ros_map,
)

MAPS = map_path("tb3_world").parent  # the shipped real maps
NAV2_KEYS = {"image", "mode", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"}


def write_map(tmp: Path, pixels: np.ndarray, name: str = "m", ext: str = ".pgm", **fields) -> Path:
    """Write ``pixels`` (image rows, row 0 on top) and a yaml with Nav2's defaults + ``fields``."""
    image = tmp / f"{name}{ext}"
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(image)
    meta = dict(image=image.name, resolution=0.5, origin=[1.0, 2.0, 0.0], negate=0,
                occupied_thresh=0.65, free_thresh=0.196)
    meta.update(fields)
    meta = {k: v for k, v in meta.items() if v is not None}
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(meta, sort_keys=False))
    return path


def read_pgm(path: Path) -> np.ndarray:
    """Decode a binary (P5) 8-bit PGM with numpy only, independently of Pillow."""
    data = path.read_bytes()
    assert data[:2] == b"P5"
    pos, tokens = 2, []
    while len(tokens) < 3:
        if data[pos:pos + 1].isspace():
            pos += 1
        elif data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
        else:
            end = pos
            while not data[end:end + 1].isspace():
                end += 1
            tokens.append(int(data[pos:end]))
            pos = end
    width, height, maxval = tokens
    assert maxval == 255
    return np.frombuffer(data, dtype=np.uint8, count=width * height, offset=pos + 1).reshape(height, width)


def trinary_rule(pixels: np.ndarray, occupied: float, free: float, negate: bool = False) -> np.ndarray:
    """Nav2's trinary rule on image rows: strict tests, occupied checked first."""
    shade = pixels.astype(np.float64) / 255.0
    occ = shade if negate else 1.0 - shade
    return np.where(occupied < occ, 100, np.where(occ < free, 0, -1)).astype(np.int8)


# ------------------------------------------------------------------ hand-made images

PIXELS_3x2 = np.array([[0, 254, 205],      # top row: image row 0 is the largest y
                       [255, 100, 30]])    # bottom row: iy = 0


def test_hand_made_3x2_trinary_with_row_flip(tmp_path):
    # occ = 1 - v/255: 0 -> 1.0 occ; 254 -> .004 free; 205 -> .19608 (not < .196) unknown;
    # 255 -> 0 free; 100 -> .608 unknown; 30 -> .882 occupied.
    world = load_ros_map(write_map(tmp_path, PIXELS_3x2))
    expected = np.array([[0, 100],     # ix = 0: (bottom 255, top 0)
                         [-1, 0],      # ix = 1: (bottom 100, top 254)
                         [100, -1]])   # ix = 2: (bottom 30, top 205)
    assert world.shape == (3, 2)
    np.testing.assert_array_equal(world.cells, expected)
    assert world.cells.dtype == np.int8
    assert world.resolution == 0.5
    np.testing.assert_array_equal(world.origin, [1.0, 2.0])
    np.testing.assert_array_equal(world.bounds, [[1.0, 2.5], [2.0, 3.0]])


def test_negate_swaps_black_and_white(tmp_path):
    # occ = v/255: 0 free; 254, 205, 255 occupied; 100 -> .392 unknown; 30 -> .118 free.
    world = load_ros_map(write_map(tmp_path, PIXELS_3x2, negate=1))
    np.testing.assert_array_equal(world.cells, [[100, 0], [-1, 100], [0, 100]])
    also = load_ros_map(write_map(tmp_path, PIXELS_3x2, name="b", negate=True))
    np.testing.assert_array_equal(also.cells, world.cells)


def test_thresholds_are_strict(tmp_path):
    # occupied needs occupied_thresh < occ and free needs occ < free_thresh, so a pixel
    # exactly at a threshold is unknown: black at occupied 1.0, white at free 0.0,
    # and 51 (occ = 1 - 0.2 == 0.8) at occupied 0.8.
    pixels = np.array([[0, 255, 51]])
    world = load_ros_map(write_map(tmp_path, pixels, occupied_thresh=1.0, free_thresh=0.0))
    np.testing.assert_array_equal(world.cells[:, 0], [-1, -1, -1])
    world = load_ros_map(write_map(tmp_path, pixels, name="b", occupied_thresh=0.8, free_thresh=0.1))
    np.testing.assert_array_equal(world.cells[:, 0], [100, 0, -1])
    np.testing.assert_array_equal(world.cells[:, 0], trinary_rule(pixels, 0.8, 0.1)[0])


def test_colour_channels_are_averaged(tmp_path):
    # (255, 0, 0) -> mean 85, occ .667 occupied; (255, 255, 0) -> 170, occ .333 unknown;
    # (255, 255, 204) -> 238, occ .067 free.
    rgb = np.array([[[255, 0, 0], [255, 255, 0], [255, 255, 204]]])
    world = load_ros_map(write_map(tmp_path, rgb, ext=".png"))
    np.testing.assert_array_equal(world.cells[:, 0], [100, -1, 0])


def test_trinary_averages_alpha_in(tmp_path):
    # Nav2 trinary adds alpha (255 = opaque) as a fourth channel of the mean:
    # opaque white -> occ 0 free; transparent white -> shade .75, occ .25 unknown;
    # opaque black -> shade .25, occ .75 occupied.
    rgba = np.array([[[255, 255, 255, 255], [255, 255, 255, 0], [0, 0, 0, 255]]])
    world = load_ros_map(write_map(tmp_path, rgba, ext=".png"))
    np.testing.assert_array_equal(world.cells[:, 0], [0, -1, 100])


def test_scale_mode_linear_and_alpha(tmp_path):
    # occ thresholds .65/.25: black 100, white 0, grey 128 -> occ .498 -> rint(62.06) = 62,
    # grey 153 -> occ .4 -> rint(37.5) = 38; any transparency -> unknown.
    rgba = np.array([[[0, 0, 0, 255], [255, 255, 255, 255], [128, 128, 128, 255],
                      [153, 153, 153, 255], [255, 255, 255, 254]]])
    world = load_ros_map(write_map(tmp_path, rgba, ext=".png", mode="scale", free_thresh=0.25))
    occ = 1 - 153 / 255
    assert np.rint((occ - 0.25) / 0.4 * 100) == 38
    np.testing.assert_array_equal(world.cells[:, 0], [100, 0, 62, 38, -1])
    grey = load_ros_map(write_map(tmp_path, np.array([[128]]), name="g", mode="scale", free_thresh=0.25))
    assert grey.cells[0, 0] == 62  # no alpha channel: everything is opaque


def test_raw_mode_values_and_negate_ignored(tmp_path):
    pixels = np.array([[0, 50, 100, 101, 255]])
    for negate in (0, 1):
        world = load_ros_map(write_map(tmp_path, pixels, name=f"r{negate}", mode="raw", negate=negate))
        np.testing.assert_array_equal(world.cells[:, 0], [0, 50, 100, -1, -1])
    # Colour: round(mean of R, G, B), as Nav2's std::round(255 * shade).
    rgb = np.array([[[10, 10, 11], [10, 11, 11], [100, 100, 101]]])
    world = load_ros_map(write_map(tmp_path, rgb, name="c", ext=".png", mode="raw"))
    np.testing.assert_array_equal(world.cells[:, 0], [10, 11, 100])


def test_mode_default_and_case(tmp_path):
    a = load_ros_map(write_map(tmp_path, PIXELS_3x2, name="a"))
    b = load_ros_map(write_map(tmp_path, PIXELS_3x2, name="b", mode="Trinary"))
    np.testing.assert_array_equal(a.cells, b.cells)


def test_image_path_relative_to_yaml_or_absolute(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    Image.fromarray(PIXELS_3x2.astype(np.uint8)).save(sub / "img.pgm")
    rel = sub / "rel.yaml"
    rel.write_text("image: img.pgm\nresolution: 1\norigin: [0, 0, 0]\nnegate: 0\n"
                   "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    absolute = tmp_path / "abs.yaml"
    absolute.write_text(rel.read_text().replace("img.pgm", str(sub / "img.pgm")))
    np.testing.assert_array_equal(load_ros_map(rel).cells, load_ros_map(absolute).cells)
    assert load_ros_map(rel).resolution == 1.0


# ------------------------------------------------------------------ real maps


@pytest.mark.parametrize(
    "name, size, origin",
    [("tb3_world", (384, 384), (-10.0, -10.0)), ("nav2_depot", (604, 307), (0.0, 0.0))],
)
def test_real_maps(name, size, origin):
    path = MAPS / f"{name}.yaml"
    meta = yaml.safe_load(path.read_text())
    world = load_ros_map(path)
    pixels = read_pgm(MAPS / meta["image"])
    assert pixels.shape[::-1] == size
    assert world.shape == size  # (width, height): x first
    assert world.resolution == 0.05
    np.testing.assert_array_equal(world.origin, origin)
    assert set(np.unique(world.cells)) <= {-1, 0, 100}
    expected = trinary_rule(pixels, meta["occupied_thresh"], meta["free_thresh"])[::-1, :].T
    np.testing.assert_array_equal(world.cells, expected)
    free = float(np.mean(world.cells == 0))
    assert free == float(np.mean(expected == 0))
    assert 0.02 < free < 0.98
    assert (world.cells == 100).any()
    # Grey 205 has occ = 50/255 = 0.19608: unknown under tb3's free_thresh 0.196, but
    # free under the depot's 0.25 -- Nav2 itself reads the depot's grey border as free.
    assert (world.cells == -1).any() == (meta["free_thresh"] <= 50 / 255)
    assert load_grid(path).shape == size


@pytest.mark.parametrize("name", ["tb3_world", "nav2_depot"])
def test_real_map_save_reload_identical(tmp_path, name):
    world = load_ros_map(MAPS / f"{name}.yaml")
    save_ros_map(world, tmp_path / "out.yaml")
    again = load_ros_map(tmp_path / "out.yaml")
    np.testing.assert_array_equal(again.cells, world.cells)
    np.testing.assert_array_equal(again.origin, world.origin)
    assert again.resolution == world.resolution
    # Pixels as Nav2's saver writes them: 254 free, 0 occupied, 205 unknown. For tb3 that is
    # the original file; the depot's 205 border was read as free, so it comes back as 254.
    original = read_pgm(MAPS / f"{name}.pgm")
    if name == "nav2_depot":
        original = np.where(original == 205, 254, original)
    np.testing.assert_array_equal(read_pgm(tmp_path / "out.pgm"), original)


# ------------------------------------------------------------------ round trips

coords = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
resolutions = st.floats(1e-3, 10.0, allow_nan=False, allow_infinity=False)


def cells_2d(values: st.SearchStrategy[int]) -> st.SearchStrategy[np.ndarray]:
    return st.tuples(st.integers(1, 9), st.integers(1, 9)).flatmap(
        lambda s: st.lists(values, min_size=s[0] * s[1], max_size=s[0] * s[1]).map(
            lambda v: np.array(v, dtype=np.int8).reshape(s)))


def roundtrip_ros(cells: np.ndarray, res: float, ox: float, oy: float, mode: str) -> GridWorld:
    world = GridWorld(cells, res, origin=(ox, oy))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "map.yaml"
        save_ros_map(world, path, mode=mode)
        meta = yaml.safe_load(path.read_text())
        assert set(meta) == NAV2_KEYS  # only standard Nav2 keys, so Nav2 reads our files
        assert meta["mode"] == mode and meta["negate"] == 0 and meta["origin"][2] == 0.0
        image = Path(tmp) / meta["image"]
        assert image.suffix == (".png" if mode == "scale" else ".pgm")
        if mode != "scale":
            pixels = read_pgm(image)
            assert pixels.shape == cells.shape[::-1]
            if mode == "trinary":
                assert set(np.unique(pixels)) <= {0, 205, 254}
        again = load_ros_map(path)
    np.testing.assert_array_equal(again.cells, world.cells)
    assert again.resolution == world.resolution
    np.testing.assert_array_equal(again.origin, world.origin)
    return again


@settings(max_examples=40, deadline=None)
@given(cells_2d(st.sampled_from([-1, 0, 100])), resolutions, coords, coords)
def test_roundtrip_trinary(cells, res, ox, oy):
    roundtrip_ros(cells, res, ox, oy, "trinary")


@settings(max_examples=40, deadline=None)
@given(cells_2d(st.integers(-1, 100)), resolutions, coords, coords)
def test_roundtrip_scale(cells, res, ox, oy):
    roundtrip_ros(cells, res, ox, oy, "scale")


@settings(max_examples=40, deadline=None)
@given(cells_2d(st.integers(-1, 100)), resolutions, coords, coords)
def test_roundtrip_raw(cells, res, ox, oy):
    roundtrip_ros(cells, res, ox, oy, "raw")


def test_scale_and_raw_exact_for_every_value():
    values = np.arange(-1, 101, dtype=np.int8).reshape(6, 17)
    for mode in ("scale", "raw"):
        roundtrip_ros(values, 0.05, -3.25, 7.125, mode)


def test_trinary_save_sorts_intermediate_cells_like_nav2(tmp_path):
    # Nav2's saver: cell <= 25 free (254), cell >= 65 occupied (0), else unknown (205).
    cells = np.array([[-1, 0, 25, 26, 50, 64, 65, 100]], dtype=np.int8).T
    save_ros_map(GridWorld(cells, 1.0), tmp_path / "t.yaml")
    np.testing.assert_array_equal(read_pgm(tmp_path / "t.pgm")[0], [205, 254, 254, 205, 205, 205, 0, 0])
    np.testing.assert_array_equal(load_ros_map(tmp_path / "t.yaml").cells[:, 0], [-1, 0, 0, -1, -1, -1, 100, 100])


def test_saved_image_orientation(tmp_path):
    cells = np.array([[0, 100], [-1, 0], [100, -1]], dtype=np.int8)  # the 3x2 example
    save_ros_map(GridWorld(cells, 0.5, origin=(1.0, 2.0)), tmp_path / "o.yaml", mode="raw")
    np.testing.assert_array_equal(read_pgm(tmp_path / "o.pgm"), [[100, 0, 255], [0, 255, 100]])
    with Image.open(tmp_path / "o.pgm") as img:
        assert img.size == (3, 2)


def test_scale_save_uses_alpha_for_unknown(tmp_path):
    cells = np.array([[-1], [0], [100], [50]], dtype=np.int8)
    save_ros_map(GridWorld(cells, 1.0), tmp_path / "s.yaml", mode="scale")
    with Image.open(tmp_path / "s.png") as img:
        assert img.mode == "RGBA"
        rgba = np.asarray(img)
    np.testing.assert_array_equal(rgba[0, :, 3], [0, 255, 255, 255])
    np.testing.assert_array_equal(rgba[0, 1:, 0], [255, 0, 128])


def test_save_rejects_3d_and_bad_mode(tmp_path):
    with pytest.raises(CprmInputError, match="2D"):
        save_ros_map(GridWorld(np.zeros((2, 2, 2), dtype=np.int8), 1.0), tmp_path / "x.yaml")
    with pytest.raises(CprmInputError, match="mode"):
        save_ros_map(GridWorld(np.zeros((2, 2), dtype=np.int8), 1.0), tmp_path / "x.yaml", mode="fancy")
    with pytest.raises(CprmInputError, match=r"\.yaml"):
        save_ros_map(GridWorld(np.zeros((2, 2), dtype=np.int8), 1.0), tmp_path / "x.pgm")


@settings(max_examples=40, deadline=None)
@given(
    st.tuples(st.integers(1, 6), st.integers(1, 6), st.integers(1, 6)).flatmap(
        lambda s: st.lists(st.integers(-1, 100), min_size=s[0] * s[1] * s[2],
                           max_size=s[0] * s[1] * s[2]).map(lambda v: np.array(v, np.int8).reshape(s))),
    resolutions, coords, coords, coords, st.integers(1, 100), st.booleans(),
)
def test_roundtrip_npz_3d(cells, res, ox, oy, oz, occupied_at, unknown):
    world = GridWorld(cells, res, origin=(ox, oy, oz), occupied_at=occupied_at, unknown_is_obstacle=unknown)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "g.npz"
        save_grid_npz(world, path)
        again = load_grid(path)
    assert again.cells.dtype == np.int8
    np.testing.assert_array_equal(again.cells, world.cells)
    assert again.resolution == world.resolution
    np.testing.assert_array_equal(again.origin, world.origin)
    assert (again.occupied_at, again.unknown_is_obstacle) == (occupied_at, unknown)


def test_roundtrip_npz_2d(tmp_path):
    world = load_ros_map(MAPS / "tb3_world.yaml")
    save_grid_npz(world, tmp_path / "tb3.npz")
    again = load_grid_npz(tmp_path / "tb3.npz")
    np.testing.assert_array_equal(again.cells, world.cells)
    np.testing.assert_array_equal(again.origin, world.origin)
    assert not list(tmp_path.glob("*.npz.npz"))


# ------------------------------------------------------------------ rejected ROS files

GOOD = dict(image="m.pgm", resolution=0.5, origin=[1.0, 2.0, 0.0], negate=0,
            occupied_thresh=0.65, free_thresh=0.196)

BAD_YAML = [
    # (change to the good yaml, field the message must name)
    (dict(image=None), "image"),
    (dict(resolution=None), "resolution"),
    (dict(origin=None), "origin"),
    (dict(negate=None), "negate"),
    (dict(occupied_thresh=None), "occupied_thresh"),
    (dict(free_thresh=None), "free_thresh"),
    (dict(image=5), "image"),
    (dict(image=""), "image"),
    (dict(resolution="fine"), "resolution"),
    (dict(resolution=True), "resolution"),
    (dict(resolution=0), "resolution"),
    (dict(resolution=-0.05), "resolution"),
    (dict(origin=[0.0, 0.0]), "origin"),
    (dict(origin="0 0 0"), "origin"),
    (dict(origin=[0.0, "a", 0.0]), "origin"),
    (dict(origin=[0.0, 0.0, 0.5]), "origin"),
    (dict(negate=0.5), "negate"),
    (dict(negate="no way"), "negate"),
    (dict(occupied_thresh="high"), "occupied_thresh"),
    (dict(occupied_thresh=1.5), "occupied_thresh"),
    (dict(free_thresh=-0.1), "free_thresh"),
    (dict(free_thresh=0.7), "free_thresh"),
    (dict(mode="fancy"), "mode"),
    (dict(mode=3), "mode"),
    (dict(mode="scale", free_thresh=0.65), "free_thresh"),
    (dict(image="missing.pgm"), "image"),
    (dict(image="garbage.pgm"), "image"),
]


@pytest.mark.parametrize("change, field", BAD_YAML)
def test_bad_ros_yaml_rejected(tmp_path, change, field):
    Image.fromarray(PIXELS_3x2.astype(np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "garbage.pgm").write_bytes(b"P5\n3 2\n255\n\x00")  # truncated
    meta = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    path = tmp_path / "bad_map.yaml"
    path.write_text(yaml.safe_dump(meta))
    with pytest.raises(CprmInputError) as info:
        load_ros_map(path)
    msg = str(info.value)
    assert "bad_map.yaml" in msg and f"'{field}'" in msg and "\n" not in msg
    if change.get("origin") == [0.0, 0.0, 0.5]:
        assert "yaw" in msg and "axis-aligned" in msg


def test_good_yaml_fixture_loads(tmp_path):
    Image.fromarray(PIXELS_3x2.astype(np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "ok.yaml").write_text(yaml.safe_dump(GOOD))
    assert load_ros_map(tmp_path / "ok.yaml").shape == (3, 2)
    # Numeric strings are numbers to Nav2's yaml-cpp (and PyYAML reads 5e-2 as a string).
    (tmp_path / "ok2.yaml").write_text(yaml.safe_dump(GOOD).replace("0.5", "5e-1"))
    assert load_ros_map(tmp_path / "ok2.yaml").resolution == 0.5


@pytest.mark.parametrize("text", ["image: [unclosed\n", "- just\n- a list\n", ""])
def test_unparseable_yaml_rejected(tmp_path, text):
    path = tmp_path / "broken_map.yaml"
    path.write_text(text)
    with pytest.raises(CprmInputError, match="broken_map.yaml"):
        load_ros_map(path)


def test_missing_files_rejected(tmp_path):
    for loader, name in ((load_ros_map, "nope.yaml"), (load_grid_npz, "nope.npz"), (load_grid, "nope.yml")):
        with pytest.raises(CprmInputError, match=name):
            loader(tmp_path / name)


def test_load_grid_unknown_extension(tmp_path):
    with pytest.raises(CprmInputError, match=r"grid\.txt.*\.yaml.*\.npz"):
        load_grid(tmp_path / "grid.txt")


# ------------------------------------------------------------------ rejected npz files


def good_npz() -> dict:
    return dict(format=np.array("cprm-grid"), version=np.array(1), cells=np.zeros((2, 3, 4), np.int8),
                resolution=np.array(0.1), origin=np.zeros(3), occupied_at=np.array(50),
                unknown_is_obstacle=np.array(True))


BAD_NPZ = [
    (dict(format=None), "format"),
    (dict(version=None), "version"),
    (dict(cells=None), "cells"),
    (dict(resolution=None), "resolution"),
    (dict(origin=None), "origin"),
    (dict(occupied_at=None), "occupied_at"),
    (dict(unknown_is_obstacle=None), "unknown_is_obstacle"),
    (dict(format=np.array("other-grid")), "format"),
    (dict(format=np.array(7)), "format"),
    (dict(version=np.array(2)), "version"),
    (dict(version=np.array("1")), "version"),
    (dict(cells=np.zeros((2, 3), np.int16)), "cells"),
    (dict(cells=np.zeros(5, np.int8)), "cells"),
    (dict(cells=np.full((2, 3, 4), 101, np.int8)), "cells"),
    (dict(cells=np.array([[1, None]], dtype=object)), "cells"),
    (dict(resolution=np.array(-1.0)), "resolution"),
    (dict(resolution=np.array([0.1, 0.1])), "resolution"),
    (dict(origin=np.zeros(2)), "origin"),
    (dict(origin=np.array([0.0, np.nan, 0.0])), "origin"),
    (dict(occupied_at=np.array(0)), "occupied_at"),
    (dict(occupied_at=np.array(50.0)), "occupied_at"),
    (dict(unknown_is_obstacle=np.array(1)), "unknown_is_obstacle"),
    (dict(colour=np.array(1)), "colour"),
]


@pytest.mark.parametrize("change, field", BAD_NPZ)
def test_bad_npz_rejected(tmp_path, change, field):
    arrays = {k: v for k, v in {**good_npz(), **change}.items() if v is not None}
    path = tmp_path / "bad_grid.npz"
    np.savez(path, **arrays)
    with pytest.raises(CprmInputError) as info:
        load_grid_npz(path)
    msg = str(info.value)
    assert "bad_grid.npz" in msg and f"'{field}'" in msg and "\n" not in msg


def test_good_npz_fixture_loads(tmp_path):
    np.savez(tmp_path / "ok.npz", **good_npz())
    assert load_grid_npz(tmp_path / "ok.npz").shape == (2, 3, 4)


def test_npz_not_an_archive(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(CprmInputError, match="junk.npz"):
        load_grid_npz(tmp_path / "junk.npz")
    with open(tmp_path / "single.npz", "wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(CprmInputError, match="single.npz"):
        load_grid_npz(tmp_path / "single.npz")
