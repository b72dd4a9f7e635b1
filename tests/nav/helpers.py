"""Hand-made floors and scripted policies for the navigation tests."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from cprm.nav.config import NavConfig, NoiseConfig
from cprm.nav.policy import NavPolicy
from cprm.worlds.grid import GridWorld


def room(width_cells: int = 60, height_cells: int = 40, resolution: float = 0.1) -> np.ndarray:
    """Free cells inside a one-cell border of walls."""
    cells = np.zeros((width_cells, height_cells), dtype=np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    return cells


def grid(cells: np.ndarray, resolution: float = 0.1) -> GridWorld:
    return GridWorld(cells, resolution)


class GoToGoal(nn.Module):
    """Turn towards the goal's bearing and drive when facing it: a straight-line local
    planner, written as a network so it runs through NavPolicy like a learned one."""

    def __init__(self, rays: int):
        super().__init__()
        self.rays = rays

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        cos, sin = obs[:, self.rays + 1], obs[:, self.rays + 2]
        bearing = torch.atan2(sin, cos)
        turn = torch.clamp(3.0 * bearing, -1.0, 1.0)
        drive = torch.where(cos > 0.999, torch.ones_like(cos), -torch.ones_like(cos))  # -1 = stop
        return torch.stack([drive, turn], dim=1)


def scripted_policy(config: NavConfig | None = None) -> NavPolicy:
    cfg = config or NavConfig(noise=NoiseConfig.none())
    return NavPolicy(nn.Sequential(GoToGoal(cfg.lidar.rays)), cfg, [], "tanh", name="go-to-goal")


class Spin(nn.Module):
    """Stand still and turn at full rate, whatever it sees."""

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tensor([[-1.0, 1.0]]).expand(len(obs), 2)


def spinning_policy(config: NavConfig | None = None) -> NavPolicy:
    cfg = config or NavConfig(noise=NoiseConfig.none())
    return NavPolicy(nn.Sequential(Spin()), cfg, [], "tanh", name="spin")
