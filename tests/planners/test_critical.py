"""Critical PRM (Algorithm 1): counts, global links of the critical states, the
proportional draw, the r_n-only ablation, determinism and refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cprm.collision import CollisionChecker
from cprm.errors import CprmInputError
from cprm.learning.model import CriticalityModel
from cprm.learning.preset import load_preset
from cprm.planners.critical import CriticalConfig, CriticalPRM, critical_count
from cprm.planners.selection import draw_proportional
from cprm.validation import validate_path
from cprm.worlds import generate_world


class FixedModel(CriticalityModel):
    """A stand-in h_θ: criticality = closeness to the first gap centre."""

    def predict(self, world, states, inputs=None, timings=None, log=False):  # type: ignore[override]
        if timings is not None:
            timings.update(features=0.0, network=0.0)
        gap = np.asarray(world.exact).reshape(-1, world.dim)[0]
        score = np.exp(-np.linalg.norm(states - gap, axis=1) / 0.02)
        return np.log1p(score) if log else score

    def predict_cells(self, world, inputs, cells, centres, timings=None):  # type: ignore[override]
        return self.predict(world, centres, inputs=inputs, timings=timings, log=True)


@pytest.fixture
def setup() -> tuple:
    world = generate_world("narrow2d", seed=11)
    checker = CollisionChecker.point_robot(world)
    model = FixedModel.untrained(load_preset("narrow2d-local"))
    return world, checker, model


@pytest.mark.parametrize("n, lam", [(20, 2.0), (100, 2.0), (1000, 2.0), (100, 10.0)])
def test_counts_match_algorithm_1(setup: tuple, n: int, lam: float) -> None:
    world, checker, model = setup
    planner = CriticalPRM(checker, model, CriticalConfig(n=n, lam=lam, seed=3)).build()
    k = round(lam * math.log(n))
    assert planner.n_critical == k == len(planner.critical_)
    assert planner.roadmap_.n_nodes == n  # k critical + (n - k) uniform
    assert np.all(checker.check_states(planner.roadmap_.nodes))


def test_n_must_exceed_lambda_log_n(setup: tuple) -> None:
    _, checker, model = setup
    assert critical_count(20, 2.0) == 6
    with pytest.raises(CprmInputError, match=r"n=20 must exceed λ·log n"):
        CriticalPRM(checker, model, CriticalConfig(n=20, lam=10.0))


def _edge_set(roadmap) -> set[tuple[int, int]]:
    i, j, _ = roadmap.edges()
    return set(zip(i.tolist(), j.tolist()))


def test_critical_states_link_to_every_visible_state(setup: tuple) -> None:
    world, checker, model = setup
    planner = CriticalPRM(checker, model, CriticalConfig(n=200, seed=1)).build()
    rm = planner.roadmap_
    edges = _edge_set(rm)
    for c in planner.critical_:
        others = np.delete(np.arange(rm.n_nodes), c)
        ok = checker.check_motions(np.repeat(rm.nodes[c][None], len(others), 0), rm.nodes[others])
        want = {(min(c, o), max(c, o)) for o in others[ok].tolist()}
        have = {e for e in edges if c in e}
        assert have == want
    # Some critical link is longer than r_n: the global connections are real.
    i, j, w = rm.edges()
    crit = np.isin(i, planner.critical_) | np.isin(j, planner.critical_)
    assert w[crit].max() > 2 * planner.build_.radius


def test_local_ablation_links_critical_states_within_r_n_only(setup: tuple) -> None:
    _, checker, model = setup
    planner = CriticalPRM(checker, model, CriticalConfig(n=200, seed=1, critical_connection="radius")).build()
    assert planner.name == "critical-local"
    _, _, w = planner.roadmap_.edges()
    assert w.max() <= planner.build_.radius


def test_critical_states_follow_the_prediction(setup: tuple) -> None:
    world, checker, model = setup
    planner = CriticalPRM(checker, model, CriticalConfig(n=500, seed=2)).build()
    gap = np.asarray(world.exact).reshape(-1, 2)[0]
    crit = planner.roadmap_.nodes[planner.critical_]
    rest = planner.roadmap_.nodes[planner.n_critical:]
    assert np.median(np.linalg.norm(crit - gap, axis=1)) < 0.1 < np.median(np.linalg.norm(rest - gap, axis=1))


def test_draw_is_proportional_and_without_replacement(rng: np.random.Generator) -> None:
    w = np.array([1.0, 0.0, 3.0, 0.0])
    picks = np.array([draw_proportional(w, 1, rng)[0] for _ in range(4000)])
    assert set(picks.tolist()) <= {0, 2}
    assert abs(np.mean(picks == 2) - 0.75) < 0.03  # 3 / (1 + 3)
    both = draw_proportional(w, 3, rng)
    assert len(set(both.tolist())) == 3  # zero-weight states fill in only when needed
    with pytest.raises(CprmInputError, match="cannot draw 5"):
        draw_proportional(w, 5, rng)


def test_multi_query_and_determinism(setup: tuple) -> None:
    world, checker, model = setup
    a = CriticalPRM(checker, model, CriticalConfig(n=300, seed=7)).build()
    b = CriticalPRM(checker, model, CriticalConfig(n=300, seed=7)).build()
    np.testing.assert_array_equal(a.roadmap_.nodes, b.roadmap_.nodes)
    q = world.queries[0]
    r1 = a.plan(q.start, q.goal)
    r2 = a.plan(q.goal, q.start)
    assert r1.roadmap is r2.roadmap  # built once
    assert r1.success and r2.success and r1.cost == pytest.approx(r2.cost)
    assert validate_path(world, checker.space, r1.path, resolution=5e-4).valid
    assert set(r1.timings) == {"prepare", "sample", "predict", "features", "network", "connect", "build", "link",
                               "search", "query", "total"}
    assert r1.timings["build"] == r2.timings["build"]  # the second query reuses the roadmap
    assert r1.timings["total"] == pytest.approx(r1.timings["build"] + r1.timings["query"], rel=1e-12)


def test_model_must_fit_the_world() -> None:
    world3 = generate_world("narrow3d", seed=0)
    model2 = CriticalityModel.untrained(load_preset("narrow2d-local"))
    with pytest.raises(CprmInputError, match="takes 2D worlds"):
        CriticalPRM(CollisionChecker.point_robot(world3), model2)


def test_timings_include_prediction(setup: tuple) -> None:
    import time

    world, checker, _ = setup

    class SlowModel(FixedModel):
        def predict(self, world, states, inputs=None, timings=None, log=False):  # type: ignore[override]
            time.sleep(0.05)
            return super().predict(world, states, inputs, timings, log)

    slow = SlowModel.untrained(load_preset("narrow2d-local"))
    r = CriticalPRM(checker, slow, CriticalConfig(n=50, seed=0)).plan(world.queries[0].start, world.queries[0].goal)
    assert r.timings["predict"] >= 0.05 and r.timings["total"] >= r.timings["predict"] + r.timings["connect"]


def test_preset_critical_radius_bounds_the_critical_links(setup: tuple) -> None:
    _, checker, model = setup
    model.preset.planner.critical_radius = 0.3
    planner = CriticalPRM(checker, model, CriticalConfig(n=200, seed=1)).build()
    _, _, w = planner.roadmap_.edges()
    assert w.max() <= 0.3 + 1e-12


@pytest.mark.parametrize("field, value", [("n", 1), ("gamma", 0.5), ("lam", 0.0), ("critical_connection", "local"),
                                          ("critical_radius", -1.0)])
def test_bad_config(field: str, value: object) -> None:
    with pytest.raises(CprmInputError, match=field.split("_")[0]):
        CriticalConfig(**{field: value})


# -- Algorithm 1, behaviour by behaviour (each fails when its rule is broken) ------------------


class CountingModel(FixedModel):
    """Records how many states each predict call was asked about."""

    calls: list[int]

    def predict(self, world, states, inputs=None, timings=None, log=False):  # type: ignore[override]
        self.calls.append(len(states))
        return super().predict(world, states, inputs, timings, log)


@pytest.mark.parametrize("n, gamma", [(20, 10.0), (37, 10.0), (100, 2.5)])
def test_exactly_ceil_gamma_n_candidates_are_predicted(setup: tuple, n: int, gamma: float) -> None:
    _, checker, _ = setup
    model = CountingModel.untrained(load_preset("narrow2d-local"))
    model.calls = []
    CriticalPRM(checker, model, CriticalConfig(n=n, gamma=gamma, seed=0, selection="proportional")).build()
    assert model.calls == [math.ceil(gamma * n)]


def test_r_n_is_the_prm_star_radius_of_the_n_minus_k_uniform_states(setup: tuple) -> None:
    world, checker, model = setup
    n = 300
    planner = CriticalPRM(checker, model, CriticalConfig(n=n, seed=4, selection="proportional")).build()
    k = planner.n_critical
    # Independently: gamma* = 2 (1 + 1/d)^(1/d) (mu / zeta_d)^(1/d) with mu = the free
    # area, here exact for disjoint boxes, zeta_2 = pi; r = 1.1 gamma* (log m / m)^(1/2).
    mu = planner.build_.free_volume
    gamma_star = 2 * math.sqrt(1.5) * math.sqrt(mu / math.pi)
    m = n - k
    assert planner.build_.radius == pytest.approx(1.1 * gamma_star * math.sqrt(math.log(m) / m), rel=1e-12)
    assert planner.build_.radius > 1.1 * gamma_star * math.sqrt(math.log(n) / n)  # not r of all n
    assert mu == pytest.approx(world.free_fraction(), rel=0.1)  # estimated from the sampler's acceptance


@pytest.mark.parametrize("n, lam", [(20, 2.0), (55, 3.0), (1000, 10.0), (148, 2.0)])
def test_k_is_round_lambda_ln_n(setup: tuple, n: int, lam: float) -> None:
    _, checker, model = setup
    planner = CriticalPRM(checker, model, CriticalConfig(n=n, lam=lam, seed=0, selection="proportional"))
    assert planner.n_critical == round(lam * math.log(n))


def test_the_draw_follows_the_prediction_not_top_k_log_or_uniform(rng: np.random.Generator) -> None:
    """A chi-square test of the draw's frequencies against the weights, with scores whose
    top-k, log-weighted and uniform draws would give very different frequencies."""
    from scipy import stats

    w = np.array([1.0, 2.0, 4.0, 8.0, 16.0, 32.0])
    trials = 6000
    counts = np.bincount([draw_proportional(w, 1, rng)[0] for _ in range(trials)], minlength=len(w))
    expected = trials * w / w.sum()
    assert stats.chisquare(counts, expected).pvalue > 1e-3
    for wrong in (np.eye(len(w))[-1], np.log1p(w), np.ones(len(w))):  # top-1, log-weighted, uniform
        alt = wrong + 1e-9
        assert stats.chisquare(counts, trials * alt / alt.sum()).pvalue < 1e-6
