"""Learning h_θ: features on hand-built worlds, the appendix's networks, presets,
checkpoints and their refusals, a tiny end-to-end training run, evaluation metrics."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from cli_runner import run
from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob
from cprm.labels.run import run_label_job
from cprm.learning.evaluation import auc, box_distance, evaluate, held_out_worlds, precision_at_k
from cprm.learning.features import compute_features, stacked_inputs, world_inputs
from cprm.learning.model import CriticalityModel, load_model, shipped_models
from cprm.learning.networks import build_network
from cprm.learning.preset import FeatureSpec, load_preset, preset_names
from cprm.learning.training import balanced_batches, load_labelled_states, split_worlds, train_model
from cprm.worlds import BoxWorld, generate_world

#: One wall x in [0.45, 0.55] with a gap y in (0.4, 0.6), in the unit square.
WALL = BoxWorld(np.array([[0.0, 1.0], [0.0, 1.0]]), np.array([[0.45, 0.0], [0.45, 0.6]]), np.array([[0.55, 0.4], [0.55, 1.0]]))

TOY_PRESET = """
name = "toy"
family = "narrow2d"
[features]
kind = "local"
dim = 2
grid_cells = 100
patch = 10
[network]
type = "mlp"
hidden = [64, 32]
dropout = 0.0
[training]
epochs = 20
batch_size = 64
lr = 0.003
patience = 20
val_fraction = 0.25
seed = 0
"""


@pytest.fixture(scope="module")
def toy_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("toy") / "data"
    run_label_job(LabelJob(family="narrow2d", worlds=8, n=400, seed=5, shard_size=4), out, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def toy_preset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("preset") / "toy.toml"
    path.write_text(TOY_PRESET)
    return path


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


# -- networks and presets --------------------------------------------------------------
def _linear(a: int, b: int) -> int:
    return a * b + b


@pytest.mark.parametrize(
    "name, expected",
    [
        # 2D: MLP 2048-1024-512-1 over a 10x10 patch + 2 offsets, or 3x(x, y) gaps + (x, y).
        ("narrow2d-local-paper", _linear(102, 2048) + _linear(2048, 1024) + _linear(1024, 512) + _linear(512, 1)),
        ("narrow2d-exact", _linear(8, 2048) + _linear(2048, 1024) + _linear(1024, 512) + _linear(512, 1)),
        # 3D exact: MLP 512x4-1 over 3x(x, y, z) holes + (x, y, z).
        ("narrow3d-exact", _linear(12, 512) + 3 * _linear(512, 512) + _linear(512, 1)),
        # 3D local: conv 16x4^3 (12^3 -> 9^3), conv 16x4^3 (-> 6^3), FC 128, FC 128, 1;
        # the cell offset (3 numbers) joins the flattened convolutions.
        ("narrow3d-local-paper",
         (16 * 64 + 16) + (16 * 16 * 64 + 16) + _linear(16 * 6**3 + 3, 128) + _linear(128, 128) + _linear(128, 1)),
        # The compact default: the paper's 2D input into an MLP 64-32-1.
        ("narrow2d-local", _linear(102, 64) + _linear(64, 32) + _linear(32, 1)),
    ],
)
def test_architectures_match_the_appendix(name: str, expected: int) -> None:
    p = load_preset(name)
    net = build_network(p.network, p.features)
    assert sum(t.numel() for t in net.parameters()) == expected
    dropouts = [m for m in net.modules() if isinstance(m, torch.nn.Dropout)]
    assert dropouts and all(d.p == 0.1 for d in dropouts)
    assert isinstance(list(net.modules())[-1], torch.nn.Linear)  # no ReLU at the output
    out = net.eval()(torch.zeros(5, p.features.size))
    assert out.shape == (5,)


def test_paper_constants_in_presets() -> None:
    assert {"narrow2d-local", "narrow2d-local-paper", "narrow2d-exact", "narrow3d-local", "narrow3d-local-paper",
            "narrow3d-exact"} <= set(preset_names())
    for name, lam in [("narrow2d-local-paper", 2), ("narrow3d-local-paper", 10), ("narrow2d-exact", 2), ("narrow3d-exact", 10)]:
        p = load_preset(name)
        assert p.planner.gamma == 10 and p.planner.lam == lam


@pytest.mark.parametrize(
    "text, message",
    [
        ('name = "x"\nfamily = "narrow2d"\ncolour = 1\n', "unknown key 'colour'"),
        ('name = "x"\nfamily = "narrow2d"\n[network]\nwidth = 3\n', "unknown key network.width"),
        ('name = "x"\nfamily = "narrow2d"\n[features]\nkind = "fuzzy"\n', "features.kind"),
        ('name = "x"\nfamily = "narrow2d"\n[training]\nbatch_size = 7\n', "batch_size must be even"),
        ('name = "x"\nfamily = "narrow2d"\n[features]\nkind = "exact"\n[network]\ntype = "conv"\nchannels = [4]\nkernels = [3]\n',
         "conv network needs local"),
        ('name = "x"\nfamily = [\n', "not valid TOML"),
    ],
)
def test_bad_presets_name_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(CprmInputError, match=message) as exc:
        load_preset(path)
    assert str(path) in str(exc.value)


def test_unknown_preset_lists_the_shipped_ones() -> None:
    with pytest.raises(CprmInputError, match="narrow2d-local"):
        load_preset("narrow9d")


# -- checkpoints ----------------------------------------------------------------------
def test_checkpoint_round_trip_and_weights_only(tmp_path: Path) -> None:
    p = load_preset("narrow3d-local")
    model = CriticalityModel.untrained(p, seed=1)
    world = generate_world("narrow3d", seed=2)
    x = np.random.default_rng(0).random((50, 3))
    full = model.save(tmp_path / "m32.pt", half=False)
    half = model.save(tmp_path / "m16.pt", half=True)
    data = torch.load(full, weights_only=True)
    assert data["format"] == "cprm-model" and data["version"] == 1 and data["preset"]["name"] == "narrow3d-local"
    assert all(t.dtype == torch.float16 for t in torch.load(half, weights_only=True)["state_dict"].values())
    np.testing.assert_array_equal(load_model(full).predict(world, x), model.predict(world, x))
    np.testing.assert_allclose(load_model(half).predict(world, x), model.predict(world, x), rtol=0.05, atol=0.05)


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
        x = np.random.default_rng(0).random((20, model.spec.dim))
        pred = model.predict(world, x)
        assert pred.shape == (20,) and np.all(pred >= 0) and np.all(np.isfinite(pred))


# -- training ---------------------------------------------------------------------------
def test_split_is_by_world_and_batches_are_balanced(rng: np.random.Generator) -> None:
    train, val = split_worlds(10, 0.2, rng)
    assert len(val) == 2 and not set(train) & set(val) and set(train) | set(val) == set(range(10))
    crit, other = np.arange(0, 5), np.arange(100, 200)
    batches = balanced_batches(crit, other, 8, 6, rng)
    for b in batches:
        assert len(b) == 8 and np.isin(b, crit).sum() == 4
    seen = np.concatenate(batches)
    assert set(crit) <= set(seen.tolist())  # every critical state appears
    with pytest.raises(CprmInputError, match="at least 2 worlds"):
        split_worlds(1, 0.5, rng)


@pytest.fixture(scope="module")
def toy_model(toy_data: Path, toy_preset: Path) -> tuple[CriticalityModel, object]:
    preset = load_preset(toy_preset)
    return train_model(preset, load_labelled_states(toy_data, preset), progress=False)


def test_tiny_training_run_lowers_the_loss(toy_data: Path, toy_preset: Path, toy_model: tuple) -> None:
    preset = load_preset(toy_preset)
    data = load_labelled_states(toy_data, preset)
    model, report = toy_model
    first = report.history[0]["train_loss"]
    assert report.history[-1]["train_loss"] < 0.75 * first
    assert report.best_val_loss < report.history[0]["val_loss"]
    assert report.train_worlds == 6 and report.val_worlds == 2
    # Seeded: the same run gives the same network.
    again, _ = train_model(preset, data, progress=False)
    x = data.states[:100]
    world = held_out_worlds(toy_data, 1)[0].world
    np.testing.assert_array_equal(model.predict(world, x), again.predict(world, x))


def test_dataset_must_match_the_preset(toy_data: Path) -> None:
    with pytest.raises(CprmInputError, match="states have 2 coordinates; preset narrow3d-local expects 3"):
        load_labelled_states(toy_data, load_preset("narrow3d-local"))
    p = load_preset("narrow2d-local")
    p.features.grid_cells = 50
    with pytest.raises(CprmInputError, match=r"grids have shape \(100, 100\); the preset expects \(50, 50\)"):
        load_labelled_states(toy_data, p)


def test_train_and_eval_commands(toy_data: Path, toy_preset: Path, tmp_path: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "models" / "nested" / "toy.pt"  # parents are created, as `cprm label` does
    code, stdout, err = run(["train", "--preset", toy_preset, "--data", toy_data, "--out", out, "--epochs", "3"], capsys)
    assert code == 0, err
    assert "best validation loss" in stdout and out.exists()
    code, stdout, err = run(["eval-model", "--model", out, "--data", toy_data, "--json", tmp_path / "e.json"], capsys)
    assert code == 0, err
    assert "nearest-obstacle" in stdout and "precision@k" in stdout
    png = tmp_path / "map.png"
    code, stdout, err = run(["plot-model", "--model", out, "--data", toy_data, "--world", "1", "--out", png], capsys)
    assert code == 0, err
    assert png.read_bytes()[:4] == b"\x89PNG"
    code, _, err = run(["train", "--preset", "nope", "--data", toy_data, "--out", out], capsys)
    assert code == 2 and "unknown preset" in err and "Traceback" not in err
    code, _, err = run(["eval-model", "--model", "narrow3d-local", "--data", toy_data], capsys)
    assert code == 2 and "takes 3D worlds" in err


# -- evaluation ---------------------------------------------------------------------------
def test_ranking_metrics_known_answers() -> None:
    pred = np.array([0.9, 0.8, 0.1, 0.7, 0.0])
    crit = np.array([True, False, False, True, False])
    assert precision_at_k(pred, crit, 2) == 0.5
    # Critical ranks (1-based among 5): 5 and 3; AUC = (5 + 3 - 3) / (2 * 3) = 5/6.
    assert auc(pred, crit) == pytest.approx(5 / 6)
    d = box_distance(WALL, np.array([[0.5, 0.5], [0.3, 0.2], [0.5, 0.1]]))
    np.testing.assert_allclose(d, [0.1, 0.15, 0.0])


def test_undefined_metrics_become_null_in_json() -> None:
    from cprm.learning.evaluation import RankingScores

    row = RankingScores("m", float("nan"), 0.5, float("nan"), 3, 0).to_dict()
    assert row["spearman"] is None and row["auc"] is None and row["precision_at_k"] == 0.5


def test_evaluate_reports_model_baseline_and_random(toy_data: Path, toy_model: tuple) -> None:
    worlds = held_out_worlds(toy_data)
    rows = evaluate(toy_model[0], worlds)
    assert [r.name for r in rows] == ["toy", "nearest-obstacle", "random"]
    for r in rows:
        assert -1 <= r.spearman <= 1 and 0 <= r.precision_at_k <= 1 and 0 <= r.auc <= 1
    # Critical states sit at gap mouths, next to walls: the baseline beats random.
    assert rows[1].auc > rows[2].auc


@pytest.mark.parametrize("name", ["narrow2d-local", "narrow3d-local"])
def test_bfloat16_inference_agrees_with_float32(name: str) -> None:
    model = load_model(name, precision="float32")
    fast = load_model(name, precision="bfloat16")  # channels-last convolutions for the 3D net
    assert (model.precision, fast.precision) == ("float32", "bfloat16")
    world = generate_world(model.preset.family, seed=9)
    x = np.random.default_rng(1).random((500, model.spec.dim))
    a, b = np.log1p(model.predict(world, x)), np.log1p(fast.predict(world, x))
    assert np.corrcoef(a, b)[0, 1] > 0.999
    assert np.abs(a - b).max() < 0.5
    with pytest.raises(CprmInputError, match="precision must be"):
        model.set_precision("float8")


def test_default_datasets_are_reused_or_refused(toy_data: Path) -> None:
    from cprm.learning.retrain import ensure_dataset

    job = LabelJob(family="narrow2d", worlds=8, n=400, seed=5, shard_size=4)
    before = {p: p.stat().st_mtime_ns for p in toy_data.glob("shard-*.npz")}
    assert ensure_dataset(job, toy_data, progress=False) == toy_data
    assert {p: p.stat().st_mtime_ns for p in toy_data.glob("shard-*.npz")} == before  # reused, not relabelled
    with pytest.raises(CprmInputError, match="holds a different dataset .*n was 400, now 300"):
        ensure_dataset(LabelJob(family="narrow2d", worlds=8, n=300, seed=5, shard_size=4), toy_data, progress=False)
