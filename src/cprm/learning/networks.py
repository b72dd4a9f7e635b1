"""The criticality networks h_θ of the paper's appendix, built from a preset.

Every hidden layer is followed by ReLU and dropout (0.1 in the paper); the output is
one linear unit that predicts log(1 + criticality). An ``mlp`` takes the whole feature
vector. A ``conv`` network runs 2D or 3D convolutions (no padding, optional max-pool)
over the patch, flattens them, appends the rest of the features (cell offset,
orientation, the orientation first through its own layers where the preset asks) and
ends in fully connected layers. The feature vector is one flat array
either way; the network splits it using the feature spec.

>>> from cprm.learning.preset import load_preset
>>> p = load_preset("narrow3d-local-paper")
>>> net = build_network(p.network, p.features)
>>> sum(t.numel() for t in net.parameters())
476961
"""

from __future__ import annotations

import torch
from torch import nn

from cprm.errors import CprmInputError
from cprm.learning.preset import FeatureSpec, NetworkConfig


def _mlp(sizes: list[int], dropout: float) -> nn.Sequential:
    """Linear layers of the given widths; ReLU + dropout after all but the last."""
    layers: list[nn.Module] = []
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if k < len(sizes) - 2:
            layers += [nn.ReLU(), nn.Dropout(dropout)]
    return nn.Sequential(*layers)


class MLPNet(nn.Module):
    """Fully connected network over the whole feature vector."""

    def __init__(self, config: NetworkConfig, features: FeatureSpec):
        super().__init__()
        self.body = _mlp([features.size, *config.hidden, 1], config.dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x).squeeze(-1)


class ConvNet(nn.Module):
    """Convolutions over the patch, then fully connected layers with the other features."""

    def __init__(self, config: NetworkConfig, features: FeatureSpec):
        super().__init__()
        self.dim, self.patch, self.patch_size = features.dim, features.patch, features.patch_size
        conv = nn.Conv2d if features.dim == 2 else nn.Conv3d
        pool = nn.MaxPool2d if features.dim == 2 else nn.MaxPool3d
        layers: list[nn.Module] = []
        channels, side = 1, features.patch
        pools = config.pools or [1] * len(config.channels)
        for out, kernel, p in zip(config.channels, config.kernels, pools):
            layers += [conv(channels, out, kernel), nn.ReLU(), nn.Dropout(config.dropout)]
            channels, side = out, side - kernel + 1
            if p > 1:
                layers.append(pool(p))
                side //= p
            if side < 1:
                raise CprmInputError(f"network: convolutions shrink the {features.patch}-cell patch below one cell")
        self.conv = nn.Sequential(*layers)
        #: Memory format of the patch batch; inference sets channels-last, which oneDNN
        #: convolves faster on CPU (1.4x for the 3D net in bfloat16 here).
        self.memory_format = torch.contiguous_format
        flat = channels * side**features.dim
        rest = features.vector_size
        #: The orientation network, when the preset has one: the last ``orientation_size``
        #: features through their own layers, each followed by ReLU and dropout.
        self.orientation: nn.Module | None = None
        self.orientation_size = features.orientation_size
        if config.orientation_hidden:
            widths = [features.orientation_size, *config.orientation_hidden]
            self.orientation = nn.Sequential(_mlp(widths, config.dropout), nn.ReLU(), nn.Dropout(config.dropout))
            rest += widths[-1] - features.orientation_size
        self.head = _mlp([flat + rest, *config.hidden, 1], config.dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        grid = x[:, : self.patch_size].reshape(-1, 1, *([self.patch] * self.dim)).contiguous(memory_format=self.memory_format)
        h = self.conv(grid).flatten(1)
        rest = x[:, self.patch_size :]
        if self.orientation is not None:
            cut = rest.shape[1] - self.orientation_size
            rest = torch.cat([rest[:, :cut], self.orientation(rest[:, cut:])], dim=1)
        return self.head(torch.cat([h, rest], dim=1)).squeeze(-1)


def build_network(config: NetworkConfig, features: FeatureSpec) -> nn.Module:
    """The network a preset describes (checked against its features first)."""
    config.check(features)
    return MLPNet(config, features) if config.type == "mlp" else ConvNet(config, features)
