"""Running a labelling job: a local process pool or a Ray cluster, resumable.

The driver gathers finished worlds and writes a shard as soon as all of its worlds are
done; a rerun with the same arguments skips finished shards (see :mod:`cprm.labels.store`).
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cprm.errors import CprmInputError
from cprm.labels.job import LabelJob, label_world, label_world_from_dict
from cprm.labels.store import MANIFEST, prepare_output, write_shard

#: How long the TCP probe of a Ray address may wait.
RAY_PROBE_TIMEOUT_S = 5.0


def _shard_worlds(job: LabelJob, shard: int) -> range:
    return range(shard * job.shard_size, min((shard + 1) * job.shard_size, job.n_worlds))


def _run_local(job: LabelJob, worlds: list[int], workers: int) -> Iterator[tuple[int, dict[str, Any]]]:
    if workers <= 1:
        for index in worlds:
            yield index, label_world(job, index)
        return
    from concurrent.futures import as_completed

    from cprm.processes import process_pool

    spec = job.to_dict()
    with process_pool(workers) as pool:
        futures = {pool.submit(label_world_from_dict, spec, i): i for i in worlds}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def probe_ray_address(address: str, timeout_s: float = RAY_PROBE_TIMEOUT_S) -> None:
    """Fail fast, in one line, when nothing listens at a Ray address.

    ``ray.init`` waits without a timeout for an address that does not answer, so a
    ``host:port`` (or ``ray://host:port``) address is first tried with a plain TCP
    connection. ``auto`` and other forms are left to Ray, which fails on its own.
    """
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout_s).close()
    except OSError as exc:
        reason = "timed out" if isinstance(exc, TimeoutError) else (exc.strerror or type(exc).__name__)
        raise CprmInputError(f"ray_address {address}: no Ray cluster answers there ({reason} after at most {timeout_s:g} s)",
                             field="ray_address") from None


def _run_ray(job: LabelJob, worlds: list[int], workers: int, address: str | None) -> Iterator[tuple[int, dict[str, Any]]]:
    try:
        import ray
    except ImportError:
        raise CprmInputError("executor ray needs the ray extra: pip install 'cprm[ray]'", field="executor") from None
    if not ray.is_initialized():
        if address:
            probe_ray_address(address)
            try:
                ray.init(address=address, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                message = " ".join(str(exc).split())[:300]
                raise CprmInputError(f"ray_address {address}: cannot connect ({message})", field="ray_address") from None
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    task = ray.remote(label_world_from_dict)
    spec = job.to_dict()
    pending = {task.remote(spec, i): i for i in worlds}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                index = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    # Bad input inside a task is still bad input: surface the one-line reason.
                    if isinstance(exc.cause, CprmInputError):
                        raise CprmInputError(str(exc.cause)) from None
                    raise
                yield index, result
    finally:
        for ref in pending:
            ray.cancel(ref)


def available_cpus() -> int:
    """CPUs this process may run on (respects affinity masks and container limits)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@dataclass
class LabelReport:
    """What a labelling run did."""

    shards_written: int
    shards_skipped: int
    worlds_labelled: int
    seconds: float


def run_label_job(
    job: LabelJob,
    out: str | os.PathLike,
    executor: str = "local",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
) -> LabelReport:
    """Label every world of ``job`` into ``out``, resuming where a previous run stopped."""
    if executor not in ("local", "ray"):
        raise CprmInputError(f"executor must be 'local' or 'ray', got {executor!r}", field="executor")
    if ray_address and executor != "ray":
        raise CprmInputError("ray_address needs executor ray", field="ray_address")
    out_path = Path(out)
    t0 = time.perf_counter()
    todo, created = prepare_output(out_path, job)
    workers = workers or available_cpus()
    worlds = [i for shard in todo for i in _shard_worlds(job, shard)]
    from tqdm import tqdm

    waiting: dict[int, dict[int, dict[str, Any]]] = {s: {} for s in todo}
    written = 0
    try:
        stream = _run_ray(job, worlds, workers, ray_address) if executor == "ray" else _run_local(job, worlds, workers)
        with tqdm(total=len(worlds), desc="labelling worlds", unit="world", disable=None if progress else True) as bar:
            for index, result in stream:
                shard = index // job.shard_size
                waiting[shard][index] = result
                bar.update(1)
                if len(waiting[shard]) == len(_shard_worlds(job, shard)):
                    write_shard(out_path, shard, [waiting[shard][i] for i in _shard_worlds(job, shard)])
                    del waiting[shard]
                    written += 1
    except BaseException:
        if written == 0 and not any(out_path.glob("shard-*.npz")):
            # Nothing was labelled: leave no dataset behind, so a corrected rerun starts clean.
            (out_path / MANIFEST).unlink(missing_ok=True)
            if created:
                out_path.rmdir()
        raise
    return LabelReport(written, job.n_shards - len(todo), len(worlds), time.perf_counter() - t0)
