"""Run the ``cprm`` command in-process, as the tests of every command do."""

from __future__ import annotations

import pytest

from cprm.cli import main


def run(argv: list[object], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Exit status (0 when main returns), stdout and stderr of ``cprm argv``."""
    try:
        main([str(a) for a in argv])
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    out, err = capsys.readouterr()
    return code, out, err
