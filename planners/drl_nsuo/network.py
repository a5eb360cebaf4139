"""DRL-NSUO networks: inverse perception, a squashed-Gaussian actor and twin critics.

Both the actor and each critic start with their own trainable inverse
perception of the min-pooled scan, p_i = 1 / (d_i - beta_i) with
beta_i = -softplus(raw_i) < 0, so d_i - beta_i > 0 for every range d_i >= 0
(the paper's reciprocal function, after Algorithm 1: "policy network parameters
(with trainable IP parameters)"). The rest of the observation passes through
unchanged. Then four fully connected hidden layers with ReLU and dropout (the
paper's "four-layer FC model with dropout-based policy regularization").

Dropout here draws its masks from a bank sampled once per network (rows taken
at a random offset per call): on one CPU thread ``nn.Dropout``'s fresh
Bernoulli masks cost as much as the matrix products of the layer, and the bank
keeps the regularisation at a fraction of that price (measured: a SAC update of
the 4 x 128 networks at batch 256 takes ~8.6 ms with the bank, ~15.6 ms with
nn.Dropout, ~8.0 ms with no dropout).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn


@dataclass(frozen=True)
class NetSpec:
    """Sizes of the networks (stored in the weights file, checked on load)."""

    obs_dim: int = 35  # network input size (ObsSpec.dim)
    n_sectors: int = 30  # leading inputs that are LiDAR ranges and go through the inverse perception
    act_dim: int = 2  # (v, w) in [-1, 1]^2
    hidden: int = 128  # units per hidden layer
    n_layers: int = 4  # hidden layers
    actor_dropout: float = 0.05  # dropout probability in the actor's hidden layers
    critic_dropout: float = 0.01  # dropout probability in the critics' hidden layers
    ip_offset_init: float = 0.2  # m, initial -beta = softplus(raw): p starts as 1 / (d + 0.2)
    log_std_min: float = -5.0  # clamp of the Gaussian's log standard deviation
    log_std_max: float = 2.0

    def to_dict(self) -> dict:
        return asdict(self)


class InversePerception(nn.Module):
    """p_i = 1 / (d_i - beta_i), beta_i = -softplus(raw_i), on the first n inputs."""

    def __init__(self, n: int, offset_init: float):
        super().__init__()
        if offset_init <= 0:
            raise ValueError(f"ip_offset_init must be > 0 m, got {offset_init}")
        raw0 = math.log(math.expm1(offset_init))  # softplus^-1
        self.raw = nn.Parameter(torch.full((n,), raw0))
        self.n = n

    @property
    def beta(self) -> torch.Tensor:
        return -F.softplus(self.raw)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        d = obs[..., : self.n]
        p = 1.0 / (d + F.softplus(self.raw))
        return torch.cat([p, obs[..., self.n :]], dim=-1)


class MaskBankDropout(nn.Module):
    """Inverted dropout whose masks are rows of a bank shared within one network."""

    def __init__(self, p: float, owner: MLP):
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout probability must be in [0, 1), got {p}")
        self.p = p
        self._owner = [owner]  # a list, so the owner is not registered as a submodule

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        bank = self._owner[0].mask_bank(x.shape[-1], self.p)
        n = x.shape[0] if x.dim() > 1 else 1
        if n > bank.shape[0]:
            raise ValueError(f"dropout batch {n} larger than the mask bank ({bank.shape[0]})")
        off = int(torch.randint(0, bank.shape[0] - n + 1, (1,)))
        return x * (bank[off : off + n] if x.dim() > 1 else bank[off])


class MLP(nn.Module):
    """n_layers x (Linear, ReLU, dropout), then a linear head of size out."""

    BANK_ROWS = 8192

    def __init__(self, inp: int, out: int, hidden: int, n_layers: int, dropout: float):
        super().__init__()
        layers: list[nn.Module] = []
        d = inp
        for _ in range(n_layers):
            layers += [nn.Linear(d, hidden), nn.ReLU()]
            if dropout > 0:
                layers.append(MaskBankDropout(dropout, self))
            d = hidden
        self.body = nn.Sequential(*layers)
        self.head = nn.Linear(d, out)
        self._bank: torch.Tensor | None = None

    def mask_bank(self, width: int, p: float) -> torch.Tensor:
        # sampled on first use in training mode (never in evaluation), from the global torch RNG
        if self._bank is None:
            self._bank = (torch.rand(self.BANK_ROWS, width) >= p).float() / (1.0 - p)
        return self._bank

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x))


class Actor(nn.Module):
    """Squashed Gaussian policy: a = tanh(mu + sigma * zeta), zeta ~ N(0, 1)."""

    def __init__(self, spec: NetSpec):
        super().__init__()
        self.spec = spec
        self.ip = InversePerception(spec.n_sectors, spec.ip_offset_init)
        self.net = MLP(spec.obs_dim, 2 * spec.act_dim, spec.hidden, spec.n_layers, spec.actor_dropout)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(self.ip(obs))
        mu, log_std = out.chunk(2, dim=-1)
        log_std = log_std.clamp(self.spec.log_std_min, self.spec.log_std_max)
        return mu, log_std

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterised sample and its log-probability (with the tanh correction)."""
        mu, log_std = self(obs)
        std = log_std.exp()
        u = mu + std * torch.randn_like(mu)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - mu) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        # log(1 - tanh(u)^2) written stably
        logp = logp - (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)
        return a, logp

    @torch.no_grad()
    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic action tanh(mu) used for evaluation."""
        mu, _ = self(obs)
        return torch.tanh(mu)


class QNet(nn.Module):
    """Q(s, a) with its own inverse perception."""

    def __init__(self, spec: NetSpec):
        super().__init__()
        self.ip = InversePerception(spec.n_sectors, spec.ip_offset_init)
        self.net = MLP(spec.obs_dim + spec.act_dim, 1, spec.hidden, spec.n_layers, spec.critic_dropout)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([self.ip(obs), act], dim=-1)).squeeze(-1)


class TwinCritic(nn.Module):
    def __init__(self, spec: NetSpec):
        super().__init__()
        self.q1 = QNet(spec)
        self.q2 = QNet(spec)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.q1(obs, act), self.q2(obs, act)
