"""Shared fixtures of the learning tests: a toy labelled dataset and preset, trained once."""

from __future__ import annotations

from pathlib import Path

import pytest

from cprm.labels.job import LabelJob
from cprm.labels.run import run_label_job
from cprm.learning.model import CriticalityModel
from cprm.learning.preset import load_preset
from cprm.learning.training import load_labelled_states, train_model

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

@pytest.fixture(scope="session")
def toy_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("toy") / "data"
    run_label_job(LabelJob(family="narrow2d", worlds=8, n=400, seed=5, shard_size=4), out, workers=1, progress=False)
    return out

@pytest.fixture(scope="session")
def toy_preset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("preset") / "toy.toml"
    path.write_text(TOY_PRESET)
    return path

@pytest.fixture(scope="session")
def toy_model(toy_data: Path, toy_preset: Path) -> tuple[CriticalityModel, object]:
    preset = load_preset(toy_preset)
    return train_model(preset, load_labelled_states(toy_data, preset), progress=False)
