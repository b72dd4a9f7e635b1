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
from cprm.learning.features import WorldInputs, compute_features, distinct_cell_patches, empty_patches, world_inputs
from cprm.learning.networks import ConvNet, MLPNet, build_network
from cprm.learning.preset import FeatureSpec, Preset
from cprm.worlds.base import World

MODEL_FORMAT = "cprm-model"
#: 2: empty patches are the zero vector; presets carry the critical-state selection.
MODEL_VERSION = 2
#: States per network call: bounds memory, keeps batches large enough to be fast.
PREDICT_CHUNK = 65_536
#: Values the largest layer output of one torch network call may hold (4 GiB as float32):
#: a floor network's first feature map holds up to 138k values a state, so 65,536 states
#: at once would need tens of gigabytes. A layer's input and output are alive together
#: (ReLU is not in place), so a call's peak is about twice this; the 80² network's dense
#: map of a floor peaks at 10 GB RSS. Every batch the benchmarks make stays whole.
PREDICT_ACTIVATIONS = 1 << 30


def bfloat16_is_fast() -> bool:
    """Whether this CPU multiplies bfloat16 natively (AVX512-BF16 or AMX)."""
    probes = ("_is_avx512_bf16_supported", "_is_amx_tile_supported")
    return any(bool(getattr(torch.cpu, name, lambda: False)()) for name in probes)


#: MLPs up to this many weights run as plain numpy matmuls by default: at the batch sizes
#: Critical PRM predicts (hundreds to thousands of states) numpy's float32 matmul beat
#: torch's float32 and bfloat16 calls, whose per-call cost dominates small nets
#: (benchmarks/bench_learning.py times both).
NUMPY_MAX_PARAMETERS = 1_000_000
RUNTIMES = ("auto", "numpy", "torch")


class CriticalityModel:
    """Predicts criticality ``float[N]`` of states ``float[N, D]`` in a world.

    Runtimes: ``"numpy"`` runs an MLP as float32 numpy matmuls; ``"torch"`` runs any
    network in torch, in bfloat16 where ``precision`` asks for it (``"auto"``: on CPUs
    that multiply it natively, AVX512-BF16 or AMX; predictions correlate with float32's
    at better than 0.999, which a test checks). ``runtime="auto"`` takes numpy for MLPs
    up to ``NUMPY_MAX_PARAMETERS`` weights and torch otherwise. Weights are kept in
    float32 whatever runs them.
    """

    def __init__(self, preset: Preset, network: torch.nn.Module, info: dict[str, Any] | None = None,
                 precision: str = "auto", runtime: str = "auto"):
        self.preset = preset
        self.spec = preset.features
        self.network = network.eval()
        self.info = info or {}
        self._empty: float | None = None
        self._chunk_rows: int | None = None
        self.set_precision(precision, runtime)

    @property
    def parameters(self) -> int:
        return sum(p.numel() for p in self.network.parameters())

    def set_precision(self, precision: str, runtime: str = "auto") -> None:
        """Choose how the network runs (see the class docstring)."""
        if precision not in ("auto", "float32", "bfloat16"):
            raise CprmInputError(f"precision must be 'auto', 'float32' or 'bfloat16', got {precision!r}")
        if runtime not in RUNTIMES:
            raise CprmInputError(f"runtime must be one of {', '.join(RUNTIMES)}, got {runtime!r}")
        is_mlp = isinstance(self.network, MLPNet)
        if runtime == "numpy" and not is_mlp:
            raise CprmInputError(f"runtime numpy runs MLPs only; model {self.name} is a {type(self.network).__name__}")
        on_cpu = next(self.network.parameters()).device.type == "cpu"
        if runtime == "auto":
            small = self.parameters <= NUMPY_MAX_PARAMETERS
            runtime = "numpy" if is_mlp and on_cpu and small and precision != "bfloat16" else "torch"
        self.runtime = runtime
        self._layers: list[tuple[NDArray[np.float32], NDArray[np.float32]]] = []
        self._inference: torch.nn.Module
        if runtime == "numpy":
            self.precision = "float32"
            assert isinstance(self.network, MLPNet)
            self._layers = [(m.weight.detach().cpu().numpy().T.copy(), m.bias.detach().cpu().numpy().copy())
                            for m in self.network.body if isinstance(m, torch.nn.Linear)]
            self._inference = self.network
            return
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

    @property
    def robot(self) -> str:
        """The robot the model's training roadmaps were built for."""
        return str((self.info.get("dataset") or {}).get("robot", self.preset.dataset.robot))

    def condition(self, world: World) -> WorldInputs:
        """The world's conditioning input y (refuses a world of the wrong kind)."""
        return world_inputs(self.spec, world)

    def predict_log(self, features: NDArray[np.float32]) -> NDArray[np.float32]:
        """The network's raw output, log(1 + criticality), without gradients."""
        if self.runtime == "numpy":
            out = np.empty(len(features), dtype=np.float32)
            for lo in range(0, len(features), PREDICT_CHUNK):
                h = features[lo : lo + PREDICT_CHUNK]
                for k, (w, b) in enumerate(self._layers):
                    h = h @ w
                    h += b
                    if k < len(self._layers) - 1:
                        np.maximum(h, 0.0, out=h)
                out[lo : lo + len(h)] = h[:, 0]
            return out
        out = np.empty(len(features), dtype=np.float32)
        net = self._inference
        first = next(net.parameters())
        rows = self.chunk_rows
        with torch.inference_mode():
            for lo in range(0, len(features), rows):
                x = torch.from_numpy(np.ascontiguousarray(features[lo : lo + rows]))
                out[lo : lo + len(x)] = net(x.to(first.device, first.dtype)).float().cpu().numpy()
        return out

    @property
    def chunk_rows(self) -> int:
        """States per torch network call: :data:`PREDICT_CHUNK`, or fewer where their
        largest layer output (measured on one zero state) would pass
        :data:`PREDICT_ACTIVATIONS` values."""
        if self._chunk_rows is None:
            net, sizes = self._inference, []
            first = next(net.parameters())
            hooks = [m.register_forward_hook(lambda _m, _i, out: sizes.append(out.numel()))
                     for m in net.modules() if not any(m.children())]
            try:
                with torch.inference_mode():
                    net(torch.zeros((1, self.spec.size), device=first.device, dtype=first.dtype))
            finally:
                for h in hooks:
                    h.remove()
            self._chunk_rows = max(1, min(PREDICT_CHUNK, PREDICT_ACTIVATIONS // max(self.spec.size, *sizes)))
        return self._chunk_rows

    @property
    def empty_value(self) -> float:
        """The network's answer for an empty patch (the zero feature vector), computed once."""
        if self._empty is None:
            self._empty = float(self.predict_log(np.zeros((1, self.spec.size), dtype=np.float32))[0])
        return self._empty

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
        (ranking on it keeps the order that clamping at 0 would tie). States whose patch
        is empty skip the network and get its one answer there (:attr:`empty_value`).
        """
        t0 = time.perf_counter()
        inputs = inputs or self.condition(world)
        empty = empty_patches(inputs, states)
        busy = np.flatnonzero(~empty)
        feats = compute_features(inputs, np.asarray(states)[busy])
        t1 = time.perf_counter()
        raw = np.empty(len(empty), dtype=np.float64)
        raw[busy] = self.predict_log(feats)
        if busy.size < len(empty):
            raw[empty] = self.empty_value
        t2 = time.perf_counter()
        if timings is not None:
            timings["features"] = t1 - t0
            timings["network"] = t2 - t1
        if log:
            return raw
        return np.maximum(np.expm1(raw), 0.0)

    def predict_headings(self, world: World, inputs: WorldInputs, positions: NDArray[np.float64],
                         headings: NDArray[np.float64], timings: dict[str, float] | None = None,
                         only: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
        """log(1 + criticality) of every pose ``(positions[p], headings[h])``, position-major
        (``float[P * H]``), for an SE(2) model; with ``only`` (``bool[P * H]``), of those
        poses alone (the others hold :attr:`empty_value`).

        A pose's features are its position's patch and offset, shared by all headings,
        then (cos θ, sin θ). With the numpy runtime the first layer's product with the
        shared part is computed once per position and the heading's part once per
        heading, and the two are summed per pose, which is the same layer (up to float
        rounding) at a fraction of its cost; the later layers then run on the poses in
        ``only`` (a field's lattice is mostly in collision for the L: about a quarter of
        its poses are free). Other runtimes ask :meth:`predict`.
        """
        pos = np.asarray(positions, dtype=np.float64)
        th = np.asarray(headings, dtype=np.float64)
        wanted = np.ones(len(pos) * len(th), dtype=bool) if only is None else np.asarray(only, dtype=bool)
        if wanted.shape != (len(pos) * len(th),):
            raise CprmInputError(f"only must hold one flag per pose ({len(pos) * len(th)}), got shape {wanted.shape}")
        raw = np.full((len(pos), len(th)), self.empty_value, dtype=np.float64)
        if self.spec.orientation != "se2" or self.runtime != "numpy":
            poses = np.column_stack([np.repeat(pos, len(th), axis=0), np.tile(th, len(pos))])[wanted]
            raw.reshape(-1)[wanted] = self.predict(world, poses, inputs=inputs, timings=timings, log=True)
            return raw.ravel()
        t0 = time.perf_counter()
        wanted = wanted.reshape(len(pos), len(th))
        at_zero = np.column_stack([pos, np.zeros(len(pos))])
        busy = np.flatnonzero(wanted.any(axis=1) & ~empty_patches(inputs, at_zero))
        shared = self.spec.size - 2  # the patch and the offset; (cos θ, sin θ) close the vector
        feats = compute_features(inputs, at_zero[busy])[:, :shared]
        t1 = time.perf_counter()
        (w0, b0), rest = self._layers[0], self._layers[1:]
        per_position = feats @ w0[:shared]
        per_heading = np.column_stack([np.cos(th), np.sin(th)]).astype(np.float32) @ w0[shared:] + b0
        step = max(PREDICT_CHUNK // max(len(th), 1), 1)
        for lo in range(0, len(busy), step):
            rows = busy[lo : lo + step]
            mask = wanted[rows]
            h = (per_position[lo : lo + step, None, :] + per_heading[None, :, :])[mask]
            for w, b in rest:
                np.maximum(h, 0.0, out=h)
                h = h @ w
                h += b
            block = raw[rows]
            block[mask] = h[:, 0]
            raw[rows] = block
        if timings is not None:
            timings["features"] = t1 - t0
            timings["network"] = time.perf_counter() - t1
        return raw.ravel()

    def predict_cells(self, world: World, inputs: WorldInputs, cells: tuple[NDArray[np.intp], ...],
                      centres: NDArray[np.float64], timings: dict[str, float] | None = None) -> NDArray[np.float64]:
        """log(1 + criticality) at the centres of grid cells ``cells`` (per-axis indices
        into the model's grid; ``centres`` their positions).

        For local features a cell centre's features are its patch alone (offset zero),
        so patches are cut straight from the grid and the network runs once per
        *distinct* patch: along a straight wall every cell at the same distance sees the
        same patch (a 2D world's 4,000 non-empty cells hold about 200 distinct ones).
        """
        if self.spec.kind != "local" or self.spec.orientation != "none":
            return self.predict(world, centres, inputs=inputs, timings=timings, log=True)
        t0 = time.perf_counter()
        patches, inverse, busy = distinct_cell_patches(inputs, cells)
        feats = np.zeros((len(patches), self.spec.size), dtype=np.float32)
        feats[:, : self.spec.patch_size] = patches
        t1 = time.perf_counter()
        raw = np.full(len(busy), self.empty_value)
        raw[busy] = self.predict_log(feats)[inverse]
        if timings is not None:
            timings["features"] = t1 - t0
            timings["network"] = time.perf_counter() - t1
        return raw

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
    try:  # fields added since the checkpoint was written take their defaults on both sides
        stored = FeatureSpec(**data["features"]) if isinstance(data["features"], dict) else None
    except TypeError:
        stored = None
    if stored != preset.features:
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


def read_model_file(name_or_path: str | Path) -> tuple[str, bytes]:
    """A model's source (for messages) and its file's bytes: a shipped name or a path."""
    path = Path(name_or_path)
    if path.suffix == ".pt" or path.exists():
        if not path.is_file():
            raise CprmInputError(f"{path}: model file not found")
        return str(path), path.read_bytes()
    entry = resources.files("cprm.models") / f"{name_or_path}.pt"
    if not entry.is_file():
        names = ", ".join(shipped_models()) or "none"
        raise CprmInputError(f"unknown model {str(name_or_path)!r}; shipped models: {names}")
    return f"shipped model {name_or_path}", entry.read_bytes()


def load_model(name_or_path: str | Path, device: str = "cpu", precision: str = "auto",
               runtime: str = "auto") -> CriticalityModel:
    """A shipped model by name, or a checkpoint file; weights are loaded without pickle."""
    source, blob = read_model_file(name_or_path)
    if not blob.startswith(b"PK\x03\x04"):  # torch.save writes a zip archive
        raise CprmInputError(f"{source}: not a cprm model checkpoint (not a PyTorch checkpoint file)")
    try:
        data = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt or foreign file
        raise CprmInputError(f"{source}: cannot read the checkpoint ({type(exc).__name__}: {_one_line(exc)})") from None
    model = _from_checkpoint(data, source)
    model.network.to(device)
    model.set_precision(precision, runtime)
    return model
