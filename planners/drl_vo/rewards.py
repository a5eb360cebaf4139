"""The DRL-VO reward terms, made per control step at the trained rate.

DRL-VO's terms (per 20 Hz step): goal +20 (within 0.3 m; here the protocol's
SUCCESS_RADIUS), -20 at the step limit; 3.2 x (goal distance 10 steps = 0.5 s
ago - now); collision -20 (here: actual contact, which ends the episode) and
-0.2 (0.9 - min range) when the nearest range is below 0.9 m; -0.1 |w| when
|w| > 1 rad/s; the velocity-obstacle heading term 0.6 (pi/6 - |d_theta|).

At a control rate f the per-step (non-terminal) terms are multiplied by
20 / f so that their value per second matches DRL-VO's, and the progress window
is round(0.5 f) steps (at least 1). ``scale`` multiplies the whole reward for
the learner (value targets of order 1); it does not change the optimum.

Deviation (default): the heading term is clipped at 0 (``heading_penalty_only``),
so it only penalises facing away from the free heading: with DRL-VO's positive
form PPO learned, after ~110k transitions, to stand still facing the sub-goal
and collect it until the step limit (training success 0.76 -> 0.12, timeouts
0 -> 0.62).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class RewardConfig:
    goal: float = 20.0  # at the goal
    timeout: float = -20.0  # at the step limit
    collision: float = -20.0  # on contact
    progress: float = 3.2  # x (distance one window ago - now), m
    progress_window_s: float = 0.5  # s, the window of the progress term
    near: float = -0.2  # x (near_range - min range) below near_range
    near_range: float = 0.9  # m
    spin: float = -0.1  # x |w| when |w| > spin_threshold
    spin_threshold: float = 1.0  # rad/s
    heading: float = 0.6  # x (pi/6 - |d_theta|)
    heading_penalty_only: bool = True  # clip the heading term at 0: no reward for merely facing the sub-goal
    # (DRL-VO's positive form, False, was reward-hacked here: after ~110k steps the agent stood still facing
    # the sub-goal until the step limit; see weights/run2_150k_heading_reward_train.png)
    reference_rate: float = 20.0  # Hz, DRL-VO's step rate the per-step weights refer to
    scale: float = 0.1  # multiplies the total

    def window(self, rate: float) -> int:
        return max(1, int(round(self.progress_window_s * rate)))

    def to_dict(self) -> dict:
        return asdict(self)


def step_reward(cfg: RewardConfig, rate: float, *, reached: bool, crashed: bool, truncated: bool,
                dist_then: float, dist_now: float, min_range: float, w: float, d_theta: float) -> float:
    """The scaled reward of one control step."""
    k = cfg.reference_rate / rate
    r = k * cfg.progress * (dist_then - dist_now)
    if min_range < cfg.near_range:
        r += k * cfg.near * (cfg.near_range - min_range)
    if abs(w) > cfg.spin_threshold:
        r += k * cfg.spin * abs(w)
    h = k * cfg.heading * (math.pi / 6 - abs(d_theta))
    r += min(h, 0.0) if cfg.heading_penalty_only else h
    if reached:
        r += cfg.goal
    elif crashed:
        r += cfg.collision
    elif truncated:
        r += cfg.timeout
    return cfg.scale * r


class WindowReward:
    """The training env's reward hook (barn_eval.training.vec_env.VecTrainEnv): :func:`step_reward` with
    the progress over the last ``window`` steps (the distance then: the episode's first before that) and
    the robot observer's latest Perception step (obs.PerceptionObserver.cur: d_theta, min_range)."""

    def __init__(self, cfg: RewardConfig, rate: float):
        self.cfg, self.rate = cfg, rate
        self.window = cfg.window(rate)

    def reset(self, rb) -> None:
        self.dists = deque([rb.dist] * (self.window + 1), maxlen=self.window + 1)

    def __call__(self, rb, tr) -> float:
        self.dists.append(rb.dist)
        cur = rb.observer.cur
        return step_reward(self.cfg, self.rate, reached=tr.reached, crashed=tr.crashed, truncated=tr.truncated,
                           dist_then=self.dists[0], dist_now=self.dists[-1], min_range=cur.min_range,
                           w=float(rb.sim.velocity[1]), d_theta=cur.d_theta)
