"""``cprm label`` writes smoothed labels unless ``--no-smoothing`` is given: its scores are
compared with betweenness computed directly on the same roadmaps, both ways."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cli_runner import run
from cprm.collision import CollisionChecker, CollisionConfig
from cprm.labels.criticality import CriticalityConfig, betweenness
from cprm.labels.job import LabelJob, load_job_world, world_seeds
from cprm.labels.store import iter_shards, read_manifest
from cprm.planners.base import PRMConfig
from cprm.planners.uniform import UniformPRM
from cprm.roadmap import RoadmapConfig

WORLDS, N = 2, 150


def _label(out: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Run ``cprm label`` in-process; per world id, its stored (states, scores)."""
    code, _, err = run(["label", "--worlds", WORLDS, "--n", N, "--workers", 1, "--out", out, *extra], capsys)
    assert code == 0, err
    worlds = {}
    for shard in iter_shards(out):
        offsets = shard["offsets"]
        for k, world_id in enumerate(shard["world_ids"].tolist()):
            lo, hi = offsets[k], offsets[k + 1]
            worlds[world_id] = (shard["states"][lo:hi], shard["scores"][lo:hi])
    assert sorted(worlds) == list(range(WORLDS))
    return worlds


def _direct(index: int, smoothing: bool) -> tuple[np.ndarray, np.ndarray]:
    """World ``index``'s roadmap rebuilt as :func:`cprm.labels.job.label_world` builds it
    (the CLI's defaults: seed 0, gamma multiplier 1.1, default resolution, all roots)."""
    job = LabelJob(family="narrow2d", worlds=WORLDS, n=N)
    _, seed_roadmap, seed_roots = world_seeds(job, index)
    checker = CollisionChecker.point_robot(load_job_world(job, index), CollisionConfig(resolution=None))
    config = PRMConfig(n=N, seed=seed_roadmap, roadmap=RoadmapConfig(gamma_multiplier=1.1))
    roadmap = UniformPRM(checker, config).build().roadmap_
    scores = betweenness(roadmap, CriticalityConfig(None, smoothing), np.random.default_rng(seed_roots)).scores
    return roadmap.nodes, scores


def test_labels_are_smoothed_unless_no_smoothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    smoothed = _label(tmp_path / "default", capsys)
    plain = _label(tmp_path / "plain", capsys, "--no-smoothing")
    assert read_manifest(tmp_path / "default")["config"]["smoothing"] is True
    assert read_manifest(tmp_path / "plain")["config"]["smoothing"] is False
    for index in range(WORLDS):
        nodes, want_smoothed = _direct(index, smoothing=True)
        _, want_plain = _direct(index, smoothing=False)
        # Same roadmap in both datasets and in the direct rebuild, so the scores compare node by node.
        np.testing.assert_array_equal(smoothed[index][0], nodes)
        np.testing.assert_array_equal(plain[index][0], nodes)
        np.testing.assert_array_equal(smoothed[index][1], want_smoothed)
        np.testing.assert_array_equal(plain[index][1], want_plain)
        # Smoothing only takes credit away, and here it does take some.
        assert np.all(want_smoothed <= want_plain) and want_smoothed.sum() < want_plain.sum()
    assert any(not np.array_equal(smoothed[i][1], plain[i][1]) for i in range(WORLDS))
