"""Training h_θ on a labelled dataset: balanced batches, a by-world split, early stopping.

The target is log(1 + score) and the loss is its mean squared error. Labels are very
sparse (about 1% of states are critical), so every batch is half critical (score > 0)
and half non-critical states, as in the paper. Worlds, not states, are split into
training and validation sets, so no world is seen on both sides. Features are cut per
batch from the stacked world grids (one gather), so memory stays at the dataset's size
even for 3D patches.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from tqdm import tqdm

from cprm.errors import CprmInputError
from cprm.labels.store import iter_shards, read_manifest, world_from_shard
from cprm.learning.features import WorldInputs, compute_features, metric_inputs, stacked_inputs, state_width, symmetric_features
from cprm.learning.model import CriticalityModel
from cprm.learning.networks import build_network
from cprm.learning.preset import Preset
from cprm.provenance import code_state, load_average, provenance
from cprm.worlds.base import World


@dataclass
class LabelledStates:
    """Every labelled state of a dataset with its world's conditioning input."""

    inputs: WorldInputs
    states: NDArray[np.float64]
    #: Index of each state's world in ``inputs`` (and in ``world_ids``).
    world: NDArray[np.intp]
    scores: NDArray[np.float64]
    config: dict[str, Any] = field(default_factory=dict)
    #: The world (floor) each entry of ``inputs`` was labelled on: a job with several
    #: roadmaps per world has several entries per world, and they must not straddle the
    #: training/validation split (``None`` = one entry per world).
    entry_world: NDArray[np.intp] | None = None

    @property
    def target(self) -> NDArray[np.float32]:
        return np.log1p(self.scores).astype(np.float32)

    def features(self, index: NDArray[np.intp]) -> NDArray[np.float32]:
        return compute_features(self.inputs, self.states[index], self.world[index])


def load_labelled_states(data: str | Path, preset: Preset) -> LabelledStates:
    """Read a dataset whole and check it fits the preset's features."""
    folder = Path(data)
    manifest = read_manifest(folder)
    spec = preset.features
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("states", "scores", "counts", "bounds", "grid", "exact", "ids")}
    worlds: list[World] = []  # metric features cut their grids from the worlds themselves
    for arrays in iter_shards(folder):
        if spec.cell_size is not None:
            worlds += [world_from_shard(arrays, k).world for k in range(len(arrays["world_ids"]))]
        parts["states"].append(arrays["states"])
        parts["scores"].append(arrays["scores"])
        parts["counts"].append(np.diff(arrays["offsets"]))
        parts["bounds"].append(arrays["bounds"])
        parts["grid"].append(arrays["grid"])
        parts["exact"].append(arrays["exact"])
        parts["ids"].append(arrays["world_ids"])
    if not parts["states"]:
        raise CprmInputError(f"{folder}: the dataset has no worlds")
    states = np.concatenate(parts["states"])
    if states.shape[1] != state_width(spec):
        raise CprmInputError(
            f"{folder}: states have {states.shape[1]} coordinates; preset {preset.name} expects {state_width(spec)}"
        )
    bounds = np.concatenate(parts["bounds"])
    if bounds.shape[1] != spec.dim:
        raise CprmInputError(f"{folder}: worlds are {bounds.shape[1]}D; preset {preset.name} is {spec.dim}D")
    exact = np.concatenate(parts["exact"]) if spec.kind == "exact" else None
    if exact is not None and np.isnan(exact).any():
        raise CprmInputError(f"{folder}: some worlds lack an exact representation; use local features")
    try:
        inputs = (metric_inputs(spec, worlds) if spec.cell_size is not None
                  else stacked_inputs(spec, bounds, np.concatenate(parts["grid"]), exact))
    except CprmInputError as exc:
        raise CprmInputError(f"{folder}: {exc}") from None
    counts = np.concatenate(parts["counts"])
    per_world = int(manifest["config"].get("roadmaps_per_world", 1))
    return LabelledStates(
        inputs=inputs,
        states=states,
        world=np.repeat(np.arange(len(counts)), counts),
        scores=np.concatenate(parts["scores"]),
        config=manifest["config"],
        entry_world=np.concatenate(parts["ids"]).astype(np.intp) // per_world if per_world > 1 else None,
    )


def split_worlds(n_worlds: int, val_fraction: float, rng: np.random.Generator) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Training and validation world indices (at least one world on each side)."""
    if n_worlds < 2:
        raise CprmInputError(f"training needs at least 2 worlds (one for validation), the dataset has {n_worlds}")
    n_val = min(max(1, round(val_fraction * n_worlds)), n_worlds - 1)
    order = rng.permutation(n_worlds)
    return np.sort(order[n_val:]), np.sort(order[:n_val])


def split_by_world(entry_world: NDArray[np.intp], val_fraction: float,
                   rng: np.random.Generator) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Training and validation entries, split by whole worlds: the roadmaps labelled on
    one world (``entry_world`` names each entry's) stay on one side, so validation
    never scores states of a floor the network trained on."""
    worlds = np.unique(entry_world)
    train_w, _ = split_worlds(len(worlds), val_fraction, rng)
    in_train = np.isin(entry_world, worlds[train_w])
    return np.flatnonzero(in_train), np.flatnonzero(~in_train)


def balanced_batches(
    critical: NDArray[np.intp], other: NDArray[np.intp], batch_size: int, n_batches: int, rng: np.random.Generator
) -> list[NDArray[np.intp]]:
    """``n_batches`` batches, each half critical (cycled, reshuffled) and half non-critical."""
    half = batch_size // 2
    need = half * n_batches
    reps = -(-need // len(critical))
    crit = np.concatenate([rng.permutation(critical) for _ in range(reps)])[:need]
    rest = other[rng.integers(0, len(other), size=need)]
    both = np.concatenate([crit.reshape(n_batches, half), rest.reshape(n_batches, half)], axis=1)
    return [rng.permutation(b) for b in both]


@dataclass
class TrainReport:
    """What a training run did."""

    epochs: int
    best_epoch: int
    best_val_loss: float
    history: list[dict[str, float]]
    wall_s: float
    train_worlds: int
    val_worlds: int
    train_critical: int
    val_critical: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _device(name: str) -> torch.device:
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise CprmInputError(f"--device {name}: this PyTorch has no CUDA device (use --device cpu)")
    try:
        return torch.device(name)
    except RuntimeError as exc:
        raise CprmInputError(f"--device {name!r} is not a torch device: {exc}") from None


def train_model(
    preset: Preset, data: LabelledStates, device: str = "cpu", progress: bool = True
) -> tuple[CriticalityModel, TrainReport]:
    """Train the preset's network on ``data``; returns the best-validation model."""
    cfg = preset.training
    dev = _device(device)
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)
    t_start = time.perf_counter()
    load_at_start, code_at_start = load_average(), code_state()
    entry_world = data.entry_world if data.entry_world is not None else np.arange(data.inputs.n_worlds)
    train_e, _ = split_by_world(entry_world, cfg.val_fraction, rng)
    n_train_worlds = len(np.unique(entry_world[train_e]))
    in_train = np.isin(data.world, train_e)
    critical = data.scores > 0
    tr_crit = np.flatnonzero(in_train & critical)
    tr_other = np.flatnonzero(in_train & ~critical)
    va_crit = np.flatnonzero(~in_train & critical)
    va_other = np.flatnonzero(~in_train & ~critical)
    if len(tr_crit) == 0 or len(tr_other) == 0:
        raise CprmInputError("the training worlds need both critical (score > 0) and non-critical states")
    if len(va_crit) == 0 or len(va_other) == 0:
        raise CprmInputError("the validation worlds have no critical states; use more worlds or a larger val_fraction")
    # A fixed balanced validation set: every critical state and as many others.
    val_idx = np.concatenate([va_crit, rng.choice(va_other, size=min(len(va_crit), len(va_other)), replace=False)])
    val_x = torch.from_numpy(data.features(val_idx)).to(dev)
    val_y = torch.from_numpy(data.target[val_idx]).to(dev)
    target = torch.from_numpy(data.target)

    network = build_network(preset.network, preset.features).to(dev)
    optimizer = torch.optim.Adam(network.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    n_batches = cfg.batches_per_epoch or max(1, math.ceil(len(tr_crit) / (cfg.batch_size // 2)))
    best_loss, best_epoch, best_state = math.inf, 0, None
    history: list[dict[str, float]] = []
    bar = tqdm(range(1, cfg.epochs + 1), desc=f"train {preset.name}", unit="epoch", disable=not progress)
    for epoch in bar:
        network.train()
        total = 0.0
        for batch in balanced_batches(tr_crit, tr_other, cfg.batch_size, n_batches, rng):
            feats = (symmetric_features(data.inputs, data.states[batch], data.world[batch], rng) if cfg.augment
                     else data.features(batch))
            x = torch.from_numpy(feats).to(dev)
            y = target[batch].to(dev)
            optimizer.zero_grad(set_to_none=True)
            loss = torch.nn.functional.mse_loss(network(x), y)
            loss.backward()
            optimizer.step()
            total += loss.detach().item()
        network.eval()
        with torch.inference_mode():
            val_loss = sum(
                float(torch.nn.functional.mse_loss(network(val_x[i : i + 8192]), val_y[i : i + 8192], reduction="sum"))
                for i in range(0, len(val_x), 8192)
            ) / len(val_x)
        if not math.isfinite(val_loss):
            raise CprmInputError(f"training diverged at epoch {epoch} (validation loss {val_loss}); lower training.lr")
        history.append({"epoch": epoch, "train_loss": total / n_batches, "val_loss": val_loss})
        if val_loss < best_loss:
            best_loss, best_epoch = val_loss, epoch
            best_state = {k: v.detach().clone() for k, v in network.state_dict().items()}
        bar.set_postfix(train=f"{total / n_batches:.3f}", val=f"{val_loss:.3f}", best=best_epoch)
        if progress:
            tqdm.write(f"epoch {epoch:3d}  train loss {total / n_batches:.4f}  val loss {val_loss:.4f}")
        if epoch - best_epoch >= cfg.patience:
            break
    assert best_state is not None
    network.load_state_dict(best_state)
    report = TrainReport(
        epochs=len(history),
        best_epoch=best_epoch,
        best_val_loss=best_loss,
        history=history,
        wall_s=time.perf_counter() - t_start,
        train_worlds=n_train_worlds,
        val_worlds=len(np.unique(entry_world)) - n_train_worlds,
        train_critical=len(tr_crit),
        val_critical=len(va_crit),
    )
    info = {"training": report.to_dict(), "dataset": data.config, "device": str(dev), "torch": str(torch.__version__),
            "provenance": provenance(load_at_start, code_at_start)}
    return CriticalityModel(preset, network.cpu(), info), report
