"""Train the E2E baseline: TD3 (Fujimoto et al. 2018) in one file, read top to bottom.

    barn-eval train e2e                          # the shipped weights (defaults below)
    barn-eval train e2e --steps 20000 --out /tmp/e2e --seed 3 --set td3.n_envs=4

The challenge's E2E agent was trained with TD3 on the BARN worlds themselves
(the test set). Here it is trained on ``worlds/train`` (BARN-like worlds of the
same generator with another seed, disjoint from the test sets ``worlds/barn_real``
and ``worlds/barn300``, which are refused by content hash).

What happens:
1. ``n_envs`` robots (barn_eval.training.vec_env.VecTrainEnv, BARN start-or-path episodes of
   barn_eval.training.worlds) act together, one batched actor call
   per 0.2 s control step (5 Hz); an episode ends at the goal (SUCCESS_RADIUS),
   on contact, or after ``max_steps`` (400) steps (truncated, bootstrapped).
2. Reward (rewards.py): +1 x progress (previous - current goal distance, m), -1 on contact,
   +20 at the goal (the challenge's terms).
3. The first ``learning_starts`` transitions use uniform random actions, then
   the actor's action plus Gaussian noise ``expl_noise``.
4. ``n_step`` (4) step returns go to the replay buffer (barn_eval.training.replay, the
   bootstrap discount in its last column); one TD3 update per
   ``update_every`` transitions: twin critics regressed on
   R + gamma^n min(Q1', Q2')(s', clip(pi'(s') + clip(N(0, 0.2), -0.5, 0.5))),
   the actor (and the Polyak targets) updated every ``policy_delay`` (2) updates.
5. A CSV row every ``log_every`` transitions; checkpoints every ``save_every`` and at the
   end: the weights file (barn_eval.training.harness.save_weights: actor + configs),
   ``e2e_log.csv`` and the curve ``e2e_curve.png``.

Budget choices (2 shared CPU cores, one thread, nice 19): 36 range sectors
instead of 720 beams, 2 x 256 units instead of 512-512 + 512-512, learning
rates 3e-4 instead of 1e-5 / 2e-5 and exploration 0.2 instead of 0.1 (for
~10^5 instead of 4 x 10^6 steps).
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from barn_eval.sim.specs import RobotSpec
from barn_eval.training.harness import (
    Trainer,
    crossed,
    seed_int,
    state_copy,
    window_rates,
    write_outputs,
)
from barn_eval.training.progress import TrainProgress
from barn_eval.training.replay import ReplayBuffer
from barn_eval.training.vec_env import VecTrainEnv
from barn_eval.training.worlds import WorldsConfig, barn_episodes, load_train_worlds

from .obs import E2ECommand, E2EObsSpec, FrameObserver
from .rewards import ProgressReward

WEIGHTS_FORMAT = "barn-eval-e2e-weights-v1"
DEFAULT_OUT = Path(__file__).resolve().parent / "weights"
CONTROL_RATE = 5.0  # Hz, the challenge's E2E holds each command 0.2 s


@dataclass(frozen=True)
class TD3Config:
    total_steps: int = 70_000  # environment transitions (all robots together); the shipped weights
    n_envs: int = 8  # robots stepped together
    max_steps: int = 400  # control steps per episode (the challenge's limit)
    learning_starts: int = 3_000  # transitions of uniform random actions first
    update_every: int = 2  # transitions per gradient update
    batch_size: int = 128  # transitions per update
    buffer_size: int = 100_000  # replay capacity
    gamma: float = 0.99  # discount per control step
    n_step: int = 4  # steps of the bootstrapped return
    tau: float = 0.005  # Polyak factor of the targets
    actor_lr: float = 3e-4  # Adam learning rate of the actor
    critic_lr: float = 3e-4  # Adam learning rate of the critics
    policy_delay: int = 2  # critic updates per actor update
    target_noise: float = 0.2  # std of the target-policy smoothing noise
    noise_clip: float = 0.5  # its clip
    expl_noise: float = 0.2  # std of the Gaussian exploration noise
    hidden: tuple[int, ...] = (256, 256)  # hidden units of actor and critics
    reward_progress: float = 1.0  # x progress (m) per step
    reward_collision: float = -1.0  # on contact
    reward_goal: float = 20.0  # at the goal

    def __post_init__(self):
        for f in ("total_steps", "n_envs", "max_steps", "update_every", "batch_size", "buffer_size",
                  "n_step", "policy_delay"):
            if getattr(self, f) < 1:
                raise ValueError(f"TD3Config.{f} must be >= 1, got {getattr(self, f)}")


@dataclass(frozen=True)
class TrainConfig:
    td3: TD3Config = field(default_factory=TD3Config)
    worlds: WorldsConfig = field(default_factory=WorldsConfig)
    obs: E2EObsSpec = field(default_factory=E2EObsSpec)
    lidar: str = "paper"  # LiDAR preset
    seed: int = 0  # training seed
    log_every: int = 2_000  # transitions between CSV rows
    save_every: int = 10_000  # transitions between checkpoints (the outputs, overwritten; 0 = only at the end)


class NStep:
    """Per-robot pending transitions -> n-step returns with their bootstrap discount."""

    def __init__(self, n: int, gamma: float):
        self.n, self.gamma = n, gamma
        self.q: deque = deque()

    def push(self, o, a, r, o2, terminated: bool, ended: bool, out: ReplayBuffer) -> None:
        self.q.append((o, a, r))
        if ended:
            while self.q:
                self._emit(o2, terminated, out)
        elif len(self.q) >= self.n:
            self._emit(o2, False, out)

    def _emit(self, o2, terminated: bool, out: ReplayBuffer) -> None:
        ret, g = 0.0, 1.0
        for _, _, r in self.q:
            ret += g * r
            g *= self.gamma
        o, a, _ = self.q.popleft()
        out.add(o[None], a[None], np.array([ret]), o2[None], np.array([0.0 if terminated else g]))


def make_env(cfg: TrainConfig, worlds, robot: RobotSpec) -> VecTrainEnv:
    """The training robots: the one vector env, BARN start-or-path episodes, E2E frames and reward."""
    t_cfg, wc, spec = cfg.td3, cfg.worlds, cfg.obs
    return VecTrainEnv(
        t_cfg.n_envs, seed=cfg.seed, stream=0xE2E, control_rate=CONTROL_RATE, lidar=cfg.lidar, robot=robot,
        profile=wc.profile, speeds=wc.speeds,
        draw=barn_episodes(worlds, start_prob=wc.start_prob, path_frac=wc.path_frac, yaw_noise=wc.yaw_noise,
                           max_steps=t_cfg.max_steps),
        command=E2ECommand(spec, robot.max_w), observer=lambda: FrameObserver(spec),
        reward=lambda: ProgressReward(t_cfg.reward_progress, t_cfg.reward_collision, t_cfg.reward_goal))


def train(cfg: TrainConfig, out_dir: Path | None, *, worlds=None, log=None, name: str = "e2e") -> dict:
    """Run one training; write <out>/e2e.pt, e2e_log.csv, e2e_curve.png (out None: nothing written).
    Returns a summary with the final actor state dict. Progress (barn_eval.training.progress): a bar on stderr
    when it is a terminal, else a line per logged row; ``log``: a callable given those lines instead."""
    import torch

    from .network import Actor, Critic, E2ENetSpec

    torch.set_num_threads(1)
    t_cfg, spec = cfg.td3, cfg.obs
    robot = RobotSpec()
    worlds = worlds if worlds is not None else load_train_worlds(cfg.worlds.world_set, cfg.worlds.world_ids)
    env = make_env(cfg, worlds, robot)
    n_env = env.num_envs
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0x7D3]))
    gen = torch.Generator().manual_seed(seed_int(cfg.seed, 0x7D3, 1))
    net = E2ENetSpec(obs_dim=spec.dim, act_dim=2, hidden=tuple(t_cfg.hidden))
    with torch.random.fork_rng():
        torch.manual_seed(seed_int(cfg.seed, 0x7D3, 2))
        actor, critic = Actor(net), Critic(net)
        actor_t, critic_t = Actor(net), Critic(net)
    actor_t.load_state_dict(actor.state_dict())
    critic_t.load_state_dict(critic.state_dict())
    opt_a = torch.optim.Adam(actor.parameters(), lr=t_cfg.actor_lr)
    opt_c = torch.optim.Adam(critic.parameters(), lr=t_cfg.critic_lr)
    buf = ReplayBuffer(t_cfg.buffer_size, spec.dim, 2, rng)  # sampled with rng, as the exploration noise
    nsteps = [NStep(t_cfg.n_step, t_cfg.gamma) for _ in range(n_env)]
    obs, _ = env.reset()
    episodes: list = []
    rows: list[dict] = []
    c_loss = a_loss = q_mean = float("nan")
    n_updates = 0
    t0 = time.perf_counter()
    step = 0
    next_log = cfg.log_every
    progress = TrainProgress(name, t_cfg.total_steps, sink=log)
    while step < t_cfg.total_steps:
        if step < t_cfg.learning_starts:
            act = rng.uniform(-1.0, 1.0, (n_env, 2))
        else:
            with torch.no_grad():
                act = actor(torch.from_numpy(obs)).numpy().astype(np.float64)
            act = np.clip(act + rng.normal(0.0, t_cfg.expl_noise, act.shape), -1.0, 1.0)
        new_obs, rew, term, trunc, info = env.step(act)
        for k in range(n_env):
            nsteps[k].push(obs[k], act[k].astype(np.float32), rew[k], info["next_obs"][k], term[k],
                           term[k] or trunc[k], buf)
        episodes.extend(info["episodes"])
        obs = new_obs
        step += n_env
        if step >= t_cfg.learning_starts and len(buf) >= t_cfg.batch_size:
            for _ in range(max(1, n_env // t_cfg.update_every)):
                o, a, r, o2, disc = (x.contiguous() for x in buf.sample(t_cfg.batch_size))
                with torch.no_grad():
                    noise = (torch.randn(a.shape, generator=gen) * t_cfg.target_noise).clamp(
                        -t_cfg.noise_clip, t_cfg.noise_clip)
                    a2 = (actor_t(o2) + noise).clamp(-1.0, 1.0)
                    q1t, q2t = critic_t(o2, a2)
                    y = r + disc * torch.min(q1t, q2t)
                q1, q2 = critic(o, a)
                loss_c = ((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean()
                opt_c.zero_grad()
                loss_c.backward()
                opt_c.step()
                n_updates += 1
                c_loss, q_mean = loss_c.item(), q1.mean().item()
                if n_updates % t_cfg.policy_delay == 0:
                    loss_a = -critic(o, actor(o))[0].mean()
                    opt_a.zero_grad()
                    loss_a.backward()
                    opt_a.step()
                    a_loss = loss_a.item()
                    with torch.no_grad():
                        for net_, tgt in ((actor, actor_t), (critic, critic_t)):
                            for p, pt in zip(net_.parameters(), tgt.parameters()):
                                pt.mul_(1.0 - t_cfg.tau).add_(p, alpha=t_cfg.tau)
        progress.update(step)
        if step >= next_log or step >= t_cfg.total_steps:
            next_log += cfg.log_every
            row = {"step": step, "wall_s": round(time.perf_counter() - t0, 1), "episodes": len(episodes),
                   "updates": n_updates, **window_rates(episodes),
                   "critic_loss": c_loss, "actor_loss": a_loss, "q_mean": q_mean}
            rows.append(row)
            progress.log(step, progress_status(row))
            if out_dir is not None and step < t_cfg.total_steps and crossed(step, n_env, cfg.save_every):
                save_outputs(cfg, _summary(actor, rows, episodes, net, t0, n_updates), Path(out_dir), name)
    progress.close()
    summary = _summary(actor, rows, episodes, net, t0, n_updates)
    if out_dir is not None:
        save_outputs(cfg, summary, Path(out_dir), name)
    return summary


def progress_status(row: dict) -> str:
    """The trainer's part of the progress line: before the first update 'warming up' instead of nan
    losses (the CSV row keeps every column)."""
    text = f"SR {row['success']:.2f} CR {row['collision']:.2f} ret {row['return_mean']:.1f}"
    if not row["updates"]:
        return text + " warming up"
    losses = [f"{k} {row[v]:.3g}" for k, v in (("q", "q_mean"), ("critic", "critic_loss"), ("actor", "actor_loss"))
              if not math.isnan(row[v])]
    return " ".join([text, *losses])


def _summary(actor, rows, episodes, net, t0, n_updates) -> dict:
    return {"actor": state_copy(actor), "rows": list(rows), "episodes": list(episodes), "net": net,
            "wall_s": time.perf_counter() - t0, "updates": n_updates, "steps": rows[-1]["step"] if rows else 0}


def save_outputs(cfg: TrainConfig, summary: dict, out: Path, name: str) -> None:
    """The weights file (harness.save_weights: the one schema), the CSV log and its curve."""
    meta = {"wall_s": round(summary["wall_s"], 1), "updates": summary["updates"],
            "episodes": len(summary["episodes"]), "steps": summary["steps"], "trained_on": cfg.worlds.world_set}
    write_outputs(out, name, WEIGHTS_FORMAT, cfg, meta, summary["rows"], f"{name}: TD3 on worlds/{cfg.worlds.world_set}",
                  actor=summary["actor"], net=summary["net"].to_dict(), obs=cfg.obs.to_dict(),
                  control_rate=CONTROL_RATE, speeds=[float(s) for s in cfg.worlds.speeds])


class E2ETrainer(Trainer):
    """``barn-eval train e2e`` (barn_eval.training.trainers)."""

    name = "e2e"
    summary = "E2E: TD3 on worlds/train, 70,000 steps"
    Config = TrainConfig
    default_out = DEFAULT_OUT
    steps_section = "td3"

    def run(self, cfg: TrainConfig, out, *, quiet: bool) -> dict:
        return train(cfg, Path(out), log=(lambda _: None) if quiet else None, name=self.name)


E2E = E2ETrainer()
