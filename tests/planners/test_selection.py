"""Choosing critical states: the separated proportional draw, the field selection, the
hand-placed oracle, and the passage measures (coverage, bridging) the benchmark reports."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.bench.passages import bridging, coverage, crossing_edges
from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.learning.model import CriticalityModel
from cprm.learning.preset import FieldConfig, load_preset
from cprm.planners.critical import ORACLE_OFFSET, CriticalConfig, CriticalPRM, OraclePRM
from cprm.planners.registry import make
from cprm.planners.selection import draw_proportional, draw_separated, refine_by_clearance, select_field
from cprm.roadmap import Roadmap
from cprm.robots import RigidBody
from cprm.worlds import BoxWorld, GridWorld, generate_world
from cprm.worlds.box import Passage


class Stub(CriticalityModel):
    """A stand-in h_θ defined by ``predict`` alone (cells are predicted at their centres)."""

    def predict_cells(self, world, inputs, cells, centres, timings=None):  # type: ignore[override]
        return self.predict(world, centres, inputs=inputs, timings=timings, log=True)


class PeaksModel(Stub):
    """A stand-in h_θ with known peaks: log-criticality falls off from each ``peak``;
    the first peak is the highest."""

    peaks: np.ndarray

    def predict(self, world, states, inputs=None, timings=None, log=False):  # type: ignore[override]
        if timings is not None:
            timings.update(features=0.0, network=0.0)
        d = np.linalg.norm(states[:, None, :2] - self.peaks[None], axis=2)
        height = 10.0 - np.arange(len(self.peaks))  # distinct heights
        raw = np.max(height[None] - d / 0.01, axis=1)
        return raw if log else np.maximum(np.expm1(raw), 0.0)


def _peaks_model(peaks: list[list[float]]) -> PeaksModel:
    model = PeaksModel.untrained(load_preset("narrow2d-local"))
    model.peaks = np.array(peaks)
    return model


EMPTY = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.zeros((0, 2)), np.zeros((0, 2)))


def test_field_selection_finds_every_peak_once() -> None:
    peaks = [[0.205, 0.305], [0.705, 0.805], [0.505, 0.105], [0.905, 0.505]]
    model = _peaks_model(peaks)
    checker = CollisionChecker.point_robot(EMPTY)
    rng = np.random.default_rng(0)
    sel = select_field(model, checker, model.condition(EMPTY), 4, FieldConfig(smooth=1, pool=1.0), rng)
    # The field is evaluated at cell centres (0.01 apart): each peak is found to within half a cell.
    got = sel.states[np.argsort(sel.states[:, 0] + 10 * sel.states[:, 1])]
    want = np.array(peaks)[np.argsort(np.array(peaks)[:, 0] + 10 * np.array(peaks)[:, 1])]
    np.testing.assert_allclose(got, want, atol=0.0051)
    assert sel.predicted == 100 * 100  # one prediction per (free) cell, in one call


def test_field_selection_draws_among_peaks_in_proportion() -> None:
    """With a pool of 2 peaks and k = 1, the draw picks the higher peak e times as often
    as the lower (log-criticality 10 against 9)."""
    model = _peaks_model([[0.305, 0.305], [0.705, 0.705]])
    checker = CollisionChecker.point_robot(EMPTY)
    inputs = model.condition(EMPTY)
    rng = np.random.default_rng(1)
    first = 0
    trials = 600
    for _ in range(trials):
        s = select_field(model, checker, inputs, 1, FieldConfig(smooth=1, pool=2.0), rng).states[0]
        first += s[0] < 0.5
    p = (np.e**10 - 1) / (np.e**10 - 1 + np.e**9 - 1)
    assert abs(first / trials - p) < 4 * np.sqrt(p * (1 - p) / trials)


def test_smoothing_moves_a_peak_out_of_a_slot_to_its_mouth() -> None:
    """A one-cell-wide ridge of high values inside a slot against a broad plateau at
    its mouth: the raw maximum lies in the slot, the smoothed one at the mouth."""
    world = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.array([[0.4, 0.0], [0.4, 0.51]]), np.array([[0.6, 0.49], [0.6, 1.0]]))

    class Ridge(Stub):
        def predict(self, world, states, inputs=None, timings=None, log=False):  # type: ignore[override]
            x, y = states[:, 0], states[:, 1]
            in_slot = (x > 0.4) & (x < 0.6)
            raw = np.where(in_slot, 6.0, np.where((x < 0.4) & (x > 0.33) & (np.abs(y - 0.5) < 0.04), 5.0, 0.0))
            return raw if log else np.expm1(raw)

    model = Ridge.untrained(load_preset("narrow2d-local"))
    checker = CollisionChecker.point_robot(world)
    inputs = model.condition(world)
    raw = select_field(model, checker, inputs, 1, FieldConfig(smooth=1, pool=1.0), np.random.default_rng(0))
    smooth = select_field(model, checker, inputs, 1, FieldConfig(smooth=3, pool=1.0), np.random.default_rng(0))
    assert 0.4 < raw.states[0, 0] < 0.6
    assert 0.33 < smooth.states[0, 0] < 0.4


class PosePeaksModel(Stub):
    """A stand-in h_θ over SE(2) with known peaks ``(x, y, θ)``: log-criticality falls off
    with position and with the wrapped heading difference; the first peak is the highest."""

    peaks: np.ndarray

    def predict(self, world, states, inputs=None, timings=None, log=False):  # type: ignore[override]
        if timings is not None:
            timings.update(features=0.0, network=0.0)
        d = np.linalg.norm(states[:, None, :2] - self.peaks[None, :, :2], axis=2)
        turn = np.abs(np.angle(np.exp(1j * (states[:, None, 2] - self.peaks[None, :, 2]))))
        height = 10.0 - np.arange(len(self.peaks))
        raw = np.max(height[None] - d / 0.01 - turn / 0.1, axis=1)
        return raw if log else np.maximum(np.expm1(raw), 0.0)


def test_se2_field_selection_finds_each_pose_peak_with_its_heading() -> None:
    """Over position × heading: each peak is found within half a cell and half a heading
    step, one of them across the heading seam at ±π, and each once (a heading's
    neighbours at the same position do not count as peaks of their own)."""
    from cprm.spaces import SE2Space

    peaks = np.array([[0.205, 0.305, 0.3], [0.705, 0.805, -2.0], [0.505, 0.105, 3.1], [0.905, 0.505, 1.6]])
    model = PosePeaksModel.untrained(load_preset("narrow2d-local"))
    model.peaks = peaks
    checker = CollisionChecker(EMPTY, SE2Space())
    config = FieldConfig(smooth=1, pool=1.0, headings=16)
    sel = select_field(model, checker, model.condition(EMPTY), 4, config, np.random.default_rng(0))
    assert sel.predicted == 100 * 100 * 16
    order = np.argsort(sel.states[:, 0] + 10 * sel.states[:, 1])
    want = peaks[np.argsort(peaks[:, 0] + 10 * peaks[:, 1])]
    np.testing.assert_allclose(sel.states[order, :2], want[:, :2], atol=0.0051)
    turn = np.abs(np.angle(np.exp(1j * (sel.states[order, 2] - want[:, 2]))))
    assert (turn <= np.pi / 16 + 1e-9).all(), turn


def test_field_selection_needs_a_position_only_or_se2_space() -> None:
    from cprm.spaces import SE3Space

    world = BoxWorld(np.array([[0.0, 1], [0, 1], [0, 1]]), np.zeros((0, 3)), np.zeros((0, 3)))
    model = _peaks_model([[0.5, 0.5]])
    checker = CollisionChecker(world, SE3Space(world.bounds))
    with pytest.raises(CprmInputError, match="selection field needs a position-only or SE.2. model"):
        select_field(model, checker, model.condition(EMPTY), 2, FieldConfig(), np.random.default_rng(0))


def test_critical_prm_with_the_field_selection() -> None:
    world = generate_world("narrow2d", 11, {"walls": 2})
    peaks = [[p.lo[0] - 0.005, p.centre[1]] for p in world.passages] + [[p.hi[0] + 0.005, p.centre[1]] for p in world.passages]
    model = _peaks_model(peaks)
    checker = CollisionChecker.point_robot(world)
    planner = CriticalPRM(checker, model, CriticalConfig(n=30, lam=1.2, seed=0, selection="field",
                                                         field={"smooth": 1, "pool": 1.0})).build()
    assert planner.n_critical == 4 and planner.selection == "field"
    assert coverage(world, planner.roadmap_.nodes[planner.critical_]) == 1.0


# -- the oracle -------------------------------------------------------------------------------


def test_oracle_places_two_states_per_passage_on_its_axis_outside_the_mouths() -> None:
    world = generate_world("narrow2d", 3, {"walls": 3})
    checker = CollisionChecker.point_robot(world)
    oracle = make("critical-oracle", checker, CriticalConfig(n=20, seed=0))
    assert isinstance(oracle, OraclePRM) and oracle.n_critical == 6
    states = oracle.states
    for p, (left, right) in zip(world.passages, states.reshape(-1, 2, 2)):
        np.testing.assert_allclose([left[1], right[1]], p.centre[1])  # on the axis
        np.testing.assert_allclose(left[0], p.lo[0] - ORACLE_OFFSET * p.width)
        np.testing.assert_allclose(right[0], p.hi[0] + ORACLE_OFFSET * p.width)
    r = oracle.plan(world.queries[0].start, world.queries[0].goal)
    assert bridging(world, r.roadmap) == 1.0
    with pytest.raises(CprmInputError, match="needs a world that records its passages"):
        make("critical-oracle", CollisionChecker.point_robot(EMPTY), CriticalConfig(n=20))
    with pytest.raises(CprmInputError, match="n=6 must exceed the oracle's 6"):
        make("critical-oracle", checker, CriticalConfig(n=6))


# -- coverage and bridging ----------------------------------------------------------------------


SLOT = Passage(np.array([0.45, 0.4]), np.array([0.55, 0.42]))
WALL = BoxWorld(np.array([[0.0, 1], [0, 1]]), np.array([[0.45, 0.0], [0.45, 0.42]]), np.array([[0.55, 0.4], [0.55, 1.0]]),
                passages=[SLOT])


def test_coverage_known_answers() -> None:
    assert SLOT.width == pytest.approx(0.02)
    assert coverage(WALL, np.array([[0.44, 0.41]])) == 1.0  # at the mouth
    assert coverage(WALL, np.array([[0.5, 0.41]])) == 1.0  # inside
    assert coverage(WALL, np.array([[0.42, 0.41]])) == 1.0  # 0.03 out: within half the depth (0.1 / 2)
    assert coverage(WALL, np.array([[0.39, 0.41]])) == 0.0  # 0.06 out: beyond
    assert coverage(WALL, np.zeros((0, 2))) == 0.0
    assert coverage(EMPTY, np.array([[0.5, 0.5]])) is None


def test_bridging_counts_edges_through_the_slot() -> None:
    a = np.array([[0.3, 0.41], [0.3, 0.2], [0.5, 0.41], [0.3, 0.41]])
    b = np.array([[0.7, 0.41], [0.7, 0.2], [0.7, 0.41], [0.44, 0.41]])
    #              through      through the wall   from inside, across the mid-plane   stops short
    np.testing.assert_array_equal(crossing_edges(SLOT, a, b), [True, False, True, False])
    checker = CollisionChecker.point_robot(WALL)
    rm = Roadmap(checker, np.array([[0.3, 0.41], [0.7, 0.41], [0.3, 0.9]]))
    assert bridging(WALL, rm) == 0.0
    rm.connect_radius(0.5)
    assert rm.n_edges >= 1 and bridging(WALL, rm) == 1.0


# -- clearance refinement --------------------------------------------------------------------
def _l_states(world, n: int, seed: int) -> tuple[CollisionChecker, np.ndarray]:
    checker = CollisionChecker.for_robot(world, "l-shape")
    rng = np.random.default_rng(seed)
    states = np.column_stack([rng.uniform(0, 1, (20 * n, 2)), rng.uniform(-np.pi, np.pi, 20 * n)])
    return checker, states[checker.check_states(states)][:n]


@pytest.mark.parametrize("rounds", [1, 3])
def test_refinement_moves_states_within_half_a_step_and_never_closer_to_collision(rounds: int) -> None:
    world = generate_world("voronoi2d", 5)
    checker, states = _l_states(world, 300, 0)
    step, heading = np.array([0.02, 0.02]), 2 * np.pi / 16
    out = refine_by_clearance(checker, states, step, heading, rounds, 16, np.random.default_rng(1))
    assert out.shape == states.shape and checker.check_states(out).all()
    before, after = checker.clearance(states, 1.0), checker.clearance(out, 1.0)
    assert (after >= before - 1e-12).all()
    assert (after > before + 1e-6).mean() > 0.5  # most states find a freer pose nearby
    reach = sum(0.5 ** r for r in range(rounds))  # the box halves every round
    assert (np.abs(out[:, :2] - states[:, :2]) <= 0.5 * step * reach + 1e-12).all()
    turn = np.abs(np.angle(np.exp(1j * (out[:, 2] - states[:, 2]))))
    assert (turn <= 0.5 * heading * reach + 1e-9).all()
    again = refine_by_clearance(checker, states, step, heading, rounds, 16, np.random.default_rng(1))
    np.testing.assert_array_equal(out, again)


def test_refinement_centres_a_point_in_a_slot() -> None:
    """A point robot off-centre in a slot: the freest nearby position is nearer the
    slot's axis."""
    cells = np.zeros((100, 100), dtype=bool)
    cells[:, 45:55] = True
    cells[40:60, 45:55] = False  # a slot 0.2 wide at x in [0.4, 0.6]
    grid = GridWorld(cells, 0.01)
    checker = CollisionChecker.point_robot(grid)
    states = np.array([[0.44, 0.5], [0.57, 0.49]])
    out = refine_by_clearance(checker, states, np.array([0.04, 0.04]), None, 3, 32, np.random.default_rng(0))
    assert (np.abs(out[:, 0] - 0.5) < np.abs(states[:, 0] - 0.5)).all()
    np.testing.assert_array_equal(refine_by_clearance(checker, states, np.array([0.04, 0.04]), None, 0, 32,
                                                      np.random.default_rng(0)), states)


def test_field_selection_refines_the_drawn_states() -> None:
    from cprm.spaces import SE2Space

    world = generate_world("voronoi2d", 5)
    model = PosePeaksModel.untrained(load_preset("narrow2d-local"))
    model.peaks = np.array([[p.centre[0], p.centre[1], 0.0] for p in world.passages])
    checker = CollisionChecker(world, SE2Space(world.bounds, 0.104), RigidBody.l_shape())
    k = len(world.passages)
    plain = select_field(model, checker, model.condition(world), k, FieldConfig(stride=2, smooth=1, pool=1.0),
                         np.random.default_rng(0))
    refined = select_field(model, checker, model.condition(world), k,
                           FieldConfig(stride=2, smooth=1, pool=1.0, refine=2), np.random.default_rng(0))
    assert checker.check_states(refined.states).all()
    np.testing.assert_array_equal(refined.scores, plain.scores)  # the same draw, then moved
    assert (np.abs(refined.states[:, :2] - plain.states[:, :2]) <= 0.015 + 1e-12).all()
    assert (checker.clearance(refined.states, 1.0) >= checker.clearance(plain.states, 1.0) - 1e-12).all()


@pytest.mark.parametrize("field,match", [({"refine": -1}, "field.refine must be an integer >= 0"),
                                         ({"refine": 1.5}, "field.refine must be an integer >= 0"),
                                         ({"refine_candidates": 0}, "field.refine_candidates must be an integer >= 1")])
def test_field_refinement_settings_are_checked(field: dict, match: str) -> None:
    with pytest.raises(CprmInputError, match=match):
        FieldConfig(**field)


def test_oracle_takes_states_placed_by_the_caller_and_keeps_the_free_ones() -> None:
    world = generate_world("voronoi2d", 5)
    checker, free = _l_states(world, 40, 2)
    blocked = np.array([[w[0], w[1], 0.0] for w in world.centers[:3]])  # on a wall's centre
    planner = OraclePRM(checker, CriticalConfig(n=200, seed=0), states=np.vstack([free, blocked]))
    assert planner.n_critical == 40
    np.testing.assert_array_equal(planner.states, free)
    planner.build()
    np.testing.assert_array_equal(planner.roadmap_.nodes[:40], free)


def test_separated_draw_without_spacing_or_among_far_apart_candidates_is_the_proportional_draw() -> None:
    rng = np.random.default_rng(0)
    w = rng.uniform(0, 1, 50)
    far = np.column_stack([np.arange(50) * 10.0, np.zeros(50)])  # 10 m apart
    for separation, positions in ((0.0, np.zeros((50, 2))), (1.0, far)):
        got = draw_separated(w, positions, 7, separation, np.random.default_rng(4))
        np.testing.assert_array_equal(got, draw_proportional(w, 7, np.random.default_rng(4)))


def test_separated_draw_spreads_over_peaks_that_a_proportional_draw_piles_onto() -> None:
    """A heavy cluster and a light one 10 m apart: two plain draws nearly always land in
    the heavy one, two draws 1 m apart take one from each."""
    rng = np.random.default_rng(1)
    positions = np.vstack([rng.uniform(0, 0.1, (100, 2)), 10 + rng.uniform(0, 0.1, (100, 2))])
    w = np.concatenate([np.full(100, 100.0), np.full(100, 1.0)])
    plain = [draw_proportional(w, 2, np.random.default_rng(s)) for s in range(50)]
    spaced = [draw_separated(w, positions, 2, 1.0, np.random.default_rng(s)) for s in range(50)]
    assert sum(int(np.all(p < 100)) for p in plain) >= 45
    assert all(s[0] < 100 <= s[1] for s in spaced)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(0, 10**6), st.floats(0.05, 3.0))
def test_separated_draw_keeps_its_spacing_unless_the_candidates_run_out(k: int, seed: int, separation: float) -> None:
    """k distinct sorted indices; either all at least ``separation`` apart, or every
    candidate predicted above 0 lies within ``separation`` of a drawn state (the first
    pass ran out of room, and only then do later passes fill up closer)."""
    rng = np.random.default_rng(seed)
    positions = rng.uniform(0, 5, (60, 2))
    w = rng.exponential(1.0, 60) * (rng.uniform(size=60) < 0.8)
    got = draw_separated(w, positions, k, separation, rng)
    assert len(got) == k and np.all(np.diff(got) > 0) and 0 <= got[0] and got[-1] < 60
    d = np.linalg.norm(positions[got][:, None] - positions[got][None], axis=-1) + np.eye(k) * 1e9
    covered = np.linalg.norm(positions[w > 0][:, None] - positions[got][None], axis=-1).min(axis=1) < separation
    assert d.min() >= separation or covered.all()
    with pytest.raises(CprmInputError, match="cannot draw 61"):
        draw_separated(w, positions, 61, separation, rng)
