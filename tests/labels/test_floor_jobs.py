"""Labelling floor plans through the sharded labeller: PRM-RL (policy) and SL
(straight-line) roadmaps, read back with the floors regenerated from their seeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cprm.errors import CprmInputError
from cprm.labels.criticality import CriticalityConfig
from cprm.labels.job import LabelJob, label_world, policy_digest, world_seeds
from cprm.labels.policy import policy_betweenness
from cprm.labels.run import run_label_job
from cprm.labels.store import iter_shards, load_labelled_world, world_from_shard
from cprm.nav.floors import FloorSet
from cprm.planners.prm_rl import PRMRLConfig, StraightLinePRM
from cprm.worlds import generate_world

SMALL = {"size_min": 20.0, "size_max": 20.0}


def sl_job(**kw) -> LabelJob:
    fields = dict(family="office", params=SMALL, worlds=2, n=60, roots=20, seed=3, shard_size=1,
                  local_planner="straight")
    return LabelJob(**{**fields, **kw})


def test_straight_line_roadmap_edges_are_the_free_segments() -> None:
    world = generate_world("office", 5, SMALL)
    planner = StraightLinePRM(world, 0.3, PRMRLConfig(n=80, seed=1, max_edge_length=4.0)).build()
    rm = planner.roadmap_
    assert rm is not None and rm.n_edges > 0
    fs = FloorSet([world], 0.3, 0.1)
    d = np.linalg.norm(rm.nodes[:, None] - rm.nodes[None], axis=-1)
    region = fs.region(rm.nodes, 0)
    i, j = np.nonzero((d <= 4.0) & ~np.eye(rm.n_nodes, dtype=bool) & (region[:, None] == region[None, :]))
    free = fs.segment_free(rm.nodes[i], rm.nodes[j], 0)
    kept = np.zeros_like(d, dtype=bool)
    kept[rm.src, rm.dst] = True
    np.testing.assert_array_equal(kept[i, j], free)
    assert kept.sum() == free.sum() and free.any() and not free.all()
    np.testing.assert_array_equal(kept, kept.T)  # straight lines go both ways


def test_floor_dataset_round_trips_and_is_a_pure_function_of_the_job(tmp_path: Path) -> None:
    job = sl_job()
    run_label_job(job, tmp_path / "d", workers=1, progress=False)
    for k in range(2):
        lw = load_labelled_world(tmp_path / "d", k)
        seed_world, seed_roadmap, seed_roots = world_seeds(job, k)
        again = generate_world("office", seed_world, SMALL)
        np.testing.assert_array_equal(lw.world.blocked, again.blocked)  # the floor is regenerated
        planner = StraightLinePRM(again, 0.3, PRMRLConfig(n=60, seed=seed_roadmap))
        want = policy_betweenness(planner, CriticalityConfig(20), np.random.default_rng(seed_roots))
        np.testing.assert_array_equal(lw.states, planner.roadmap_.nodes)
        np.testing.assert_array_equal(lw.scores, want.scores)
        assert (lw.scores > 0).any() and lw.grid.size == 0 and lw.grid_resolution == pytest.approx(0.1)
    arrays = next(iter_shards(tmp_path / "d"))
    assert world_from_shard(arrays, 0).world.family == "office"


def test_policy_floor_job_records_the_policy_and_labels_with_rollouts() -> None:
    job = LabelJob(family="office", params=SMALL, worlds=1, n=12, roots=6, seed=0, trials=2)
    assert job.policy == "office-ppo" and job.policy_digest == policy_digest("office-ppo")
    out = label_world(job, 0)
    assert out["states"].shape == (12, 2) and np.all(out["scores"] >= 0)
    with pytest.raises(CprmInputError, match="policy office-ppo: the file changed"):
        LabelJob(family="office", params=SMALL, worlds=1, n=12, policy_digest="0" * 64)


@pytest.mark.parametrize(("fields", "message"), [
    ({"local_planner": "rrt"}, "local_planner must be 'policy' or 'straight'"),
    ({"robot": "l-shape"}, "the robot is the policy's disc"),
    ({"policy": "no-such-policy"}, "unknown policy 'no-such-policy'"),
    ({"trials": 0}, "trials must be an integer >= 1"),
    ({"max_edge_length": -1.0}, "max_edge_length must be a positive number"),
])
def test_bad_floor_jobs_are_refused_in_one_line(fields, message) -> None:
    with pytest.raises(CprmInputError, match=message):
        LabelJob(family="office", params=SMALL, worlds=1, n=20, **fields)
