"""Bench presets: one TOML per benchmark (``cprm/presets/bench/*.toml``) naming the
world family, the models, the number of problems and each method's sweep."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from cprm.errors import CprmInputError
from cprm.io import is_int, read_toml
from cprm.planners.registry import ROADMAP_METHODS, config_class
from cprm.robots import ROBOTS


@dataclass
class BenchPreset:
    """One benchmark's problems, models and sweeps."""

    name: str
    family: str
    problems: int = 50
    params: dict[str, Any] = field(default_factory=dict)
    #: Learned method -> shipped model name or checkpoint path.
    models: dict[str, str] = field(default_factory=dict)
    #: Method -> ascending sweep of sample budgets n.
    sweeps: dict[str, list[int]] = field(default_factory=dict)
    #: Method -> fields of its config (e.g. Hybrid PRM's ``sigma``, a ``query_connection``),
    #: chosen by the recorded sweeps of ``benchmarks/bench_baselines.py``.
    configs: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: OMPL's time budgets in seconds (ascending).
    ompl_budgets: list[float] = field(default_factory=lambda: [0.1, 1.0])
    stop_at: float = 1.0
    #: The robot (:data:`cprm.robots.ROBOTS`); ``l-shape`` plans in SE(2), ``rod`` in SE(3).
    robot: str = "point"

    def __post_init__(self) -> None:
        if not is_int(self.problems) or self.problems < 1:
            raise CprmInputError(f"problems must be an integer >= 1, got {self.problems!r}")
        if not isinstance(self.stop_at, (int, float)) or not 0 < self.stop_at <= 1:
            raise CprmInputError(f"stop_at must lie in (0, 1], got {self.stop_at!r}")
        bad = sorted(set(self.sweeps) - set(ROADMAP_METHODS))
        if bad:
            raise CprmInputError(f"unknown method {bad[0]!r} in [sweeps] (known: {', '.join(ROADMAP_METHODS)})")
        for method, values in self.sweeps.items():
            if not values or any(not is_int(v) or v < 2 for v in values) or sorted(values) != values:
                raise CprmInputError(f"sweeps.{method} must be ascending integers >= 2, got {values}")
        bad = sorted(set(self.configs) - set(ROADMAP_METHODS))
        if bad:
            raise CprmInputError(f"unknown method {bad[0]!r} in [configs] (known: {', '.join(ROADMAP_METHODS)})")
        for method, fields in self.configs.items():
            if not isinstance(fields, dict):
                raise CprmInputError(f"[configs.{method}] must be a table of config fields")
            try:
                config_class(method)(**fields)
            except (TypeError, CprmInputError) as exc:
                raise CprmInputError(f"[configs.{method}]: {exc}") from None
        if self.robot not in ROBOTS:
            raise CprmInputError(f"robot must be one of {', '.join(ROBOTS)}, got {self.robot!r}")
        b = self.ompl_budgets
        if not b or any(not isinstance(v, (int, float)) or not v > 0 for v in b) or sorted(b) != b:
            raise CprmInputError(f"ompl_budgets must be ascending positive seconds, got {b}")


def load_bench_preset(name_or_path: str) -> BenchPreset:
    """A shipped bench preset by name (``narrow2d``), or a TOML file."""
    data, source = read_toml(name_or_path, "cprm.presets.bench", "bench preset")
    names = {f.name for f in dataclasses.fields(BenchPreset)}
    bad = sorted(set(data) - names)
    if bad:
        raise CprmInputError(f"{source}: unknown key {bad[0]!r} (expected one of {sorted(names)})")
    try:
        return BenchPreset(**data)
    except (TypeError, CprmInputError) as exc:
        raise CprmInputError(f"{source}: {exc}") from None
