"""Features: patches, exact vectors, the empty-patch zero vector and grid-symmetric augmentation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.errors import CprmInputError
from cprm.learning import features
from cprm.learning.features import (
    compute_features,
    distinct_cell_patches,
    empty_patches,
    stacked_inputs,
    symmetric_features,
    world_inputs,
)
from cprm.learning.preset import FeatureSpec, load_preset
from cprm.worlds import BoxWorld, generate_world

#: One wall x in [0.45, 0.55] with a gap y in (0.4, 0.6), in the unit square.
WALL = BoxWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), np.array([[0.45, 0.0], [0.45, 0.6]]), np.array([[0.55, 0.4], [0.55, 1.0]]))



# -- features -------------------------------------------------------------------------
def local_spec(**kw: object) -> FeatureSpec:
    return dataclasses.replace(FeatureSpec(kind="local", dim=2, grid_cells=100, patch=10), **kw)

def test_patch_next_to_a_known_wall() -> None:
    spec = local_spec()
    # State in cell (41, 20): the patch spans cells 36..45 in x and 15..24 in y. The wall
    # covers cell centres x in [0.45, 0.55] (cells 45..54) below y = 0.4, so only the
    # patch's last column is wall; a patch shifted by one cell either way would differ.
    f = compute_features(world_inputs(spec, WALL), np.array([[0.415, 0.205]]))
    patch = f[0, :100].reshape(10, 10)
    expected = np.zeros((10, 10))
    expected[9, :] = 1
    np.testing.assert_array_equal(patch, expected)
    # In cell (42, 50) (x = 0.425, in the gap's row): cells 45..46 of x are wall for y
    # outside the gap; the gap rows 40..59 are free.
    f = compute_features(world_inputs(spec, WALL), np.array([[0.425, 0.385]]))
    patch = f[0, :100].reshape(10, 10)  # x cells 37..46, y cells 33..42
    expected = np.zeros((10, 10))
    expected[8:10, 0:7] = 1  # x cells 45, 46 and y cells 33..39 (centres below 0.4)
    np.testing.assert_array_equal(patch, expected)
    # The state's offset inside its cell (42, 38): (0.5, 0.5) of the cell minus 0.5.
    np.testing.assert_allclose(f[0, 100:], [0.0, 0.0], atol=1e-5)

def test_cells_outside_the_world_are_occupied() -> None:
    spec = local_spec()
    f = compute_features(world_inputs(spec, WALL), np.array([[0.001, 0.999]]))
    patch = f[0, :100].reshape(10, 10)  # state's cell (0, 99) sits at patch index (5, 5)
    assert patch[:5].all() and patch[:, 6:].all()  # x < 0 and y > 1 are outside
    assert not patch[5:, :6].any()
    np.testing.assert_allclose(f[0, 100:], [-0.4, 0.4], atol=1e-4)

def test_exact_features_are_the_world_vector_and_the_state() -> None:
    world = generate_world("narrow2d", seed=4)
    spec = FeatureSpec(kind="exact", dim=2, exact_size=6)
    x = np.array([[0.3, 0.7], [0.9, 0.1]])
    f = compute_features(world_inputs(spec, world), x)
    np.testing.assert_allclose(f, np.hstack([np.tile(world.exact, (2, 1)), x]), rtol=1e-6)

@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_stacked_worlds_gather_equals_one_world_at_a_time(seed: int) -> None:
    spec = local_spec()
    worlds = [generate_world("narrow2d", seed=seed + k) for k in range(3)]
    rng = np.random.default_rng(seed)
    stacked = stacked_inputs(spec, np.stack([w.bounds for w in worlds]),
                             np.stack([w.rasterize(100).blocked.astype(np.uint8) for w in worlds]), None)
    x = rng.random((30, 2))
    which = rng.integers(0, 3, size=30)
    together = compute_features(stacked, x, which)
    for k, w in enumerate(worlds):
        np.testing.assert_array_equal(together[which == k], compute_features(world_inputs(spec, w), x[which == k]))

def test_3d_patch_shape_and_wrong_state_width() -> None:
    spec = FeatureSpec(kind="local", dim=3, grid_cells=36, patch=12)
    world = generate_world("narrow3d", seed=0)
    f = compute_features(world_inputs(spec, world), np.full((4, 3), 0.5))
    assert f.shape == (4, 12**3 + 3) and f.dtype == np.float32
    with pytest.raises(CprmInputError, match=r"float\[N, 3\]"):
        compute_features(world_inputs(spec, world), np.full((4, 2), 0.5))


class Fixed:
    """An rng stand-in that always picks the given flips and axis order."""

    def __init__(self, flips: list[bool], perm: list[int]):
        self.flips, self.perm = np.array(flips, dtype=float), np.array(perm, dtype=float)
        self.calls = 0

    def random(self, shape: tuple[int, int]) -> np.ndarray:
        self.calls += 1
        if self.calls == 1:  # flips: < 0.5 means reflect
            return np.tile(np.where(self.flips > 0, 0.0, 1.0), (shape[0], 1))
        return np.tile(np.argsort(self.perm), (shape[0], 1)).astype(float)  # whose argsort is perm


def _transformed(world: BoxWorld, flips: list[bool], perm: list[int]) -> BoxWorld:
    """The world mapped by x -> reflect the flipped axes of the unit cube, then reorder
    the axes as ``perm``: new axis a is old axis perm[a]."""
    lo, hi = world.mins.copy(), world.maxs.copy()
    for a, f in enumerate(flips):
        if f:
            lo[:, a], hi[:, a] = 1 - world.maxs[:, a], 1 - world.mins[:, a]
    return BoxWorld(world.bounds, lo[:, perm], hi[:, perm])


@pytest.mark.parametrize("name, flips, perm", [
    ("narrow2d-local", [True, False], [0, 1]), ("narrow2d-local", [False, True], [1, 0]),
    ("narrow3d-local", [True, False, True], [2, 0, 1]), ("narrow3d-local", [False, False, False], [1, 2, 0]),
])
def test_symmetric_features_are_the_features_of_the_transformed_world(name: str, flips: list[bool],
                                                                      perm: list[int]) -> None:
    spec = load_preset(name).features
    world = generate_world(name.split("-")[0], 4)
    x = np.random.default_rng(0).random((500, spec.dim))
    got = symmetric_features(world_inputs(spec, world), x, np.zeros(len(x), dtype=np.intp), Fixed(flips, perm))
    y = x.copy()
    for a, f in enumerate(flips):
        if f:
            y[:, a] = 1 - x[:, a]
    want = compute_features(world_inputs(spec, _transformed(world, flips, perm)), y[:, perm])
    # States exactly on a cell face map to the neighbouring cell; they have measure zero.
    assert np.mean(np.isclose(got, want, atol=1e-6).all(axis=1)) == 1.0


def test_an_empty_patch_is_the_zero_vector() -> None:
    spec = load_preset("narrow2d-local").features
    world = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.array([[0.45, 0.0]]), np.array([[0.55, 0.3]]))
    inputs = world_inputs(spec, world)
    far, near = np.array([[0.25, 0.75], [0.26, 0.71]]), np.array([[0.5, 0.33], [0.41, 0.2]])
    assert empty_patches(inputs, far).all() and not empty_patches(inputs, near).any()
    feats = compute_features(inputs, np.vstack([far, near]))
    assert not feats[:2].any()  # offset zeroed too: one answer for all of them
    assert feats[2:, : spec.patch_size].any(axis=1).all() and feats[2:, spec.patch_size:].any()


@pytest.mark.parametrize("family, cells, patch", [("narrow2d", 100, 10), ("narrow3d", 36, 8), ("narrow2d", 20, 5)])
@pytest.mark.parametrize("hash_collides", [False, True])
def test_distinct_cell_patches_are_the_patches_cut_one_by_one(family: str, cells: int, patch: int, hash_collides: bool,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """Every cell's patch, from the distinct ones, equals its features cut directly; the
    distinct ones are distinct; a first hash that lumps every window together (forced
    here) is caught by the second, and the patches are then compared themselves."""
    if hash_collides:
        real = features._window_hashes
        monkeypatch.setattr(features, "_window_hashes",
                            lambda grid, p, salt: real(grid, p, salt) * np.uint64(salt))
    world = generate_world(family, seed=5)
    dim = world.dim
    spec = FeatureSpec(kind="local", dim=dim, grid_cells=cells, patch=patch)
    inputs = world_inputs(spec, world)
    index = np.stack(np.meshgrid(*[np.arange(cells)] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    centres = world.bounds[:, 0] + (index + 0.5) * (world.bounds[:, 1] - world.bounds[:, 0]) / cells
    patches, inverse, busy = distinct_cell_patches(inputs, tuple(index.T))
    np.testing.assert_array_equal(busy, ~empty_patches(inputs, centres))
    direct = compute_features(inputs, centres[busy])[:, : spec.patch_size]
    np.testing.assert_array_equal(patches[inverse], direct)
    assert len(np.unique(patches, axis=0)) == len(patches) == len(np.unique(direct, axis=0)) < len(direct)


def test_rod_features_end_in_the_axis_and_ignore_the_roll() -> None:
    """Local SE(3) rod features: patch, offset, then the six axis numbers; two poses that
    differ by a roll about the rod (or by q -> -q) get the same features."""
    import math

    from cprm.learning.features import axis_features
    from cprm.learning.preset import load_preset
    from cprm.worlds import generate_world

    spec = load_preset("narrow3d-se3-local").features
    world = generate_world("narrow3d-rod", 1)
    inputs = world_inputs(spec, world)
    rng = np.random.default_rng(0)
    q = rng.standard_normal((50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    states = np.hstack([rng.uniform(0.2, 0.8, (50, 3)), q])
    f = compute_features(inputs, states)
    assert f.shape == (50, spec.size) and spec.size == 12**3 + 3 + 6
    busy = f.any(axis=1)
    np.testing.assert_allclose(f[busy, -6:], axis_features(q[busy]), atol=1e-6)
    half_roll = np.array([math.cos(0.7), math.sin(0.7), 0.0, 0.0])  # 1.4 rad about the body x axis
    w, x, y, z = q.T
    rolled = np.column_stack([w * half_roll[0] - x * half_roll[1], w * half_roll[1] + x * half_roll[0],
                              y * half_roll[0] + z * half_roll[1], z * half_roll[0] - y * half_roll[1]])
    np.testing.assert_allclose(compute_features(inputs, np.hstack([states[:, :3], rolled])), f, atol=1e-6)
    np.testing.assert_array_equal(compute_features(inputs, np.hstack([states[:, :3], -q])), f)
    with pytest.raises(CprmInputError, match="float\\[N, 7\\]"):
        compute_features(inputs, states[:, :3])
