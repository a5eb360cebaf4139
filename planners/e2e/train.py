"""Train the E2E baseline: TD3 (Fujimoto et al. 2018) in one file, read top to bottom.

    python -m planners.e2e.train                 # the shipped weights (defaults below)
    python -m planners.e2e.train --steps 20000 --out /tmp/e2e --seed 3

The challenge's E2E agent was trained with TD3 on the BARN worlds themselves
(the test set). Here it is trained on ``worlds/train`` (BARN-like worlds of the
same generator with another seed, disjoint from the test sets ``worlds/barn_real``
and ``worlds/barn300``, which are refused by content hash).

What happens:
1. ``n_envs`` robots (train_env.NavRobot) act together, one batched actor call
   per 0.2 s control step (5 Hz); an episode ends at the goal (SUCCESS_RADIUS),
   on contact, or after ``max_steps`` (400) steps (truncated, bootstrapped).
2. Reward: +1 x progress (previous - current goal distance, m), -1 on contact,
   +20 at the goal (the challenge's terms).
3. The first ``learning_starts`` transitions use uniform random actions, then
   the actor's action plus Gaussian noise ``expl_noise``.
4. ``n_step`` (4) step returns go to a replay buffer; one TD3 update per
   ``update_every`` transitions: twin critics regressed on
   R + gamma^n min(Q1', Q2')(s', clip(pi'(s') + clip(N(0, 0.2), -0.5, 0.5))),
   the actor (and the Polyak targets) updated every ``policy_delay`` (2) updates.
5. A CSV row every ``log_every`` transitions; at the end the weights file (actor
   + configs), the CSV and the curve PNG.

Budget choices (2 shared CPU cores, one thread, nice 19): 36 range sectors
instead of 720 beams, 2 x 256 units instead of 512-512 + 512-512, learning
rates 3e-4 instead of 1e-5 / 2e-5 and exploration 0.2 instead of 0.1 (for
~10^5 instead of 4 x 10^6 steps).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from barn_eval.agents.weights import save_weights_blob
from barn_eval.sim.specs import PROFILES, RobotSpec, lidar_preset
from barn_eval.training.progress import TrainProgress
from barn_eval.training.sim import profile_lidar

from .obs import E2EObsSpec, FrameStack, action_to_command, frame
from .train_env import NavRobot, WorldsConfig, load_train_worlds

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


class Replay:
    def __init__(self, cap: int, obs_dim: int, act_dim: int):
        self.o = np.zeros((cap, obs_dim), np.float32)
        self.a = np.zeros((cap, act_dim), np.float32)
        self.r = np.zeros(cap, np.float32)
        self.o2 = np.zeros((cap, obs_dim), np.float32)
        self.disc = np.zeros(cap, np.float32)
        self.cap, self.n, self.i = cap, 0, 0

    def add(self, o, a, r, o2, disc):
        k = self.i
        self.o[k], self.a[k], self.r[k], self.o2[k], self.disc[k] = o, a, r, o2, disc
        self.i = (k + 1) % self.cap
        self.n = min(self.n + 1, self.cap)

    def sample(self, rng: np.random.Generator, b: int):
        idx = rng.integers(0, self.n, b)
        return self.o[idx], self.a[idx], self.r[idx], self.o2[idx], self.disc[idx]


class NStep:
    """Per-robot pending transitions -> n-step returns with their bootstrap discount."""

    def __init__(self, n: int, gamma: float):
        self.n, self.gamma = n, gamma
        self.q: deque = deque()

    def push(self, o, a, r, o2, terminated: bool, ended: bool, out: Replay) -> None:
        self.q.append((o, a, r))
        if ended:
            while self.q:
                self._emit(o2, terminated, out)
        elif len(self.q) >= self.n:
            self._emit(o2, False, out)

    def _emit(self, o2, terminated: bool, out: Replay) -> None:
        ret, g = 0.0, 1.0
        for _, _, r in self.q:
            ret += g * r
            g *= self.gamma
        o, a, _ = self.q.popleft()
        out.add(o, a, ret, o2, 0.0 if terminated else g)


def _seed_int(*key: int) -> int:
    return int(np.random.SeedSequence(list(key)).generate_state(1, np.uint32)[0])


def train(cfg: TrainConfig, out_dir: Path | None, *, worlds=None, log=None, name: str = "e2e") -> dict:
    """Run one training; write <out>/e2e.pt, e2e_train.csv, e2e_train.png (out None: nothing written).
    Returns a summary with the final actor state dict. Progress (barn_eval.training.progress): a bar on stderr
    when it is a terminal, else a line per logged row; ``log``: a callable given those lines instead."""
    import torch

    from .network import Actor, Critic, E2ENetSpec

    torch.set_num_threads(1)
    t_cfg, spec = cfg.td3, cfg.obs
    lidar = lidar_preset(cfg.lidar)
    robot = RobotSpec()
    worlds = worlds if worlds is not None else load_train_worlds(cfg.worlds)
    robots = [NavRobot(cfg.worlds, worlds, np.random.default_rng(np.random.SeedSequence([cfg.seed, i, 0xE2E])),
                       robot, lidar, CONTROL_RATE, t_cfg.max_steps) for i in range(t_cfg.n_envs)]
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0x7D3]))
    gen = torch.Generator().manual_seed(_seed_int(cfg.seed, 0x7D3, 1))
    net = E2ENetSpec(obs_dim=spec.dim, act_dim=2, hidden=tuple(t_cfg.hidden))
    with torch.random.fork_rng():
        torch.manual_seed(_seed_int(cfg.seed, 0x7D3, 2))
        actor, critic = Actor(net), Critic(net)
        actor_t, critic_t = Actor(net), Critic(net)
    actor_t.load_state_dict(actor.state_dict())
    critic_t.load_state_dict(critic.state_dict())
    opt_a = torch.optim.Adam(actor.parameters(), lr=t_cfg.actor_lr)
    opt_c = torch.optim.Adam(critic.parameters(), lr=t_cfg.critic_lr)
    buf = Replay(t_cfg.buffer_size, spec.dim, 2)
    nsteps = [NStep(t_cfg.n_step, t_cfg.gamma) for _ in robots]
    stacks = [FrameStack(spec) for _ in robots]
    w_limit = robot.max_w

    def first_obs(k: int) -> np.ndarray:
        rb = robots[k]
        rb.reset()
        rb.prev_a = np.zeros(2)
        rb.ret = 0.0
        return stacks[k].reset(frame(spec, rb.scan, rb.goal_robot(), rb.prev_a))

    obs = np.stack([first_obs(k) for k in range(len(robots))])
    episodes: list[dict] = []
    rows: list[dict] = []
    c_loss = a_loss = q_mean = float("nan")
    n_updates = 0
    t0 = time.perf_counter()
    step = 0
    next_log = cfg.log_every
    progress = TrainProgress(name, t_cfg.total_steps, sink=log)
    while step < t_cfg.total_steps:
        if step < t_cfg.learning_starts:
            act = rng.uniform(-1.0, 1.0, (len(robots), 2))
        else:
            with torch.no_grad():
                act = actor(torch.from_numpy(obs)).numpy().astype(np.float64)
            act = np.clip(act + rng.normal(0.0, t_cfg.expl_noise, act.shape), -1.0, 1.0)
        new_obs = np.empty_like(obs)
        for k, rb in enumerate(robots):
            v, w = action_to_command(act[k], rb.vmax, spec.w_scale, w_limit)
            crashed, reached, prog = rb.step(v, w)
            r = t_cfg.reward_progress * prog
            if crashed:
                r += t_cfg.reward_collision
            if reached:
                r += t_cfg.reward_goal
            rb.ret += r
            rb.prev_a = act[k]
            o2 = stacks[k].push(frame(spec, rb.scan, rb.goal_robot(), rb.prev_a))
            terminated = crashed or reached
            ended = terminated or rb.truncated
            nsteps[k].push(obs[k], act[k].astype(np.float32), r, o2, terminated, ended, buf)
            if ended:
                episodes.append({"status": "collision" if crashed else ("success" if reached else "timeout"),
                                 "ret": rb.ret, "len": rb.steps, "from_start": rb.from_start,
                                 "world": rb.world.name, "vmax": rb.vmax})
                o2 = first_obs(k)
            new_obs[k] = o2
        obs = new_obs
        step += len(robots)
        if step >= t_cfg.learning_starts and buf.n >= t_cfg.batch_size:
            for _ in range(max(1, len(robots) // t_cfg.update_every)):
                o, a, r, o2, disc = (torch.from_numpy(x) for x in buf.sample(rng, t_cfg.batch_size))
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
            last = episodes[-50:]
            fs = [e for e in episodes[-200:] if e["from_start"]][-50:]

            def rate(es, s):
                return sum(e["status"] == s for e in es) / len(es) if es else float("nan")

            row = {"step": step, "wall_s": round(time.perf_counter() - t0, 1), "episodes": len(episodes),
                   "updates": n_updates,
                   "return_mean": float(np.mean([e["ret"] for e in last])) if last else float("nan"),
                   "success": rate(last, "success"), "collision": rate(last, "collision"),
                   "timeout": rate(last, "timeout"), "success_from_start": rate(fs, "success"),
                   "critic_loss": c_loss, "actor_loss": a_loss, "q_mean": q_mean}
            rows.append(row)
            progress.log(step, progress_status(row))
            if out_dir is not None and cfg.save_every and step < t_cfg.total_steps and \
                    step // cfg.save_every != (step - len(robots)) // cfg.save_every:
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
    return {"actor": {k: v.detach().clone() for k, v in actor.state_dict().items()}, "rows": list(rows),
            "episodes": list(episodes), "net": net, "wall_s": time.perf_counter() - t0, "updates": n_updates,
            "steps": rows[-1]["step"] if rows else 0}


def _cfg_dict(cfg: TrainConfig) -> dict:
    return json.loads(json.dumps(asdict(cfg)))


def save_outputs(cfg: TrainConfig, summary: dict, out: Path, name: str) -> None:
    import torch

    out.mkdir(parents=True, exist_ok=True)
    meta = {"config": _cfg_dict(cfg), "wall_s": round(summary["wall_s"], 1), "updates": summary["updates"],
            "episodes": len(summary["episodes"]), "steps": summary["steps"], "python": platform.python_version(),
            "torch": torch.__version__, "numpy": np.__version__, "trained_on": cfg.worlds.world_set,
            "command": "python -m planners.e2e.train " + " ".join(sys.argv[1:])}
    blob = {"format": WEIGHTS_FORMAT, "actor": summary["actor"], "net": summary["net"].to_dict(),
            "obs": cfg.obs.to_dict(), "control_rate": CONTROL_RATE,
            "speeds": [float(s) for s in cfg.worlds.speeds], "meta": json.dumps(meta)}
    save_weights_blob(out / f"{name}.pt", blob)
    rows = summary["rows"]
    if rows:
        with open(out / f"{name}_train.csv", "w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=list(rows[0]))
            wr.writeheader()
            wr.writerows(rows)
        plot_curve(rows, out / f"{name}_train.png", f"{name}: TD3 on worlds/{cfg.worlds.world_set}")


def plot_curve(rows: list[dict], png: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = [r["step"] for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    ax[0].plot(s, [r["return_mean"] for r in rows])
    ax[0].set_xlabel("transitions")
    ax[0].set_ylabel("episode return (last 50)")
    for key in ("success", "collision", "timeout", "success_from_start"):
        ax[1].plot(s, [r[key] for r in rows], label=key)
    ax[1].set_xlabel("transitions")
    ax[1].set_ylabel("rate (last 50 episodes)")
    ax[1].set_ylim(-0.02, 1.02)
    ax[1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png, dpi=80)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m planners.e2e.train", description=__doc__.splitlines()[0])
    d = TD3Config()
    p.add_argument("--steps", type=int, default=d.total_steps, help="environment transitions")
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--n-envs", type=int, default=d.n_envs, help="robots stepped together")
    p.add_argument("--world-set", default="train", help="training world set (never a test set: barn_real, barn300)")
    p.add_argument("--out", default=str(DEFAULT_OUT), help="folder for e2e.pt, e2e_train.csv, e2e_train.png")
    p.add_argument("--profile", default="ideal",
                    help="simulator profile of the training robots (ideal, gazebo; its LiDAR is used)")
    p.add_argument("--force", action="store_true", help="replace e2e.pt if --out holds one (default: refused)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    a = p.parse_args(argv)
    if a.profile not in PROFILES:
        p.error(f"unknown --profile {a.profile!r}; valid profiles: {', '.join(PROFILES)}")
    if a.seed < 0:
        p.error("--seed must be >= 0")
    if (Path(a.out) / "e2e.pt").exists() and not a.force:
        p.error(f"{Path(a.out) / 'e2e.pt'} exists; pass --force to replace it or choose another --out")
    cfg = TrainConfig(td3=TD3Config(total_steps=a.steps, n_envs=a.n_envs),
                      worlds=WorldsConfig(world_set=a.world_set, profile=a.profile), seed=a.seed,
                      lidar=profile_lidar(a.profile))
    train(cfg, Path(a.out), log=(lambda s: None) if a.quiet else None)
    print(f"wrote {Path(a.out) / 'e2e.pt'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
