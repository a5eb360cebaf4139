"""Train the DRL-VO-style agent: PPO (Schulman et al. 2017) in one file, read top to bottom.

    barn-eval train drl_vo                          # the shipped weights (defaults below)
    barn-eval train drl_vo --steps 20000 --out /tmp/drl_vo --seed 3 --set reward.heading_penalty_only=false

What happens:
1. ``n_envs`` robots (barn_eval.training.vec_env.VecTrainEnv, BARN start-or-path
   episodes of ``worlds/train``, never the test set: barn_eval.training.worlds) act
   together at 5 Hz; each runs the same Perception as the planner (obs.PerceptionObserver) (scan-built costmaps, navfn global plan,
   pure-pursuit sub-goal 2 m ahead, scan history, velocity maps: zeros, as no
   training world has moving obstacles).
2. An episode ends at the goal, on contact, or after ``max_steps`` (400) steps
   (the step-limit penalty; treated as terminal, as DRL-VO does).
3. Reward: rewards.WindowReward (DRL-VO's terms, per-second equivalent).
4. Every ``n_steps`` steps per robot: GAE(lambda) advantages, then ``epochs``
   passes of clipped-surrogate PPO over minibatches of ``batch_size``
   (normalised advantages, value loss, gradient-norm clip).
5. A CSV row every rollout; checkpoints every ``save_every`` transitions and at
   the end: the weights file (barn_eval.training.harness.save_weights: network + configs),
   ``drl_vo_log.csv`` and the curve ``drl_vo_curve.png``.

DRL-VO: 20 Hz, n_steps 512, batch 128, 10 epochs, lr 1e-3 from scratch. Here
5 Hz (four times fewer costmap updates per simulated second), n_steps 128 x 8
robots, lr 3e-4.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from barn_eval.training.harness import (
    Trainer,
    crossed,
    seed_int,
    state_copy,
    window_rates,
    write_outputs,
)
from barn_eval.training.progress import TrainProgress
from barn_eval.training.vec_env import VecTrainEnv
from barn_eval.training.worlds import WorldsConfig, barn_episodes, load_train_worlds

from .features import PLANNER_RATE, PerceptionObserver, VOCommand
from .obs import DRLVOObsSpec
from .rewards import RewardConfig, WindowReward

WEIGHTS_FORMAT = "barn-eval-drl-vo-weights-v1"
DEFAULT_OUT = Path(__file__).resolve().parent / "weights"
CONTROL_RATE = 5.0  # Hz (DRL-VO: 20 Hz)


@dataclass(frozen=True)
class PPOConfig:
    total_steps: int = 100_352  # environment transitions (all robots together; 98 rollouts of 1024): the shipped weights
    n_envs: int = 8  # robots stepped together
    n_steps: int = 128  # steps per robot per rollout
    max_steps: int = 400  # control steps per episode
    epochs: int = 10  # passes over a rollout
    batch_size: int = 128  # transitions per minibatch
    lr: float = 3e-4  # Adam learning rate
    gamma: float = 0.99  # discount per control step
    gae_lambda: float = 0.95  # GAE lambda
    clip: float = 0.2  # PPO ratio clip
    vf_coef: float = 0.5  # weight of the value loss
    ent_coef: float = 0.0  # weight of the entropy bonus
    max_grad_norm: float = 0.5  # gradient-norm clip

    def __post_init__(self):
        for f in ("total_steps", "n_envs", "n_steps", "max_steps", "epochs", "batch_size"):
            if getattr(self, f) < 1:
                raise ValueError(f"PPOConfig.{f} must be >= 1, got {getattr(self, f)}")


@dataclass(frozen=True)
class TrainConfig:
    ppo: PPOConfig = field(default_factory=PPOConfig)
    worlds: WorldsConfig = field(default_factory=WorldsConfig)
    obs: DRLVOObsSpec = field(default_factory=DRLVOObsSpec)
    reward: RewardConfig = field(default_factory=RewardConfig)
    hidden: int = 256  # units of the fused layer
    lidar: str = "paper"  # LiDAR preset
    seed: int = 0  # training seed
    save_every: int = 10_000  # transitions between checkpoints (0 = only at the end)


def make_env(cfg: TrainConfig, worlds) -> VecTrainEnv:
    """The training robots: the one vector env, BARN start-or-path episodes, the planner's Perception and
    DRL-VO's reward."""
    p, wc, spec = cfg.ppo, cfg.worlds, cfg.obs
    return VecTrainEnv(
        p.n_envs, seed=cfg.seed, stream=0xD0, control_rate=CONTROL_RATE, lidar=cfg.lidar, profile=wc.profile,
        speeds=wc.speeds,
        draw=barn_episodes(worlds, start_prob=wc.start_prob, path_frac=wc.path_frac, yaw_noise=wc.yaw_noise,
                           max_steps=p.max_steps),
        command=VOCommand(spec), observer=lambda: PerceptionObserver(spec, CONTROL_RATE),
        reward=lambda: WindowReward(cfg.reward, CONTROL_RATE))


def train(cfg: TrainConfig, out_dir: Path | None, *, worlds=None, log=None, name: str = "drl_vo") -> dict:
    """Run one training; write <out>/drl_vo.pt, drl_vo_log.csv, drl_vo_curve.png (out None: nothing
    written). Progress (barn_eval.training.progress): a bar on stderr when it is a terminal, else a line per
    rollout; ``log``: a callable given those lines instead."""
    import torch

    from .network import ActorCritic, DRLVONetSpec

    torch.set_num_threads(1)
    p, spec = cfg.ppo, cfg.obs
    worlds = worlds if worlds is not None else load_train_worlds(cfg.worlds.world_set, cfg.worlds.world_ids)
    env = make_env(cfg, worlds)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0x990]))
    gen = torch.Generator().manual_seed(seed_int(cfg.seed, 0x990, 1))
    net = DRLVONetSpec(hidden=cfg.hidden)
    with torch.random.fork_rng():
        torch.manual_seed(seed_int(cfg.seed, 0x990, 2))
        model = ActorCritic(spec, net)
    opt = torch.optim.Adam(model.parameters(), lr=p.lr, eps=1e-5)
    obs, _ = env.reset()
    episodes: list = []
    rows: list[dict] = []
    t0 = time.perf_counter()
    step = 0
    n_env, T = p.n_envs, p.n_steps
    progress = TrainProgress(name, p.total_steps, sink=log)
    while step < p.total_steps:
        b_obs = np.zeros((T, n_env, spec.dim), np.float32)
        b_act = np.zeros((T, n_env, 2), np.float32)
        b_logp = np.zeros((T, n_env), np.float32)
        b_val = np.zeros((T + 1, n_env), np.float32)
        b_rew = np.zeros((T, n_env), np.float32)
        b_done = np.zeros((T, n_env), np.float32)
        for t in range(T):
            with torch.no_grad():
                x = torch.from_numpy(obs)
                mu = model.mean(x)
                std = model.log_std.exp()
                a = mu + std * torch.randn(mu.shape, generator=gen)
                logp = torch.distributions.Normal(mu, std).log_prob(a).sum(-1)
                val = model.value(x)
            b_obs[t], b_act[t], b_logp[t], b_val[t] = obs, a.numpy(), logp.numpy(), val.numpy()
            obs, b_rew[t], term, trunc, info = env.step(a.numpy().astype(np.float64))
            b_done[t] = term | trunc
            episodes.extend(info["episodes"])
            progress.update(step + (t + 1) * n_env)
        step += T * n_env
        with torch.no_grad():
            b_val[T] = model.value(torch.from_numpy(obs)).numpy()
        adv = np.zeros((T, n_env), np.float32)
        last = np.zeros(n_env, np.float32)
        for t in reversed(range(T)):
            nonterm = 1.0 - b_done[t]
            delta = b_rew[t] + p.gamma * b_val[t + 1] * nonterm - b_val[t]
            last = delta + p.gamma * p.gae_lambda * nonterm * last
            adv[t] = last
        ret = adv + b_val[:T]
        fo = torch.from_numpy(b_obs.reshape(T * n_env, -1))
        fa = torch.from_numpy(b_act.reshape(T * n_env, 2))
        flp = torch.from_numpy(b_logp.reshape(-1))
        fadv = torch.from_numpy(adv.reshape(-1))
        fret = torch.from_numpy(ret.reshape(-1))
        n = T * n_env
        pl = vl = kl = 0.0
        for _ in range(p.epochs):
            perm = rng.permutation(n)
            for s0 in range(0, n, p.batch_size):
                idx = torch.from_numpy(perm[s0:s0 + p.batch_size])
                d = model.dist(fo[idx])
                lp = d.log_prob(fa[idx]).sum(-1)
                ratio = (lp - flp[idx]).exp()
                ad = fadv[idx]
                ad = (ad - ad.mean()) / (ad.std() + 1e-8)
                loss_pi = -torch.min(ratio * ad, ratio.clamp(1 - p.clip, 1 + p.clip) * ad).mean()
                loss_v = ((model.value(fo[idx]) - fret[idx]) ** 2).mean()
                ent = d.entropy().sum(-1).mean()
                loss = loss_pi + p.vf_coef * loss_v - p.ent_coef * ent
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), p.max_grad_norm)
                opt.step()
                pl, vl = loss_pi.item(), loss_v.item()
                kl = (flp[idx] - lp).mean().item()
        row = {"step": step, "wall_s": round(time.perf_counter() - t0, 1), "episodes": len(episodes),
               **window_rates(episodes),
               "policy_loss": pl, "value_loss": vl, "approx_kl": kl,
               "std": float(model.log_std.detach().exp().mean())}
        rows.append(row)
        progress.log(step, f"SR {row['success']:.2f} CR {row['collision']:.2f} ret {row['return_mean']:.1f} "
                           f"kl {kl:.3g} std {row['std']:.3g}")
        if out_dir is not None and step < p.total_steps and crossed(step, T * n_env, cfg.save_every):
            save_outputs(cfg, _summary(model, rows, episodes, net, t0), Path(out_dir), name)
    progress.close()
    summary = _summary(model, rows, episodes, net, t0)
    if out_dir is not None:
        save_outputs(cfg, summary, Path(out_dir), name)
    return summary


def _summary(model, rows, episodes, net, t0) -> dict:
    return {"model": state_copy(model), "rows": list(rows), "episodes": list(episodes), "net": net,
            "wall_s": time.perf_counter() - t0, "steps": rows[-1]["step"] if rows else 0}


def save_outputs(cfg: TrainConfig, summary: dict, out: Path, name: str) -> None:
    """The weights file (harness.save_weights: the one schema), the CSV log and its curve."""
    meta = {"wall_s": round(summary["wall_s"], 1), "steps": summary["steps"], "episodes": len(summary["episodes"]),
            "trained_on": cfg.worlds.world_set, "planner_rate": PLANNER_RATE}
    write_outputs(out, name, WEIGHTS_FORMAT, cfg, meta, summary["rows"], f"{name}: PPO on worlds/{cfg.worlds.world_set}",
                  model=summary["model"], net=summary["net"].to_dict(), obs=cfg.obs.to_dict(),
                  control_rate=CONTROL_RATE, planner_rate=PLANNER_RATE, speeds=[float(s) for s in cfg.worlds.speeds])


class DRLVOTrainer(Trainer):
    """``barn-eval train drl_vo`` (barn_eval.training.trainers)."""

    name = "drl_vo"
    summary = "DRL-VO-style: PPO on worlds/train following a navfn path, 100,352 steps"
    Config = TrainConfig
    default_out = DEFAULT_OUT
    steps_section = "ppo"

    def run(self, cfg: TrainConfig, out, *, quiet: bool) -> dict:
        return train(cfg, Path(out), log=(lambda _: None) if quiet else None, name=self.name)


DRL_VO = DRLVOTrainer()
