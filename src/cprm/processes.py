"""Process pools whose workers end with the process that started them.

A pool's workers outlive a parent that is killed on its own (``kill PID``, a job
scheduler's SIGTERM or SIGKILL; Ctrl-C reaches the whole process group and is not the
case here): each finishes the tasks already handed to it, which for a labelling shard or
a floor-bench run takes minutes, on cores that a rerun then shares, so the rerun's
timings are wrong. Each worker here watches its parent and exits once it is gone.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor

#: Seconds between a worker's checks that its parent is alive.
PARENT_CHECK_S = 0.5


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes (no forked state: torch and numba are not
    fork-safe) that exit when this process dies."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                               initializer=_exit_with_parent, initargs=(os.getpid(),))


def _exit_with_parent(parent: int) -> None:
    threading.Thread(target=_watch_parent, args=(parent,), name="exit-with-parent", daemon=True).start()


def _watch_parent(parent: int) -> None:
    # An orphan is re-parented (to init or a subreaper), so its parent id changes.
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)
