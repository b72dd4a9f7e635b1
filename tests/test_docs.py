"""The README and docs/ name files of the repository; a moved or renamed file must not
leave a page pointing at nothing."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: A path written in backticks from the repository root, without wildcards or placeholders.
REPO_PATH = re.compile(r"`((?:benchmarks|src|tests|scripts|docs)/[^`\s*<>{}…]+)`")
LINK = re.compile(r"\]\(([^)#\s]+)\)")


def test_docs_folder_holds_the_experiment_pages() -> None:
    assert {p.name for p in PAGES} >= {"README.md", "se2.md", "se3.md", "floor-plans.md", "critical-prm-rl.md"}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_link_and_repository_path_exists(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    links = [m for m in LINK.findall(text) if "://" not in m]
    missing = [m for m in links if not (page.parent / m).exists()]
    missing += [m for m in REPO_PATH.findall(text) if not (ROOT / m).exists()]
    assert not missing, f"{page.name} names files that do not exist: {missing}"


def test_the_checks_catch_a_missing_file() -> None:
    """The patterns do match what the pages write (a check that matches nothing passes)."""
    text = "see [the page](docs/nowhere.md) and `benchmarks/results/none.txt`"
    assert LINK.findall(text) == ["docs/nowhere.md"]
    assert REPO_PATH.findall(text) == ["benchmarks/results/none.txt"]
