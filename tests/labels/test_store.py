"""Labelled datasets: determinism across executors, kill-and-resume, refusals, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cli_runner import run
from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob
from cprm.labels.run import run_label_job
from cprm.labels.store import iter_shards, label_stats, load_labelled_world, shard_path
from cprm.worlds import generate_world, save_box_world

CPRM = str(Path(sys.executable).with_name("cprm"))
SMALL = dict(family="narrow2d", worlds=6, n=150, roots=150, seed=3, shard_size=2)


def _arrays(folder: Path) -> list[dict[str, np.ndarray]]:
    return list(iter_shards(folder))


def _assert_same_dataset(a: Path, b: Path) -> None:
    sa, sb = _arrays(a), _arrays(b)
    assert len(sa) == len(sb)
    for x, y in zip(sa, sb):
        assert x.keys() == y.keys()
        for key in x:
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)


def test_serial_and_process_pool_give_identical_datasets(tmp_path: Path) -> None:
    run_label_job(LabelJob(**SMALL), tmp_path / "serial", workers=1, progress=False)
    run_label_job(LabelJob(**SMALL), tmp_path / "pool", workers=2, progress=False)
    _assert_same_dataset(tmp_path / "serial", tmp_path / "pool")


def test_dataset_contents(tmp_path: Path) -> None:
    job = LabelJob(**SMALL)
    run_label_job(job, tmp_path / "d", workers=1, progress=False)
    manifest = json.loads((tmp_path / "d" / "manifest.json").read_text())
    assert manifest["format"] == "cprm-label-dataset" and manifest["config"]["n"] == 150
    assert manifest["code_version"]["cprm"]
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == [
        "manifest.json", "shard-00000.npz", "shard-00001.npz", "shard-00002.npz",
    ]
    for world_id in range(6):
        lw = load_labelled_world(tmp_path / "d", world_id)
        assert lw.world_id == world_id
        assert lw.states.shape == (150, 2) and lw.scores.shape == (150,)
        assert lw.grid.shape == (100, 100) and lw.grid.dtype == np.uint8
        assert lw.grid_resolution == pytest.approx(0.01)
        # The stored world is the one its seed generates, and so is the grid.
        again = generate_world("narrow2d", lw.world_seed)
        np.testing.assert_array_equal(lw.world.mins, again.mins)
        np.testing.assert_array_equal(lw.exact, again.exact)
        np.testing.assert_array_equal(lw.grid, again.rasterize(100).blocked.astype(np.uint8))
        assert lw.world.family == "narrow2d" and lw.world.params == again.params  # read back, not None
        assert np.all(lw.scores >= 0)
    stats = label_stats(tmp_path / "d")
    all_scores = np.concatenate([a["scores"] for a in _arrays(tmp_path / "d")])
    assert stats.worlds == 6 and stats.samples == 900
    assert stats.critical_fraction == pytest.approx(np.mean(all_scores > 0))
    assert stats.quantiles["q100"] == pytest.approx(all_scores.max())


def test_3d_dataset_stores_36_cubed_grids(tmp_path: Path) -> None:
    job = LabelJob(family="narrow3d", worlds=2, n=120, roots=30, seed=0, shard_size=2)
    run_label_job(job, tmp_path / "d3", workers=1, progress=False)
    lw = load_labelled_world(tmp_path / "d3", 1)
    assert lw.grid.shape == (36, 36, 36) and lw.states.shape == (120, 3)
    assert lw.exact.shape == (9,)


@pytest.mark.parametrize("workers", ["1", "2"])
def test_kill_and_resume_matches_an_uninterrupted_run(tmp_path: Path, workers: str) -> None:
    """SIGKILL the whole process group (driver and pool workers) part-way, then resume."""
    args = ["label", "--family", "narrow2d", "--worlds", "8", "--n", "400", "--roots", "400",
            "--seed", "5", "--shard-size", "1", "--workers", workers]
    killed = tmp_path / "killed"
    proc = subprocess.Popen([CPRM, *args, "--out", str(killed)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(killed.glob("shard-*.npz"))) < 2:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = len(list(killed.glob("shard-*.npz")))
    assert 2 <= done_before < 8, "the run must be killed part-way"
    resumed = subprocess.run([CPRM, *args, "--out", str(killed)], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{done_before} already done" in resumed.stdout
    assert not list(killed.glob("*.tmp*")), "stale temp files must be cleaned up"
    full = tmp_path / "full"
    subprocess.run([CPRM, *args, "--out", str(full)], check=True, capture_output=True, timeout=300)
    _assert_same_dataset(killed, full)


def test_rerun_resumes_and_different_arguments_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    base = ["label", "--worlds", "3", "--n", "100", "--shard-size", "2", "--workers", "1", "--out", str(out)]
    code, stdout, _ = run(base, capsys)
    assert code == 0 and "2 shards written, 0 already done, 3 worlds labelled" in stdout
    code, stdout, _ = run(["label", "--worlds", "1", "--n", "100", "--out", str(tmp_path / "one")], capsys)
    assert code == 0 and "1 shard written" in stdout and "1 world labelled" in stdout
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    code, stdout, _ = run(base, capsys)
    assert code == 0 and "0 shards written, 2 already done" in stdout
    code, _, err = run(base[:-2] + ["--seed", "9", "--out", str(out)], capsys)
    assert code == 2 and "different arguments" in err and "seed was 0, now 9" in err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before


def test_world_files_are_labelled_and_changes_detected(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = tmp_path / "worlds"
    files.mkdir()
    for k in range(3):
        save_box_world(generate_world("narrow2d", 40 + k, {"gap": 0.05}), files / f"w{k}.json")
    out = tmp_path / "d"
    argv = ["label", "--world-files", str(files), "--n", "120", "--workers", "1", "--out", str(out)]
    assert run(argv, capsys)[0] == 0
    lw = load_labelled_world(out, 2)
    np.testing.assert_array_equal(lw.world.mins, generate_world("narrow2d", 42, {"gap": 0.05}).mins)
    save_box_world(generate_world("narrow2d", 99), files / "w1.json")
    code, _, err = run(argv, capsys)
    assert code == 2 and "world_digests" in err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--family", "nope"], "nope"),
        (["--roots", "200"], "m=200 must satisfy"),
        (["--n", "0"], "empty roadmap"),
        (["--param", "gap=wide"], "gap"),
        (["--shard-size", "0"], "shard-size"),
    ],
)
def test_bad_label_arguments_write_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str],
                                           message: str) -> None:
    out = tmp_path / "never"
    code, _, err = run(["label", "--worlds", "2", "--n", "100", "--out", str(out), *extra], capsys)
    assert code == 2
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_world_with_no_free_space_fails_clearly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = tmp_path / "worlds"
    files.mkdir()
    full = {"format": "cprm-box-world", "version": 1, "bounds": [[0, 1], [0, 1]], "boxes": [{"min": [0, 0], "max": [1, 1]}]}
    (files / "blocked.json").write_text(json.dumps(full))
    out = tmp_path / "d"
    code, _, err = run(["label", "--world-files", str(files), "--n", "20", "--workers", "1", "--out", str(out)], capsys)
    assert code == 2 and "blocked.json" in err and "free" in err
    assert not out.exists(), "a run that labelled nothing must leave no dataset behind"


def test_missing_and_corrupt_shards_are_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    run_label_job(LabelJob(**SMALL), out, workers=1, progress=False)
    victim = shard_path(out, 1)
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])
    code, _, err = run(["label-stats", str(out)], capsys)
    assert code == 2 and "shard-00001.npz" in err and "corrupt" in err
    victim.unlink()
    code, _, err = run(["label-stats", str(out)], capsys)
    assert code == 2 and "shard-00001.npz" in err and "missing" in err
    code, _, err = run(["label-stats", str(tmp_path / "nowhere")], capsys)
    assert code == 2 and "not a cprm dataset" in err
    # Resuming recomputes the missing shard and the dataset is whole again.
    run_label_job(LabelJob(**SMALL), out, workers=1, progress=False)
    assert label_stats(out).worlds == 6


def test_label_stats_and_plot_labels_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    run_label_job(LabelJob(**SMALL), out, workers=1, progress=False)
    code, stdout, _ = run(["label-stats", str(out)], capsys)
    assert code == 0 and "worlds           6" in stdout and "samples          900" in stdout
    png = tmp_path / "labels.png"
    code, _, _ = run(["plot-labels", "--data", str(out), "--world", "1", "--out", str(png)], capsys)
    assert code == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = run(["plot-labels", "--data", str(out), "--world", "6", "--out", str(png)], capsys)
    assert code == 2 and "out of range" in err


def test_ray_executor_matches_local(tmp_path: Path) -> None:
    if os.environ.get("CI"):
        import ray  # CI installs the ray extra: a missing one must fail, not skip
    else:
        ray = pytest.importorskip("ray")
    run_label_job(LabelJob(**SMALL), tmp_path / "local", workers=1, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        run_label_job(LabelJob(**SMALL), tmp_path / "ray", executor="ray", progress=False)
    finally:
        ray.shutdown()
    _assert_same_dataset(tmp_path / "local", tmp_path / "ray")


def test_job_validation() -> None:
    with pytest.raises(CprmInputError, match="^worlds must be >= 1") as exc:
        LabelJob(worlds=0)
    assert exc.value.field == "worlds"  # the library names the field; the CLI maps it to --worlds
    with pytest.raises(CprmInputError, match="^seed"):
        LabelJob(seed=-1)


def test_unreachable_ray_address_fails_fast_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import socket
    import time

    with socket.socket() as s:  # a free port with nothing listening on it
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    code, _, err = run(["label", "--worlds", "2", "--n", "50", "--executor", "ray", "--ray-address", f"127.0.0.1:{port}",
                        "--out", str(tmp_path / "d")], capsys)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert f"--ray-address 127.0.0.1:{port}: no Ray cluster answers there" in err
    assert time.perf_counter() - t0 < 10
    assert not (tmp_path / "d").exists()


def test_conflicting_or_inconsistent_label_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    files = tmp_path / "mixed"
    files.mkdir()
    save_box_world(generate_world("narrow2d", 1), files / "a.json")
    save_box_world(generate_world("narrow3d", 1), files / "b.json")
    out = tmp_path / "never"
    code, _, err = run(["label", "--world-files", str(files), "--out", str(out)], capsys)
    assert code == 2 and "mixes 2D worlds" in err
    code, _, err = run(["label", "--world-files", str(files), "--family", "narrow2d", "--out", str(out)], capsys)
    assert code == 2 and "drop --family" in err
    code, _, err = run(["label", "--worlds", "2", "--ray-address", "localhost:1", "--out", str(out)], capsys)
    assert code == 2 and "--ray-address needs executor ray" in err
    code, _, err = run(["label", "--worlds", "2", "--grid-cells", "100000", "--out", str(out)], capsys)
    assert code == 2 and "--grid-cells" in err
    assert not out.exists()


def test_corrupt_manifest_is_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    run_label_job(LabelJob(**SMALL), out, workers=1, progress=False)
    manifest = json.loads((out / "manifest.json").read_text())
    for broken in ({**manifest, "config": {"foo": 1}}, {**manifest, "n_shards": "x"}, {**manifest, "n_shards": 7}):
        (out / "manifest.json").write_text(json.dumps(broken))
        for argv in (["label-stats", str(out)], ["plot-labels", "--data", str(out), "--out", str(tmp_path / "p.png")]):
            code, _, err = run(argv, capsys)
            assert code == 2 and "manifest.json" in err and "Traceback" not in err


def test_code_changes_refuse_resume(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import cprm.labels.store as ds

    out = tmp_path / "d"
    run_label_job(LabelJob(**SMALL), out, workers=1, progress=False)
    monkeypatch.setattr(ds, "source_digest", lambda: "0123456789abcdef")
    with pytest.raises(CprmInputError, match="different code"):
        run_label_job(LabelJob(**SMALL), out, workers=1, progress=False)
