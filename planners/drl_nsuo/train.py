"""Train DRL-NSUO or IPAPRec: soft actor-critic in one file, read top to bottom (cleanrl style).

    barn-eval train drl_nsuo            # or: python -m planners.drl_nsuo.train drl_nsuo
    barn-eval train ipaprec --steps 200000 --out planners/drl_nsuo/weights --seed 0

What happens:
1. ``n_envs`` robots (train_env.VecTrainEnv) act together: one batched forward
   pass of the actor per control step for all of them.
2. For the first ``learning_starts`` transitions actions are uniform random
   (Algorithm 1's "sample a random action"), then sampled from the policy.
3. After that, one SAC gradient update per ``update_every`` transitions: twin
   clipped double-Q critics, a reparameterised squashed-Gaussian actor, and the
   entropy temperature alpha tuned towards ``target_entropy`` (Haarnoja et al. 2018).
4. Each finished episode goes to the curriculum (DRL-NSUO only): when the
   success rate of the window reaches rho_T, c rises and the network is saved;
   the shipped file is the network of the last switch (the paper's choice), or
   the final one if c never moved. IPAPRec ships its final network.
5. A CSV row every ``log_every`` transitions; at the end the weights file (actor
   + all configs + package versions), the CSV, an events JSON and a curve PNG.

Compute (2 shared CPU cores, one thread): the update dominates. It is one fused twin critic
(network.FusedTwinCritic: both Q networks as one module with a leading dimension of 2, one
torch.baddbmm per layer for Q1 and Q2, targets likewise), each network's parameters and gradients
views into one flat tensor (FlatParams: Adam, the gradient-norm clip and the Polyak average are a
few tensor operations per network instead of a few per parameter tensor), a replay buffer that is
one preallocated torch tensor, and the losses read only when a row is logged. The numbers are
those of the update it replaced (legacy_sac.py, kept as the reference: tests/test_drl_nsuo_fast.py
checks 30 updates against it in float64). ``barn-eval bench trainer`` times both in one process
(results/bench_trainer.json, at load average 4-5 on the 2 shared cores): a 4 x 128 update at batch
256 takes 20.6 ms legacy and 13.8 ms fused (13.6 / 9.4 ms of CPU), 20,000 training steps 92.8 s and
58.0 s, and 200,000 steps project to 19.5 and 12.0 min (13.7 and 9.5 min of one core's CPU). A
full 200,000-step run of the fused trainer took 752 s (results/bench_trainer_200k/). The defaults
stay 4 x 128 units and one update per 4 transitions (UTD 0.25): 48,752 updates in 200,000 steps (a
pilot at UTD 0.5 already reached 0.9 training success after ~6.5k updates, so the budget goes to
more environment steps rather than more updates); ``train(..., legacy=True)`` runs the old update.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import platform
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from barn_eval.agents.weights import save_weights_blob
from barn_eval.training.progress import TrainProgress

from .curriculum import Curriculum, CurriculumConfig
from .obs import ObsSpec
from .rewards import RewardConfig
from .train_env import EnvConfig, VecTrainEnv

WEIGHTS_FORMAT = "barn-eval-drl-nsuo-weights-v1"
AGENTS = ("drl_nsuo", "ipaprec")
DEFAULT_OUT = Path(__file__).resolve().parent / "weights"


@dataclass(frozen=True)
class SACConfig:
    """The learner."""

    total_steps: int = 200_000  # environment transitions (all robots together), the paper's budget
    n_envs: int = 8  # robots stepped together with one batched policy call
    learning_starts: int = 5_000  # transitions of uniform random actions before learning
    update_every: int = 4  # transitions per gradient update (update-to-data ratio 1/4)
    batch_size: int = 256  # transitions per gradient update
    buffer_size: int = 200_000  # replay capacity (transitions)
    gamma: float = 0.99  # discount per 0.2 s control step
    tau: float = 0.005  # Polyak factor of the target critics
    actor_lr: float = 3e-4  # Adam learning rate of the actor
    critic_lr: float = 3e-4  # Adam learning rate of the critics
    alpha_lr: float = 3e-4  # Adam learning rate of log(alpha)
    init_alpha: float = 0.2  # initial entropy temperature
    target_entropy: float = -2.0  # nats; -|A| (automatic entropy tuning)
    grad_clip: float = 10.0  # max global gradient norm per network (0 = no clipping)

    def __post_init__(self):
        for f in ("total_steps", "n_envs", "update_every", "batch_size", "buffer_size"):
            if getattr(self, f) < 1:
                raise ValueError(f"SACConfig.{f} must be >= 1, got {getattr(self, f)}")


@dataclass(frozen=True)
class TrainConfig:
    """One training run (every part a typed frozen config; stored in the weights file)."""

    agent: str = "drl_nsuo"  # "drl_nsuo" or "ipaprec" (no r_env, no r_speed, no curriculum)
    seed: int = 0  # everything derives from it (rooms, starts, speeds, torch init, replay)
    sac: SACConfig = field(default_factory=SACConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    obs: ObsSpec = field(default_factory=ObsSpec)
    reward: RewardConfig = field(default_factory=RewardConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    hidden: int = 128  # units per hidden layer of actor and critics
    n_layers: int = 4  # hidden layers (the paper's four-layer FC model)
    actor_dropout: float = 0.05  # dropout probability in the actor
    critic_dropout: float = 0.01  # dropout probability in the critics
    log_every: int = 2_000  # transitions between CSV rows
    stats_window: int = 100  # episodes in the logged success/collision/return averages
    stop_when_complete: bool = False  # stop at the first completion of the curriculum (rho_T at c_max)
    threads: int = 1  # torch threads

    def __post_init__(self):
        if self.agent not in AGENTS:
            raise ValueError(f"TrainConfig.agent must be one of {AGENTS}, got {self.agent!r}")
        if self.seed < 0:
            raise ValueError(f"TrainConfig.seed must be >= 0, got {self.seed}")

    def to_dict(self) -> dict:
        return asdict(self)


def agent_config(agent: str, **overrides) -> TrainConfig:
    """The preset of an agent: IPAPRec = DRL-NSUO without r_env, r_speed and the curriculum."""
    if agent not in AGENTS:
        raise ValueError(f"unknown agent {agent!r}; valid agents: {', '.join(AGENTS)}")
    cfg = TrainConfig(agent=agent)
    if agent == "ipaprec":
        cfg = replace(cfg, reward=replace(cfg.reward, use_env=False, use_speed=False),
                      curriculum=replace(cfg.curriculum, enabled=False))
    return replace(cfg, **overrides) if overrides else cfg


def config_from_dict(d: dict) -> TrainConfig:
    """Inverse of TrainConfig.to_dict (tuples restored)."""
    def mk(cls, vals):
        kw = {}
        for f in fields(cls):
            if f.name in vals:
                v = vals[f.name]
                kw[f.name] = tuple(v) if isinstance(v, list) else v
        return cls(**kw)
    top = {k: v for k, v in d.items() if k not in ("sac", "env", "obs", "reward", "curriculum")}
    return TrainConfig(
        **top, sac=mk(SACConfig, d["sac"]), env=mk(EnvConfig, d["env"]), obs=mk(ObsSpec, d["obs"]),
        reward=mk(RewardConfig, d["reward"]), curriculum=mk(CurriculumConfig, d["curriculum"]))


def package_versions() -> dict:
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for name in ("torch", "numpy", "barn-eval", "python-fcl", "numba", "gymnasium"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    return out


class ReplayBuffer:
    """Transitions in one preallocated torch tensor, a row each (obs, act, rew, next_obs, done);
    a batch is one index_select of rows drawn uniformly by ``rng`` (the same draws as numpy's
    rng.integers(0, len, n)), its parts views of it."""

    def __init__(self, size: int, obs_dim: int, act_dim: int, rng: np.random.Generator):
        import torch

        self.torch = torch
        self.data = torch.zeros((size, 2 * obs_dim + act_dim + 2), dtype=torch.float32)
        o, a = obs_dim, act_dim
        self.cols = (slice(0, o), slice(o, o + a), o + a, slice(o + a + 1, 2 * o + a + 1), 2 * o + a + 1)
        self.size, self.ptr, self.full, self.rng = size, 0, False, rng
        self._row = np.zeros((0, self.data.shape[1]), np.float32)

    def add(self, obs, act, rew, next_obs, done):
        n = len(obs)
        if self._row.shape[0] != n:
            self._row = np.zeros((n, self.data.shape[1]), np.float32)
        row = self._row  # the n rows assembled in numpy, then copied in at most two slices
        for col, x in zip(self.cols, (obs, act, rew, next_obs, done)):
            row[:, col] = x
        rows = self.torch.from_numpy(row)
        p = self.ptr
        k = min(n, self.size - p)
        self.data[p : p + k] = rows[:k]
        if k < n:
            self.data[: n - k] = rows[k:]
        self.ptr = (p + n) % self.size
        self.full = self.full or p + n >= self.size

    def __len__(self):
        return self.size if self.full else self.ptr

    def sample(self, n: int):
        idx = self.torch.from_numpy(self.rng.integers(0, len(self), n))
        batch = self.data.index_select(0, idx)
        return tuple(batch[:, c] for c in self.cols)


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


def save_weights(path: Path, actor, cfg: TrainConfig, net_spec, meta: dict) -> None:
    blob = {
        "format": WEIGHTS_FORMAT,
        "agent": cfg.agent,
        "actor": {k: v.detach().clone() for k, v in actor.state_dict().items()},
        "net": net_spec.to_dict(),
        "obs": cfg.obs.to_dict(),
        "speeds": [float(s) for s in cfg.env.speeds],
        "wmax": float(cfg.env.wmax),
        "control_rate": float(cfg.env.control_rate),
        "train_config": json.dumps(cfg.to_dict(), sort_keys=True),
        "versions": json.dumps(package_versions(), sort_keys=True),
        "meta": json.dumps(meta, sort_keys=True),
    }
    save_weights_blob(path, blob)


LOG_FIELDS = ("step", "episodes", "success_rate", "collision_rate", "timeout_rate",
              "success_room", "success_barn", "success_barn_start", "mean_return",
              "mean_length", "mean_v", "mean_change_rate", "c", "curriculum_rate", "alpha",
              "q_loss", "actor_loss", "entropy", "updates", "wall_s", "steps_per_s")


def _kind_rate(recent, pred) -> float:
    sel = [e for e in recent if pred(e)]
    return sum(e.status == "success" for e in sel) / len(sel) if sel else float("nan")


def train(cfg: TrainConfig, out_dir: str | os.PathLike = DEFAULT_OUT, *, barn_worlds=None,
          quiet: bool = False, legacy: bool = False) -> dict:
    """Run one training; write ``<agent>.pt``, ``<agent>_log.csv``, ``<agent>_events.json``,
    ``<agent>_curve.png`` and ``<agent>_config.json`` into out_dir. Returns a summary dict.
    ``legacy``: the learner and replay buffer of legacy_sac.py (the benchmark's reference)."""
    import torch

    from .network import NetSpec

    torch.set_num_threads(cfg.threads)
    torch.set_flush_denormal(True)
    torch.manual_seed(cfg.seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sac = cfg.sac
    progress = TrainProgress(cfg.agent, sac.total_steps, enabled=not quiet)

    # ---- environment, networks, optimisers ------------------------------------------------
    env = VecTrainEnv(cfg.env, cfg.obs, cfg.reward, sac.n_envs, cfg.seed, barn_worlds=barn_worlds)
    net_spec = NetSpec(obs_dim=cfg.obs.dim, n_sectors=cfg.obs.n_sectors, hidden=cfg.hidden,
                       n_layers=cfg.n_layers, actor_dropout=cfg.actor_dropout,
                       critic_dropout=cfg.critic_dropout)
    if legacy:  # the update before the fused critics, kept as the benchmark's reference
        from .legacy_sac import LegacyReplayBuffer as Buffer
        from .legacy_sac import LegacySAC as Learner
    else:
        Buffer, Learner = ReplayBuffer, SAC
    learner = Learner(net_spec, sac)
    actor = learner.actor
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0xB0FF]))
    buf = Buffer(sac.buffer_size, cfg.obs.dim, 2, rng)
    act_rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0xAC7]))

    cur = Curriculum(cfg.curriculum)
    env.set_c(cur.c, cfg.curriculum.c_start)

    # ---- bookkeeping -------------------------------------------------------------------------
    agent = cfg.agent
    log_path, ev_path = out / f"{agent}_log.csv", out / f"{agent}_events.json"
    (out / f"{agent}_config.json").write_text(
        json.dumps({"train_config": cfg.to_dict(), "net": net_spec.to_dict(),
                    "versions": package_versions()}, indent=1, sort_keys=True) + "\n")
    log_f = open(log_path, "w", newline="")
    log_w = csv.writer(log_f)
    log_w.writerow(LOG_FIELDS)
    recent: deque = deque(maxlen=cfg.stats_window or None)  # the last stats_window finished episodes
    events: list[dict] = []
    last_switch_saved = False
    updates = 0
    update_s = 0.0  # wall seconds in SAC updates (sampling included)
    t_start = time.perf_counter()

    def episode_meta(step):
        return {"step": step, "episodes": cur.episodes, "c": cur.c, "curriculum": cur.state(),
                "updates": updates, "wall_s": time.perf_counter() - t_start}

    obs = env.reset()
    step = 0
    stop = False
    while step < sac.total_steps and not stop:
        # ---- act --------------------------------------------------------------------------
        if step < sac.learning_starts:
            actions = act_rng.uniform(-1.0, 1.0, (env.n, 2)).astype(np.float32)
        else:
            actions = learner.act(obs)
        next_obs, rew, term, obs_after, finished = env.step(actions)
        buf.add(obs, actions, rew, next_obs, term)
        obs = obs_after
        prev_step, step = step, step + env.n

        # ---- episodes and the curriculum ----------------------------------------------------
        for st in finished:
            recent.append(st)
            ev = cur.record(st.status == "success")
            if ev is not None:
                events.append({"step": step, **asdict(ev)})
                progress.note(f"[{agent}] step {step:,}: curriculum {'completed' if ev.completed else 'switch'} "
                              f"c {ev.c_before} -> {ev.c_after} at success rate {ev.rate:.2f}")
                # the network at this switch: the paper ships the last one
                save_weights(out / f"{agent}.pt", actor, cfg, net_spec,
                             {**episode_meta(step), "selected": "last curriculum switch"})
                save_weights(out / f"{agent}_c{ev.c_before:g}.pt", actor, cfg, net_spec,
                             {**episode_meta(step), "selected": f"end of stage c={ev.c_before:g}"})
                last_switch_saved = True
                env.set_c(cur.c, cfg.curriculum.c_start)
                if ev.completed and cfg.stop_when_complete:
                    stop = True

        # ---- learn --------------------------------------------------------------------------
        if step >= sac.learning_starts:
            n_upd = step // sac.update_every - prev_step // sac.update_every
            t_upd = time.perf_counter()
            for _ in range(n_upd):
                learner.update(buf.sample(sac.batch_size))
            update_s += time.perf_counter() - t_upd
            updates += n_upd

        # ---- log --------------------------------------------------------------------------------
        if step // cfg.log_every > prev_step // cfg.log_every or stop or step >= sac.total_steps:
            wall = time.perf_counter() - t_start
            q_loss, a_loss, entropy = learner.stats()
            n = len(recent)
            rates = {s: (sum(e.status == s for e in recent) / n if n else float("nan"))
                     for s in ("success", "collision", "timeout")}
            row = {
                "success_room": _kind_rate(recent, lambda e: e.kind == "room"),
                "success_barn": _kind_rate(recent, lambda e: e.kind == "barn"),
                "success_barn_start": _kind_rate(recent, lambda e: e.kind == "barn" and e.from_start),
                "step": step, "episodes": cur.episodes, "success_rate": rates["success"],
                "collision_rate": rates["collision"], "timeout_rate": rates["timeout"],
                "mean_return": np.mean([e.ret for e in recent]) if n else float("nan"),
                "mean_length": np.mean([e.length for e in recent]) if n else float("nan"),
                "mean_v": (np.sum([e.v_sum for e in recent]) / max(1, np.sum([e.length for e in recent])))
                if n else float("nan"),
                "mean_change_rate": (np.sum([e.v_c_sum for e in recent])
                                     / max(1, np.sum([e.v_c_n for e in recent]))) if n else float("nan"),
                "c": cur.c, "curriculum_rate": cur.rate, "alpha": learner.alpha,
                "q_loss": q_loss, "actor_loss": a_loss, "entropy": entropy, "updates": updates,
                "wall_s": wall, "steps_per_s": step / wall if wall > 0 else float("nan"),
            }
            log_w.writerow([f"{row[k]:.6g}" if isinstance(row[k], float) else row[k] for k in LOG_FIELDS])
            log_f.flush()
            progress.log(step, f"SR {row['success_rate']:.2f} CR {row['collision_rate']:.2f} "
                               f"ret {row['mean_return']:.1f}"
                               + (f" c {cur.c:.1f}" if cfg.curriculum.enabled else "")
                               + (f" alpha {row['alpha']:.3f} q {q_loss:.3f}" if updates else " warming up"))
        else:
            progress.update(step)
        if step % 20_000 < env.n and step >= sac.learning_starts:
            save_weights(out / f"{agent}_latest.pt", actor, cfg, net_spec,
                         {**episode_meta(step), "selected": "latest checkpoint"})

    log_f.close()
    progress.close()
    final_meta = {**episode_meta(step), "selected": "final network"}
    save_weights(out / f"{agent}_final.pt", actor, cfg, net_spec, final_meta)
    if not last_switch_saved:  # c never moved (or IPAPRec): ship the final network
        save_weights(out / f"{agent}.pt", actor, cfg, net_spec, final_meta)
    latest = out / f"{agent}_latest.pt"
    if latest.exists():
        latest.unlink()
    ev_path.write_text(json.dumps({"events": events, "curriculum": cur.state(),
                                   "steps": step, "updates": updates,
                                   "wall_s": time.perf_counter() - t_start}, indent=1) + "\n")
    try:
        plot_curve(log_path, out / f"{agent}_curve.png", events, agent)
    except ImportError:
        pass
    return {"steps": step, "updates": updates, "events": events, "curriculum": cur.state(),
            "wall_s": time.perf_counter() - t_start, "update_s": update_s,
            "weights": str(out / f"{agent}.pt")}


CURVE_DPI = 150


def curve_events(events: list[dict]) -> dict:
    """The curriculum events by kind: ``raises`` (c changed), ``first_completion`` (rho_T first reached at
    c_max, or None) and ``repeats`` (rho_T reached again later: the checkpoints, the last one shipped)."""
    raises = [e for e in events if not e.get("completed") and e["c_after"] != e["c_before"]]
    done = [e for e in events if e.get("completed")]
    return {"raises": raises, "first_completion": done[0] if done else None, "repeats": done[1:]}


def plot_curve(log_csv: Path, png: Path, events: list[dict], agent: str) -> None:
    """Success / collision rate, episode return and c over training steps, the curriculum's events labelled:
    each raise of c and the first time rho_T was reached at c_max as labelled lines, later completions
    (each saves a checkpoint; the last is shipped) as ticks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(log_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    col = {k: np.array([float(r[k]) for r in rows]) for k in ("step", "success_rate", "collision_rate",
                                                               "mean_return", "c")}
    ev = curve_events(events)
    fig, ax = plt.subplots(3, 1, figsize=(7, 6), sharex=True, layout="constrained",
                           gridspec_kw={"height_ratios": [1.4, 1, 0.8]})
    ax[0].plot(col["step"], col["success_rate"], color="#2e7d32", lw=1.2, label="success")
    ax[0].plot(col["step"], col["collision_rate"], color="#c62828", lw=1.2, label="collision")
    ax[0].set_ylabel("rate (last episodes)")
    ax[0].set_ylim(0, 1.02)
    ax[1].plot(col["step"], col["mean_return"], color="#37474f", lw=1.0)
    ax[1].set_ylabel("episode return")
    if ev["raises"]:  # c exactly as the curriculum moved it (the log samples it every log_every steps)
        xs = [0] + [e["step"] for e in ev["raises"]] + [col["step"][-1]]
        cs = [ev["raises"][0]["c_before"]] + [e["c_after"] for e in ev["raises"]]
        ax[2].stairs(cs, xs, color="#37474f", lw=1.2, baseline=None)
    else:
        ax[2].step(col["step"], col["c"], where="post", color="#37474f", lw=1.2)
    ax[2].set_ylabel("curriculum c")
    ax[2].set_xlabel("training steps")
    marks = [(e, "#1565c0", (0, (4, 2)), f"c {e['c_before']:.1f} → {e['c_after']:.1f} at step {e['step']:,} "
              f"(window success {e['rate']:.2f})") for e in ev["raises"]]
    styles = [(0, (4, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2))]
    marks = [(e, c, styles[i % len(styles)], lab) for i, (e, c, _s, lab) in enumerate(marks)]
    if ev["first_completion"] is not None:
        e = ev["first_completion"]
        marks.append((e, "#6a1b9a", "-", f"$\\rho_T$ first reached at c = {e['c_after']:.1f}: step {e['step']:,} "
                      f"({e['rate']:.2f})"))
    for e, color, ls, label in marks:
        for i, a in enumerate(ax):
            a.axvline(e["step"], color=color, lw=1.0, ls=ls, label=label if i == 0 else None)
    if ev["repeats"]:
        steps = [e["step"] for e in ev["repeats"]]
        ax[0].plot(steps, np.full(len(steps), 1.0), "|", color="#6a1b9a", ms=7, mew=0.9, clip_on=False,
                   label=f"$\\rho_T$ reached again ({len(steps)}x, a checkpoint each; the last, "
                         f"step {steps[-1]:,}, shipped)")
    ax[0].legend(loc="lower right", fontsize=7, framealpha=0.9)
    for a in ax:
        a.grid(alpha=0.3)
        a.tick_params(labelsize=8)
    title = f"{agent} training"
    if not events:
        title += f" (no curriculum: c stays at {col['c'][0]:g})"
    fig.suptitle(title, fontsize=10)
    fig.savefig(png, dpi=CURVE_DPI, metadata={"Software": None})
    plt.close(fig)


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("agent", choices=AGENTS)
    p.add_argument("--steps", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(DEFAULT_OUT))
    p.add_argument("--force", action="store_true", help="replace AGENT.pt if --out holds one (default: refused)")
    a = p.parse_args(argv)
    if (Path(a.out) / f"{a.agent}.pt").exists() and not a.force:
        p.error(f"{Path(a.out) / (a.agent + '.pt')} exists; pass --force to replace it or choose another --out")
    cfg = agent_config(a.agent, seed=a.seed)
    if a.steps:
        cfg = replace(cfg, sac=replace(cfg.sac, total_steps=a.steps))
    print(json.dumps(train(cfg, a.out), default=str)[:2000])
    return 0


if __name__ == "__main__":
    sys.exit(main())
