"""The DRL-NSUO rewards: r_all = r_nav + r_env + r_speed (MISSION.md, "DRL-NSUO made precise").

- r_nav  = r_reach at the goal, r_crash on collision, else nav_gain * (d_t - d_{t+1})
  (d = distance to the goal; the paper names the gain c1, here ``nav_gain`` so it is
  not confused with the change rate's c1).
- r_env  = c (k1 / v_c - k2)          if v_c > 1
           c (k1 / (k1 - v_c) - k2)   if v_c <= 1
  with v_c = barn_eval.episode.change_rate.change_rate(previous scan, scan) and c the
  curriculum's learning factor. Its maximum is c (k1 / (k1 - 1) - k2) at v_c = 1
  (0.1 c with the defaults) and it falls towards -c k2 on both sides.
- r_speed = speed_gain * v while c equals the curriculum's first value (1.5), else 0.

IPAPRec, the distance-based baseline, uses r_nav alone (``use_env = use_speed = False``).

Why r_nav is Long et al.'s (15, -15, 2.5) times 4 here. r_env pays +0.1 c per
step for standing still (v_c = 1) and, measured in worlds/train, about
-0.0 to -0.3 c per step for driving at 0.5-1.0 m/s (turning on the spot at
1.5 rad/s: about -0.5 c). With the unscaled values a step of progress earns
2.5 * 0.1 m = 0.25, so from c = 2 on waiting out the clock pays more than
driving (0.1 c/(1 - gamma) = 25 at c = 2.5): our first full run with them
completed the curriculum (c = 2.5 reached at 31k steps, 0.92 success there)
but then slowed down, and its network timed out in 20-24 % of barn300 worlds
0-99 (SR 69 % / 75 % at 0.5 / 1.0 m/s). Scaling r_nav by 4 (the same as
scaling c by 1/4, which the paper does fix) keeps driving worth more than
waiting at every stage while r_env still dominates the spiky steps (v_c = 3 at
a corner costs 1.2 c). The original values stay one --set away
(reward.r_reach=15 reward.r_crash=-15 reward.nav_gain=2.5).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from barn_eval.episode.change_rate import change_rate


@dataclass(frozen=True)
class RewardConfig:
    """Every constant of the reward, named."""

    # r_nav's three constants (the paper gives no values): Long et al. 2018's 15 / -15 / 2.5 scaled
    # by NAV_SCALE = 4, see the module docstring for why.
    r_reach: float = 15.0 * 4  # reward on reaching the goal
    r_crash: float = -15.0 * 4  # reward on a collision
    nav_gain: float = 2.5 * 4  # the paper's c1 of r_nav: reward per metre of progress towards the goal
    use_env: bool = True  # add r_env (False for IPAPRec)
    cr_c1: float = 1.0  # change rate baseline offset c1
    cr_c2: float = 10.0  # change rate scaling factor c2
    cr_n1: int = 0  # first beam index of the change-rate sum
    cr_n2: int = -1  # last beam index (inclusive) of the sum; -1 = the last beam
    k1: float = 2.0  # r_env constant k1 (must be > 1 so k1 - v_c > 0 for v_c <= 1)
    k2: float = 1.9  # r_env constant k2
    use_speed: bool = True  # add r_speed during the first curriculum stage (False for IPAPRec)
    speed_gain: float = 0.5  # the paper's beta of r_speed, per m/s of measured linear velocity

    def __post_init__(self):
        if not self.k1 > 1.0:
            raise ValueError(f"RewardConfig.k1 must be > 1 (r_env divides by k1 - v_c), got {self.k1}")
        if self.cr_n1 < 0 or (self.cr_n2 != -1 and self.cr_n2 < self.cr_n1):
            raise ValueError(
                f"RewardConfig beam range [{self.cr_n1}, {self.cr_n2}] is empty or negative"
            )
        if self.cr_c2 <= 0:
            raise ValueError(f"RewardConfig.cr_c2 must be > 0, got {self.cr_c2}")

    def to_dict(self) -> dict:
        return asdict(self)


def r_nav(cfg: RewardConfig, d_prev: float, d_next: float, reached: bool, crashed: bool) -> float:
    """Navigation reward of one step (a crash wins over reaching in the same step)."""
    if crashed:
        return cfg.r_crash
    if reached:
        return cfg.r_reach
    return cfg.nav_gain * (d_prev - d_next)


def r_env_of_rate(v_c: float, c: float, k1: float, k2: float) -> float:
    """The paper's symmetric first-order r_env of a change rate v_c."""
    if not math.isfinite(v_c):
        raise ValueError(f"change rate is not finite: {v_c}")
    if v_c > 1.0:
        return c * (k1 / v_c - k2)
    return c * (k1 / (k1 - v_c) - k2)


def env_change_rate(cfg: RewardConfig, prev_ranges: np.ndarray, ranges: np.ndarray,
                    range_max: float) -> float:
    """v_c between two consecutive scans (one home: barn_eval.episode.change_rate)."""
    return change_rate(
        prev_ranges, ranges, c1=cfg.cr_c1, c2=cfg.cr_c2, n1=cfg.cr_n1,
        n2=None if cfg.cr_n2 == -1 else cfg.cr_n2, range_max=range_max,
    )


def r_speed(cfg: RewardConfig, v: float, c: float, first_c: float) -> float:
    """speed_gain * v while the curriculum is at its first stage, else 0."""
    if not cfg.use_speed or not math.isclose(c, first_c, abs_tol=1e-9):
        return 0.0
    return cfg.speed_gain * v


@dataclass(frozen=True)
class StepReward:
    total: float
    nav: float
    env: float
    speed: float
    v_c: float


def step_reward(cfg: RewardConfig, *, d_prev: float, d_next: float, reached: bool, crashed: bool,
                prev_ranges: np.ndarray, ranges: np.ndarray, range_max: float, v: float,
                c: float, first_c: float) -> StepReward:
    """r_all = r_nav + r_env + r_speed for one control step."""
    nav = r_nav(cfg, d_prev, d_next, reached, crashed)
    v_c = env_change_rate(cfg, prev_ranges, ranges, range_max) if cfg.use_env else float("nan")
    env = r_env_of_rate(v_c, c, cfg.k1, cfg.k2) if cfg.use_env else 0.0
    speed = r_speed(cfg, v, c, first_c)
    return StepReward(nav + env + speed, nav, env, speed, v_c)


class CurriculumReward:
    """The training env's reward hook (barn_eval.training.vec_env.VecTrainEnv): :func:`step_reward` at the
    curriculum's ``c`` (and ``first_c``, set by the trainer: set_c in train_env.py); the episode's
    ``extra`` sums ``v_c_sum`` / ``v_c_n`` (the change rate, where finite)."""

    def __init__(self, cfg: RewardConfig, c: float = 1.5, first_c: float = 1.5):
        self.cfg, self.c, self.first_c = cfg, c, first_c

    def reset(self, rb) -> None:
        rb.stats.extra.update(v_c_sum=0.0, v_c_n=0)

    def __call__(self, rb, tr) -> float:
        rw = step_reward(self.cfg, d_prev=tr.d_prev, d_next=rb.dist, reached=tr.reached, crashed=tr.crashed,
                         prev_ranges=tr.prev_scan, ranges=rb.scan, range_max=rb.lidar.range_max,
                         v=float(rb.sim.velocity[0]), c=self.c, first_c=self.first_c)
        if math.isfinite(rw.v_c):
            rb.stats.extra["v_c_sum"] += rw.v_c
            rb.stats.extra["v_c_n"] += 1
        return rw.total
