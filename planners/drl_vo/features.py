"""What the DRL-VO-style agent perceives each step, shared by the planner and its trainer.

A :class:`Perception` owns the episode's move_base machinery
(barn_eval.nav.movebase.MoveBase: scan-built local and global costmaps and a navfn
global plan, replanned at ``planner_rate``), the scan history and the
velocity-obstacle heading, and turns one step's raw inputs into the flat
observation of planners.drl_vo.obs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from barn_eval.agents.api import EpisodeContext, Observation
from barn_eval.nav.movebase import MoveBase, MoveBaseConfig

from .obs import (
    DRLVOObsSpec,
    ScanHistory,
    action_to_command,
    assemble,
    best_free_heading,
    pure_pursuit,
    sector_features,
    tracks_in_robot_frame,
    velocity_maps,
)

PLANNER_RATE = 0.5  # Hz, navfn replanning (move_base's planner_frequency; the classical planners use 1 Hz)
BLOCKED_REPLAN_PERIOD = 1.0  # s, at most one extra replan per second when the plan crosses an inscribed cell
PLAN_MARGIN = 2.0  # m, navfn searches the start-goal box grown by this (the whole map if it has no path)


def movebase_config(control_rate: float) -> MoveBaseConfig:
    """The costmaps of the BARN move_base (scan-built, 0.05 m, inflation 0.30 m); navfn at the rates above
    (chosen so that training at 5 Hz spends less time in navfn than in the simulator)."""
    # the maps as they were when the weights were trained (before issue 18): no footprint clearing, the
    # textbook ray tracing; DRL-VO-style is not a move_base planner, only its sub-goal uses navfn
    return MoveBaseConfig(control_rate=control_rate, planner_rate=PLANNER_RATE,
                          blocked_replan_period=BLOCKED_REPLAN_PERIOD, plan_margin=PLAN_MARGIN,
                          footprint_clearing=False, legacy_raytrace=True)


@dataclass
class Step:
    obs: np.ndarray  # flat observation
    subgoal: np.ndarray  # (2,) robot frame, m
    d_theta: float  # rad, |best free heading| (robot heading = 0); pi when nothing is free
    min_range: float  # m, nearest scan return


class Perception:
    def __init__(self, spec: DRLVOObsSpec, ctx: EpisodeContext, control_rate: float):
        self.spec, self.ctx = spec, ctx
        self.mb = MoveBase(movebase_config(control_rate), ctx)
        self.history = ScanHistory(spec)

    def step(self, obs: Observation) -> Step:
        spec = self.spec
        self.mb.update(obs)
        pose = np.asarray(obs.pose, dtype=np.float64)
        lidar = self.history.push(sector_features(spec, obs.ranges))
        subgoal = pure_pursuit(self.mb.plan, pose, spec.lookahead)
        maps = velocity_maps(spec, obs.tracks, pose)
        x = assemble(spec, lidar, subgoal, obs.velocity, self.ctx.max_speed, maps)
        goal_angle = math.atan2(subgoal[1], subgoal[0])
        best = best_free_heading(goal_angle, tracks_in_robot_frame(obs.tracks, pose), self.ctx.max_speed)
        d_theta = math.pi if math.isnan(best) else abs(best)
        r = np.asarray(obs.ranges, dtype=np.float64)
        return Step(x, subgoal, d_theta, float(np.min(r)) if len(r) else math.inf)


# ---------------------------------------------------------------------------
# The training env's hooks (barn_eval.training.vec_env.VecTrainEnv)
# ---------------------------------------------------------------------------
class VOCommand:
    """The action as the training robot's command: :func:`action_to_command`, v clipped to +-vmax."""

    def __init__(self, spec: DRLVOObsSpec):
        self.spec = spec

    def __call__(self, rb, action: np.ndarray) -> tuple[float, float]:
        v, w = action_to_command(action, rb.vmax, self.spec.w_max)
        return float(np.clip(v, -rb.vmax, rb.vmax)), float(w)


class PerceptionObserver:
    """A training robot's observation: the planner's own Perception (features.py: costmaps, navfn plan,
    sub-goal, scan history, velocity maps), a fresh one per episode, fed what the robot believes.
    ``cur``: the latest Perception step (its ``d_theta`` and ``min_range`` feed the reward)."""

    def __init__(self, spec: DRLVOObsSpec, control_rate: float):
        self.spec, self.control_rate = spec, control_rate

    def _observe(self, rb) -> np.ndarray:
        sim = rb.sim
        o = Observation(ranges=rb.scan, angles=sim.lidar.angles, pose=rb.seen_pose.copy(),
                        velocity=rb.seen_vel.copy(), goal=rb.goal, goal_robot=rb.goal_robot(), time=sim.time,
                        tracks=sim.tracks(rb.lidar.range_max))
        self.cur = self.perc.step(o)
        return self.cur.obs

    def reset(self, rb) -> np.ndarray:
        ctx = EpisodeContext(seed=0, max_speed=rb.vmax, robot=rb.robot, lidar=rb.lidar, goal=rb.goal)
        self.perc = Perception(self.spec, ctx, self.control_rate)
        return self._observe(rb)

    def step(self, rb, action: np.ndarray) -> np.ndarray:
        return self._observe(rb)
