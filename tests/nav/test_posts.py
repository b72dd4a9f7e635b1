"""Posts scattered over training floors (cprm.nav.posts) and the floor lists that ask
for them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cprm.errors import CprmInputError
from cprm.nav.floors import FloorSet
from cprm.nav.posts import obstacle_sizes, scatter_posts, speckle_density
from cprm.nav.training import FloorSpec, load_policy_preset
from cprm.worlds.grid import GridWorld

from .helpers import grid, room


def two_rooms() -> GridWorld:
    """Two 3 x 4 m rooms joined by a 0.8 m door in the wall between them."""
    cells = room(61, 40)
    cells[30, :] = 100
    cells[30, 16:24] = 0
    return grid(cells)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), density=st.floats(0.5, 20.0), clearance=st.floats(0.3, 1.2),
       side=st.integers(1, 3))
def test_posts_stand_only_where_the_floor_was_clear_enough(seed: int, density: float, clearance: float, side: int):
    world = two_rooms()
    out = scatter_posts(world, density, side * world.resolution, clearance, np.random.default_rng(seed))
    new = out.blocked & ~world.blocked
    assert not (world.blocked & ~out.blocked).any()  # nothing is cleared
    # every new cell lies within a post's reach from its centre cell, which was
    # clearance away (the distance field changes by at most the step between cells)
    reach = -(-(side - 1) // 2) * world.resolution * np.sqrt(2) + 1e-9
    assert (world.distance_field[new] >= clearance - reach).all()


def test_posts_never_close_the_door():
    world = two_rooms()
    out = scatter_posts(world, 30.0, 0.1, 0.9, np.random.default_rng(0))
    assert (out.blocked & ~world.blocked).sum() > 20  # dense: most clear cells hold a post
    # posts keep 0.9 m from the walls, so the disc still goes round every room and
    # through the door: the far corners of the two rooms share one region
    left, right = FloorSet([out], 0.3).region(np.array([[0.55, 0.55], [5.55, 0.55]]), np.zeros(2, dtype=np.int64))
    assert left >= 0 and left == right


def test_post_count_averages_the_density_over_the_clear_area():
    world = two_rooms()
    clear_area = float((world.distance_field >= 0.5).sum()) * world.resolution ** 2
    counts = [(scatter_posts(world, 4.0, 0.1, 0.5, np.random.default_rng(s)).blocked & ~world.blocked).sum()
              for s in range(60)]
    expected = 4.0 * clear_area
    # Poisson: the mean of 60 draws lies within 4 standard errors (a few posts merge or
    # fall on one cell only when two centres coincide, which the draw without
    # replacement rules out for one-cell posts)
    assert abs(np.mean(counts) - expected) < 4 * np.sqrt(expected / 60)


def test_no_density_leaves_the_floor_alone():
    world = two_rooms()
    assert scatter_posts(world, 0.0, 0.1, 0.9, np.random.default_rng(0)) is world


def test_floor_lists_scatter_posts_reproducibly_per_seed():
    plain = FloorSpec(office_seeds=[3], office_params={"size_min": 20, "size_max": 20})
    spec = FloorSpec(office_seeds=[3], office_params={"size_min": 20, "size_max": 20}, posts=0.6, posts_seed=4)
    again = FloorSpec(office_seeds=[3], office_params={"size_min": 20, "size_max": 20}, posts=0.6, posts_seed=4)
    other = FloorSpec(office_seeds=[3], office_params={"size_min": 20, "size_max": 20}, posts=0.6, posts_seed=5)
    (p,), (a,), (b,), (o,) = plain.worlds(), spec.worlds(), again.worlds(), other.worlds()
    np.testing.assert_array_equal(a.cells, b.cells)
    assert (a.blocked & ~p.blocked).any() and not np.array_equal(a.cells, o.cells)
    assert not (p.blocked & ~a.blocked).any()


@pytest.mark.parametrize("field, value", [("posts", -0.1), ("post_size", float("nan")), ("post_clearance", "far"),
                                          ("posts_seed", -1), ("posts_seed", 1.5)])
def test_bad_post_settings_name_the_field(field: str, value: object):
    with pytest.raises(CprmInputError, match=field):
        FloorSpec(office_seeds=[0], **{field: value})  # type: ignore[arg-type]


def test_posts_need_a_floor_plan():
    volume = GridWorld(np.zeros((4, 4, 4), dtype=np.int8), 0.1)
    with pytest.raises(CprmInputError, match="2D floor plans"):
        scatter_posts(volume, 1.0, 0.1, 0.1, np.random.default_rng(0))


def test_posts_preset_differs_from_office_ppo_geodesic_near_only_in_its_posts():
    shaped = load_policy_preset("office-ppo-geodesic-near").to_dict()
    posts = load_policy_preset("office-ppo-posts-near").to_dict()
    for split, seed in (("train", 1), ("validation", 2)):
        assert (posts[split].pop("posts"), posts[split].pop("posts_seed")) == (0.2, seed)
        shaped[split].pop("posts"), shaped[split].pop("posts_seed")
    assert posts["test"]["posts"] == 0.0  # the held-out floors stay as they are
    assert {k: v for k, v in posts.items() if k != "name"} == {k: v for k, v in shaped.items() if k != "name"}


def test_speckle_density_counts_small_components_per_free_area():
    cells = room(40, 40)  # 4 x 4 m, its border one component
    cells[10, 10] = 100  # a one-cell speckle
    cells[20:22, 20:22] = 100  # four cells: still a speckle
    cells[30, 30] = cells[31, 31] = 100  # diagonal neighbours join (8-connected): two cells, one speckle
    cells[5:8, 30:32] = 100  # six cells: not a speckle
    world = grid(cells)
    labels, sizes = obstacle_sizes(world)
    assert sorted(sizes.tolist()) == [1, 2, 4, 6, 156]
    assert labels[10, 10] > 0 and sizes[labels[10, 10] - 1] == 1 and labels[1, 1] == 0
    free_area = float((~world.blocked).sum()) * 0.01
    assert speckle_density(world) == pytest.approx(3 / free_area)
    assert speckle_density(world, max_cells=6) == pytest.approx(4 / free_area)
    assert speckle_density(world, max_cells=20, min_cells=5) == pytest.approx(1 / free_area)
