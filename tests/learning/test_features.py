"""Features beyond the paper's: the empty-patch zero vector and grid-symmetric augmentation."""

from __future__ import annotations

import numpy as np
import pytest

from cprm.learning.features import compute_features, empty_patches, symmetric_features, world_inputs
from cprm.learning.preset import load_preset
from cprm.worlds import BoxWorld, generate_world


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
