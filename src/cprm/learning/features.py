"""Network inputs y(x): the exact world vector or a local occupancy patch, in batch.

*Exact* features are the family's exact world vector (for narrow passages, the padded
gap centres) followed by the state's position. *Local* features are the occupancy
patch of ``patch`` cells per axis cut from a coarse ``grid_cells`` grid of the whole
world, with the state's cell at index ``patch // 2`` on every axis, followed by the
state's offset inside its cell (in [-0.5, 0.5) per axis). Rigid bodies append their
orientation (cos θ, sin θ for SE(2); the quaternion with qw >= 0 for SE(3); for
the rod the outer product of its axis with itself, :func:`axis_features`).

*Metric* local features (``cell_size`` set: floor plans, whose sizes differ) cut the
patch from the world's own occupancy at cells of ``cell_size`` metres counted from its
lower corner, so a patch always covers ``patch * cell_size`` metres; many floors stack
by padding the smaller grids with occupied cells.

Cells outside the world count as **occupied**: the world's boundary blocks the robot
exactly as a wall does, so a patch at the edge looks like one next to a wall.

A patch with no occupied cell is described by the **zero vector** (offset and
orientation zeroed too): far from every obstacle nothing distinguishes one state from
another, so the network's answer there is one constant, which prediction computes once
instead of per state (``WorldInputs.counts`` tells the empty patches apart in one
lookup).

Patches are cut by one gather: each world's grid is padded by ``patch`` occupied cells,
and a strided window view of the padded grids (``sliding_window_view``: the patch
offsets live in its strides) is indexed with every state's world and corner cell at
once. Many worlds stack into one array, so a training batch drawn from hundreds of
worlds is one indexing call with no Python loop per sample. (The view copies the
patches directly; building an explicit table of N × patch³ flat indices was 5× slower
in 3D, where it allocates 138 MB for 10⁴ states.)
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from cprm.errors import CprmInputError
from cprm.learning.preset import FeatureSpec
from cprm.spaces import quaternion_matrices
from cprm.worlds.base import World
from cprm.worlds.box import BoxWorld
from cprm.worlds.walls import WallWorld


@dataclass
class WorldInputs:
    """The conditioning input of one or more worlds, ready for :func:`compute_features`."""

    spec: FeatureSpec
    #: ``float[W, d, 2]`` bounds of each world.
    bounds: NDArray[np.float64]
    #: ``uint8[W, *padded shape]`` grids padded with ``patch`` occupied cells (local features).
    padded: NDArray[np.uint8] | None = None
    #: ``int32[W, ...]`` occupied cells of the patch at each padded-grid corner (local).
    counts: NDArray[np.int32] | None = None
    #: ``float32[W, exact_size]`` exact vectors (exact features).
    exact: NDArray[np.float32] | None = None
    #: ``float[W, d]`` cell side and ``int[W, d]`` grid cells per axis of each world
    #: (local features; default: ``grid_cells`` cells stretched over the bounds).
    cell: NDArray[np.float64] | None = None
    cells: NDArray[np.intp] | None = None

    def __post_init__(self) -> None:
        if self.spec.kind == "local" and self.cell is None:
            self.cell = (self.bounds[:, :, 1] - self.bounds[:, :, 0]) / self.spec.grid_cells
            self.cells = np.full(self.cell.shape, self.spec.grid_cells, dtype=np.intp)

    @property
    def n_worlds(self) -> int:
        return int(self.bounds.shape[0])


def coarse_grid(world: World, cells: int) -> NDArray[np.bool_]:
    """The world's occupancy at ``cells`` per axis, by the cell-centre rule.

    Box and wall worlds use their ``occupancy`` (the grid the datasets store); other
    worlds test each cell centre. Cells are square only in a cubic world.
    """
    if isinstance(world, (BoxWorld, WallWorld)):
        return world.occupancy(cells)
    b = world.bounds
    return _centre_occupancy(world, [b[k, 0] + (b[k, 1] - b[k, 0]) * (np.arange(cells) + 0.5) / cells
                                     for k in range(world.dim)])


def _centre_occupancy(world: World, axes: list[NDArray[np.float64]]) -> NDArray[np.bool_]:
    """Whether each point of the grid of cell centres ``axes`` (one array per axis) collides."""
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, world.dim)
    return world.points_collide(centres).reshape([len(a) for a in axes])


def metric_grid(world: World, cell_size: float) -> NDArray[np.bool_]:
    """The world's occupancy at cells of ``cell_size`` from its lower corner.

    A floor whose resolution divides ``cell_size`` (from its own origin) is pooled: a
    cell is occupied when any floor cell in it is, so a thin partition or a small object
    survives the coarser grid. Otherwise each cell takes the occupancy of its centre.
    """
    from cprm.worlds.grid import GridWorld

    b = world.bounds
    if isinstance(world, GridWorld) and np.allclose(world.origin, b[:, 0]):
        ratio = cell_size / world.resolution
        m = int(round(ratio))
        if m >= 1 and math.isclose(ratio, m, rel_tol=1e-9):
            blocked = np.asarray(world.blocked, dtype=bool)
            if m == 1:
                return blocked
            shape = [-(-n // m) for n in blocked.shape]
            padded = np.ones([k * m for k in shape], dtype=bool)  # beyond the floor: occupied
            padded[tuple(slice(0, n) for n in blocked.shape)] = blocked
            blocks = padded.reshape([v for k in shape for v in (k, m)])
            return np.asarray(blocks.any(axis=tuple(range(1, 2 * len(shape), 2))))
    shape = [max(1, int(math.ceil((b[k, 1] - b[k, 0]) / cell_size - 1e-9))) for k in range(world.dim)]
    return _centre_occupancy(world, [b[k, 0] + cell_size * (np.arange(shape[k]) + 0.5) for k in range(world.dim)])


def metric_inputs(spec: FeatureSpec, worlds: list[World]) -> WorldInputs:
    """Metric inputs of one or more worlds, the smaller grids padded with occupied cells."""
    assert spec.cell_size is not None
    grids = [metric_grid(w, spec.cell_size) for w in worlds]
    shape = np.max([g.shape for g in grids], axis=0)
    canvas = np.ones((len(grids), *shape), dtype=np.uint8)
    for k, g in enumerate(grids):
        canvas[k][tuple(slice(0, n) for n in g.shape)] = g
    bounds = np.stack([w.bounds for w in worlds]).astype(np.float64)
    padded = np.stack([_pad(g, spec.patch) for g in canvas])
    return WorldInputs(spec, bounds, padded=padded, counts=_window_counts(padded, spec.patch),
                       cell=np.full((len(worlds), spec.dim), float(spec.cell_size)),
                       cells=np.array([g.shape for g in grids], dtype=np.intp))


def _pad(grid: NDArray[np.bool_] | NDArray[np.uint8], patch: int) -> NDArray[np.uint8]:
    return np.pad(np.asarray(grid, dtype=np.uint8), patch, mode="constant", constant_values=1)


def _window_counts(padded: NDArray[np.uint8], patch: int) -> NDArray[np.int32]:
    """Occupied cells in every ``patch``-wide window of stacked padded grids: a running
    sum along each axis in turn (O(cells) per axis, whatever the patch size)."""
    counts = padded.astype(np.int32)
    for axis in range(1, padded.ndim):
        shape = list(counts.shape)
        shape[axis] += 1
        c = np.zeros(shape, dtype=np.int32)
        inner = [slice(None)] * counts.ndim
        inner[axis] = slice(1, None)
        np.cumsum(counts, axis=axis, out=c[tuple(inner)])
        hi, lo = [slice(None)] * counts.ndim, [slice(None)] * counts.ndim
        hi[axis], lo[axis] = slice(patch, None), slice(None, -patch)
        counts = c[tuple(hi)] - c[tuple(lo)]
    return counts


def _local_inputs(spec: FeatureSpec, bounds: NDArray[np.float64], padded: NDArray[np.uint8]) -> WorldInputs:
    return WorldInputs(spec, bounds, padded=padded, counts=_window_counts(padded, spec.patch))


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
    if spec.cell_size is not None:
        return metric_inputs(spec, [world])
    if spec.kind == "exact":
        return WorldInputs(spec, bounds, exact=np.asarray(world.exact, dtype=np.float32)[None])  # type: ignore[attr-defined]
    grid = coarse_grid(world, spec.grid_cells)
    return _local_inputs(spec, bounds, _pad(grid, spec.patch)[None])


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
    return _local_inputs(spec, bounds, padded)


def _orientation(spec: FeatureSpec, states: NDArray[np.float64]) -> NDArray[np.float64]:
    if spec.orientation == "se2":
        th = states[:, spec.dim]
        return np.column_stack([np.cos(th), np.sin(th)])
    if spec.orientation == "se3":
        q = states[:, spec.dim : spec.dim + 4]
        return q * np.where(q[:, :1] < 0, -1.0, 1.0)
    if spec.orientation == "axis":
        return axis_features(states[:, spec.dim : spec.dim + 4])
    return np.zeros((len(states), 0))


def axis_features(quaternions: NDArray[np.float64]) -> NDArray[np.float64]:
    """``u uᵀ`` of the body x axis ``u`` each unit quaternion turns to, as its six
    distinct entries (off-diagonal ones scaled by √2 so the map keeps distances): a
    continuous description in which the rod's two ends, and its roll, do not show.
    (A sign rule such as ``u_z >= 0`` would jump where ``u_z`` crosses zero.)"""
    u = quaternion_matrices(quaternions)[:, :, 0]
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r2 = math.sqrt(2.0)
    return np.column_stack([u[:, 0] ** 2, u[:, 1] ** 2, u[:, 2] ** 2,
                            r2 * u[:, 0] * u[:, 1], r2 * u[:, 0] * u[:, 2], r2 * u[:, 1] * u[:, 2]])


def state_width(spec: FeatureSpec) -> int:
    return spec.dim + {"none": 0, "se2": 1, "se3": 4, "axis": 4}[spec.orientation]


def _check_states(spec: FeatureSpec, states: NDArray[np.float64]) -> NDArray[np.float64]:
    x = np.asarray(states, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != state_width(spec):
        raise CprmInputError(f"states must be float[N, {state_width(spec)}] for this model, got shape {x.shape}")
    return x


def _corners(inputs: WorldInputs, pos: NDArray[np.float64], w: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """Each state's patch corner (in padded-grid cells) and its offset inside its cell."""
    spec = inputs.spec
    assert inputs.cell is not None and inputs.cells is not None
    u = (pos - inputs.bounds[w, :, 0]) / inputs.cell[w]
    cell = np.clip(np.floor(u).astype(np.intp), 0, inputs.cells[w] - 1)
    return cell - spec.patch // 2 + spec.patch, u - cell - 0.5


def empty_patches(inputs: WorldInputs, states: NDArray[np.float64],
                  world_index: NDArray[np.intp] | None = None) -> NDArray[np.bool_]:
    """``True`` where a state's patch holds no occupied cell (never, for exact features)."""
    spec = inputs.spec
    x = _check_states(spec, states)
    if spec.kind == "exact":
        return np.zeros(len(x), dtype=bool)
    assert inputs.counts is not None
    w = np.zeros(len(x), dtype=np.intp) if world_index is None else np.asarray(world_index, dtype=np.intp)
    corner, _ = _corners(inputs, x[:, : spec.dim], w)
    return inputs.counts[(w, *corner.T)] == 0


@functools.lru_cache(maxsize=32)
def _hash_powers(length: int, salt: int, axis: int) -> tuple[NDArray[np.uint64], NDArray[np.uint64]]:
    """Powers B^k and B^-k (mod 2^64, k = 0..length) of a fixed random odd base B."""
    base = int(np.random.default_rng([0x5EED, salt, axis]).integers(0, 2**63)) * 2 + 1
    inv = pow(base, -1, 1 << 64)
    up = [pow(base, k, 1 << 64) for k in range(length + 1)]
    down = [pow(inv, k, 1 << 64) for k in range(length + 1)]
    return np.array(up, dtype=np.uint64), np.array(down, dtype=np.uint64)


def _window_hashes(grid: NDArray[np.uint8], patch: int, salt: int) -> NDArray[np.uint64]:
    """A 64-bit hash of every ``patch``-wide window of ``grid``, indexed by the window's
    first cell: along each axis in turn, a polynomial rolling hash in a random odd base
    (wrapping uint64 arithmetic, where odd numbers are invertible), from one prefix sum
    per axis: window(y) = (S[y + patch] - S[y]) · B^-y with S[k] = sum_{j<k} h[j] B^j.
    ``salt`` picks the bases."""
    h = grid.astype(np.uint64)
    for axis in range(grid.ndim):
        length = h.shape[axis]
        up, down = _hash_powers(length, salt, axis)
        shape = [1] * h.ndim
        shape[axis] = length
        prefix = np.zeros(h.shape[:axis] + (length + 1,) + h.shape[axis + 1 :], dtype=np.uint64)
        inner = [slice(None)] * h.ndim
        inner[axis] = slice(1, None)
        np.cumsum(h * up[:length].reshape(shape), axis=axis, out=prefix[tuple(inner)])
        n = length - patch + 1
        hi, lo = list(inner), list(inner)
        hi[axis], lo[axis] = slice(patch, patch + n), slice(0, n)
        shape[axis] = n
        h = (prefix[tuple(hi)] - prefix[tuple(lo)]) * down[:n].reshape(shape)
    return h


def distinct_cell_patches(inputs: WorldInputs, cells: tuple[NDArray[np.intp], ...]
                          ) -> tuple[NDArray[np.uint8], NDArray[np.intp], NDArray[np.bool_]]:
    """The patches cut at the grid cells ``cells`` (per-axis index arrays, first world),
    once per distinct patch: ``patches`` (the distinct non-empty ones, flattened),
    ``inverse`` (each non-empty cell's row in ``patches``) and ``busy`` (which cells are
    non-empty).

    Patches are told apart by a hash of their window (:func:`_window_hashes`) and checked
    by a second, independent one; should the two ever disagree, the patches themselves
    are compared. Only the distinct patches are copied out.
    """
    spec = inputs.spec
    assert inputs.padded is not None and inputs.counts is not None
    grid = inputs.padded[0]
    at = tuple(c - spec.patch // 2 + spec.patch for c in cells)
    busy = inputs.counts[0][at] > 0
    picked = tuple(a[busy] for a in at)
    windows = sliding_window_view(grid, (spec.patch,) * spec.dim)
    key = _window_hashes(grid, spec.patch, 0)[picked]
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    check = _window_hashes(grid, spec.patch, 1)[picked]
    if not np.array_equal(check[first][inverse], check):
        rows = windows[picked].reshape(len(key), -1)
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    patches = windows[tuple(a[first] for a in picked)].reshape(len(first), -1)
    return patches, inverse.reshape(-1).astype(np.intp), busy


def compute_features(
    inputs: WorldInputs, states: NDArray[np.float64], world_index: NDArray[np.intp] | None = None
) -> NDArray[np.float32]:
    """Features ``float32[N, spec.size]`` of ``states`` in worlds ``world_index`` (default: world 0)."""
    spec = inputs.spec
    x = _check_states(spec, states)
    w = np.zeros(len(x), dtype=np.intp) if world_index is None else np.asarray(world_index, dtype=np.intp)
    pos = x[:, : spec.dim]
    orient = _orientation(spec, x)
    if spec.kind == "exact":
        assert inputs.exact is not None
        return np.hstack([inputs.exact[w], pos, orient]).astype(np.float32)
    assert inputs.padded is not None and inputs.counts is not None
    corner, offset = _corners(inputs, pos, w)
    out = np.empty((len(x), spec.size), dtype=np.float32)
    at = (w, *corner.T)
    if inputs.n_worlds == 1:  # one world's view, without the world axis, indexes twice as fast
        windows = sliding_window_view(inputs.padded[0], (spec.patch,) * spec.dim)
        out[:, : spec.patch_size] = windows[tuple(corner.T)].reshape(len(x), -1)
    else:
        windows = sliding_window_view(inputs.padded, (spec.patch,) * spec.dim, axis=tuple(range(1, spec.dim + 1)))
        out[:, : spec.patch_size] = windows[at].reshape(len(x), -1)
    out[:, spec.patch_size : spec.patch_size + spec.dim] = offset
    out[:, spec.patch_size + spec.dim :] = orient
    out[inputs.counts[at] == 0] = 0.0  # an empty patch is the zero vector (module docstring)
    return out


def symmetric_features(inputs: WorldInputs, states: NDArray[np.float64], world_index: NDArray[np.intp],
                       rng: np.random.Generator) -> NDArray[np.float32]:
    """Local features of ``states`` as seen through a random symmetry of the grid each:
    a permutation of the axes and a reflection of each (8 in 2D, 48 in 3D).

    Criticality is invariant under isometries of the world, and a local patch with the
    state's offset is mapped exactly by a grid symmetry, so these are valid extra
    training examples (data augmentation). A reflection moves an even-sided patch's
    centre cell by one, so patches are cut one cell wider on each side and cropped after
    the reflection. Position-only models.
    """
    spec = inputs.spec
    if spec.kind != "local" or spec.orientation != "none":
        raise CprmInputError("training.augment needs local features of a position-only model")
    assert inputs.padded is not None
    x = _check_states(spec, states)
    w = np.asarray(world_index, dtype=np.intp)
    d, p = spec.dim, spec.patch
    corner, offset = _corners(inputs, x[:, :d], w)
    windows = sliding_window_view(inputs.padded, (p + 2,) * d, axis=tuple(range(1, d + 1)))
    big = windows[(w, *(corner - 1).T)]  # [N, p+2, ...], the state's cell at 1 + p // 2
    flips = rng.random((len(x), d)) < 0.5
    perms = np.argsort(rng.random((len(x), d)), axis=1)
    out = np.empty((len(x), spec.size), dtype=np.float32)
    patches = np.empty((len(x),) + (p,) * d, dtype=np.uint8)
    keys = flips.astype(np.intp) @ (1 << np.arange(d)) * 10 + perms @ (d ** np.arange(d))
    for key in np.unique(keys):
        rows = np.flatnonzero(keys == key)
        flip, perm = flips[rows[0]], perms[rows[0]]
        g = big[rows]
        start = []
        for a in range(d):
            if flip[a]:
                g = np.flip(g, axis=1 + a)
                start.append(p - 2 * (p // 2))  # where the reflected centre cell lands, minus p // 2
            else:
                start.append(1)
        g = g[(slice(None), *(slice(s, s + p) for s in start))]
        patches[rows] = np.transpose(g, (0, *(1 + perm)))
        o = np.where(flip, -offset[rows], offset[rows])
        offset[rows] = o[:, perm]
    out[:, : spec.patch_size] = patches.reshape(len(x), -1)
    out[:, spec.patch_size :] = offset
    out[patches.reshape(len(x), -1).sum(axis=1) == 0] = 0.0
    return out
