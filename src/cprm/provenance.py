"""Where results come from: the code version of cprm that made them."""

from __future__ import annotations

from pathlib import Path


def source_digest() -> str:
    """SHA-256 over cprm's own source files: any code change gives a new code version,
    so a resumed dataset never mixes shards made by different code."""
    import hashlib

    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]
