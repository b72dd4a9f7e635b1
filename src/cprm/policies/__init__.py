"""The shipped navigation policies (``*.pt``), and finding a policy file by name or path.

Kept free of torch, so a labelling job can record which policy file it uses without
loading the network (:func:`cprm.nav.policy.load_policy` does that).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from cprm.errors import CprmInputError


def shipped_policies() -> list[str]:
    """Names of the policies shipped with cprm."""
    return sorted(p.name[:-3] for p in resources.files(__name__).iterdir() if p.name.endswith(".pt"))


def read_policy_file(name_or_path: str | Path) -> tuple[str, bytes, str]:
    """``(source, bytes, name)`` of a shipped policy by name, or of a policy file; a
    path (anything ending in ``.pt``, or that exists) is never taken for a name."""
    path = Path(name_or_path)
    if path.suffix == ".pt" or path.exists():
        if not path.is_file():
            raise CprmInputError(f"{path}: policy file not found")
        return str(path), path.read_bytes(), path.stem
    entry = resources.files(__name__) / f"{name_or_path}.pt"
    if not entry.is_file():
        raise CprmInputError(f"unknown policy {str(name_or_path)!r}; shipped policies: "
                             f"{', '.join(shipped_policies()) or 'none'}")
    return f"shipped policy {name_or_path}", entry.read_bytes(), str(name_or_path)
