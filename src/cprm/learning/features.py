"""Network inputs y(x): the exact world vector or a local occupancy patch, in batch.

*Exact* features are the family's exact world vector (for narrow passages, the padded
gap centres) followed by the state's position. *Local* features are the occupancy
patch of ``patch`` cells per axis cut from a coarse ``grid_cells`` grid of the whole
world, with the state's cell at index ``patch // 2`` on every axis, followed by the
state's offset inside its cell (in [-0.5, 0.5) per axis). Rigid bodies append their
orientation (cos θ, sin θ for SE(2); the quaternion with qw >= 0 for SE(3)).

Cells outside the world count as **occupied**: the world's boundary blocks the robot
exactly as a wall does, so a patch at the edge looks like one next to a wall.

Patches are cut by one gather: each world's grid is padded by ``patch`` occupied cells,
and a strided window view of the padded grids (``sliding_window_view``: the patch
offsets live in its strides) is indexed with every state's world and corner cell at
once. Many worlds stack into one array, so a training batch drawn from hundreds of
worlds is one indexing call with no Python loop per sample. (The view copies the
patches directly; building an explicit table of N × patch³ flat indices was 5× slower
in 3D, where it allocates 138 MB for 10⁴ states.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from cprm.errors import CprmInputError
from cprm.learning.preset import FeatureSpec
from cprm.worlds.base import World
from cprm.worlds.box import BoxWorld


@dataclass
class WorldInputs:
    """The conditioning input of one or more worlds, ready for :func:`compute_features`."""

    spec: FeatureSpec
    #: ``float[W, d, 2]`` bounds of each world.
    bounds: NDArray[np.float64]
    #: ``uint8[W, *padded shape]`` grids padded with ``patch`` occupied cells (local features).
    padded: NDArray[np.uint8] | None = None
    #: ``float32[W, exact_size]`` exact vectors (exact features).
    exact: NDArray[np.float32] | None = None

    @property
    def n_worlds(self) -> int:
        return int(self.bounds.shape[0])


def coarse_grid(world: World, cells: int) -> NDArray[np.bool_]:
    """The world's occupancy at ``cells`` per axis, by the cell-centre rule.

    Box worlds use :meth:`BoxWorld.rasterize` (the grid the datasets store); other
    worlds test each cell centre. Cells are square only in a cubic world.
    """
    if isinstance(world, BoxWorld):
        return world.rasterize(cells).blocked
    b = world.bounds
    axes = [b[k, 0] + (b[k, 1] - b[k, 0]) * (np.arange(cells) + 0.5) / cells for k in range(world.dim)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, world.dim)
    return world.points_collide(centres).reshape((cells,) * world.dim)


def _pad(grid: NDArray[np.bool_] | NDArray[np.uint8], patch: int) -> NDArray[np.uint8]:
    return np.pad(np.asarray(grid, dtype=np.uint8), patch, mode="constant", constant_values=1)


def check_world(spec: FeatureSpec, world: World) -> None:
    """Refuse a world these features cannot describe."""
    if world.dim != spec.dim:
        raise CprmInputError(f"the model takes {spec.dim}D worlds, but the world is {world.dim}D")
    if spec.kind == "exact":
        exact = getattr(world, "exact", None)
        if exact is None:
            raise CprmInputError("the model needs the world's exact representation (an 'exact' vector), which it lacks")
        if np.size(exact) != spec.exact_size:
            raise CprmInputError(
                f"the model's exact input has {spec.exact_size} numbers, but the world's 'exact' vector has {np.size(exact)}"
            )


def world_inputs(spec: FeatureSpec, world: World) -> WorldInputs:
    """The conditioning input y of one world (Algorithm 1, line 1)."""
    check_world(spec, world)
    bounds = world.bounds[None].astype(np.float64)
    if spec.kind == "exact":
        return WorldInputs(spec, bounds, exact=np.asarray(world.exact, dtype=np.float32)[None])  # type: ignore[attr-defined]
    grid = coarse_grid(world, spec.grid_cells)
    return WorldInputs(spec, bounds, padded=_pad(grid, spec.patch)[None])


def stacked_inputs(
    spec: FeatureSpec, bounds: NDArray[np.float64], grids: NDArray[np.uint8] | None, exact: NDArray[np.float64] | None
) -> WorldInputs:
    """Inputs of many worlds from a dataset's stored grids or exact vectors."""
    if spec.kind == "exact":
        if exact is None or exact.shape[1] != spec.exact_size:
            got = None if exact is None else exact.shape[1]
            raise CprmInputError(f"the dataset's exact vectors have {got} numbers; the preset expects {spec.exact_size}")
        return WorldInputs(spec, bounds, exact=exact.astype(np.float32))
    want = (spec.grid_cells,) * spec.dim
    if grids is None or grids.shape[1:] != want:
        got = None if grids is None else grids.shape[1:]
        raise CprmInputError(f"the dataset's grids have shape {got}; the preset expects {want}")
    padded = np.stack([_pad(g, spec.patch) for g in grids])
    return WorldInputs(spec, bounds, padded=padded)


def _orientation(spec: FeatureSpec, states: NDArray[np.float64]) -> NDArray[np.float64]:
    if spec.orientation == "se2":
        th = states[:, spec.dim]
        return np.column_stack([np.cos(th), np.sin(th)])
    if spec.orientation == "se3":
        q = states[:, spec.dim : spec.dim + 4]
        return q * np.where(q[:, :1] < 0, -1.0, 1.0)
    return np.zeros((len(states), 0))


def state_width(spec: FeatureSpec) -> int:
    return spec.dim + {"none": 0, "se2": 1, "se3": 4}[spec.orientation]


def compute_features(
    inputs: WorldInputs, states: NDArray[np.float64], world_index: NDArray[np.intp] | None = None
) -> NDArray[np.float32]:
    """Features ``float32[N, spec.size]`` of ``states`` in worlds ``world_index`` (default: world 0)."""
    spec = inputs.spec
    x = np.asarray(states, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != state_width(spec):
        raise CprmInputError(f"states must be float[N, {state_width(spec)}] for this model, got shape {x.shape}")
    w = np.zeros(len(x), dtype=np.intp) if world_index is None else np.asarray(world_index, dtype=np.intp)
    lo = inputs.bounds[w, :, 0]
    hi = inputs.bounds[w, :, 1]
    pos = x[:, : spec.dim]
    orient = _orientation(spec, x)
    if spec.kind == "exact":
        assert inputs.exact is not None
        return np.hstack([inputs.exact[w], pos, orient]).astype(np.float32)
    assert inputs.padded is not None
    cells = spec.grid_cells
    u = (pos - lo) / (hi - lo) * cells
    cell = np.clip(np.floor(u).astype(np.intp), 0, cells - 1)
    offset = u - cell - 0.5
    corner = cell - spec.patch // 2 + spec.patch  # in padded-grid cells
    windows = sliding_window_view(inputs.padded, (spec.patch,) * spec.dim, axis=tuple(range(1, spec.dim + 1)))
    out = np.empty((len(x), spec.size), dtype=np.float32)
    out[:, : spec.patch_size] = windows[(w, *corner.T)].reshape(len(x), -1)
    out[:, spec.patch_size : spec.patch_size + spec.dim] = offset
    out[:, spec.patch_size + spec.dim :] = orient
    return out
