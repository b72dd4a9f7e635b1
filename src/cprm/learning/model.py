"""A trained criticality network with its preset, saved and loaded as a checkpoint.

A checkpoint is a plain dict of strings, numbers and tensors, so it loads with
``torch.load(weights_only=True)`` (no pickled code runs). It holds the format tag and
version, the full preset (which rebuilds the network and the features), the weights
(stored as float16 for shipped models, computed in float32) and how it was trained.

Shipped models live in ``cprm/models/`` as package data; :func:`load_model` takes a
shipped name (``narrow2d-local``) or a file path.
"""

from __future__ import annotations

import copy
import io
import re
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from cprm.errors import CprmInputError
from cprm.learning.features import WorldInputs, compute_features, world_inputs
from cprm.learning.networks import ConvNet, build_network
from cprm.learning.preset import Preset
from cprm.worlds.base import World

MODEL_FORMAT = "cprm-model"
MODEL_VERSION = 1
#: States per network call: bounds memory, keeps batches large enough to be fast.
PREDICT_CHUNK = 65_536


def bfloat16_is_fast() -> bool:
    """Whether this CPU multiplies bfloat16 natively (AVX512-BF16 or AMX)."""
    probes = ("_is_avx512_bf16_supported", "_is_amx_tile_supported")
    return any(bool(getattr(torch.cpu, name, lambda: False)()) for name in probes)


class CriticalityModel:
    """Predicts criticality ``float[N]`` of states ``float[N, D]`` in a world.

    ``precision="auto"`` runs the network in bfloat16 on CPUs that multiply it natively
    (about 4× faster than float32 for the 2D MLP here, see benchmarks/bench_learning.py;
    predictions correlate with float32's at better than 0.999) and in float32 elsewhere. Weights are always kept in float32.
    """

    def __init__(self, preset: Preset, network: torch.nn.Module, info: dict[str, Any] | None = None,
                 precision: str = "auto"):
        self.preset = preset
        self.spec = preset.features
        self.network = network.eval()
        self.info = info or {}
        self.set_precision(precision)

    def set_precision(self, precision: str) -> None:
        """``"float32"``, ``"bfloat16"`` or ``"auto"`` (bfloat16 where the CPU has it)."""
        if precision not in ("auto", "float32", "bfloat16"):
            raise CprmInputError(f"precision must be 'auto', 'float32' or 'bfloat16', got {precision!r}")
        on_cpu = next(self.network.parameters()).device.type == "cpu"
        use_bf16 = precision == "bfloat16" or (precision == "auto" and on_cpu and bfloat16_is_fast())
        self.precision = "bfloat16" if use_bf16 else "float32"
        self._inference = copy.deepcopy(self.network).to(torch.bfloat16).eval() if use_bf16 else self.network
        if use_bf16 and isinstance(self._inference, ConvNet):
            fmt = torch.channels_last if self.spec.dim == 2 else torch.channels_last_3d
            self._inference.conv.to(memory_format=fmt)  # type: ignore[call-overload]  # stubs lack it
            self._inference.memory_format = fmt

    @classmethod
    def untrained(cls, preset: Preset, seed: int = 0) -> CriticalityModel:
        torch.manual_seed(seed)
        return cls(preset, build_network(preset.network, preset.features))

    @property
    def name(self) -> str:
        return self.preset.name

    def condition(self, world: World) -> WorldInputs:
        """The world's conditioning input y (refuses a world of the wrong kind)."""
        return world_inputs(self.spec, world)

    def predict_log(self, features: NDArray[np.float32]) -> NDArray[np.float32]:
        """The network's raw output, log(1 + criticality), without gradients."""
        out = np.empty(len(features), dtype=np.float32)
        net = self._inference
        first = next(net.parameters())
        with torch.inference_mode():
            for lo in range(0, len(features), PREDICT_CHUNK):
                x = torch.from_numpy(np.ascontiguousarray(features[lo : lo + PREDICT_CHUNK]))
                out[lo : lo + len(x)] = net(x.to(first.device, first.dtype)).float().cpu().numpy()
        return out

    def predict(
        self,
        world: World,
        states: NDArray[np.float64],
        inputs: WorldInputs | None = None,
        timings: dict[str, float] | None = None,
        log: bool = False,
    ) -> NDArray[np.float64]:
        """Criticality (>= 0, in label units) of each state; fills ``timings`` if given.

        Pass ``inputs`` from :meth:`condition` to reuse a world's grid across calls.
        ``log=True`` returns the network's raw output, log(1 + criticality), unclamped
        (ranking on it keeps the order that clamping at 0 would tie).
        """
        t0 = time.perf_counter()
        inputs = inputs or self.condition(world)
        feats = compute_features(inputs, states)
        t1 = time.perf_counter()
        raw = self.predict_log(feats)
        t2 = time.perf_counter()
        if timings is not None:
            timings["features"] = t1 - t0
            timings["network"] = t2 - t1
        if log:
            return raw.astype(np.float64)
        return np.maximum(np.expm1(raw.astype(np.float64)), 0.0)

    # -- checkpoints ---------------------------------------------------------------
    def checkpoint(self, half: bool = True) -> dict[str, Any]:
        """The model as a ``weights_only``-loadable dict (float16 weights if ``half``)."""
        dtype = torch.float16 if half else torch.float32
        weights = {k: v.detach().cpu().to(dtype).clone() for k, v in self.network.state_dict().items()}
        return {
            "format": MODEL_FORMAT,
            "version": MODEL_VERSION,
            "preset": self.preset.to_dict(),
            "features": self.preset.to_dict()["features"],
            "state_dict": weights,
            "info": self.info,
        }

    def save(self, path: str | Path, half: bool = True) -> Path:
        """Write the checkpoint atomically."""
        from cprm.io import atomic_write

        path = Path(path)

        def write(tmp: Path) -> None:
            torch.save(self.checkpoint(half), tmp)

        atomic_write(path, write)
        return path


def _from_checkpoint(data: Any, source: str) -> CriticalityModel:
    if not isinstance(data, dict) or data.get("format") != MODEL_FORMAT:
        raise CprmInputError(f"{source}: not a cprm model checkpoint (no format {MODEL_FORMAT!r})")
    if data.get("version") != MODEL_VERSION:
        raise CprmInputError(
            f"{source}: model format version {data.get('version')!r} is not supported (expected {MODEL_VERSION})"
        )
    for key in ("preset", "features", "state_dict"):
        if key not in data:
            raise CprmInputError(f"{source}: checkpoint lacks {key!r}")
    preset = Preset.from_dict(data["preset"], f"{source}: preset")
    if preset.to_dict()["features"] != data["features"]:
        raise CprmInputError(f"{source}: the feature spec disagrees with the preset's")
    network = build_network(preset.network, preset.features)
    weights = {k: v.float() for k, v in data["state_dict"].items()}
    try:
        network.load_state_dict(weights)
    except RuntimeError as exc:
        raise CprmInputError(f"{source}: weights do not fit the preset's network: {_one_line(exc)}") from None
    return CriticalityModel(preset, network, data.get("info") or {})


def _one_line(exc: BaseException, limit: int = 400) -> str:
    """torch's messages span lines (and colour codes); the CLI prints one line."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(exc))
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    keep = [ln for ln in lines if "WeightsUnpickler error" in ln or "size mismatch" in ln or "Missing key" in ln]
    joined = "; ".join((keep or lines)[:3])
    return joined if len(joined) <= limit else joined[: limit - 3] + "..."


def shipped_models() -> list[str]:
    """Names of the models shipped with cprm."""
    return sorted(p.name[:-3] for p in resources.files("cprm.models").iterdir() if p.name.endswith(".pt"))


def load_model(name_or_path: str | Path, device: str = "cpu", precision: str = "auto") -> CriticalityModel:
    """A shipped model by name, or a checkpoint file; weights are loaded without pickle."""
    path = Path(name_or_path)
    if path.suffix == ".pt" or path.exists():
        if not path.is_file():
            raise CprmInputError(f"{path}: model file not found")
        source, blob = str(path), path.read_bytes()
    else:
        entry = resources.files("cprm.models") / f"{name_or_path}.pt"
        if not entry.is_file():
            names = ", ".join(shipped_models()) or "none"
            raise CprmInputError(f"unknown model {str(name_or_path)!r}; shipped models: {names}")
        source, blob = f"shipped model {name_or_path}", entry.read_bytes()
    if not blob.startswith(b"PK\x03\x04"):  # torch.save writes a zip archive
        raise CprmInputError(f"{source}: not a cprm model checkpoint (not a PyTorch checkpoint file)")
    try:
        data = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt or foreign file
        raise CprmInputError(f"{source}: cannot read the checkpoint ({type(exc).__name__}: {_one_line(exc)})") from None
    model = _from_checkpoint(data, source)
    model.network.to(device)
    model.set_precision(precision)
    return model
