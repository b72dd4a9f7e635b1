"""Where results come from: the code, the machine, its load and the libraries that made them.

Every results file the benchmark and the learning commands write carries
:func:`provenance`, so a number can be traced to the commit (and whether the tree was
dirty), the CPU and its load, the thread limits in force and the library versions.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

#: Libraries whose versions results record.
LIBRARIES = ("numpy", "scipy", "torch", "numba", "matplotlib", "ompl", "threadpoolctl")
PROVENANCE_KEYS = ("code", "machine", "load_average", "threads", "libraries")


def source_digest() -> str:
    """SHA-256 over cprm's own source files: any code change gives a new code version,
    so a resumed dataset never mixes shards made by different code."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def git_state(root: Path | None = None) -> dict[str, Any]:
    """The git commit of the checkout cprm runs from (or of ``root``) and whether it has
    changes (both ``None`` outside a git checkout). A file git neither tracks nor
    ignores counts as a change: a new preset or module not yet committed is part of
    what ran."""
    root = Path(__file__).resolve().parents[2] if root is None else root

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain") if commit else None
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else the platform's word)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def load_average() -> list[float] | None:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def thread_limits() -> dict[str, Any]:
    """Threads torch and the BLAS/OpenMP pools may use right now."""
    out: dict[str, Any] = {}
    try:
        import torch

        out["torch"] = torch.get_num_threads()
    except ImportError:
        out["torch"] = None
    try:
        from threadpoolctl import threadpool_info

        out["blas_openmp"] = sorted({int(p["num_threads"]) for p in threadpool_info()})
    except ImportError:
        out["blas_openmp"] = None
    return out


def library_versions() -> dict[str, str | None]:
    versions: dict[str, str | None] = {}
    for name in LIBRARIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def code_state() -> dict[str, Any]:
    """The version, source digest and git commit of the code running now."""
    from cprm import __version__

    return {"cprm": __version__, "source": source_digest(), **git_state()}


def provenance(load_at_start: list[float] | None = None, code_at_start: dict[str, Any] | None = None) -> dict[str, Any]:
    """Where a result comes from, for a results file. Pass the load average and
    :func:`code_state` measured when the work began (a long run's checkout may change
    under it; the code imported at the start is what ran); the end's load is read now."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "code": code_at_start or code_state(),
        "machine": {"cpu": cpu_model(), "cores": cores, "platform": platform.platform(),
                    "python": platform.python_version()},
        "load_average": {"start": load_at_start, "end": load_average()},
        "threads": thread_limits(),
        "libraries": library_versions(),
    }
