"""Learned criticality: prediction speed, and the shipped models' quality on held-out worlds.

1. Predicting 10^4 states in one 2D world with the shipped narrow2d-local model, features
   included, one thread: float32 and bfloat16 (the default where the CPU has it), with
   the split between feature cutting and the network. Target <= 30 ms.
2. The 3D local model on 10^4 states, the same way.
3. Each shipped model's ranking quality on 100 held-out worlds (labelled from seed 1,
   disjoint from the training seed 0; labelled here if data/<family>-test is missing),
   against the nearest-obstacle and random baselines, and the training wall time and
   epochs the model's checkpoint records (from `cprm train-default`).

Run: .venv/bin/python benchmarks/bench_learning.py [--quick]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

import harness  # noqa: F401  (one BLAS thread; import before numpy)
from cprm.learning.evaluation import evaluate, format_table, held_out_worlds
from cprm.learning.model import bfloat16_is_fast, load_model, shipped_models
from cprm.learning.retrain import HELD_OUT_SEED, dataset_job, ensure_dataset
from cprm.worlds import generate_world
from harness import best_of, emit, loadavg, ok, table

TARGET_MS = 30.0


def prediction(name: str, family: str, states: int, repeats: int) -> list[list[str]]:
    rows = []
    world = generate_world(family, seed=424242)
    x = np.random.default_rng(0).random((states, world.dim))
    precisions = ["float32"] + (["bfloat16"] if bfloat16_is_fast() else [])
    for precision in precisions:
        model = load_model(name, precision=precision)

        def once() -> dict[str, float]:
            timings: dict[str, float] = {}
            model.predict(world, x, timings=timings)
            return timings

        once()
        best, timings = best_of(once, repeats)  # the split of the fastest call
        rows.append([name, precision, f"{states:,}", f"{best * 1e3:.1f}", f"{timings['features'] * 1e3:.1f}",
                     f"{timings['network'] * 1e3:.1f}", ok(best * 1e3 <= TARGET_MS) if family == "narrow2d" else "-"])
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
    have = shipped_models()
    if not have:
        sys.exit("no shipped models: run `cprm train-default` first")
    rows = []
    for name, family in (("narrow2d-local", "narrow2d"), ("narrow3d-local", "narrow3d")):
        if name in have:
            rows += prediction(name, family, 10_000, repeats)
    emit(table(f"1-2. Predicting 10^4 states in one world, features included (best of {repeats}; target <= "
               f"{TARGET_MS:g} ms in 2D)", ["model", "precision", "states", "total ms", "features ms",
                                             "network ms", "target"], rows))
    emit()
    emit("3. Ranking quality on held-out worlds (Spearman over all labelled states; precision@k with k = the")
    emit("   world's number of critical states; AUC of critical over non-critical)")
    for name in have:
        model = load_model(name)
        job = dataset_job(model.preset, held_out=True)
        folder = ensure_dataset(job, Path(args.data_dir) / f"{model.preset.dataset.family}-test", progress=False)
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
