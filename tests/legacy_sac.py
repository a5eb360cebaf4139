"""The SAC update as it was before the fused trainer (issue 11, part 4), frozen as a reference.

tests/test_drl_nsuo_fast.py checks that the trainer's update (planners.drl_nsuo.sac) agrees with it (the
same initial weights, replay batches and random draws give the same networks after many updates, to
float32 rounding). It lives under tests/: no trainer can select it.

The network classes below are network.py's at commit 97f3b6a, verbatim (an actor saved from them
has the same state_dict keys); ``LegacySAC.update`` is that commit's update loop of train.py, and
``LegacyReplayBuffer`` its replay buffer (a numpy copy per row on add, numpy -> torch per batch).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from planners.drl_nsuo.network import NetSpec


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


class LegacyReplayBuffer:
    def __init__(self, size: int, obs_dim: int, act_dim: int, rng: np.random.Generator):
        self.obs = np.zeros((size, obs_dim), np.float32)
        self.next_obs = np.zeros((size, obs_dim), np.float32)
        self.act = np.zeros((size, act_dim), np.float32)
        self.rew = np.zeros(size, np.float32)
        self.done = np.zeros(size, np.float32)
        self.size, self.ptr, self.full, self.rng = size, 0, False, rng

    def add(self, obs, act, rew, next_obs, done):
        for i in range(len(obs)):
            p = self.ptr
            self.obs[p], self.act[p], self.rew[p] = obs[i], act[i], rew[i]
            self.next_obs[p], self.done[p] = next_obs[i], done[i]
            self.ptr = (p + 1) % self.size
            self.full = self.full or self.ptr == 0

    def __len__(self):
        return self.size if self.full else self.ptr

    def sample(self, n: int):
        idx = self.rng.integers(0, len(self), n)
        return tuple(torch.from_numpy(x) for x in (self.obs[idx], self.act[idx], self.rew[idx],
                                                   self.next_obs[idx], self.done[idx]))


class LegacySAC:
    """Actor, twin critics, targets, alpha and their Adams, built and updated as train.py did."""

    def __init__(self, spec: NetSpec, sac):
        self.sac = sac
        self.actor = Actor(spec)
        self.critic = TwinCritic(spec)
        self.critic_t = copy.deepcopy(self.critic)
        for p in self.critic_t.parameters():
            p.requires_grad_(False)
        self.q_params, self.qt_params = list(self.critic.parameters()), list(self.critic_t.parameters())
        self.a_opt = torch.optim.Adam(self.actor.parameters(), lr=sac.actor_lr)
        self.q_opt = torch.optim.Adam(self.q_params, lr=sac.critic_lr)
        self.log_alpha = torch.tensor(math.log(sac.init_alpha), requires_grad=True)
        self.al_opt = torch.optim.Adam([self.log_alpha], lr=sac.alpha_lr)
        self.q_loss = self.a_loss = self.entropy = float("nan")

    def act(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.actor.sample(torch.from_numpy(obs))[0].numpy()

    @property
    def alpha(self) -> float:
        return self.log_alpha.exp().item()

    def stats(self) -> tuple[float, float, float]:
        return self.q_loss, self.a_loss, self.entropy

    def update(self, batch) -> None:
        sac, actor, critic, critic_t = self.sac, self.actor, self.critic, self.critic_t
        q_params, qt_params, log_alpha = self.q_params, self.qt_params, self.log_alpha
        o, a, r, o2, d = batch
        alpha = log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = actor.sample(o2)
            q1t, q2t = critic_t(o2, a2)
            target = r + sac.gamma * (1.0 - d) * (torch.min(q1t, q2t) - alpha * logp2)
        q1, q2 = critic(o, a)
        ql = F.mse_loss(q1, target) + F.mse_loss(q2, target)
        self.q_opt.zero_grad(set_to_none=True)
        ql.backward()
        if sac.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(q_params, sac.grad_clip)
        self.q_opt.step()

        for p in q_params:
            p.requires_grad_(False)
        pa, logp = actor.sample(o)
        q1p, q2p = critic(o, pa)
        al = (alpha * logp - torch.min(q1p, q2p)).mean()
        self.a_opt.zero_grad(set_to_none=True)
        al.backward()
        if sac.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(actor.parameters(), sac.grad_clip)
        self.a_opt.step()
        for p in q_params:
            p.requires_grad_(True)

        alpha_loss = -(log_alpha * (logp.detach() + sac.target_entropy)).mean()
        self.al_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.al_opt.step()

        with torch.no_grad():
            torch._foreach_lerp_(qt_params, q_params, sac.tau)
        self.q_loss, self.a_loss, self.entropy = ql.item(), al.item(), -logp.mean().item()
