"""Learned criticality: prediction speed, and the shipped models' quality on held-out worlds.

1. Predicting 10^4 states in one world with each shipped local model, features included,
   one thread, in each runtime it can use (numpy float32; torch float32 and, where the
   CPU has it, bfloat16), with the split between feature cutting and the network.
   Targets (the speed issue): <= 1 µs per state in 2D, <= 5 µs in 3D.
2. Each shipped model's ranking quality on 100 held-out worlds (labelled from seed 1,
   disjoint from the training seed 0; labelled here if data/<dataset>-test is missing),
   against the nearest-obstacle and random baselines, and the training wall time and
   epochs the model's checkpoint records (from `cprm train-default`). A compact model
   must rank about as well as the paper's network: precision@k within 0.05.

Run: .venv/bin/python benchmarks/bench_learning.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

import harness  # noqa: F401  (one BLAS thread; import before numpy)
from cprm.learning.evaluation import evaluate, format_table, held_out_worlds
from cprm.learning.model import bfloat16_is_fast, load_model, shipped_models
from cprm.learning.retrain import HELD_OUT_SEED, dataset_job, ensure_dataset
from cprm.provenance import provenance
from cprm.worlds import generate_world
from harness import best_of, emit, loadavg, ok, table

TARGET_US = {2: 1.0, 3: 5.0}


def prediction(name: str, family: str, states: int, repeats: int) -> list[list[str]]:
    rows = []
    world = generate_world(family, seed=424242)
    x = np.random.default_rng(0).random((states, world.dim))
    probe = load_model(name)
    runs = [("torch", "float32")] + ([("torch", "bfloat16")] if bfloat16_is_fast() else [])
    if probe.runtime == "numpy":
        runs.insert(0, ("numpy", "float32"))
    for runtime, precision in runs:
        model = load_model(name, precision=precision, runtime=runtime)

        def once() -> dict[str, float]:
            timings: dict[str, float] = {}
            model.predict(world, x, timings=timings)
            return timings

        once()
        best, timings = best_of(once, repeats)  # the split of the fastest call
        us = best * 1e6 / states
        rows.append([name, f"{model.parameters:,}", runtime, precision, f"{states:,}", f"{best * 1e3:.1f}",
                     f"{timings['features'] * 1e3:.1f}", f"{timings['network'] * 1e3:.1f}", f"{us:.3f}",
                     ok(us <= TARGET_US[world.dim])])
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and 20 held-out worlds")
    ap.add_argument("--data-dir", default="data")
    args = ap.parse_args()
    torch.set_num_threads(1)
    repeats = 3 if args.quick else 10
    emit(f"cprm learning benchmark; torch {torch.__version__}, 1 thread; load average {loadavg()}; "
         f"bfloat16 native: {bfloat16_is_fast()}")
    emit(f"provenance: {json.dumps(provenance())}")
    have = shipped_models()
    if not have:
        sys.exit("no shipped models: run `cprm train-default` first")
    rows = []
    for name in have:
        model = load_model(name)
        if model.spec.kind == "local":
            rows += prediction(name, model.preset.family, 10_000, repeats)
    emit(table(f"1. Predicting 10^4 states in one world, features included (best of {repeats}; target <= 1 µs "
               "per state in 2D, <= 5 µs in 3D)", ["model", "weights", "runtime", "precision", "states", "total ms",
                                                  "features ms", "network ms", "µs per state", "target"], rows))
    emit()
    emit("2. Ranking quality on held-out worlds (Spearman over all labelled states; precision@k with k = the")
    emit("   world's number of critical states; AUC of critical over non-critical)")
    for name in have:
        model = load_model(name)
        job = dataset_job(model.preset, held_out=True)
        folder = ensure_dataset(job, Path(args.data_dir) / f"{model.preset.dataset.folder}-test", progress=False)
        worlds = held_out_worlds(folder, 20 if args.quick else None)
        emit(f"\n{name}: {len(worlds)} held-out worlds ({folder}, seed {HELD_OUT_SEED})")
        emit(format_table(evaluate(model, worlds)))
        tr = model.info.get("training", {})
        if tr:
            emit(f"training: {tr['wall_s']:.0f} s wall, {tr['epochs']} epochs (best {tr['best_epoch']}), "
                 f"{tr['train_worlds']} training / {tr['val_worlds']} validation worlds, "
                 f"{tr['train_critical']} critical training states; device {model.info.get('device')}")


if __name__ == "__main__":
    main()
