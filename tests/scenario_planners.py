"""Scripted test planners for the scenario tests (importable by the benchmark's workers)."""

from __future__ import annotations

import math

from barn_eval.agents.api import Planner

CORNER_ROUTE = ((0.0, 6.6), (0.4, 7.0), (6.0, 7.0))  # the corner's reference path after the start


class RouteFollower(Planner):
    """Blind: follows CORNER_ROUTE at the full speed cap (slowing only to turn), sees nothing."""

    name = "test_route"
    stop_y = math.inf  # m: stop dead (v = w = 0) for good once the robot centre reaches this y
    learned = False
    uses_global_path = False

    def reset(self, ctx):
        super().reset(ctx)
        self.k = 0
        self.stopped = False

    def act(self, obs):
        x, y, yaw = obs.pose
        if self.stopped or y >= self.stop_y:
            self.stopped = True
            return (0.0, 0.0)
        if self.k < len(CORNER_ROUTE) - 1 and math.dist((x, y), CORNER_ROUTE[self.k]) < 0.35:
            self.k += 1
        tx, ty = CORNER_ROUTE[self.k]
        b = (math.atan2(ty - y, tx - x) - yaw + math.pi) % (2 * math.pi) - math.pi
        return (self.ctx.max_speed * max(0.0, math.cos(b)) ** 2, 4.0 * b)


class CornerStopper(RouteFollower):
    """Drives up the corridor and stops dead before the junction (y = 4.5), for good."""

    name = "test_stopper"
    stop_y = 4.5


class StandStill(RouteFollower):
    name = "test_still"

    def act(self, obs):
        return (0.0, 0.0)


class GoalSeeker(RouteFollower):
    """Blind: turns to the goal and drives at the speed cap (the DynaBARN tests: straight at the movers)."""

    name = "test_goal"

    def act(self, obs):
        x, y, yaw = obs.pose
        gx, gy = obs.goal
        b = (math.atan2(gy - y, gx - x) - yaw + math.pi) % (2 * math.pi) - math.pi
        return (self.ctx.max_speed * max(0.0, math.cos(b)) ** 2, 4.0 * b)


PLANNERS = {"test_route": RouteFollower, "test_stopper": CornerStopper, "test_still": StandStill,
            "test_goal": GoalSeeker}


def register() -> None:
    from barn_eval import registry

    for name, cls in PLANNERS.items():
        registry.register(name, f"scenario_planners:{cls.__name__}", overwrite=True)


def unregister() -> None:
    from barn_eval import registry

    for name in PLANNERS:
        registry.unregister(name)
