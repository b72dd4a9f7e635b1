"""Experiment presets: features, network, Critical PRM constants, data and training.

One TOML file per model lives in ``cprm/presets/`` (package data). The ``-paper`` and
``-exact`` presets hold the numbers of the paper's appendix: Γ = 10 everywhere, λ = 2 in
2D and 10 in 3D, a 10² patch of a 100² grid in 2D and a 12³ patch of a 36³ grid in 3D,
and the listed architectures; the plain ``-local`` presets are the compact defaults. A
preset is plain data: the checkpoint stores it whole, so a model carries everything
needed to rebuild its network and features.

>>> p = load_preset("narrow2d-local-paper")
>>> p.features.kind, p.features.patch, p.network.hidden, p.planner.lam, p.planner.selection
('local', 10, [2048, 1024, 512], 2.0, 'proportional')
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from cprm.errors import CprmInputError
from cprm.io import is_int, read_toml, shipped_names

ORIENTATIONS = ("none", "se2", "se3", "axis")




@dataclass
class FeatureSpec:
    """What the network sees of a state and its world."""

    #: ``"exact"``: the family's exact world vector and the state; ``"local"``: an
    #: occupancy patch around the state, its offset inside its cell and orientation.
    kind: Literal["exact", "local"] = "local"
    #: Workspace dimension (2 or 3).
    dim: int = 2
    #: Coarse grid cells per axis of the whole world (local features).
    grid_cells: int = 100
    #: Metric local features (floor plans, whose size varies): cut the patch from the
    #: world's occupancy at cells of this side (m), counted from its lower corner, in
    #: place of a ``grid_cells`` grid stretched over the world.
    cell_size: float | None = None
    #: Patch cells per axis, centred on the state's cell (local features).
    patch: int = 10
    #: Length of the exact world vector (exact features).
    exact_size: int = 6
    #: Orientation encoding appended for rigid bodies: none, se2 (cos θ, sin θ), se3
    #: (the unit quaternion with qw >= 0) or axis (an SE(3) body symmetric about its x
    #: axis and end for end, such as the rod: the six distinct entries of u uᵀ for its
    #: axis u, the same for u and -u and for any roll).
    orientation: str = "none"

    def check(self, where: str = "features") -> None:
        if self.kind not in ("exact", "local"):
            raise CprmInputError(f"{where}.kind must be 'exact' or 'local', got {self.kind!r}")
        for name in ("grid_cells", "patch", "exact_size"):
            if not is_int(getattr(self, name)):
                raise CprmInputError(f"{where}.{name} must be an integer, got {getattr(self, name)!r}")
        if self.dim not in (2, 3):
            raise CprmInputError(f"{where}.dim must be 2 or 3, got {self.dim!r}")
        if self.orientation not in ORIENTATIONS:
            raise CprmInputError(f"{where}.orientation must be one of {ORIENTATIONS}, got {self.orientation!r}")
        if self.cell_size is not None and (self.kind != "local" or isinstance(self.cell_size, bool)
                                           or not isinstance(self.cell_size, (int, float)) or not self.cell_size > 0):
            raise CprmInputError(f"{where}.cell_size must be a positive number of metres, for local features; "
                                 f"got {self.cell_size!r}")
        if self.kind == "local" and self.cell_size is None and not (1 <= self.patch <= self.grid_cells):
            raise CprmInputError(f"{where}: patch={self.patch} must lie in 1..grid_cells={self.grid_cells}")
        if self.kind == "exact" and self.exact_size < 1:
            raise CprmInputError(f"{where}.exact_size must be >= 1, got {self.exact_size}")

    @property
    def patch_size(self) -> int:
        """Number of patch cells (0 for exact features)."""
        return self.patch**self.dim if self.kind == "local" else 0

    @property
    def orientation_size(self) -> int:
        return {"none": 0, "se2": 2, "se3": 4, "axis": 6}[self.orientation]

    @property
    def vector_size(self) -> int:
        """Features after the patch: cell offset (local) or exact vector and position."""
        base = self.dim if self.kind == "local" else self.exact_size + self.dim
        return base + self.orientation_size

    @property
    def size(self) -> int:
        """Total feature length: ``patch_size + vector_size``."""
        return self.patch_size + self.vector_size


@dataclass
class NetworkConfig:
    """A network of the appendix: an MLP, or convolutions followed by an MLP."""

    #: ``"mlp"`` or ``"conv"`` (convolutions over the patch; needs local features).
    type: Literal["mlp", "conv"] = "mlp"
    #: Hidden widths of the MLP (for ``conv``: of the fully connected layers after it).
    hidden: list[int] = field(default_factory=lambda: [2048, 1024, 512])
    #: Output channels of each convolution (``conv`` only).
    channels: list[int] = field(default_factory=list)
    #: Kernel side of each convolution (one per entry of ``channels``).
    kernels: list[int] = field(default_factory=list)
    #: Max-pool side after each convolution (1 = none).
    pools: list[int] = field(default_factory=list)
    #: Widths of an orientation network (``conv`` only): when given, the orientation
    #: features pass through these layers on their own before they join the
    #: convolutions' output (the paper's SE(3) network, "256-256").
    orientation_hidden: list[int] = field(default_factory=list)
    #: Dropout after every hidden layer.
    dropout: float = 0.1

    def check(self, features: FeatureSpec, where: str = "network") -> None:
        if self.type not in ("mlp", "conv"):
            raise CprmInputError(f"{where}.type must be 'mlp' or 'conv', got {self.type!r}")
        for name in ("hidden", "channels", "kernels", "pools", "orientation_hidden"):
            if any(not is_int(v) or v < 1 for v in getattr(self, name)):
                raise CprmInputError(f"{where}.{name} must be positive integers, got {getattr(self, name)}")
        if not 0 <= self.dropout < 1:
            raise CprmInputError(f"{where}.dropout must lie in [0, 1), got {self.dropout}")
        if self.type == "conv":
            if features.kind != "local":
                raise CprmInputError(f"{where}: a conv network needs local (patch) features")
            if not self.channels or len(self.kernels) != len(self.channels):
                raise CprmInputError(f"{where}: conv needs one kernel per channel entry, got {self.channels} / {self.kernels}")
            if self.pools and len(self.pools) != len(self.channels):
                raise CprmInputError(f"{where}.pools needs one entry per convolution, got {self.pools}")
        if self.orientation_hidden and (self.type != "conv" or features.orientation_size == 0):
            raise CprmInputError(f"{where}.orientation_hidden needs a conv network over features with an orientation")


#: How Critical PRM chooses its critical states (see :mod:`cprm.planners.selection`).
SELECTIONS = ("proportional", "field")


@dataclass
class FieldConfig:
    """The ``field`` selection's constants (see :mod:`cprm.planners.selection`)."""

    #: Predict at every ``stride``-th cell centre of the model's grid on each axis.
    stride: int = 1
    #: Side, in evaluated cells, of the box average that smooths the field (odd; 1 = none).
    smooth: int = 3
    #: Peaks kept before the draw, per critical state.
    pool: float = 3.0
    #: Peaks closer than this (a fraction of the workspace's longest side) count once.
    separation: float = 0.03
    #: SE(2) only: headings evaluated at each cell centre, evenly spaced over the circle
    #: (the field is then over position × heading, periodic in heading).
    headings: int = 16
    #: Rounds of clearance refinement of the chosen states (0 = none): each round tries
    #: ``refine_candidates`` poses about each state, within half a lattice step (halved
    #: every round), and keeps the one farthest from collision.
    refine: int = 0
    refine_candidates: int = 16

    def __post_init__(self) -> None:
        for name in ("stride", "smooth", "headings", "refine_candidates"):
            value = getattr(self, name)
            if not is_int(value) or value < 1:
                raise CprmInputError(f"field.{name} must be an integer >= 1, got {value!r}", field=f"field.{name}")
        if not is_int(self.refine) or self.refine < 0:
            raise CprmInputError(f"field.refine must be an integer >= 0, got {self.refine!r}", field="field.refine")
        if self.smooth % 2 == 0:
            raise CprmInputError(f"field.smooth must be odd, got {self.smooth}", field="field.smooth")
        if isinstance(self.pool, bool) or not isinstance(self.pool, (int, float)) or not self.pool >= 1:
            raise CprmInputError(f"field.pool must be a number >= 1, got {self.pool!r}", field="field.pool")
        if isinstance(self.separation, bool) or not isinstance(self.separation, (int, float)) or not 0 <= self.separation < 1:
            raise CprmInputError(f"field.separation must lie in [0, 1), got {self.separation!r}", field="field.separation")


@dataclass
class PlannerPreset:
    """Critical PRM's constants (Algorithm 1)."""

    #: Γ: candidates per roadmap sample whose criticality is predicted.
    gamma: float = 10.0
    #: λ: λ·log n critical states are drawn.
    lam: float = 2.0
    #: Connection radius of the critical states (``None`` = all states); a planner
    #: config's own ``critical_radius`` overrides it.
    critical_radius: float | None = None
    #: PRM* radius multiplier the model was meant for (informative: the planner config's
    #: ``RoadmapConfig`` sets the roadmap's).
    gamma_multiplier: float = 1.1
    #: How critical states are chosen: ``"proportional"`` (the paper's draw from Γ·n
    #: uniform candidates) or ``"field"`` (a draw among the peaks of the smoothed
    #: prediction over the model's grid); see :mod:`cprm.planners.selection`.
    selection: str = "proportional"
    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)

    def __post_init__(self) -> None:
        if isinstance(self.field, dict):
            unknown = sorted(set(self.field) - set(FieldConfig.__dataclass_fields__))
            if unknown:
                raise CprmInputError(f"unknown key planner.field.{unknown[0]}")
            self.field = FieldConfig(**self.field)
        if self.selection not in SELECTIONS:
            raise CprmInputError(f"planner.selection must be one of {', '.join(SELECTIONS)}, got {self.selection!r}")


@dataclass
class DatasetPreset:
    """How the training labels are made (``cprm label`` arguments)."""

    #: The dataset's folder name under the data directory (presets that share one
    #: dataset name it alike; ``None`` = the family).
    name: str | None = None
    family: str = "narrow2d"
    #: Family parameters: the training distribution (ranges such as ``gap_max``).
    params: dict[str, Any] = field(default_factory=dict)
    worlds: int = 1000
    n: int = 1000
    #: Roadmaps labelled on each world (see :class:`cprm.labels.job.LabelJob`).
    roadmaps_per_world: int = 1
    roots: int | None = None
    seed: int = 0
    #: The robot whose roadmaps are labelled (:data:`cprm.robots.ROBOTS`).
    robot: str = "point"
    #: Worlds of the held-out evaluation dataset ``cprm train-default`` labels.
    held_out_worlds: int = 100
    #: Worlds per shard (a floor plan takes minutes: one each, so a stop loses little).
    shard_size: int = 50
    #: Floor plans only (see :class:`cprm.labels.job.LabelJob`): ``"policy"`` (PRM-RL
    #: roadmaps) or ``"straight"`` (the SL ablation), the policy, its trials and range.
    local_planner: str = "policy"
    policy: str = "office-ppo"
    trials: int = 20
    max_edge_length: float = 5.0

    @property
    def folder(self) -> str:
        return self.name or self.family


@dataclass
class TrainConfig:
    """Training hyperparameters."""

    epochs: int = 60
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 0.0
    #: Stop after this many epochs without a better validation loss.
    patience: int = 8
    #: Fraction of the worlds held out for validation (split by world).
    val_fraction: float = 0.1
    #: Balanced batches per epoch (``None`` = enough to see every critical state once).
    batches_per_epoch: int | None = None
    #: Show each training state through a random symmetry of the grid (axis permutations
    #: and reflections; local, position-only features): more examples for free.
    augment: bool = False
    seed: int = 0

    def check(self, where: str = "training") -> None:
        for name in ("epochs", "batch_size", "patience"):
            if not is_int(getattr(self, name)) or getattr(self, name) < 1:
                raise CprmInputError(f"{where}.{name} must be an integer >= 1, got {getattr(self, name)!r}")
        if self.batch_size % 2:
            raise CprmInputError(f"{where}.batch_size must be even (half critical, half not), got {self.batch_size}")
        if not self.lr > 0:
            raise CprmInputError(f"{where}.lr must be positive, got {self.lr}")
        if not 0 < self.val_fraction < 1:
            raise CprmInputError(f"{where}.val_fraction must lie in (0, 1), got {self.val_fraction}")
        if self.batches_per_epoch is not None and self.batches_per_epoch < 1:
            raise CprmInputError(f"{where}.batches_per_epoch must be >= 1, got {self.batches_per_epoch}")


@dataclass
class Preset:
    """One paper experiment's settings."""

    name: str
    family: str
    features: FeatureSpec = field(default_factory=FeatureSpec)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    planner: PlannerPreset = field(default_factory=PlannerPreset)
    dataset: DatasetPreset = field(default_factory=DatasetPreset)
    training: TrainConfig = field(default_factory=TrainConfig)

    def check(self) -> None:
        self.features.check()
        self.network.check(self.features)
        self.training.check()
        if not self.planner.gamma >= 1:
            raise CprmInputError(f"planner.gamma (Γ) must be >= 1, got {self.planner.gamma}")
        if not self.planner.lam > 0:
            raise CprmInputError(f"planner.lam (λ) must be positive, got {self.planner.lam}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "preset") -> Preset:
        """Build and check a preset, naming the file and key of any bad entry."""
        sections = {"features": FeatureSpec, "network": NetworkConfig, "planner": PlannerPreset,
                    "dataset": DatasetPreset, "training": TrainConfig}
        top = {"name", "family", *sections}
        unknown = sorted(set(data) - top)
        if unknown:
            raise CprmInputError(f"{source}: unknown key {unknown[0]!r} (expected {sorted(top)})")
        for key in ("name", "family"):
            if not isinstance(data.get(key), str):
                raise CprmInputError(f"{source}: {key!r} must be a string")
        parts: dict[str, Any] = {}
        for key, kind in sections.items():
            raw = data.get(key, {})
            if not isinstance(raw, dict):
                raise CprmInputError(f"{source}: [{key}] must be a table")
            names = {f.name for f in dataclasses.fields(kind)}
            bad = sorted(set(raw) - names)
            if bad:
                raise CprmInputError(f"{source}: unknown key {key}.{bad[0]} (expected one of {sorted(names)})")
            parts[key] = kind(**raw)
        try:
            preset = cls(name=data["name"], family=data["family"], **parts)
            preset.check()
        except CprmInputError as exc:
            raise CprmInputError(f"{source}: {exc}") from None
        except TypeError as exc:  # e.g. a list where a number belongs
            raise CprmInputError(f"{source}: {exc}") from None
        return preset




def preset_names() -> list[str]:
    """Names of the presets shipped with cprm."""
    return shipped_names("cprm.presets")




def load_preset(name_or_path: str | Path) -> Preset:
    """A shipped preset by name (``narrow2d-local``), or a TOML file by path."""
    data, source = read_toml(name_or_path, "cprm.presets", "preset")
    return Preset.from_dict(data, source)
