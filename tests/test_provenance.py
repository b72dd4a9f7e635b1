"""Provenance records the code that ran: captured when the work starts."""

from __future__ import annotations

import pytest

from cprm import provenance as prov


def test_provenance_keeps_the_code_state_captured_at_the_start(monkeypatch: pytest.MonkeyPatch) -> None:
    start = prov.code_state()
    assert set(start) >= {"cprm", "source"}
    monkeypatch.setattr(prov, "source_digest", lambda: "edited meanwhile")  # the checkout changes under a long run
    assert prov.provenance([0.0], start)["code"] == start
    assert prov.provenance([0.0])["code"]["source"] == "edited meanwhile"
