"""The one exception type for bad user input.

The CLI turns a :class:`CprmInputError` into a one-line message on stderr and exit
status 2, so every message must name the file, field or state at fault and say what
is wrong with it. Library callers can catch it like any ``ValueError``.

Library messages name config *fields* (``worlds must be >= 1``), never command-line
flags; an error raised for a field says which one in ``field``, and the CLI rewrites
that name into the flag the user typed (``--worlds must be >= 1``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping


class CprmInputError(ValueError):
    """Input (a file, a parameter, a state) that cprm cannot use, with the reason."""

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        #: The config field at fault, when the message starts with its name.
        self.field = field

    def with_flag(self, flags: Mapping[str, str]) -> CprmInputError:
        """This error with its leading field name replaced by the option the user typed
        for that field, from ``flags`` (field -> option); itself when the field has no
        option there or the message does not start with the field's name."""
        message = str(self)
        if self.field is None or self.field not in flags or not re.match(rf"{re.escape(self.field)}\b", message):
            return self
        return CprmInputError(flags[self.field] + message[len(self.field):], field=self.field)
