"""The appendix's networks, built from presets: layer sizes and parameter counts worked out by hand."""

from __future__ import annotations

import pytest
import torch

from cprm.learning.networks import build_network
from cprm.learning.preset import load_preset


# -- networks and presets --------------------------------------------------------------
def _linear(a: int, b: int) -> int:
    return a * b + b

@pytest.mark.parametrize(
    "name, expected",
    [
        # 2D: MLP 2048-1024-512-1 over a 10x10 patch + 2 offsets, or 3x(x, y) gaps + (x, y).
        ("narrow2d-local-paper", _linear(102, 2048) + _linear(2048, 1024) + _linear(1024, 512) + _linear(512, 1)),
        ("narrow2d-exact", _linear(8, 2048) + _linear(2048, 1024) + _linear(1024, 512) + _linear(512, 1)),
        # 3D exact: MLP 512x4-1 over 3x(x, y, z) holes + (x, y, z).
        ("narrow3d-exact", _linear(12, 512) + 3 * _linear(512, 512) + _linear(512, 1)),
        # 3D local: conv 16x4^3 (12^3 -> 9^3), conv 16x4^3 (-> 6^3), FC 128, FC 128, 1;
        # the cell offset (3 numbers) joins the flattened convolutions.
        ("narrow3d-local-paper",
         (16 * 64 + 16) + (16 * 16 * 64 + 16) + _linear(16 * 6**3 + 3, 128) + _linear(128, 128) + _linear(128, 1)),
        # The compact default: the paper's 2D input into an MLP 64-32-1.
        ("narrow2d-local", _linear(102, 64) + _linear(64, 32) + _linear(32, 1)),
        # SE(3) exact: 2x(x, y, z) holes + (x, y, z) + the rod axis's 6 numbers, MLP 512x4-1.
        ("narrow3d-se3-exact", _linear(15, 512) + 3 * _linear(512, 512) + _linear(512, 1)),
        # SE(3) local: three 16x4^3 convolutions (12^3 -> 9^3 -> 6^3 -> 3^3); the axis (6)
        # through 256-256; both with the offset (3) into 256-256-1.
        ("narrow3d-se3-local",
         (16 * 64 + 16) + 2 * (16 * 16 * 64 + 16) + _linear(6, 256) + _linear(256, 256)
         + _linear(16 * 27 + 3 + 256, 256) + _linear(256, 256) + _linear(256, 1)),
    ],
)
def test_architectures_match_the_appendix(name: str, expected: int) -> None:
    p = load_preset(name)
    net = build_network(p.network, p.features)
    assert sum(t.numel() for t in net.parameters()) == expected
    dropouts = [m for m in net.modules() if isinstance(m, torch.nn.Dropout)]
    assert dropouts and all(d.p == 0.1 for d in dropouts)
    assert isinstance(list(net.modules())[-1], torch.nn.Linear)  # no ReLU at the output
    out = net.eval()(torch.zeros(5, p.features.size))
    assert out.shape == (5,)


def test_the_orientation_network_sees_only_the_orientation() -> None:
    """Changing the rod's axis features changes the output only through the orientation
    network: with its first layer zeroed, the output ignores them."""
    p = load_preset("narrow3d-se3-local")
    net = build_network(p.network, p.features).eval()
    x = torch.rand(4, p.features.size)
    y = x.clone()
    y[:, -6:] = torch.rand(4, 6)
    assert not torch.allclose(net(x), net(y))
    first = net.orientation[0][0]
    with torch.no_grad():
        first.weight.zero_()
    assert torch.allclose(net(x), net(y))


def test_orientation_hidden_needs_a_conv_net_with_an_orientation() -> None:
    from cprm.errors import CprmInputError

    p = load_preset("narrow3d-local-paper")  # positions only
    p.network.orientation_hidden = [32]
    with pytest.raises(CprmInputError, match="orientation_hidden"):
        build_network(p.network, p.features)
