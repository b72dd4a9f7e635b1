"""The one exception type for bad user input.

The CLI turns a :class:`CprmInputError` into a one-line message on stderr and exit
status 2, so every message must name the file, field or state at fault and say what
is wrong with it. Library callers can catch it like any ``ValueError``.
"""

from __future__ import annotations


class CprmInputError(ValueError):
    """Input (a file, a parameter, a state) that cprm cannot use, with the reason."""
