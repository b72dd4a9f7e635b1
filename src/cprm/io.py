"""File input and output shared by every step: atomic writes, output-path checks,
JSON results, and TOML files that are either shipped resources or user paths.

Writes are atomic (a temp file beside the target, then a rename): a reader, or a rerun
after a crash, sees either the old file or the whole new one, never half of one, and a
failed write leaves no temp file behind.
"""

from __future__ import annotations

import json
import os
import tomllib
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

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
    def write(tmp: Path) -> None:
        tmp.write_text(text)

    atomic_write(path, write)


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


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write JSON atomically (strict: NaN and infinity are refused, never written)."""
    atomic_write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
    return Path(path)


def check_figure_path(out: str | os.PathLike) -> None:
    """Fail before any work if a figure cannot be written: a missing folder, no
    extension, or a format matplotlib does not know."""
    check_output_file(out)
    suffix = Path(out).suffix.lower()
    from matplotlib.backend_bases import FigureCanvasBase

    kinds = FigureCanvasBase.get_supported_filetypes()
    if suffix.lstrip(".") not in kinds:
        raise CprmInputError(
            f"{out}: cannot write a figure as {suffix or 'a file without extension'!r}; use one of {', '.join(sorted(kinds))}"
        )


def is_int(v: Any) -> bool:
    """An integer that is not a bool (TOML and JSON give both)."""
    return isinstance(v, int) and not isinstance(v, bool)


def shipped_names(package: str) -> list[str]:
    """Names of the ``.toml`` files shipped in a package folder."""
    return sorted(p.name[:-5] for p in resources.files(package).iterdir() if p.name.endswith(".toml"))


def read_toml(name_or_path: str | Path, package: str, kind: str) -> tuple[dict[str, Any], str]:
    """A shipped TOML file of ``package`` by name, or a file by path: its data and a
    source label for error messages (``kind`` names what it is, e.g. "bench preset")."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise CprmInputError(f"{path}: {kind} file not found")
        text, source = path.read_text(), str(path)
    else:
        entry = resources.files(package) / f"{name_or_path}.toml"
        if not entry.is_file():
            shipped = ", ".join(shipped_names(package))
            raise CprmInputError(f"unknown {kind} {str(name_or_path)!r}; shipped {kind}s: {shipped}")
        text, source = entry.read_text(), f"{kind} {name_or_path}"
    try:
        return tomllib.loads(text), source
    except tomllib.TOMLDecodeError as exc:
        raise CprmInputError(f"{source}: not valid TOML: {exc}") from None
