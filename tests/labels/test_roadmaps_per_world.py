"""Several roadmaps labelled on one world (the physical preset's "2 environments, 5k
samples"): shared world seeds, own roadmap seeds, and a training split that keeps a
world's roadmaps on one side."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cli_runner import run
from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob, world_seeds
from cprm.labels.run import run_label_job
from cprm.labels.store import load_labelled_world
from cprm.learning.preset import load_preset
from cprm.learning.training import load_labelled_states, split_by_world, split_worlds, train_model


def test_one_roadmap_per_world_keeps_the_seeds_every_dataset_was_made_with() -> None:
    job = LabelJob(family="narrow2d", worlds=5, n=10, seed=7)
    for k in range(5):
        want = np.random.SeedSequence(7, spawn_key=(k,)).generate_state(3)
        assert world_seeds(job, k) == tuple(int(v) for v in want)


def test_roadmaps_of_a_world_share_its_floor_and_draw_their_own_samples() -> None:
    one = LabelJob(family="narrow2d", worlds=3, n=10, seed=7)
    many = LabelJob(family="narrow2d", worlds=3, n=10, seed=7, roadmaps_per_world=4)
    assert many.n_worlds == 12 and many.n_shards == 1
    seeds = [world_seeds(many, k) for k in range(12)]
    for w in range(3):
        block = seeds[4 * w: 4 * w + 4]
        assert {s[0] for s in block} == {world_seeds(one, w)[0]}  # the same world as a one-roadmap job's
        assert block[0] == world_seeds(one, w)  # whose first roadmap it also keeps
    assert len({s[1] for s in seeds}) == 12 and len({s[2] for s in seeds}) == 12


@pytest.mark.parametrize(("fields", "message"), [
    ({"roadmaps_per_world": 0}, "roadmaps_per_world must be >= 1, got 0"),
    ({"world_files": ["a.json"], "world_digests": ["0"], "roadmaps_per_world": 2},
     "roadmaps_per_world applies to a family's worlds"),
])
def test_bad_roadmap_counts_are_refused(fields, message) -> None:
    with pytest.raises(CprmInputError, match=message):
        LabelJob(family="narrow2d", worlds=2, n=10, **fields)


@given(st.lists(st.integers(0, 6), min_size=2, max_size=40).filter(lambda w: len(set(w)) >= 2),
       st.floats(0.05, 0.9), st.integers(0, 2**32 - 1))
def test_the_split_never_puts_one_world_on_both_sides(entry_world, fraction, seed) -> None:
    w = np.array(entry_world)
    train, val = split_by_world(w, fraction, np.random.default_rng(seed))
    assert len(train) and len(val)
    np.testing.assert_array_equal(np.sort(np.concatenate([train, val])), np.arange(len(w)))
    assert not set(w[train]) & set(w[val])


def test_one_entry_per_world_splits_as_before() -> None:
    train, val = split_by_world(np.arange(10), 0.2, np.random.default_rng(3))
    want_train, want_val = split_worlds(10, 0.2, np.random.default_rng(3))
    np.testing.assert_array_equal(train, want_train)
    np.testing.assert_array_equal(val, want_val)


def test_a_many_roadmap_dataset_labels_reads_back_and_trains_by_world(tmp_path: Path) -> None:
    job = LabelJob(family="narrow2d", worlds=3, n=150, seed=2, roadmaps_per_world=2, shard_size=2)
    run_label_job(job, tmp_path / "d", workers=1, progress=False)
    a, b, c = (load_labelled_world(tmp_path / "d", k) for k in (0, 1, 2))
    assert a.world_seed == b.world_seed != c.world_seed
    np.testing.assert_array_equal(a.grid, b.grid)
    assert not np.array_equal(a.states, b.states)
    preset = load_preset("narrow2d-local")
    preset.training.epochs = 1
    preset.training.val_fraction = 0.3
    data = load_labelled_states(tmp_path / "d", preset)
    np.testing.assert_array_equal(data.entry_world, [0, 0, 1, 1, 2, 2])
    _, report = train_model(preset, data, progress=False)
    assert (report.train_worlds, report.val_worlds) == (2, 1)


def test_the_label_command_draws_several_roadmaps_per_world(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    code, stdout, err = run(["label", "--worlds", "2", "--roadmaps-per-world", "2", "--n", "60", "--workers", "1",
                             "--out", str(out)], capsys)
    assert code == 0, err
    assert "4 roadmaps labelled" in stdout
    assert load_labelled_world(out, 1).world_seed == load_labelled_world(out, 0).world_seed
    code, _, err = run(["label", "--roadmaps-per-world", "0", "--out", str(tmp_path / "e")], capsys)
    assert code != 0 and "--roadmaps-per-world must be >= 1, got 0" in err and not (tmp_path / "e").exists()
