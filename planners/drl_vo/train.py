"""Train the DRL-VO-style agent: PPO (Schulman et al. 2017) in one file, read top to bottom.

    barn-eval train drl_vo                          # the shipped weights (defaults below)
    barn-eval train drl_vo --steps 20000 --out /tmp/drl_vo --seed 3 --set reward.heading_penalty_only=false

What happens:
1. ``n_envs`` robots (planners.e2e.train_env.NavRobot, BARN-like worlds of
   ``worlds/train``, never the test set) act together at 5 Hz; each runs the
   same Perception as the planner (scan-built costmaps, navfn global plan,
   pure-pursuit sub-goal 2 m ahead, scan history, velocity maps: zeros, as no
   training world has moving obstacles).
2. An episode ends at the goal, on contact, or after ``max_steps`` (400) steps
   (the step-limit penalty; treated as terminal, as DRL-VO does).
3. Reward: planners.drl_vo.rewards (DRL-VO's terms, per-second equivalent).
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
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from barn_eval.agents.api import EpisodeContext, Observation
from barn_eval.sim.specs import RobotSpec, lidar_preset
from barn_eval.training.harness import (
    TrainLog,
    curve_path,
    log_path,
    plot_curve,
    prepare_out,
    save_weights,
    seed_int,
)
from barn_eval.training.progress import TrainProgress
from planners.e2e.train_env import (  # the shared robot of worlds/train
    NavRobot,
    WorldsConfig,
    load_train_worlds,
)

from .features import PLANNER_RATE, Perception
from .obs import DRLVOObsSpec, action_to_command
from .rewards import RewardConfig, step_reward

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


class VORobot:
    """A NavRobot with the DRL-VO perception and reward."""

    def __init__(self, nav: NavRobot, spec: DRLVOObsSpec, reward: RewardConfig):
        self.nav, self.spec, self.reward = nav, spec, reward
        self.window = reward.window(CONTROL_RATE)

    def _observe(self):
        nav = self.nav
        sim = nav.sim
        o = Observation(ranges=nav.scan, angles=sim.lidar.angles, pose=nav.seen_pose.copy(),
                        velocity=nav.seen_vel.copy(),
                        goal=nav.goal, goal_robot=nav.goal_robot(), time=sim.time,
                        tracks=sim.tracks(nav.lidar.range_max))
        return self.perc.step(o)

    def reset(self) -> np.ndarray:
        nav = self.nav
        nav.reset()
        ctx = EpisodeContext(seed=0, max_speed=nav.vmax, robot=nav.robot, lidar=nav.lidar, goal=nav.goal)
        self.perc = Perception(self.spec, ctx, CONTROL_RATE)
        self.dists = deque([nav.dist] * (self.window + 1), maxlen=self.window + 1)
        self.ret = 0.0
        self.cur = self._observe()
        return self.cur.obs

    def step(self, a: np.ndarray):
        nav = self.nav
        v, w = action_to_command(a, nav.vmax, self.spec.w_max)
        crashed, reached, _ = nav.step(v, w)
        self.dists.append(nav.dist)
        nxt = self._observe()
        truncated = not (crashed or reached) and nav.truncated
        r = step_reward(self.reward, CONTROL_RATE, reached=reached, crashed=crashed, truncated=truncated,
                        dist_then=self.dists[0], dist_now=self.dists[-1], min_range=nxt.min_range,
                        w=float(nav.sim.velocity[1]), d_theta=nxt.d_theta)
        self.ret += r
        self.cur = nxt
        done = crashed or reached or truncated
        status = "collision" if crashed else ("success" if reached else ("timeout" if truncated else ""))
        return nxt.obs, r, done, status


def train(cfg: TrainConfig, out_dir: Path | None, *, worlds=None, log=None, name: str = "drl_vo") -> dict:
    """Run one training; write <out>/drl_vo.pt, drl_vo_log.csv, drl_vo_curve.png (out None: nothing
    written). Progress (barn_eval.training.progress): a bar on stderr when it is a terminal, else a line per
    rollout; ``log``: a callable given those lines instead."""
    import torch

    from .network import ActorCritic, DRLVONetSpec

    torch.set_num_threads(1)
    p, spec = cfg.ppo, cfg.obs
    lidar, robot = lidar_preset(cfg.lidar), RobotSpec()
    worlds = worlds if worlds is not None else load_train_worlds(cfg.worlds)
    robots = [VORobot(NavRobot(cfg.worlds, worlds,
                               np.random.default_rng(np.random.SeedSequence([cfg.seed, i, 0xD0])),
                               robot, lidar, CONTROL_RATE, p.max_steps), spec, cfg.reward)
              for i in range(p.n_envs)]
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0x990]))
    gen = torch.Generator().manual_seed(seed_int(cfg.seed, 0x990, 1))
    net = DRLVONetSpec(hidden=cfg.hidden)
    with torch.random.fork_rng():
        torch.manual_seed(seed_int(cfg.seed, 0x990, 2))
        model = ActorCritic(spec, net)
    opt = torch.optim.Adam(model.parameters(), lr=p.lr, eps=1e-5)
    obs = np.stack([rb.reset() for rb in robots])
    episodes: list[dict] = []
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
            for k, rb in enumerate(robots):
                o2, r, done, status = rb.step(a[k].numpy().astype(np.float64))
                b_rew[t, k], b_done[t, k] = r, float(done)
                if done:
                    nav = rb.nav
                    episodes.append({"status": status, "ret": rb.ret, "len": nav.steps,
                                     "from_start": nav.from_start, "world": nav.world.name, "vmax": nav.vmax})
                    o2 = rb.reset()
                obs[k] = o2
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
        lastep = episodes[-50:]
        fs = [e for e in episodes[-200:] if e["from_start"]][-50:]

        def rate(es, s):
            return sum(e["status"] == s for e in es) / len(es) if es else float("nan")

        row = {"step": step, "wall_s": round(time.perf_counter() - t0, 1), "episodes": len(episodes),
               "return_mean": float(np.mean([e["ret"] for e in lastep])) if lastep else float("nan"),
               "success": rate(lastep, "success"), "collision": rate(lastep, "collision"),
               "timeout": rate(lastep, "timeout"), "success_from_start": rate(fs, "success"),
               "policy_loss": pl, "value_loss": vl, "approx_kl": kl,
               "std": float(model.log_std.detach().exp().mean())}
        rows.append(row)
        progress.log(step, f"SR {row['success']:.2f} CR {row['collision']:.2f} ret {row['return_mean']:.1f} "
                           f"kl {kl:.3g} std {row['std']:.3g}")
        if out_dir is not None and cfg.save_every and step < p.total_steps and \
                step // cfg.save_every != (step - T * n_env) // cfg.save_every:
            save_outputs(cfg, _summary(model, rows, episodes, net, t0), Path(out_dir), name)
    progress.close()
    summary = _summary(model, rows, episodes, net, t0)
    if out_dir is not None:
        save_outputs(cfg, summary, Path(out_dir), name)
    return summary


def _summary(model, rows, episodes, net, t0) -> dict:
    return {"model": {k: v.detach().clone() for k, v in model.state_dict().items()}, "rows": list(rows),
            "episodes": list(episodes), "net": net, "wall_s": time.perf_counter() - t0,
            "steps": rows[-1]["step"] if rows else 0}


def save_outputs(cfg: TrainConfig, summary: dict, out: Path, name: str) -> None:
    """The weights file (harness.save_weights: the one schema), the CSV log and its curve."""
    meta = {"wall_s": round(summary["wall_s"], 1), "steps": summary["steps"], "episodes": len(summary["episodes"]),
            "trained_on": cfg.worlds.world_set, "planner_rate": PLANNER_RATE}
    save_weights(out / f"{name}.pt", WEIGHTS_FORMAT, cfg, meta, model=summary["model"],
                 net=summary["net"].to_dict(), obs=cfg.obs.to_dict(), control_rate=CONTROL_RATE,
                 planner_rate=PLANNER_RATE, speeds=[float(s) for s in cfg.worlds.speeds])
    rows = summary["rows"]
    if rows:
        with TrainLog(log_path(out, name), list(rows[0])) as log:
            for row in rows:
                log.write(row)
        plot_curve(rows, curve_path(out, name), f"{name}: PPO on worlds/{cfg.worlds.world_set}")


class DRLVOTrainer:
    """``barn-eval train drl_vo`` (barn_eval.training.trainers)."""

    name = "drl_vo"
    summary = "DRL-VO-style: PPO on worlds/train following a navfn path, 100,352 steps"
    Config = TrainConfig
    default_out = DEFAULT_OUT

    def config(self, *, profile: str = "ideal", speeds=None) -> TrainConfig:
        from barn_eval.training.sim import profile_lidar

        worlds = replace(WorldsConfig(), profile=profile, **({"speeds": tuple(speeds)} if speeds else {}))
        return TrainConfig(worlds=worlds, lidar=profile_lidar(profile))

    def train(self, config: TrainConfig, out, *, seed: int, steps: int | None, force: bool, quiet: bool) -> dict:
        cfg = replace(config, seed=seed)
        if steps is not None:
            cfg = replace(cfg, ppo=replace(cfg.ppo, total_steps=steps))
        out = prepare_out(out, self.name, force, shipped=Path(out).resolve() == DEFAULT_OUT)
        s = train(cfg, out, log=(lambda _: None) if quiet else None, name=self.name)
        return {"weights": str(out / f"{self.name}.pt"), "steps": s["steps"], "wall_s": round(s["wall_s"], 1)}


DRL_VO = DRLVOTrainer()
