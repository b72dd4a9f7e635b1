"""Regenerate the shipped models from scratch: label, train, evaluate.

``cprm train-default`` runs this. For each shipped preset it labels the preset's
training dataset (``<data>/<family>``, seed 0) and a held-out one (``<data>/<family>-test``,
the preset's ``held_out_worlds`` from seed 1, a disjoint seed stream) unless they exist, trains the network,
saves it as float16 into ``<out>/<preset>.pt``, and evaluates it on the held-out worlds.
Labelling resumes, so an interrupted run picks up where it stopped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob
from cprm.labels.run import run_label_job
from cprm.labels.store import MANIFEST, first_difference, read_manifest, shard_path
from cprm.learning.evaluation import RankingScores, evaluate, held_out_worlds
from cprm.learning.preset import Preset, load_preset
from cprm.learning.training import TrainReport, load_labelled_states, train_model
from cprm.worlds.families import get_family

#: Where the shipped models live (package data).
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
#: The models cprm ships, in training order.
SHIPPED = ("narrow2d-local", "narrow2d-local-paper", "narrow2d-exact", "narrow3d-local", "narrow3d-local-paper",
           "narrow3d-exact", "voronoi2d-se2", "voronoi2d-se2-compact", "narrow3d-se3-exact", "narrow3d-se3-local",
           "narrow3d-se3-local-compact", "office-prmrl", "office-prmrl-compact", "office-prmrl-sl",
           "office-prmrl-physical", "office-prmrl-physical-compact", "office-prmrl-near-compact",
           "office-prmrl-physical-near-compact")
#: Seed of the held-out evaluation datasets (their size is the preset's ``held_out_worlds``).
HELD_OUT_SEED = 1


@dataclass
class DefaultModel:
    name: str
    path: Path
    report: TrainReport
    evaluation: list[RankingScores]


def dataset_job(preset: Preset, held_out: bool = False) -> LabelJob:
    """The label job behind a preset's training (or held-out) dataset."""
    d = preset.dataset
    floor: dict[str, Any] = {"local_planner": d.local_planner, "policy": d.policy, "trials": d.trials,
             "max_edge_length": d.max_edge_length} if get_family(d.family).kind == "grid" else {}
    worlds, seed = (d.held_out_worlds, HELD_OUT_SEED) if held_out else (d.worlds, d.seed)
    return LabelJob(family=d.family, params=d.params, worlds=worlds, n=d.n, roots=d.roots, seed=seed, robot=d.robot,
                    shard_size=d.shard_size, roadmaps_per_world=d.roadmaps_per_world, **floor)


def ensure_dataset(job: LabelJob, folder: Path, progress: bool = True) -> Path:
    """Label ``job`` into ``folder``. A finished dataset of the same job is reused (even if
    cprm's code changed since: its labels are what that job made), one of another job is
    refused, and a partial one is resumed (which refuses other code, as `cprm label` does)."""
    if (folder / MANIFEST).exists():
        manifest = read_manifest(folder)
        differs = first_difference(manifest["config"], job.to_dict())
        if differs:
            raise CprmInputError(f"{folder}: holds a different dataset ({differs}); move it away or pass another --data-dir")
        if all(shard_path(folder, k).exists() for k in range(job.n_shards)):
            return folder
    run_label_job(job, folder, progress=progress)
    return folder


def train_default(data_dir: str | Path, out_dir: str | Path, names: tuple[str, ...] = SHIPPED,
                  device: str = "cpu", progress: bool = True) -> list[DefaultModel]:
    """Label (if needed), train, save and evaluate each named shipped model."""
    data, out = Path(data_dir), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    done = []
    for name in names:
        preset = load_preset(name)
        train_dir = ensure_dataset(dataset_job(preset), data / preset.dataset.folder, progress)
        test_dir = ensure_dataset(dataset_job(preset, held_out=True), data / f"{preset.dataset.folder}-test", progress)
        model, report = train_model(preset, load_labelled_states(train_dir, preset), device=device, progress=progress)
        model.info["evaluation"] = [r.to_dict() for r in evaluate(model, held_out_worlds(test_dir))]
        path = model.save(out / f"{name}.pt", half=True)
        done.append(DefaultModel(name, path, report, [RankingScores(**r) for r in model.info["evaluation"]]))
    return done
