"""Metric local features for floor plans: patches cut from the floor's own cells, floors of
different sizes stacked, and a floor dataset trained on end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob
from cprm.labels.run import run_label_job
from cprm.learning.features import compute_features, metric_grid, metric_inputs, symmetric_features, world_inputs
from cprm.learning.networks import build_network
from cprm.learning.preset import FeatureSpec, Preset, load_preset
from cprm.learning.retrain import HELD_OUT_SEED
from cprm.learning.training import load_labelled_states, train_model
from cprm.worlds import generate_world
from cprm.worlds.grid import GridWorld

SPEC = FeatureSpec(kind="local", dim=2, cell_size=0.1, patch=10)


def floor(nx: int, ny: int, origin=(0.0, 0.0)) -> GridWorld:
    cells = np.zeros((nx, ny), dtype=np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    cells[nx // 2, : ny // 2] = 100
    return GridWorld(cells, 0.1, np.array(origin))


def reference_patch(world: GridWorld, xy: np.ndarray, patch: int) -> np.ndarray:
    """The floor's blocked cells around xy's cell, cell by cell; off the floor = blocked."""
    c = np.floor((xy - world.origin) / world.resolution).astype(int)
    out = np.ones((patch, patch))
    for a in range(patch):
        for b in range(patch):
            i, j = c[0] - patch // 2 + a, c[1] - patch // 2 + b
            if 0 <= i < world.blocked.shape[0] and 0 <= j < world.blocked.shape[1]:
                out[a, b] = world.blocked[i, j]
    return out


def test_a_patch_is_the_floor_cells_around_the_state() -> None:
    world = floor(40, 30, origin=(-1.0, 2.0))
    rng = np.random.default_rng(0)
    xy = world.origin + rng.uniform(0.05, [3.95, 2.95], (50, 2))
    f = compute_features(world_inputs(SPEC, world), xy)
    busy = f[:, :100].any(axis=1)
    for k in np.flatnonzero(busy):
        np.testing.assert_array_equal(f[k, :100].reshape(10, 10), reference_patch(world, xy[k], 10))
        offset = (xy[k] - world.origin) / 0.1 - np.floor((xy[k] - world.origin) / 0.1) - 0.5
        np.testing.assert_allclose(f[k, 100:], offset, atol=1e-6)
    assert busy.mean() > 0.5


def test_metric_grid_pools_whole_multiples_and_samples_centres_otherwise() -> None:
    world = floor(41, 30)
    world.blocked[7, 7] = True  # one 0.1 m object: a coarser grid must keep it
    np.testing.assert_array_equal(metric_grid(world, 0.1), world.blocked)
    coarse = metric_grid(world, 0.2)
    assert coarse.shape == (21, 15)
    for i in range(21):
        for j in range(15):
            block = world.blocked[2 * i : 2 * i + 2, 2 * j : 2 * j + 2]
            assert coarse[i, j] == (block.any() or block.shape != (2, 2))  # past the floor: occupied
    odd = metric_grid(world, 0.15)
    assert odd.shape == (28, 20)
    centres = (np.stack(np.meshgrid(np.arange(28), np.arange(20), indexing="ij"), -1).reshape(-1, 2) + 0.5) * 0.15
    np.testing.assert_array_equal(odd.ravel(), world.points_collide(centres))


def test_floors_of_different_sizes_stack_without_changing_features() -> None:
    worlds = [floor(40, 30), floor(25, 60, origin=(3.0, -2.0))]
    inputs = metric_inputs(SPEC, worlds)
    rng = np.random.default_rng(1)
    for k, w in enumerate(worlds):
        xy = w.bounds[:, 0] + rng.uniform(0.05, 0.95, (30, 2)) * (w.bounds[:, 1] - w.bounds[:, 0])
        alone = compute_features(world_inputs(SPEC, w), xy)
        np.testing.assert_array_equal(compute_features(inputs, xy, np.full(30, k)), alone)
    # a symmetric view keeps the patch's content (a reflection or transpose of it)
    xy = np.array([[2.05, 1.05]])
    view = symmetric_features(inputs, xy, np.zeros(1, dtype=np.intp), rng)[0, :100]
    assert view.sum() == compute_features(inputs, xy, np.zeros(1, dtype=np.intp))[0, :100].sum()


def test_bad_cell_size_is_refused() -> None:
    with pytest.raises(CprmInputError, match="cell_size must be a positive number"):
        FeatureSpec(kind="local", cell_size=-0.1).check()
    with pytest.raises(CprmInputError, match="cell_size must be a positive number"):
        FeatureSpec(kind="exact", cell_size=0.1).check()


def conv_layers(name: str, window: float = 10.0):
    p = load_preset(name)
    assert p.features.cell_size * p.features.patch == pytest.approx(window)  # metres the image spans
    assert (p.planner.gamma, p.planner.lam) == (10.0, 15.0)
    net = build_network(p.network, p.features)
    convs = [(m.out_channels, m.kernel_size) for m in net.conv if isinstance(m, torch.nn.Conv2d)]
    return convs, [m.out_features for m in net.head if hasattr(m, "out_features")], net.head[0].in_features


def test_office_presets_have_the_papers_network_and_a_compact_one() -> None:
    # 100 -> 93 -> pool 46 -> 39 -> 32: 32 x 32 x 32 features (and the offset), then 128, 128, 1
    assert conv_layers("office-prmrl") == ([(16, (8, 8)), (32, (8, 8)), (32, (8, 8))], [128, 128, 1], 32 ** 3 + 2)
    # 50 -> 47 -> pool 23 -> 20 -> pool 10 -> 7
    compact = ([(16, (4, 4)), (32, (4, 4)), (32, (4, 4))], [128, 128, 1], 32 * 49 + 2)
    assert conv_layers("office-prmrl-compact") == compact == conv_layers("office-prmrl-sl")
    assert load_preset("office-prmrl-sl").dataset.local_planner == "straight"
    assert load_preset("office-prmrl-compact").dataset == load_preset("office-prmrl").dataset


def test_physical_presets_have_the_appendix_image_network_and_data() -> None:
    # 80 -> 73 -> pool 36 -> 29 -> 22; compact: 40 -> 37 -> pool 18 -> 15 -> pool 7 -> 4
    assert conv_layers("office-prmrl-physical", 8.0) == ([(16, (8, 8)), (32, (8, 8)), (32, (8, 8))], [128, 128, 1],
                                                         32 * 22 ** 2 + 2)
    assert conv_layers("office-prmrl-physical-compact", 8.0) == ([(16, (4, 4)), (32, (4, 4)), (32, (4, 4))],
                                                                 [128, 128, 1], 32 * 16 + 2)
    for name in ("office-prmrl-physical", "office-prmrl-physical-compact"):
        d = load_preset(name).dataset
        # a few floors, unlike office-prmrl's and its held-out ones (seed 1), ~5k labels
        assert d.seed not in (load_preset("office-prmrl").dataset.seed, HELD_OUT_SEED)
        assert d.worlds == 3 and d.worlds * d.roadmaps_per_world * d.n == 5400
    assert load_preset("office-prmrl-physical").dataset == load_preset("office-prmrl-physical-compact").dataset


def test_a_floor_dataset_trains_end_to_end(tmp_path: Path) -> None:
    params = {"size_min": 20.0, "size_max": 20.0}
    job = LabelJob(family="office", params=params, worlds=3, n=80, roots=30, seed=0, shard_size=1,
                   local_planner="straight")
    run_label_job(job, tmp_path / "d", workers=1, progress=False)
    preset = Preset.from_dict({
        "name": "floor-toy", "family": "office",
        "features": {"kind": "local", "dim": 2, "cell_size": 0.2, "patch": 16},
        "network": {"type": "mlp", "hidden": [16], "dropout": 0.0},
        "training": {"epochs": 2, "batch_size": 32, "val_fraction": 0.34, "augment": True},
    })
    data = load_labelled_states(tmp_path / "d", preset)
    assert data.inputs.n_worlds == 3 and len(data.states) == 240
    model, report = train_model(preset, data, progress=False)
    assert report.epochs == 2
    world = generate_world("office", 77, params)
    scores = model.predict(world, world.bounds[:, 0] + np.array([[5.0, 5.0], [10.0, 12.0]]))
    assert scores.shape == (2,) and np.all(scores >= 0)
