"""The configs of a DRL-NSUO / IPAPRec training: the learner (SACConfig) and the run (TrainConfig).

Every part is a typed frozen dataclass, stored in the weights file (``train_config``) and built strictly
from ``barn-eval train --set SECTION.KEY=VALUE`` (barn_eval.training.trainers.apply_sets).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

from .curriculum import CurriculumConfig
from .obs import ObsSpec
from .rewards import RewardConfig
from .train_env import EnvConfig

AGENTS = ("drl_nsuo", "ipaprec")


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

