"""The navigation policy as plain weights plus the config it was trained under.

Training uses stable-baselines3 PPO; what ships is only its actor (the policy network's
mean action), saved as a ``torch.load(weights_only=True)`` dict like the criticality
models, so loading runs no pickled code and needs no SB3. The simulator config rides
along because the observation layout (rays, ranges, scales) is part of the policy.

Inference is one batched network call for any number of robots.
"""

from __future__ import annotations

import dataclasses
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from cprm.errors import CprmInputError
from cprm.nav.config import NavConfig
from cprm.policies import read_policy_file

POLICY_FORMAT = "cprm-nav-policy"
POLICY_VERSION = 1
ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}


def nav_config_from_dict(data: dict[str, Any], source: str) -> NavConfig:
    """A :class:`NavConfig` from its ``dataclasses.asdict`` form, with a clear error."""
    try:
        return NavConfig(**data)
    except TypeError as exc:
        raise CprmInputError(f"{source}: bad simulator config ({exc})") from None


def build_actor(inputs: int, hidden: list[int], activation: str) -> nn.Sequential:
    """SB3's MLP actor: hidden layers with ``activation``, then a linear mean action."""
    if activation not in ACTIVATIONS:
        raise CprmInputError(f"activation must be one of {', '.join(ACTIVATIONS)}, got {activation!r}", field="activation")
    layers: list[nn.Module] = []
    width = inputs
    for h in hidden:
        layers += [nn.Linear(width, h), ACTIVATIONS[activation]()]
        width = h
    layers.append(nn.Linear(width, 2))
    return nn.Sequential(*layers)


class NavPolicy:
    """A deterministic navigation policy: observations in, normalised actions out."""

    def __init__(self, actor: nn.Sequential, config: NavConfig, hidden: list[int], activation: str,
                 info: dict[str, Any] | None = None, name: str = "policy"):
        self.actor = actor.eval()
        self.config = config
        self.hidden = list(hidden)
        self.activation = activation
        self.info = info or {}
        self.name = name

    @torch.no_grad()
    def act(self, observation: NDArray[np.float32], chunk: int = 65536) -> NDArray[np.float64]:
        """Mean actions in ``[-1, 1]^2`` for ``observation[n, obs]`` (one call per chunk)."""
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != self.config.observation_size:
            raise CprmInputError(f"policy {self.name} takes observations of {self.config.observation_size} numbers, "
                                 f"got shape {obs.shape}")
        out = np.empty((len(obs), 2))
        for lo in range(0, len(obs), chunk):
            out[lo: lo + chunk] = self.actor(torch.from_numpy(obs[lo: lo + chunk])).numpy()
        return np.clip(out, -1.0, 1.0)

    @classmethod
    def from_sb3(cls, model: Any, config: NavConfig, info: dict[str, Any] | None = None) -> NavPolicy:
        """The actor of an SB3 PPO ``MlpPolicy`` (its policy branch and action head)."""
        kwargs = model.policy.net_arch if hasattr(model.policy, "net_arch") else {}
        hidden = list(kwargs["pi"] if isinstance(kwargs, dict) else kwargs)
        names = {cls: name for name, cls in ACTIVATIONS.items()}
        if model.policy.activation_fn not in names:
            raise CprmInputError(f"the SB3 model's activation {model.policy.activation_fn.__name__} has no cprm name")
        activation = names[model.policy.activation_fn]
        actor = build_actor(config.observation_size, hidden, activation)
        linears = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, nn.Linear)]
        linears.append(model.policy.action_net)
        targets = [m for m in actor if isinstance(m, nn.Linear)]
        for dst, src in zip(targets, linears):
            dst.load_state_dict(src.state_dict())
        return cls(actor, config, hidden, activation, info)

    def checkpoint(self, half: bool = True) -> dict[str, Any]:
        dtype = torch.float16 if half else torch.float32
        return {
            "format": POLICY_FORMAT,
            "version": POLICY_VERSION,
            "config": json.dumps(dataclasses.asdict(self.config)),
            "hidden": list(self.hidden),
            "activation": self.activation,
            "state_dict": {k: v.detach().to(dtype).clone() for k, v in self.actor.state_dict().items()},
            "info": json.dumps(self.info),
        }

    def save(self, path: str | Path, half: bool = True) -> Path:
        """Write the policy atomically (float16 weights if ``half``)."""
        from cprm.io import atomic_write

        path = Path(path)
        atomic_write(path, lambda tmp: torch.save(self.checkpoint(half), tmp))
        return path


def load_policy(name_or_path: str | Path) -> NavPolicy:
    """A shipped policy by name, or a policy file; weights load without pickle."""
    source, blob, name = read_policy_file(name_or_path)
    if not blob.startswith(b"PK\x03\x04"):
        raise CprmInputError(f"{source}: not a cprm policy (not a PyTorch checkpoint file)")
    try:
        data = torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a corrupt or foreign file
        raise CprmInputError(f"{source}: cannot read the policy ({type(exc).__name__})") from None
    if not isinstance(data, dict) or data.get("format") != POLICY_FORMAT:
        raise CprmInputError(f"{source}: not a cprm policy (no format {POLICY_FORMAT!r})")
    if data.get("version") != POLICY_VERSION:
        raise CprmInputError(f"{source}: policy format version {data.get('version')!r} is not supported "
                             f"(expected {POLICY_VERSION})")
    for key in ("config", "hidden", "activation", "state_dict"):
        if key not in data:
            raise CprmInputError(f"{source}: policy lacks {key!r}")
    try:
        config = nav_config_from_dict(json.loads(data["config"]), source)
        hidden = [int(h) for h in data["hidden"]]
        actor = build_actor(config.observation_size, hidden, str(data["activation"]))
        actor.load_state_dict({k: v.float() for k, v in data["state_dict"].items()})
    except CprmInputError as exc:
        raise CprmInputError(f"{source}: {exc}") from None
    except (RuntimeError, TypeError, ValueError, AttributeError, json.JSONDecodeError):
        raise CprmInputError(f"{source}: the policy's network description or weights are malformed") from None
    return NavPolicy(actor, config, hidden, str(data["activation"]), json.loads(data.get("info") or "{}"), name)
