"""Atomic file writes: a temp file beside the target, then a rename.

A reader (or a rerun after a crash) sees either the old file or the whole new one,
never half of one, and a failed write leaves no temp file behind.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

from cprm.errors import CprmInputError


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` to fill a temp file, then rename it onto ``path``."""
    target = Path(path)
    tmp = target.with_name(f"{target.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(text))


def check_output_file(path: str | os.PathLike) -> None:
    """Fail early, with a clear message, when a file cannot be written where asked."""
    parent = Path(path).parent
    if not parent.is_dir():
        raise CprmInputError(f"{path}: directory {parent} does not exist")
    if Path(path).is_dir():
        raise CprmInputError(f"{path}: is a folder, not a file")


def make_output_dir(path: str | os.PathLike) -> Path:
    """Create an output folder (and its parents), or say clearly why it cannot be."""
    folder = Path(path)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise CprmInputError(f"{folder}: cannot create the folder: it or a parent is a file") from None
    except OSError as exc:
        raise CprmInputError(f"{folder}: cannot create the folder ({exc.strerror})") from None
    return folder
