"""Regenerating the shipped models: datasets are reused when they match and refused when not."""

from __future__ import annotations

from pathlib import Path

import pytest

from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob


def test_default_datasets_are_reused_or_refused(toy_data: Path) -> None:
    from cprm.learning.retrain import ensure_dataset

    job = LabelJob(family="narrow2d", worlds=8, n=400, seed=5, shard_size=4)
    before = {p: p.stat().st_mtime_ns for p in toy_data.glob("shard-*.npz")}
    assert ensure_dataset(job, toy_data, progress=False) == toy_data
    assert {p: p.stat().st_mtime_ns for p in toy_data.glob("shard-*.npz")} == before  # reused, not relabelled
    with pytest.raises(CprmInputError, match="holds a different dataset .*n was 400, now 300"):
        ensure_dataset(LabelJob(family="narrow2d", worlds=8, n=300, seed=5, shard_size=4), toy_data, progress=False)
