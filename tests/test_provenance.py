"""Provenance records the code that ran: captured when the work starts."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from cprm import provenance as prov


def test_provenance_keeps_the_code_state_captured_at_the_start(monkeypatch: pytest.MonkeyPatch) -> None:
    start = prov.code_state()
    assert set(start) >= {"cprm", "source"}
    monkeypatch.setattr(prov, "source_digest", lambda: "edited meanwhile")  # the checkout changes under a long run
    assert prov.provenance([0.0], start)["code"] == start
    assert prov.provenance([0.0])["code"]["source"] == "edited meanwhile"


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_git_state_counts_untracked_files_but_not_ignored_ones(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))  # a repository above tmp_path is not ours

    def git(*args: str) -> None:
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false", *args],
                       cwd=tmp_path, check=True, capture_output=True)

    assert prov.git_state(tmp_path) == {"commit": None, "dirty": None}
    git("init", "-q")
    (tmp_path / ".gitignore").write_text("/runs/\n")
    git("add", ".gitignore")
    git("commit", "-qm", "start")
    assert prov.git_state(tmp_path)["dirty"] is False
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "model.pt").write_text("ignored output")
    assert prov.git_state(tmp_path)["dirty"] is False
    (tmp_path / "preset.toml").write_text("name = 'new'")  # not committed yet, but it ran
    assert prov.git_state(tmp_path)["dirty"] is True
    git("add", "preset.toml")
    git("commit", "-qm", "preset")
    assert prov.git_state(tmp_path)["dirty"] is False
    (tmp_path / ".gitignore").write_text("/runs/\n/data/\n")
    assert prov.git_state(tmp_path)["dirty"] is True
