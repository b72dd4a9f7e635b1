"""Presets: the paper's constants, and bad files refused with the file and key named."""

from __future__ import annotations

from pathlib import Path

import pytest

from cprm.errors import CprmInputError
from cprm.learning.preset import load_preset, preset_names


def test_paper_constants_in_presets() -> None:
    assert {"narrow2d-local", "narrow2d-local-paper", "narrow2d-exact", "narrow3d-local", "narrow3d-local-paper",
            "narrow3d-exact"} <= set(preset_names())
    for name, lam in [("narrow2d-local-paper", 2), ("narrow3d-local-paper", 10), ("narrow2d-exact", 2), ("narrow3d-exact", 10)]:
        p = load_preset(name)
        assert p.planner.gamma == 10 and p.planner.lam == lam

@pytest.mark.parametrize(
    "text, message",
    [
        ('name = "x"\nfamily = "narrow2d"\ncolour = 1\n', "unknown key 'colour'"),
        ('name = "x"\nfamily = "narrow2d"\n[network]\nwidth = 3\n', "unknown key network.width"),
        ('name = "x"\nfamily = "narrow2d"\n[features]\nkind = "fuzzy"\n', "features.kind"),
        ('name = "x"\nfamily = "narrow2d"\n[training]\nbatch_size = 7\n', "batch_size must be even"),
        ('name = "x"\nfamily = "narrow2d"\n[features]\nkind = "exact"\n[network]\ntype = "conv"\nchannels = [4]\nkernels = [3]\n',
         "conv network needs local"),
        ('name = "x"\nfamily = [\n', "not valid TOML"),
    ],
)
def test_bad_presets_name_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(CprmInputError, match=message) as exc:
        load_preset(path)
    assert str(path) in str(exc.value)

def test_unknown_preset_lists_the_shipped_ones() -> None:
    with pytest.raises(CprmInputError, match="narrow2d-local"):
        load_preset("narrow9d")
