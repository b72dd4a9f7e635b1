"""Tests for the voronoi2d family (cprm.worlds.voronoi): determinism, reachability,
passages that are real gaps, walls that seal every border, and parameter checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import ndimage

from cprm.errors import CprmInputError
from cprm.worlds import generate_world, make_params
from cprm.worlds.voronoi import VoronoiParams
from cprm.worlds.walls import WallWorld

SEEDS = range(12)
VARIED = {"gap": 0.055, "gap_max": 0.07, "wall": 0.02, "wall_max": 0.03}


def normal_of(along: np.ndarray) -> np.ndarray:
    return np.array([-along[1], along[0]])


def assert_identical(a: WallWorld, b: WallWorld) -> None:
    for name in ("bounds", "centers", "angles", "half", "sites", "links"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert len(a.passages) == len(b.passages)
    for p, q in zip(a.passages, b.passages):
        np.testing.assert_array_equal(np.r_[p.centre, p.along, p.gap, p.thickness],
                                      np.r_[q.centre, q.along, q.gap, q.thickness])
    assert a.params == b.params and a.seed == b.seed and a.family == b.family == "voronoi2d"


@pytest.mark.parametrize("params", [None, VARIED, {"closed_fraction": 0.4, "sites": 6}])
def test_same_seed_same_world(params) -> None:
    for seed in (0, 3, 99):
        assert_identical(generate_world("voronoi2d", seed, params), generate_world("voronoi2d", seed, params))


def test_different_seeds_differ() -> None:
    worlds = [generate_world("voronoi2d", s) for s in SEEDS]
    keys = {w.sites.round(12).tobytes() for w in worlds}
    assert len(keys) == len(worlds)
    for a, b in zip(worlds, worlds[1:]):
        assert a.centers.shape != b.centers.shape or not np.array_equal(a.centers, b.centers)


def test_defaults_and_recorded_params() -> None:
    world = generate_world("voronoi2d", 1)
    assert isinstance(world, WallWorld)
    assert world.family == "voronoi2d" and world.seed == 1
    assert world.params == dataclasses.asdict(VoronoiParams())
    np.testing.assert_array_equal(world.bounds, [[0, 1], [0, 1]])
    world = generate_world("voronoi2d", 1, {"gap": "0.07", "sites": "5"})  # CLI strings are typed
    assert world.params["gap"] == 0.07 and world.params["sites"] == 5 and len(world.sites) == 5


@pytest.mark.parametrize("params", [None, VARIED, {"closed_fraction": 0.5}, {"passage_margin": 0.1},
                                    {"sites": 20, "min_site_spacing": 0.12}])
@pytest.mark.parametrize("seed", range(8))
def test_structure(seed: int, params) -> None:
    """Sites spaced and inside the margin; every region reachable through passages;
    walls exactly as thick as drawn; one link per passage, joining the two regions the
    passage lies between."""
    p = make_params("voronoi2d", params)
    world = generate_world("voronoi2d", seed, params)
    sites = world.sites
    k = len(sites)
    assert (p.min_sites <= k <= p.max_sites) if not p.sites else k == p.sites
    assert np.all((sites >= p.margin) & (sites <= 1 - p.margin))
    d = np.linalg.norm(sites[:, None] - sites[None], axis=2)
    assert d[np.triu_indices(k, 1)].min() >= p.min_site_spacing

    hops = world.region_hops()
    assert hops.shape == (k, k) and np.all(hops >= 0), "every region is reachable"
    assert np.all(np.diag(hops) == 0) and np.all(hops[~np.eye(k, dtype=bool)] >= 1)

    thick = 2 * world.half[:, 1]
    if p.wall_max > p.wall:
        assert np.all((thick >= p.wall - 1e-12) & (thick <= p.wall_max + 1e-12))
        assert np.ptp(thick) > 0
    else:
        np.testing.assert_allclose(thick, p.wall, rtol=1e-12)
    gaps = np.array([q.gap for q in world.passages])
    if p.gap_max > p.gap:
        assert np.all((gaps >= p.gap) & (gaps <= p.gap_max)) and np.ptp(gaps) > 0
    else:
        np.testing.assert_array_equal(gaps, p.gap)

    assert world.links.shape == (len(world.passages), 2)
    assert len({tuple(pair) for pair in world.links.tolist()}) == len(world.links), "one passage per border"
    for q, (i, j) in zip(world.passages, world.links):
        assert i < j
        assert np.linalg.norm(q.along) == pytest.approx(1.0)
        # On the bisector of sites i and j, along the border (perpendicular to i -> j) ...
        assert np.linalg.norm(q.centre - sites[i]) == pytest.approx(np.linalg.norm(q.centre - sites[j]), abs=1e-9)
        assert abs(q.along @ (sites[j] - sites[i])) < 1e-9
        # ... and on the border itself: no other site is nearer.
        assert np.linalg.norm(q.centre - sites, axis=1).min() >= np.linalg.norm(q.centre - sites[i]) - 1e-9
        # Its wall is as thick as the passage says.
        side = world.signed_distance(np.array([q.centre + (q.gap / 2 + q.thickness / 2 + 1e-3) * q.along]))[0]
        assert side == pytest.approx(-q.thickness / 2, abs=1e-9)
        # Stepping out of the wall on either side lands in the two regions.
        n = normal_of(q.along)
        out = np.array([q.centre + (q.thickness / 2 + 1e-3) * n, q.centre - (q.thickness / 2 + 1e-3) * n])
        assert sorted(world.region_of(out).tolist()) == [i, j]


@pytest.mark.parametrize("params", [None, VARIED])
@pytest.mark.parametrize("seed", SEEDS)
def test_passages_are_free_gaps_exactly_gap_wide(seed: int, params) -> None:
    """Across the wall, through the passage's middle (centre + t * normal, |t| <= half
    the thickness), the free disc is at least half the gap wide; the gap ends exactly
    gap / 2 either side of the centre (points there touch a wall, points just beyond
    are inside one)."""
    world = generate_world("voronoi2d", seed, params)
    assert world.passages
    for q in world.passages:
        n = normal_of(q.along)
        t = np.linspace(-q.thickness / 2, q.thickness / 2, 21)
        line = q.centre + t[:, None] * n
        assert world.signed_distance(line).min() >= q.gap / 2 - 1e-9, f"passage at {q.centre} is blocked"
        # Wider than the gap at the wall's middle it is not.
        ends = np.array([q.centre + q.gap / 2 * q.along, q.centre - q.gap / 2 * q.along])
        np.testing.assert_allclose(world.signed_distance(ends), 0.0, atol=1e-9)
        beyond = np.array([q.centre + (q.gap / 2 + 1e-4) * q.along, q.centre - (q.gap / 2 + 1e-4) * q.along])
        assert np.all(world.signed_distance(beyond) < 0)
        # A point robot fits through, with the bounds too.
        assert np.all(world.free_radius(line) >= q.gap / 2 - 1e-9)
        # The border goes on, walled, for at least passage_margin either side of the gap.
        margin = world.params["passage_margin"]
        for sign in (1, -1):
            s = np.linspace(1e-4, margin, 12)  # from the gap's edge; depth grows to half the thickness
            depth = world.signed_distance(q.centre + sign * (q.gap / 2 + s)[:, None] * q.along)
            assert np.all(depth <= -np.minimum(s, q.thickness / 2) + 1e-9)


def _fill_passages(world: WallWorld) -> WallWorld:
    """The same world with every passage plugged by a wall piece over its gap."""
    plugs_c = [q.centre for q in world.passages]
    plugs_a = [math.atan2(q.along[1], q.along[0]) for q in world.passages]
    plugs_h = [[q.gap / 2 + 1e-6, q.thickness / 2] for q in world.passages]
    return WallWorld(world.bounds, np.vstack([world.centers, *plugs_c]), np.r_[world.angles, plugs_a],
                     np.vstack([world.half, *plugs_h]), sites=world.sites, links=world.links)


THIN = {"sites": 20, "min_site_spacing": 0.12, "margin": 0.05, "gap": 0.04, "passage_margin": 0.02, "wall": 0.015}


@pytest.mark.parametrize("params", [None, VARIED, THIN])
@pytest.mark.parametrize("seed", [0, 1, 4, 5])  # THIN seed 4 walls off a one-cell pocket
def test_walls_seal_every_border(seed: int, params) -> None:
    """With its passages plugged, free space falls apart into the Voronoi regions: no
    leak where walls meet at a Voronoi vertex, every region one connected piece.
    With them open, it is one piece. (Free cells of a 400x400 grid, 4-connected; a wall
    is at least 6 cells thick, so a grid cannot step across one.)"""
    world = generate_world("voronoi2d", seed, params)
    n = 400
    xs = (np.arange(n) + 0.5) / n
    centres = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1).reshape(-1, 2)
    region = world.region_of(centres).reshape(n, n)
    assert 2 * world.half[:, 1].min() > 4 / n

    plugged = _fill_passages(world)
    free = (plugged.signed_distance(centres) > 0).reshape(n, n)
    labels, count = ndimage.label(free)
    sizes = ndimage.sum(np.ones_like(labels), labels, np.arange(1, count + 1))
    for lab in range(1, count + 1):
        assert len(np.unique(region[labels == lab])) == 1, f"component {lab} spans several regions"
    # One large piece per region; where walls meet at a sharp angle they may wall off a
    # pocket of a few cells, which no roadmap needs.
    big = np.flatnonzero(sizes > 50) + 1
    assert sorted(int(region[labels == lab][0]) for lab in big) == list(range(len(world.sites)))
    assert sizes[sizes <= 50].sum() < 1e-3 * n * n

    open_free = (world.signed_distance(centres) > 0).reshape(n, n)
    open_labels, open_count = ndimage.label(open_free)
    open_sizes = ndimage.sum(np.ones_like(open_labels), open_labels, np.arange(1, open_count + 1))
    assert (open_sizes > 50).sum() == 1


def test_closed_borders_get_no_passage() -> None:
    """closed_fraction closes borders (same sites, fewer passages than with none closed,
    on average), and never so many that a region is cut off."""
    counts_open, counts_closed = [], []
    for seed in SEEDS:
        a = generate_world("voronoi2d", seed)
        b = generate_world("voronoi2d", seed, {"closed_fraction": 0.3})
        counts_open.append(len(a.passages))
        counts_closed.append(len(b.passages))
        assert np.all(b.region_hops() >= 0)
        assert len(b.links) >= len(b.sites) - 1
    assert sum(counts_closed) < sum(counts_open)


@pytest.mark.parametrize("sites", [2, 3, 4])
def test_few_regions(sites: int) -> None:
    world = generate_world("voronoi2d", 0, {"sites": sites})
    assert len(world.sites) == sites
    hops = world.region_hops()
    assert np.all(hops >= 0)


@pytest.mark.parametrize("params,match", [
    ({"gap_max": 0.05}, "gap_max"),
    ({"wall_max": 0.01}, "wall_max"),
    ({"closed_fraction": 1.0}, "closed_fraction"),
    ({"closed_fraction": -0.1}, "closed_fraction"),
    ({"gap": 0.0}, "gap"),
    ({"gap": -0.06}, "gap"),
    ({"wall": 0.0}, "wall"),
    ({"min_site_spacing": 0.0}, "min_site_spacing"),
    ({"margin": 0.5}, "margin"),
    ({"margin": 0.0}, "margin"),
    ({"passage_margin": -0.01}, "passage_margin"),
    ({"min_sites": 1}, "min_sites"),
    ({"min_sites": 10, "max_sites": 9}, "min_sites"),
    ({"max_sites": 65}, "max_sites"),
    ({"sites": 1}, "sites"),
    ({"sites": 65}, "sites"),
    ({"sites": 40, "min_site_spacing": 0.3}, "sites"),  # cannot be placed
])
def test_bad_params_are_rejected(params, match: str) -> None:
    with pytest.raises(CprmInputError, match=match):
        generate_world("voronoi2d", 0, params)


def test_gap_max_equal_to_gap_is_fine() -> None:
    world = generate_world("voronoi2d", 0, {"gap": 0.06, "gap_max": 0.06, "wall_max": 0.025})
    assert world.passages and all(q.gap == 0.06 for q in world.passages)


def test_make_params_checks_names_and_types() -> None:
    p = make_params("voronoi2d", {"gap": 0.08, "sites": 9.0})
    assert isinstance(p, VoronoiParams) and p.gap == 0.08 and p.sites == 9 and isinstance(p.sites, int)
    for bad, match in [({"gapp": 0.05}, "unknown param 'gapp'"), ({"sites": 2.5}, "sites"),
                       ({"gap": "wide"}, "gap"), ({"gap": float("nan")}, "gap"), ({"closed_fraction": True}, "closed")]:
        with pytest.raises(CprmInputError, match=match):
            make_params("voronoi2d", bad)
    with pytest.raises(CprmInputError, match="unknown param"):
        generate_world("voronoi2d", 0, {"thickness": 0.02})
