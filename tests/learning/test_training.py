"""Training: by-world splits, balanced batches, a loss that falls, the train and eval commands."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cli_runner import run
from cprm.errors import CprmInputError
from cprm.learning.evaluation import held_out_worlds
from cprm.learning.preset import load_preset
from cprm.learning.training import balanced_batches, load_labelled_states, split_worlds, train_model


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

def test_tiny_training_run_lowers_the_loss(toy_data: Path, toy_preset: Path, toy_model: tuple) -> None:
    preset = load_preset(toy_preset)
    data = load_labelled_states(toy_data, preset)
    model, report = toy_model
    first = report.history[0]["train_loss"]
    assert report.history[-1]["train_loss"] < 0.75 * first
    assert report.best_val_loss < report.history[0]["val_loss"]
    assert report.train_worlds == 6 and report.val_worlds == 2
    # Seeded: the same run gives the same network, up to float32 rounding (the session
    # fixture may have trained under another intra-op thread count, which reorders
    # sums; an unseeded run differs by orders of magnitude more).
    again, _ = train_model(preset, data, progress=False)
    x = data.states[:100]
    world = held_out_worlds(toy_data, 1)[0].world
    np.testing.assert_allclose(model.predict(world, x), again.predict(world, x), rtol=1e-4)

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
