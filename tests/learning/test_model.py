"""Checkpoints and prediction: round trips, refusals, shipped models, bfloat16 against float32."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cprm.errors import CprmInputError
from cprm.learning.features import empty_patches, state_width
from cprm.learning.model import CriticalityModel, load_model, shipped_models
from cprm.learning.preset import load_preset
from cprm.worlds import BoxWorld, generate_world
from cprm.worlds.walls import WallWorld

#: One wall x in [0.45, 0.55] with a gap y in (0.4, 0.6), in the unit square.
WALL = BoxWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), np.array([[0.45, 0.0], [0.45, 0.6]]), np.array([[0.55, 0.4], [0.55, 1.0]]))



# -- checkpoints ----------------------------------------------------------------------
def test_checkpoint_round_trip_and_weights_only(tmp_path: Path) -> None:
    p = load_preset("narrow3d-local")
    model = CriticalityModel.untrained(p, seed=1)
    world = generate_world("narrow3d", seed=2)
    x = np.random.default_rng(0).random((50, 3))
    full = model.save(tmp_path / "m32.pt", half=False)
    half = model.save(tmp_path / "m16.pt", half=True)
    data = torch.load(full, weights_only=True)
    assert data["format"] == "cprm-model" and data["version"] == 2 and data["preset"]["name"] == "narrow3d-local"
    assert all(t.dtype == torch.float16 for t in torch.load(half, weights_only=True)["state_dict"].values())
    np.testing.assert_array_equal(load_model(full).predict(world, x), model.predict(world, x))
    # float16 weights round each weight by at most 2^-11 relatively; over this untrained
    # net's outputs (log1p values of about 0.2) that moves the answer by ~4e-5.
    np.testing.assert_allclose(load_model(half).predict(world, x, log=True), model.predict(world, x, log=True), atol=2e-4)

def test_mismatched_checkpoints_and_worlds_are_refused(tmp_path: Path) -> None:
    model2d = CriticalityModel.untrained(load_preset("narrow2d-local"))
    with pytest.raises(CprmInputError, match="takes 2D worlds, but the world is 3D"):
        model2d.predict(generate_world("narrow3d", 0), np.full((3, 3), 0.5))
    exact = CriticalityModel.untrained(load_preset("narrow2d-exact"))
    with pytest.raises(CprmInputError, match="exact representation"):
        exact.predict(WALL, np.full((3, 2), 0.5))
    four_walls = generate_world("narrow2d", 0, {"max_walls": 4})
    with pytest.raises(CprmInputError, match="exact input has 6 numbers, but the world's 'exact' vector has 8"):
        exact.predict(four_walls, np.full((3, 2), 0.5))
    # A checkpoint whose weights do not fit its preset, a foreign file, a wrong version.
    ckpt = model2d.checkpoint()
    ckpt["preset"]["network"]["hidden"] = [16]
    bad = tmp_path / "bad.pt"
    torch.save(ckpt, bad)
    with pytest.raises(CprmInputError, match="weights do not fit"):
        load_model(bad)
    torch.save({"hello": 1}, bad)
    with pytest.raises(CprmInputError, match="not a cprm model checkpoint"):
        load_model(bad)
    ckpt = model2d.checkpoint()
    ckpt["version"] = 99
    torch.save(ckpt, bad)
    with pytest.raises(CprmInputError, match="version 99"):
        load_model(bad)
    for text in (b"not a zip", b"every word of a text file", b"PK\x03\x04 but a broken zip"):
        bad.write_bytes(text)
        with pytest.raises(CprmInputError, match=r"not a PyTorch checkpoint|cannot read the checkpoint") as exc:
            load_model(bad)
        assert str(bad) in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(CprmInputError, match="model file not found"):
        load_model(tmp_path / "missing.pt")

def test_shipped_models_load_and_predict() -> None:
    names = set(shipped_models())
    assert {"narrow2d-local", "narrow2d-exact", "narrow3d-local"} <= names
    for name in names:
        model = load_model(name)
        # A shipped model was trained from the shipped preset of its name (retrain after editing one).
        assert model.preset.to_dict() == load_preset(name).to_dict()
        world = generate_world(model.preset.family, seed=123)
        x = np.random.default_rng(0).random((20, state_width(model.spec)))  # SE(2) models take (x, y, θ)
        pred = model.predict(world, x)
        assert pred.shape == (20,) and np.all(pred >= 0) and np.all(np.isfinite(pred))

def test_conv_predictions_come_in_chunks_that_bound_memory(monkeypatch: pytest.MonkeyPatch) -> None:
    """The 80² floor network's first feature map holds 16 x 73² values a state: a dense
    map of a floor (40,000 states) in one call ran out of 24 GiB. Calls are cut to the
    activation budget, and cutting them does not change the answers (beyond float
    rounding: the kernels sum in another order for another batch size)."""
    import cprm.learning.model as model_module

    model = load_model("office-prmrl-physical")
    assert model.chunk_rows == model_module.PREDICT_ACTIVATIONS // (16 * 73 * 73)
    assert load_model("narrow2d-local-paper").chunk_rows == model_module.PREDICT_CHUNK  # small maps: no cut
    world = generate_world("office", seed=3)
    x = np.column_stack([np.linspace(2, 18, 60), np.linspace(3, 15, 60)])
    whole = model.predict(world, x, log=True)
    monkeypatch.setattr(model_module, "PREDICT_ACTIVATIONS", 7 * 16 * 73 * 73)
    small = load_model("office-prmrl-physical")
    assert small.chunk_rows == 7
    np.testing.assert_allclose(small.predict(world, x, log=True), whole, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("name", ["narrow2d-local", "narrow2d-local-paper", "narrow3d-local", "narrow3d-local-paper"])
def test_bfloat16_inference_agrees_with_float32(name: str) -> None:
    model = load_model(name, precision="float32")
    fast = load_model(name, precision="bfloat16")  # channels-last convolutions for the 3D conv net
    assert (model.precision, fast.precision) == ("float32", "bfloat16") and fast.runtime == "torch"
    world = generate_world(model.preset.family, seed=9)
    x = np.random.default_rng(1).random((500, model.spec.dim))
    a, b = model.predict(world, x, log=True), fast.predict(world, x, log=True)
    assert np.corrcoef(a, b)[0, 1] > 0.9999
    # bfloat16 keeps 8 bits of mantissa (0.4% per value); outputs span 0-13 in log1p units
    # and differed by at most 0.12 when measured: 0.25 leaves room for other CPUs' kernels.
    assert np.abs(a - b).max() < 0.25
    with pytest.raises(CprmInputError, match="precision must be"):
        model.set_precision("float8")


@pytest.mark.parametrize("name", ["narrow2d-local", "narrow3d-local"])
def test_prediction_at_cell_centres_equals_prediction_of_the_states(name: str) -> None:
    """predict_cells (once per distinct patch) answers what predict answers state by state."""
    model = load_model(name)
    world = generate_world(model.preset.family, seed=11)
    cells, dim = model.spec.grid_cells, world.dim
    index = np.stack(np.meshgrid(*[np.arange(0, cells, 2)] * dim, indexing="ij"), axis=-1).reshape(-1, dim)
    centres = world.bounds[:, 0] + (index + 0.5) * (world.bounds[:, 1] - world.bounds[:, 0]) / cells
    inputs = model.condition(world)
    np.testing.assert_allclose(model.predict_cells(world, inputs, tuple(index.T), centres),
                               model.predict(world, centres, inputs=inputs, log=True), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("name", ["voronoi2d-se2-compact", "voronoi2d-se2"])
def test_prediction_over_headings_equals_prediction_of_the_poses(name: str) -> None:
    """predict_headings (the first layer's product with a position's patch computed once
    for all its headings, with the numpy runtime; the conv net asks predict) answers
    what predict answers pose by pose, positions with empty patches included, and
    with ``only`` answers those poses alone."""
    model = load_model(name)
    full = generate_world("voronoi2d", seed=3)
    one_wall = WallWorld(full.bounds, np.array([[0.1, 0.1]]), np.array([0.3]), np.array([[0.05, 0.01]]))
    rng = np.random.default_rng(0)
    positions = rng.uniform(0.0, 1.0, (300, 2))
    headings = rng.uniform(-np.pi, np.pi, 7)
    poses = np.column_stack([np.repeat(positions, 7, axis=0), np.tile(headings, len(positions))])
    for world in (full, one_wall):
        inputs = model.condition(world)
        want = model.predict(world, poses, inputs=inputs, log=True)
        got = model.predict_headings(world, inputs, positions, headings)
        assert got.shape == (len(poses),)
        np.testing.assert_allclose(got, want, atol=1e-5)
        assert np.ptp(want.reshape(-1, 7), axis=1).max() > 1e-3  # the heading matters somewhere
        only = rng.random(len(poses)) < 0.3  # some positions keep no heading at all
        masked = model.predict_headings(world, inputs, positions, headings, only=only)
        np.testing.assert_allclose(masked[only], want[only], atol=1e-5)
        assert np.all(masked[~only] == model.empty_value)
    with pytest.raises(CprmInputError, match="one flag per pose"):
        model.predict_headings(full, model.condition(full), positions, headings, only=only[:-1])
    empty = empty_patches(inputs, np.column_stack([positions, np.zeros(len(positions))]))
    assert 10 < empty.sum() < len(positions)  # the one-wall world has empty patches
