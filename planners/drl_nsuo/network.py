"""DRL-NSUO networks: inverse perception, a squashed-Gaussian actor and twin critics.

The trainer uses FusedTwinCritic, the two critics as one network with batched weights (the same
numbers as TwinCritic, which stays the reference and the layout of the initialisation).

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

_LOG2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)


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
        self.dropout = dropout
        # the hidden Linear layers, for forward (a plain tuple: deepcopy keeps it pointing at the copies)
        self._linears = tuple(m for m in layers if isinstance(m, nn.Linear))
        self._bank: torch.Tensor | None = None

    def mask_bank(self, width: int, p: float) -> torch.Tensor:
        # sampled on first use in training mode (never in evaluation), from the global torch RNG
        if self._bank is None:
            self._bank = (torch.rand(self.BANK_ROWS, width) >= p).float() / (1.0 - p)
        return self._bank

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """= head(body(x)), without a module call per layer: in training mode all the dropout
        offsets of one call are drawn at once (the same numbers, in the same order, as one draw per
        layer) and the mask and ReLU are applied in place (relu(h * m) = relu(h) * m for m >= 0)."""
        linears = self._linears
        masks = None
        if self.training and self.dropout > 0:
            bank = self.mask_bank(linears[0].out_features, self.dropout)
            n = x.shape[0] if x.dim() > 1 else 1
            if n > bank.shape[0]:
                raise ValueError(f"dropout batch {n} larger than the mask bank ({bank.shape[0]})")
            offs = torch.randint(0, bank.shape[0] - n + 1, (len(linears),)).tolist()
            masks = [bank[o : o + n] if x.dim() > 1 else bank[o] for o in offs]
        for i, lin in enumerate(linears):
            x = F.linear(x, lin.weight, lin.bias)
            if masks is not None:
                x = x.mul_(masks[i])
            x = x.relu_()
        return F.linear(x, self.head.weight, self.head.bias)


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
        zeta = torch.randn_like(mu)
        u = torch.addcmul(mu, log_std.exp(), zeta)
        a = torch.tanh(u)
        # log N(u; mu, sigma) - log(1 - tanh(u)^2), the latter written stably; (u - mu) / sigma = zeta
        logp = (-0.5 * zeta.square() - log_std - 2.0 * (_LOG2 - u - F.softplus(-2.0 * u))).sum(-1)
        return a, logp - self.spec.act_dim * _HALF_LOG_2PI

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


class FusedTwinCritic(nn.Module):
    """Both critics of a TwinCritic as one network: every weight has a leading dimension of 2.

    One forward computes Q1 and Q2 with one batched matrix product per layer (torch.baddbmm over
    the pair), so the pair costs the small-operation overhead of one critic. The numbers are those
    of TwinCritic: own inverse perception per critic, the same layers, and dropout masks from one
    bank per critic, with the offsets drawn in TwinCritic's order (critic 1's layers, then critic
    2's); ``FusedTwinCritic(spec, twin)`` and ``to_twin`` convert. Returns Q as a (2, batch) tensor.
    """

    def __init__(self, spec: NetSpec, twin: TwinCritic | None = None):
        """The weights of ``twin``, or of a new TwinCritic(spec): the same initialisation (and random
        draws) as the two separate networks."""
        super().__init__()
        self.spec = spec
        twin = TwinCritic(spec) if twin is None else twin
        q1, q2 = twin.q1, twin.q2
        self.ip_raw = nn.Parameter(torch.stack([q1.ip.raw.detach(), q2.ip.raw.detach()]))
        lin1, lin2 = q1.net._linears + (q1.net.head,), q2.net._linears + (q2.net.head,)
        # weight l: (2, in, out), so that h @ W is the layer; bias l: (2, 1, out)
        self.weights = nn.ParameterList(
            [nn.Parameter(torch.stack([a.weight.detach().t(), b.weight.detach().t()]).contiguous())
             for a, b in zip(lin1, lin2)])
        self.biases = nn.ParameterList(
            [nn.Parameter(torch.stack([a.bias.detach(), b.bias.detach()]).unsqueeze(1)) for a, b in zip(lin1, lin2)])
        self.dropout = spec.critic_dropout
        self.n_hidden = spec.n_layers
        self._layers = tuple(zip(self.biases, self.weights))  # plain tuple: no ParameterList lookups
        self._bank: torch.Tensor | None = None

    @torch.no_grad()
    def to_twin(self) -> TwinCritic:
        """The two separate networks with these weights (the global torch RNG is left as it was)."""
        with torch.random.fork_rng(devices=[]):
            twin = TwinCritic(self.spec)
        for c, q in enumerate((twin.q1, twin.q2)):
            q.ip.raw.copy_(self.ip_raw[c])
            for lin, w, b in zip(q.net._linears + (q.net.head,), self.weights, self.biases):
                lin.weight.copy_(w[c].t())
                lin.bias.copy_(b[c, 0])
        return twin

    def _masks(self, n: int) -> list[torch.Tensor] | None:
        """One (2, n, hidden) dropout mask per hidden layer: views of the two banks, no copy."""
        if not self.training or self.dropout == 0.0:
            return None
        rows, width = MLP.BANK_ROWS, self.weights[0].shape[-1]
        if n > rows:
            raise ValueError(f"dropout batch {n} larger than the mask bank ({rows})")
        hi = rows - n + 1
        if self._bank is None:  # TwinCritic's order: bank 1, critic 1's offsets, bank 2, critic 2's
            banks, offs = [], []
            for _ in range(2):
                banks.append((torch.rand(rows, width) >= self.dropout).float() / (1.0 - self.dropout))
                offs += torch.randint(0, hi, (self.n_hidden,)).tolist()
            self._bank = torch.stack(banks)
        else:
            offs = torch.randint(0, hi, (2 * self.n_hidden,)).tolist()
        bank = self._bank
        # critic c's mask of layer l is bank[c, o:o + n] with o = offs[c * n_hidden + l]: both in one
        # strided view (row stride of the pair = the distance between the two slices)
        out = []
        for o1, o2 in zip(offs[: self.n_hidden], offs[self.n_hidden :]):
            out.append(bank.as_strided((2, n, width), ((rows + o2 - o1) * width, width, 1), o1 * width))
        return out

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        n_s = self.spec.n_sectors
        b = obs.shape[0]
        p = torch.reciprocal(obs[:, :n_s] + F.softplus(self.ip_raw).unsqueeze(1))  # (2, b, n_sectors)
        rest = torch.cat([obs[:, n_s:], act], dim=-1)
        x = torch.cat([p, rest.expand(2, b, rest.shape[-1])], dim=-1)
        masks = self._masks(b)
        layers = self._layers
        for i in range(self.n_hidden):
            x = torch.baddbmm(layers[i][0], x, layers[i][1])
            if masks is not None:
                x = x.mul_(masks[i])
            x = x.relu_()
        return torch.baddbmm(layers[-1][0], x, layers[-1][1]).squeeze(-1)
