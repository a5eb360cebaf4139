"""E2E networks (torch): a tanh actor and twin Q critics, ``hidden`` units per layer, ReLU.

The challenge's E2E uses a 512-512 encoder and a 512-512 head; the default here
is two layers of 256 (trainable on one CPU thread in ~20 minutes).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class E2ENetSpec:
    obs_dim: int = 160  # stacked observation size
    act_dim: int = 2  # (a0, a1)
    hidden: tuple[int, ...] = (256, 256)  # units of the hidden layers

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d


def mlp(sizes: list[int], out_act: nn.Module | None = None) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    if out_act is not None:
        layers.append(out_act)
    return nn.Sequential(*layers)


class Actor(nn.Module):
    def __init__(self, spec: E2ENetSpec):
        super().__init__()
        self.net = mlp([spec.obs_dim, *spec.hidden, spec.act_dim], nn.Tanh())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class Critic(nn.Module):
    """Twin Q networks Q1, Q2 of (obs, action)."""

    def __init__(self, spec: E2ENetSpec):
        super().__init__()
        sizes = [spec.obs_dim + spec.act_dim, *spec.hidden, 1]
        self.q1 = mlp(sizes)
        self.q2 = mlp(sizes)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([obs, act], dim=-1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)
