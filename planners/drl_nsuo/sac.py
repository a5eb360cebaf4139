"""The SAC learner of DRL-NSUO / IPAPRec: fused twin critics on flat parameters.

The update dominates a training on 2 shared CPU cores: one fused twin critic (network.FusedTwinCritic:
both Q networks as one module with a leading dimension of 2, one torch.baddbmm per layer), each
network's parameters and gradients views into one flat tensor (FlatParams: Adam, the gradient-norm
clip and the Polyak average are a few tensor operations per network), and the losses read only when a
row is logged. The numbers are those of the update it replaced (tests/legacy_sac.py, kept as the
frozen reference: tests/test_drl_nsuo_fast.py checks 30 updates against it in float64).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from .config import SACConfig


class FlatParams:
    """A module's parameters as views into one flat tensor, their gradients as views into another.

    Adam, the gradient-norm clip and the Polyak average then cost a few tensor operations for the
    whole network instead of a few per parameter tensor (on one CPU thread torch.optim.Adam's
    per-tensor loop over the 4 x 128 actor and critics cost ~2 ms per update). Gradients
    accumulate into the flat buffer (backward adds into a parameter's existing .grad in place), so
    ``zero_grad`` zeroes it rather than setting it to None. The module keeps its parameters and
    state_dict keys.
    """

    def __init__(self, module, grads: bool = True):
        import torch

        params = list(module.parameters())
        with torch.no_grad():
            self.data = torch.cat([p.detach().reshape(-1) for p in params])
        self.grad = torch.zeros_like(self.data) if grads else None
        o = 0
        for p in params:
            n = p.numel()
            p.data = self.data[o : o + n].view_as(p)
            if grads:
                p.grad = self.grad[o : o + n].view_as(p)
            o += n
        self.params = params

    def zero_grad(self) -> None:
        self.grad.zero_()

    def clip_grad_norm_(self, max_norm: float) -> None:
        """torch.nn.utils.clip_grad_norm_ over the parameters (one norm of the flat gradient)."""
        import torch

        norm = torch.linalg.vector_norm(self.grad)
        self.grad.mul_(torch.clamp(max_norm / (norm + 1e-6), max=1.0))

    def requires_grad_(self, flag: bool) -> None:
        for p in self.params:
            p.requires_grad_(flag)


class FlatAdam:
    """torch.optim.Adam (no weight decay, not amsgrad) on one flat tensor: the same operations as
    its single-tensor implementation, without its per-step Python machinery."""

    def __init__(self, param, grad, lr: float, betas=(0.9, 0.999), eps: float = 1e-8):
        import torch

        self.param, self.grad, self.lr, self.betas, self.eps = param, grad, lr, betas, eps
        self.exp_avg, self.exp_avg_sq = torch.zeros_like(param), torch.zeros_like(param)
        self.t = 0

    def step(self) -> None:
        self.t += 1
        b1, b2 = self.betas
        self.exp_avg.lerp_(self.grad, 1 - b1)
        self.exp_avg_sq.mul_(b2).addcmul_(self.grad, self.grad, value=1 - b2)
        bias_correction1 = 1 - b1 ** self.t
        bias_correction2_sqrt = (1 - b2 ** self.t) ** 0.5
        denom = (self.exp_avg_sq.sqrt() / bias_correction2_sqrt).add_(self.eps)
        self.param.addcdiv_(self.exp_avg, denom, value=-self.lr / bias_correction1)


class SAC:
    """The learner: actor, fused twin critics and their Polyak targets, the temperature alpha.

    ``update`` is one SAC gradient step (Haarnoja et al. 2018): the critics regressed on
    r + gamma (1 - done) (min(Q1', Q2')(s', a') - alpha log pi(a'|s')), a' ~ pi(s'); then the actor
    on alpha log pi(a|s) - min(Q1, Q2)(s, a), a ~ pi(s) reparameterised, the critics frozen; then
    log alpha towards the target entropy; then the targets by tau. Each network's gradient norm is
    clipped to ``grad_clip``. The numbers are those of legacy_sac.LegacySAC (tests/test_drl_nsuo_fast.py).
    """

    def __init__(self, spec, sac: SACConfig):
        import torch

        from .network import Actor, FusedTwinCritic

        self.torch, self.sac = torch, sac
        self.actor = Actor(spec)
        self.critic = FusedTwinCritic(spec)
        self.critic_t = copy.deepcopy(self.critic)
        for p in self.critic_t.parameters():
            p.requires_grad_(False)
        self.a_flat, self.q_flat = FlatParams(self.actor), FlatParams(self.critic)
        self.qt_flat = FlatParams(self.critic_t, grads=False)
        self.a_opt = FlatAdam(self.a_flat.data, self.a_flat.grad, sac.actor_lr)
        self.q_opt = FlatAdam(self.q_flat.data, self.q_flat.grad, sac.critic_lr)
        self.log_alpha = torch.tensor(math.log(sac.init_alpha), requires_grad=True)
        self.log_alpha.grad = torch.zeros_like(self.log_alpha)
        self.al_opt = FlatAdam(self.log_alpha.data, self.log_alpha.grad, sac.alpha_lr)
        self._last = None  # the last update's losses (tensors; read at log time)

    def act(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            return self.actor.sample(self.torch.from_numpy(obs))[0].numpy()

    @property
    def alpha(self) -> float:
        return self.log_alpha.exp().item()

    def stats(self) -> tuple[float, float, float]:
        """(critic loss, actor loss, policy entropy estimate) of the last update."""
        if self._last is None:
            return float("nan"), float("nan"), float("nan")
        ql, al, logp = self._last
        return ql.item(), al.item(), -logp.mean().item()

    def update(self, batch) -> None:
        torch, sac = self.torch, self.sac
        actor, critic = self.actor, self.critic
        o, a, r, o2, d = batch
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            a2, logp2 = actor.sample(o2)
            target = r + sac.gamma * (1.0 - d) * (self.critic_t(o2, a2).amin(0) - alpha * logp2)
        ql = (critic(o, a) - target).square().mean(1).sum()  # mse(Q1, y) + mse(Q2, y)
        self.q_flat.zero_grad()
        ql.backward()
        if sac.grad_clip > 0:
            self.q_flat.clip_grad_norm_(sac.grad_clip)
        self.q_opt.step()

        self.q_flat.requires_grad_(False)
        pa, logp = actor.sample(o)
        al = (alpha * logp - critic(o, pa).amin(0)).mean()
        self.a_flat.zero_grad()
        al.backward()
        if sac.grad_clip > 0:
            self.a_flat.clip_grad_norm_(sac.grad_clip)
        self.a_opt.step()
        self.q_flat.requires_grad_(True)

        # alpha loss -(log alpha (log pi + target entropy)).mean(): its gradient, written out
        logp = logp.detach()
        torch.neg(torch.mean(logp + sac.target_entropy), out=self.log_alpha.grad)
        self.al_opt.step()

        self.qt_flat.data.lerp_(self.q_flat.data, sac.tau)
        self._last = (ql.detach(), al.detach(), logp)

