"""State spaces: metric axioms, geodesic interpolation, wrapping, slerp, volumes, embeddings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.errors import CprmInputError
from cprm.neighbors import NeighborIndex
from cprm.spaces import BoxSpace, SE2Space, SE3Space, space_from_dict, wrap_angle

SPACES = {
    "R2": BoxSpace.unit(2),
    "R3": BoxSpace.unit(3),
    "SE2": SE2Space(rotation_weight=0.3),
    "SE3": SE3Space(rotation_weight=0.3),
}


def _states(name: str, seed: int, n: int) -> np.ndarray:
    return SPACES[name].sample_uniform(n, np.random.default_rng(seed))


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(SPACES)), seed=st.integers(0, 2**32 - 1))
def test_metric_axioms(name: str, seed: int) -> None:
    space = SPACES[name]
    a, b, c = (_states(name, seed + k, 64) for k in range(3))
    dab, dba = space.distance(a, b), space.distance(b, a)
    assert np.all(dab >= 0)
    np.testing.assert_allclose(dab, dba, atol=1e-12)
    np.testing.assert_allclose(space.distance(a, a), 0.0, atol=1e-6)
    assert np.all(space.distance(a, c) <= dab + space.distance(b, c) + 1e-9)


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(SPACES)), seed=st.integers(0, 2**32 - 1))
def test_interpolation_endpoints_and_geodesic(name: str, seed: int) -> None:
    space = SPACES[name]
    a, b = _states(name, seed, 50), _states(name, seed + 1, 50)
    t = np.random.default_rng(seed).random(50)
    np.testing.assert_allclose(space.distance(space.interpolate(a, b, np.zeros(50)), a), 0.0, atol=1e-6)
    np.testing.assert_allclose(space.distance(space.interpolate(a, b, np.ones(50)), b), 0.0, atol=1e-6)
    mid = space.interpolate(a, b, t)
    # Constant-speed geodesic: the point at t splits the distance exactly.
    np.testing.assert_allclose(space.distance(a, mid), t * space.distance(a, b), atol=1e-6)
    np.testing.assert_allclose(space.distance(mid, b), (1 - t) * space.distance(a, b), atol=1e-6)


def test_se2_theta_wraps_the_short_way() -> None:
    space = SE2Space(rotation_weight=1.0)
    a = np.array([[0.5, 0.5, math.pi - 0.1]])
    b = np.array([[0.5, 0.5, -math.pi + 0.1]])
    assert space.distance(a, b)[0] == pytest.approx(0.2)
    mid = space.interpolate(a, b, np.array([0.5]))
    # Halfway across the +-pi seam, not through 0.
    assert abs(abs(mid[0, 2]) - math.pi) < 1e-9
    assert np.all((wrap_angle(np.linspace(-10, 10, 101)) >= -math.pi) & (wrap_angle(np.linspace(-10, 10, 101)) < math.pi))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.01, 3.0))
def test_se2_batched_distance_equals_the_formula(seed: int, weight: float) -> None:
    """Batches ``[M, 3]`` take a compiled pass; it answers the numpy formula bit for bit,
    headings half a turn apart and unwrapped inputs included."""
    rng = np.random.default_rng(seed)
    a = np.column_stack([rng.random((50, 2)), rng.uniform(-8.0, 8.0, 50)])
    b = np.column_stack([rng.random((50, 2)), rng.uniform(-8.0, 8.0, 50)])
    b[:5, 2] = a[:5, 2] + math.pi
    space = SE2Space(rotation_weight=weight)
    dp = b[:, :2] - a[:, :2]
    dth = weight * wrap_angle(b[:, 2] - a[:, 2])
    assert space.distance(a, b).tolist() == np.sqrt(np.einsum("ij,ij->i", dp, dp) + dth * dth).tolist()
    assert space.distance(a, b).tolist() == space.distance(a[:, None], b[:, None])[:, 0].tolist()


def test_se2_weight_scales_rotation() -> None:
    a = np.array([0.2, 0.2, 0.0])
    b = np.array([0.2, 0.2, 1.0])
    assert SE2Space(rotation_weight=0.5).distance(a, b) == pytest.approx(0.5)
    assert SE2Space(rotation_weight=2.0).distance(a, b) == pytest.approx(2.0)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_se3_slerp_unit_norm_and_sign_invariance(seed: int) -> None:
    space = SPACES["SE3"]
    a, b = _states("SE3", seed, 40), _states("SE3", seed + 7, 40)
    t = np.random.default_rng(seed).random(40)
    q = space.interpolate(a, b, t)[:, 3:]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    flipped = b.copy()
    flipped[:, 3:] *= -1  # the same rotations
    np.testing.assert_allclose(space.distance(a, flipped), space.distance(a, b), atol=1e-12)


def test_se3_rotation_angle_known_answer() -> None:
    space = SE3Space(rotation_weight=1.0)
    half = math.pi / 4  # a rotation of pi/2 about z
    a = np.array([0.5, 0.5, 0.5, 1.0, 0.0, 0.0, 0.0])
    b = np.array([0.5, 0.5, 0.5, math.cos(half), 0.0, 0.0, math.sin(half)])
    assert space.distance(a, b) == pytest.approx(math.pi / 2)
    r = space.rotation_matrices(b[None])[0]
    np.testing.assert_allclose(r @ np.array([1.0, 0, 0]), [0, 1, 0], atol=1e-12)


def test_volumes() -> None:
    assert BoxSpace([[0, 2], [0, 3]]).volume() == pytest.approx(6.0)
    assert SE2Space(rotation_weight=0.5).volume() == pytest.approx(2 * math.pi * 0.5)
    assert SE3Space(rotation_weight=1.0).volume() == pytest.approx(8 * math.pi**2)


def test_se3_volume_matches_monte_carlo_ball_fraction() -> None:
    """The fraction of SO(3) within angle r of the identity is (r - sin r) / pi."""
    space = SE3Space(rotation_weight=1.0)
    x = space.sample_uniform(200_000, np.random.default_rng(3))
    ident = np.array([0.5, 0.5, 0.5, 1, 0, 0, 0.0])
    ang = space.rotation_angle(ident, x)
    for r in (0.5, 1.5, 2.5):
        assert np.mean(ang <= r) == pytest.approx((r - math.sin(r)) / math.pi, abs=0.005)


@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(sorted(SPACES)), seed=st.integers(0, 2**32 - 1), radius=st.floats(0.05, 0.6))
def test_neighbor_index_matches_brute_force(name: str, seed: int, radius: float) -> None:
    space = SPACES[name]
    x = _states(name, seed, 150)
    i, j = NeighborIndex(space, x).pairs_within(radius)
    d = space.distance(x[:, None, :], x[None, :, :])
    bi, bj = np.nonzero(np.triu(d <= radius, k=1))
    assert set(zip(i.tolist(), j.tolist())) == set(zip(bi.tolist(), bj.tolist()))


@settings(max_examples=20, deadline=None)
@given(name=st.sampled_from(sorted(SPACES)), seed=st.integers(0, 2**32 - 1), k=st.integers(1, 12))
def test_k_nearest_matches_brute_force(name: str, seed: int, k: int) -> None:
    space = SPACES[name]
    x = _states(name, seed, 80)
    i, j = NeighborIndex(space, x).k_nearest_pairs(k)
    d = space.distance(x[:, None, :], x[None, :, :])
    np.fill_diagonal(d, np.inf)
    kth = np.sort(d, axis=1)[:, k - 1]
    assert len(i) == 80 * k
    # Every reported neighbour is no farther than the true k-th nearest distance.
    assert np.all(d[i, j] <= kth[i] + 1e-12)


def test_validate_rejects_bad_states() -> None:
    space = BoxSpace.unit(2)
    with pytest.raises(CprmInputError, match="start .*out of bounds"):
        space.check_state([1.2, 0.5], "start")
    with pytest.raises(CprmInputError, match="NaN"):
        space.check_state([math.nan, 0.5], "goal")
    with pytest.raises(CprmInputError, match="dimension 3"):
        space.check_state([0.1, 0.2, 0.3], "start")
    with pytest.raises(CprmInputError, match="start .*has norm 0, not 1"):
        SE3Space().check_state([0.5, 0.5, 0.5, 0, 0, 0, 0], "start")
    with pytest.raises(CprmInputError, match="zero quaternion"):
        SE3Space().normalize(np.array([[0.5, 0.5, 0.5, 0, 0, 0, 0]]))


def test_space_dict_round_trip() -> None:
    for space in SPACES.values():
        again = space_from_dict(space.to_dict())
        assert again.to_dict() == space.to_dict()


def test_sampling_is_seeded() -> None:
    for space in SPACES.values():
        a = space.sample_uniform(10, np.random.default_rng(5))
        b = space.sample_uniform(10, np.random.default_rng(5))
        np.testing.assert_array_equal(a, b)
