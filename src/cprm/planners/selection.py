"""Choosing Critical PRM's critical states from a criticality model.

``proportional`` (the paper's Algorithm 1)
    Γ·n uniform free candidates; k of them drawn without replacement with probability
    proportional to the predicted criticality.
``field``
    The model is asked once about the whole world: at the centre of every
    ``stride``-th cell of its coarse grid (free cells; an empty patch costs nothing,
    see :mod:`cprm.learning.features`). The field is smoothed by a box average over
    ``smooth`` cells per axis (obstacle cells count zero), its local maxima at least
    ``separation`` apart are found, and k of the ``pool`` × k best are drawn, without
    replacement, with probability proportional to their smoothed criticality.

    Why: the prediction peaks on a passage's axis, at its ends, and a proportional
    draw from uniform candidates rarely finds those thin peaks (a candidate must land
    in them) and piles its draws onto one passage. The peaks of the raw field sit just
    inside a slot, where a globally linked state sees out of it only through a cone;
    averaging over neighbouring cells moves them to the mouths, where a state sees
    its whole side and its partner at the other mouth (the hand-placed oracle shows
    that such pairs bridge a passage). Separation makes a peak count once; the draw
    keeps the paper's rule among the peaks.

    In SE(2) the field is over position × ``headings`` evenly spaced headings, periodic
    in heading and smoothed over positions only: a state at a passage helps only with
    a heading that lines the robot up with the gap, and a uniform candidate rarely
    has both. Separation stays in position, so a peak takes its best heading.

    With ``refine`` rounds, each drawn state then moves within half a lattice step to
    the freest pose nearby (:func:`refine_by_clearance`): a lattice pose is too coarse
    to cross an SE(2) passage.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.learning.preset import FieldConfig
from cprm.samplers import UniformSampler
from cprm.spaces import SE2Space

if TYPE_CHECKING:
    from cprm.learning.features import WorldInputs
    from cprm.learning.model import CriticalityModel

FloatArray = NDArray[np.float64]
#: Clearance counts up to this many lattice steps in refinement (farther than that
#: from every wall, a pose is in no passage).
REFINE_CAP_STEPS = 2.0
#: Spacing, as a fraction of the asked one, below which :func:`draw_separated`'s last
#: pass fills up without any.
MIN_SEPARATION = 1 / 16
#: Field cells per axis for exact-input models, which have no grid of their own.
DEFAULT_FIELD_CELLS = {2: 100, 3: 36}


def draw_proportional(weights: NDArray[np.float64], k: int, rng: np.random.Generator) -> NDArray[np.intp]:
    """k distinct indices drawn with probability proportional to ``weights`` (>= 0).

    Sequential sampling without replacement, drawn at once by Efraimidis and Spirakis'
    keys (the k smallest of E_i / w_i, E_i exponential: the same distribution as k
    successive proportional draws, without numpy ``choice``'s per-call cost). States
    predicted at exactly 0 keep a vanishing weight so that k draws always exist.
    """
    w = np.asarray(weights, dtype=np.float64)
    _check_count(k, len(w))
    if k == 0:
        return np.zeros(0, dtype=np.intp)
    keys = _draw_keys(w, rng)
    return np.sort(np.argpartition(keys, k - 1)[:k]) if k < len(w) else np.arange(len(w))


def _check_count(k: int, candidates: int) -> None:
    """Both draws need k distinct candidates (the spaced one would otherwise never end)."""
    if k > candidates:
        raise CprmInputError(f"cannot draw {k} critical states from {candidates} candidates")


def _draw_keys(w: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.float64]:
    """Efraimidis and Spirakis' keys E_i / w_i: drawing in increasing key order is drawing
    in proportion to ``w`` without replacement. States predicted at exactly 0 keep a
    vanishing weight, so that every state has a finite key."""
    floor = 1e-12 * max(float(w.max(initial=0.0)), 1.0)
    return rng.standard_exponential(len(w)) / (np.maximum(w, 0.0) + floor)


def draw_separated(weights: NDArray[np.float64], positions: NDArray[np.float64], k: int, separation: float,
                   rng: np.random.Generator) -> NDArray[np.intp]:
    """k distinct indices drawn in :func:`draw_proportional`'s key order, each kept only if it
    lies at least ``separation`` from those kept before it (Poisson-disc thinning of the
    proportional draw). If fewer than k survive, further passes over the same draw order
    fill up at half the spacing each, the last at none; only that last pass takes states
    predicted at 0 (a far state of no criticality is no better than a close one).

    Why: criticality peaks over a whole corridor or door, not at one point, and
    proportional draws from Γ·n candidates land many states on the same peak. Globally
    linked states that close see the same nodes, so each extra one adds edge tests and
    little reach. On the held-out bench floor at n = 200, plain draws hold twice the
    pairs within the policy's 5 m that as many uniform states do, and draws 1.5 m apart
    1.2 times (``benchmarks/bench_critical_spacing.py``).
    """
    w = np.asarray(weights, dtype=np.float64)
    _check_count(k, len(w))
    if k == 0 or separation <= 0:
        return draw_proportional(w, k, rng)
    order = np.argsort(_draw_keys(w, rng), kind="stable")
    tree = cKDTree(positions)
    predicted = w > 0
    kept = np.zeros(len(w), dtype=bool)
    keep: list[int] = []
    radius = separation
    while len(keep) < k:  # each pass over the draw order halves the spacing of the one before
        near = tree.query_ball_point(positions, radius) if radius >= MIN_SEPARATION * separation else None
        blocked = kept.copy()
        if near is not None:  # a spaced pass draws only states predicted critical at all
            blocked |= ~predicted
            for i in keep:
                blocked[near[i]] = True
        for i in order[~blocked[order]].tolist():
            if blocked[i]:
                continue
            keep.append(i)
            kept[i] = blocked[i] = True
            if len(keep) == k:
                break
            if near is not None:
                blocked[near[i]] = True
        radius /= 2
    return np.sort(np.asarray(keep, dtype=np.intp))


@dataclass
class Selection:
    """The chosen critical states, their predicted criticality and what choosing cost."""

    states: FloatArray
    scores: FloatArray
    #: States predicted (candidates, lattice and proposals).
    predicted: int
    #: Candidate draws (``proportional``) and their acceptance, for the free volume.
    attempts: int
    accepted: int
    timings: dict[str, float]


def _predict(model: CriticalityModel, checker: CollisionChecker, inputs: WorldInputs, states: FloatArray,
             timings: dict[str, float], log: bool) -> FloatArray:
    """The model's answer for ``states``, its wall time added to ``timings["predict"]``
    (and the model's own split into ``features`` and ``network``)."""
    t: dict[str, float] = {}
    t0 = time.perf_counter()
    out = model.predict(checker.world, states, inputs=inputs, timings=t, log=log)
    timings["predict"] += time.perf_counter() - t0
    timings["features"] += t.get("features", 0.0)
    timings["network"] += t.get("network", 0.0)
    return out


def select_proportional(model: CriticalityModel, checker: CollisionChecker, inputs: WorldInputs, k: int,
                        n_candidates: int, rng: np.random.Generator) -> Selection:
    """Algorithm 1, lines 2-3."""
    timings = {"predict": 0.0, "features": 0.0, "network": 0.0}
    batch = UniformSampler(checker).sample(n_candidates, rng)
    scores = _predict(model, checker, inputs, batch.states, timings, log=False)
    chosen = draw_proportional(scores, k, rng)
    return Selection(batch.states[chosen], scores[chosen], len(batch.states), batch.attempts, batch.accepted, timings)


def _separated(states: FloatArray, order: NDArray[np.intp], radius: float, limit: int, space: Any) -> list[int]:
    """Greedy non-maximum suppression: in ``order``, keep states whose positions are no
    closer than ``radius`` to one already kept, until ``limit``."""
    m = len(states)
    pos = space.position(states)
    gap = pos[:, None, :] - pos[None, :, :]
    near = np.einsum("ijk,ijk->ij", gap, gap) <= radius * radius
    taken = np.zeros(m, dtype=bool)
    keep: list[int] = []
    for i in order.tolist():
        if not taken[i]:
            keep.append(i)
            taken |= near[i]
            if len(keep) == limit:
                break
    return keep


def cell_centres(checker: CollisionChecker, cells: int,
                  stride: int) -> tuple[FloatArray, tuple[NDArray[np.intp], ...], tuple[int, ...]]:
    """Every ``stride``-th cell of a ``cells``-per-axis grid over the workspace: their
    centres, their per-axis indices, and the shape of the strided grid (computed once
    per workspace and grid; the arrays are read-only)."""
    return _cell_centres(tuple(map(float, checker.space.bounds.ravel())), cells, stride)


@functools.lru_cache(maxsize=32)
def _cell_centres(bounds: tuple[float, ...], cells: int,
                  stride: int) -> tuple[FloatArray, tuple[NDArray[np.intp], ...], tuple[int, ...]]:
    b = np.asarray(bounds).reshape(-1, 2)
    lo, hi = b[:, 0], b[:, 1]
    index = np.arange(stride // 2, cells, stride)
    ij = np.meshgrid(*[index] * len(lo), indexing="ij")
    shape = ij[0].shape
    flat = tuple(a.ravel() for a in ij)
    centres = np.column_stack([lo[k] + (hi[k] - lo[k]) * (flat[k] + 0.5) / cells for k in range(len(lo))])
    for a in (centres, *flat):
        a.flags.writeable = False
    return centres, flat, shape


def _lattice(centres: FloatArray, shape: tuple[int, ...], headings: int | None) -> tuple[FloatArray, tuple[int, ...]]:
    """The field's states: the cell centres themselves (``headings=None``, a
    position-only space); in SE(2), every centre at ``headings`` evenly spaced headings
    (position-major), with the field's shape gaining a periodic heading axis."""
    if headings is None:
        return np.asarray(centres), shape
    theta = -np.pi + (np.arange(headings) + 0.5) * (2 * np.pi / headings)
    states = np.column_stack([np.repeat(centres, headings, axis=0), np.tile(theta, len(centres))])
    return states, (*shape, headings)


def select_field(model: CriticalityModel, checker: CollisionChecker, inputs: WorldInputs, k: int,
                 config: FieldConfig, rng: np.random.Generator) -> Selection:
    """The ``field`` selection (module docstring)."""
    timings = {"predict": 0.0, "features": 0.0, "network": 0.0}
    space = checker.space
    se2 = isinstance(space, SE2Space)
    if space.dim != space.workspace_dim and not se2:
        raise CprmInputError(f"selection field needs a position-only or SE(2) model and space, not {space.name}; "
                             "use selection proportional", field="selection")
    if k == 0:
        return Selection(np.zeros((0, space.dim)), np.zeros(0), 0, 0, 0, timings)
    spec = model.spec
    cells = spec.grid_cells if spec.kind == "local" else DEFAULT_FIELD_CELLS[spec.dim]
    centres, index, cell_shape = cell_centres(checker, cells, config.stride)
    states, shape = _lattice(centres, cell_shape, config.headings if se2 else None)
    free = checker.check_states(states)
    value = np.zeros(len(states))
    t: dict[str, float] = {}
    t0 = time.perf_counter()
    if se2:  # every heading of a position shares its patch: the model cuts it once
        headings = states[: config.headings, 2]
        value[free] = model.predict_headings(checker.world, inputs, centres, headings, t, only=free)[free]
    else:  # positions only: the model cuts each cell's patch once
        value[free] = model.predict_cells(checker.world, inputs, tuple(a[free] for a in index), centres[free], t)
    timings["predict"] += time.perf_counter() - t0
    timings["features"] += t.get("features", 0.0)
    timings["network"] += t.get("network", 0.0)
    grid, open_ = value.reshape(shape), free.reshape(shape)
    # Smoothing and peaks are over positions; in SE(2) the heading axis is periodic and
    # not smoothed, so a peak keeps the heading that lines the robot up.
    size = (config.smooth,) * len(cell_shape) + (1,) * (len(shape) - len(cell_shape))
    edge = ("constant",) * len(cell_shape) + ("wrap",) * (len(shape) - len(cell_shape))
    smooth = ndimage.uniform_filter(np.where(open_, grid, 0.0), size=size, mode=edge)
    smooth = np.where(open_, smooth, -np.inf)
    near = ("nearest",) * len(cell_shape) + ("wrap",) * (len(shape) - len(cell_shape))
    peaks = np.flatnonzero(((smooth >= ndimage.maximum_filter(smooth, size=3, mode=near)) & open_).ravel())
    if len(peaks) < k:  # too few distinct peaks: the best other free cells fill up
        rest = np.setdiff1d(np.flatnonzero(free), peaks)
        peaks = np.concatenate([peaks, rest[np.argsort(-smooth.ravel()[rest], kind="stable")]])
    if len(peaks) < k:
        raise CprmInputError(f"the field holds {len(peaks)} free cells, fewer than the {k} critical states asked for",
                             field="n")
    flat = smooth.ravel()
    # Separation is greedy over the best peaks only (a flat field's plateau is all peaks).
    want = max(k, int(np.ceil(config.pool * k)))
    order = peaks[np.argsort(-flat[peaks], kind="stable")][: 4 * want]
    side = float((space.bounds[:, 1] - space.bounds[:, 0]).max())
    pool = [int(order[i]) for i in _separated(states[order], np.arange(len(order)), config.separation * side, want, space)]
    if len(pool) < k:
        pool += [int(i) for i in order if int(i) not in pool][: k - len(pool)]
    pool_idx = np.asarray(pool, dtype=np.intp)
    scores = np.maximum(np.expm1(flat[pool_idx]), 0.0)
    chosen = pool_idx[draw_proportional(scores, k, rng)]
    picked = states[chosen]
    if config.refine:
        step = config.stride * (space.bounds[: space.workspace_dim, 1] - space.bounds[: space.workspace_dim, 0]) / cells
        picked = refine_by_clearance(checker, picked, step, 2 * np.pi / config.headings if se2 else None,
                                     config.refine, config.refine_candidates, rng)
    return Selection(picked, np.maximum(np.expm1(flat[chosen]), 0.0), int(free.sum()), 0, 0, timings)


def refine_by_clearance(checker: CollisionChecker, states: FloatArray, step: FloatArray, heading_step: float | None,
                        rounds: int, candidates: int, rng: np.random.Generator) -> FloatArray:
    """Each free state moved, within half a lattice step, to the nearby pose farthest
    from collision: ``rounds`` of ``candidates`` uniform tries about the current pose
    (itself among them, so clearance never drops and the state stays free), the box
    halved every round.

    Why: a lattice pose at a passage is up to half a step off the poses that cross it,
    and in SE(2) that is enough to miss them. Crossing chains found by a dense local
    roadmap solve nearly every held-out problem at n = 250, and no longer do once
    rounded to the lattice (``benchmarks/bench_se2_oracle.py``); the freest pose nearby
    lies on the passage's medial axis (as medial-axis PRM retracts its samples), where
    a state links to the most others.
    """
    if rounds == 0 or len(states) == 0:
        return states
    half = np.concatenate([0.5 * np.asarray(step, dtype=np.float64),
                           [0.5 * heading_step] if heading_step is not None else []])
    cap = REFINE_CAP_STEPS * float(np.max(step))
    current = np.asarray(states, dtype=np.float64).copy()
    m = len(current)
    for _ in range(rounds):
        tries = np.repeat(current, candidates, axis=0)
        tries[:, : len(half)] += rng.uniform(-1.0, 1.0, (m * candidates, len(half))) * half
        tries[::candidates] = current
        if heading_step is not None:
            tries[:, 2] = (tries[:, 2] + np.pi) % (2 * np.pi) - np.pi
        best = np.argmax(checker.clearance(tries, cap).reshape(m, candidates), axis=1)
        current = tries[np.arange(m) * candidates + best]
        half = half / 2
    return current
