"""move_base's state machine (move_base.cpp, navigation 1.16.7), shared by DWA, Fast-DWA and E-Band."""

from __future__ import annotations

import math

import numpy as np

from barn_eval.agents.api import Observation
from barn_eval.nav.movebase import MoveBase, MoveBaseConfig
from barn_eval.protocol import JACKAL_CMD_TIMEOUT_S

PLANNING, CONTROLLING, CLEARING = "planning", "controlling", "clearing"
PLANNING_R, CONTROLLING_R = "planning", "controlling"  # recovery triggers (oscillation_timeout 0: no third)
# The default recovery behaviours in order: conservative_reset and aggressive_reset clear a layer named
# "obstacles" (clear_costmap_recovery's layer_names default); the challenge's obstacle layer is named
# "obstacles_layer", so both are no-ops here, and are kept as such.
RECOVERIES = ("conservative_reset", "rotate_recovery", "aggressive_reset", "rotate_recovery")


class RotateRecovery:
    """rotate_recovery's runBehavior, one loop iteration per control step: turn counter-clockwise until
    past 180 deg and back within yaw tolerance of the start angle, at sqrt(2 acc dist_left) clipped to
    [min, max]; before each command the rest of the turn is checked on the local costmap with the padded
    footprint, lethal cells only (any negative footprint cost ends the behaviour)."""

    def __init__(self, cfg: MoveBaseConfig, yaw: float):
        self.cfg = cfg
        self.start = float(yaw)
        self.got_180 = False

    def step(self, mb: MoveBase, pose: np.ndarray) -> float | None:
        """The commanded yaw rate, or None when the behaviour has ended (done or blocked)."""
        from barn_eval.nav.footprint import footprint_cost

        cfg = self.cfg
        cur = float(pose[2])
        if self.got_180 and abs(math.remainder(self.start - cur, 2 * math.pi)) <= cfg.recovery_yaw_tolerance:
            return None
        if not self.got_180:
            to_180 = abs(math.remainder(self.start + math.pi - cur, 2 * math.pi))
            dist_left = math.pi + to_180
            if to_180 < cfg.recovery_yaw_tolerance:
                self.got_180 = True
        else:
            dist_left = abs(math.remainder(self.start - cur, 2 * math.pi))
        lc = mb.local
        ox, oy = lc.origin
        sim = 0.0
        while sim < dist_left:
            if footprint_cost(lc.cost, ox, oy, lc.resolution, mb.corners, float(pose[0]), float(pose[1]),
                              cur + sim) < 0:
                return None  # "can't rotate in place because there is a potential collision"
            sim += cfg.recovery_sim_granularity
        vel = math.sqrt(2.0 * cfg.recovery_acc_lim_theta * dist_left)
        return min(max(vel, cfg.recovery_min_vel_theta), cfg.recovery_max_vel_theta)


class MoveBaseFSM:
    """move_base's planning / controlling / clearing cycle around a local planner.

    Each control step runs, in this order, what move_base's threads do within one controller period:
    the costmap updates, the planner thread (navfn at ``planner_rate`` while it is asked to run, at once
    when woken), then executeCycle:

    - PLANNING: ask the planner to run; nothing is published (the last command holds until the base's
      0.25 s command timeout; after a failure it was zero);
    - CONTROLLING: the local planner's command; when it finds none, zero velocity and back to
      PLANNING, or to CLEARING once ``controller_patience`` has passed since its last valid command;
    - CLEARING: the next recovery behaviour (RECOVERIES), then PLANNING; when none is left, the goal is
      aborted and the robot stands still for the rest of the episode.

    navfn failing while PLANNING for ``planner_patience`` also leads to CLEARING (and stops the planner).
    A successful plan sets CONTROLLING whenever the planner is running, as planThread does; with the
    planner at the control rate that happens before the next executeCycle, so a controller failure
    with a working navfn retries control rather than running recoveries (the two threads' order).
    """

    def __init__(self, cfg: MoveBaseConfig, mb: MoveBase):
        self.cfg = cfg
        self.mb = mb
        self.state = PLANNING
        self.run_planner = True
        self.woken = True
        self.new_plan = False
        self.next_plan_t = -math.inf
        self.last_valid_plan = self.last_valid_control = None  # set at the first step (the goal's arrival)
        self.recovery_index = 0
        self.trigger: str | None = None
        self.behaviour: RotateRecovery | None = None
        self.aborted = False
        self.recoveries = 0
        self.controller_failures = 0
        self.reversal_m = 0.0
        self.last_cmd = (0.0, 0.0)
        self._prev_xy: np.ndarray | None = None
        self._t = self._t_pub = 0.0  # this step's time, and when a command was last published
        self.events: list[tuple[float, str]] = []  # (t, what): each recovery behaviour started, the abort

    def _plan_step(self, t: float, pose: np.ndarray) -> None:
        if not self.run_planner or not (self.woken or t + 1e-9 >= self.next_plan_t):
            return
        self.woken = False
        rate = self.cfg.planner_rate
        self.next_plan_t = t + (1.0 / rate if rate > 0 else math.inf)
        if self.mb.replan(pose):
            self.last_valid_plan = t
            self.new_plan = True
            if self.run_planner:
                self.state = CONTROLLING
            if rate <= 0:
                self.run_planner = False
        elif self.state == PLANNING and t > self.last_valid_plan + self.cfg.planner_patience:
            self.state = CLEARING
            self.run_planner = False
            self.trigger = PLANNING_R
            self.last_cmd = (0.0, 0.0)

    def step(self, obs: Observation, controller) -> tuple[float, float]:
        """One control step: ``controller(obs, new_plan)`` is the local planner's computeVelocityCommands,
        returning (v, w) or None when it finds no valid command."""
        t = float(obs.time)
        self._t = t
        pose = np.asarray(obs.pose, dtype=np.float64)
        if self._prev_xy is not None and self.last_cmd[0] < 0:
            self.reversal_m += float(np.hypot(*(pose[:2] - self._prev_xy)))
        self._prev_xy = pose[:2].copy()
        if self.last_valid_plan is None:
            self.last_valid_plan = self.last_valid_control = t
        self.mb.update_maps(obs)
        if self.aborted:
            return self._out((0.0, 0.0))
        self._plan_step(t, pose)
        fresh = self.new_plan
        if self.new_plan:
            self.new_plan = False
            if self.trigger == PLANNING_R:
                self.recovery_index = 0
        if self.state == PLANNING:
            self.run_planner = True
            self.woken = True
            return self._held(t)
        if self.state == CONTROLLING:
            self.behaviour = None
            cmd = controller(obs, fresh)
            if cmd is not None:
                self.last_valid_control = t
                if self.trigger == CONTROLLING_R:
                    self.recovery_index = 0
                return self._out(cmd)
            self.controller_failures += 1
            if t > self.last_valid_control + self.cfg.controller_patience:
                self.state = CLEARING
                self.trigger = CONTROLLING_R
            else:
                self.last_valid_plan = t
                self.state = PLANNING
                self.run_planner = True
                self.woken = True
            return self._out((0.0, 0.0))
        return self._clearing(t, pose)

    def abort(self, t: float, why: str) -> None:
        """The goal is aborted from inside executeCycle (e.g. the local planner's setPlan failed): the
        planner stops and the robot stands still for the rest of the episode."""
        self.aborted = True
        self.run_planner = False
        self.events.append((t, f"abort: {why}"))

    def _clearing(self, t: float, pose: np.ndarray) -> tuple[float, float]:
        if self.behaviour is None:
            if not (self.cfg.recovery_behavior_enabled and self.recovery_index < len(RECOVERIES)):
                self.aborted = True
                self.run_planner = False
                self.events.append((t, "abort"))
                return self._out((0.0, 0.0))
            self.recoveries += 1
            self.events.append((t, RECOVERIES[self.recovery_index]))
            if RECOVERIES[self.recovery_index] == "rotate_recovery":
                self.behaviour = RotateRecovery(self.cfg, float(pose[2]))
            else:  # a clear-costmap reset of a layer this configuration does not have: nothing to do
                return self._recovery_done(t)
        w = self.behaviour.step(self.mb, pose)
        if w is None:
            return self._recovery_done(t)
        return self._out((0.0, w))

    def _recovery_done(self, t: float) -> tuple[float, float]:
        self.behaviour = None
        self.last_valid_plan = t
        self.state = PLANNING
        self.recovery_index += 1
        return self._held(t)  # runBehavior returned: nothing new is published this cycle

    def _out(self, cmd) -> tuple[float, float]:
        self.last_cmd = (float(cmd[0]), float(cmd[1]))
        self._t_pub = self._t
        return self.last_cmd

    def _held(self, t: float) -> tuple[float, float]:
        """Nothing published this cycle: the base keeps the last command until its cmd_vel_timeout."""
        if t - self._t_pub < JACKAL_CMD_TIMEOUT_S - 1e-9:
            return self.last_cmd
        return (0.0, 0.0)

    def info(self) -> dict:
        """The episode's move_base columns (barn_eval.bench.files.NAV_COLUMNS)."""
        return {"recoveries": int(self.recoveries), "reversal_m": float(self.reversal_m),
                "wiped_cells": int(self.mb.wiped_cells), "aborted": int(self.aborted)}
