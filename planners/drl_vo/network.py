"""DRL-VO-style actor-critic (torch), the 2D substitute of its ResNet.

Each of the actor and the critic: the lidar history (n_scans x 2 x n_sectors)
through a 1-D CNN over the sectors (channels = scans x {min, mean}), the two
velocity maps through a small 2-D CNN, both flattened and concatenated with the
sub-goal and the velocity, then a 256-unit layer and the head (DRL-VO fuses
lidar and maps early in one ResNet and concatenates the sub-goal before its
256-unit layer). The policy is a diagonal Gaussian with a state-independent
log standard deviation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from .obs import DRLVOObsSpec


@dataclass(frozen=True)
class DRLVONetSpec:
    hidden: int = 256  # units of the fused layer
    lidar_channels: int = 16  # channels of the 1-D lidar convolutions
    map_channels: int = 8  # channels of the 2-D velocity-map convolutions
    init_log_std: float = -0.5  # initial log std of the policy

    def to_dict(self) -> dict:
        return asdict(self)


class Encoder(nn.Module):
    def __init__(self, obs: DRLVOObsSpec, net: DRLVONetSpec):
        super().__init__()
        self.o = obs
        c = net.lidar_channels
        self.lidar = nn.Sequential(
            nn.Conv1d(2 * obs.n_scans, c, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv1d(c, c, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten())
        m = net.map_channels
        self.maps = nn.Sequential(
            nn.Conv2d(2, m, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(m, m, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten())
        with torch.no_grad():
            nl = self.lidar(torch.zeros(1, 2 * obs.n_scans, obs.n_sectors)).shape[1]
            nm = self.maps(torch.zeros(1, 2, obs.map_cells, obs.map_cells)).shape[1]
        self.fuse = nn.Sequential(nn.Linear(nl + nm + 4, net.hidden), nn.ReLU())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        o = self.o
        b = x.shape[0]
        li = x[:, :o.lidar_dim].reshape(b, 2 * o.n_scans, o.n_sectors)
        rest = x[:, o.lidar_dim:o.lidar_dim + 4]
        mp = x[:, o.lidar_dim + 4:].reshape(b, 2, o.map_cells, o.map_cells)
        return self.fuse(torch.cat([self.lidar(li), self.maps(mp), rest], dim=1))


class ActorCritic(nn.Module):
    def __init__(self, obs: DRLVOObsSpec, net: DRLVONetSpec):
        super().__init__()
        self.pi_enc = Encoder(obs, net)
        self.v_enc = Encoder(obs, net)
        self.mu = nn.Linear(net.hidden, 2)
        self.v = nn.Linear(net.hidden, 1)
        self.log_std = nn.Parameter(torch.full((2,), float(net.init_log_std)))
        with torch.no_grad():
            self.mu.weight.mul_(0.01)
            self.mu.bias.zero_()

    def mean(self, x: torch.Tensor) -> torch.Tensor:
        return self.mu(self.pi_enc(x))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.v(self.v_enc(x)).squeeze(-1)

    def dist(self, x: torch.Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(self.mean(x), self.log_std.exp().expand(x.shape[0], 2))
