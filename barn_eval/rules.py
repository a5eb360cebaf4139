"""Rule sets: where an episode starts, where it ends, when its clock runs. One named value each.

The harness rules of the BARN challenge changed over its history (../shared/gazebo_dwa_calibration,
"Corrections"); a run names the rule set it ran under (run.json, the table header), as it names its
simulator profile:

- ``paper``: the DRL-NSUO paper's protocol as barn-eval has always run it: each world's own start and
  goal (a BARN world's: (-2.25, 3, pi/2) and (-2.25, 13)), success within 1 m, 100 s, the clock from t = 0.
- ``challenge``: today's challenge run.py: the same start, goal and radius, the clock from 0.1 m of
  motion.
- ``challenge2022``: run.py of March 2022 (commit 9eb0fa1), the rules the Gazebo DWA log was written
  under: start (-2, 3, yaw 1.57), goal (-2, 13), success within 0.5 m, the clock from 0.1 m of
  motion, 100 s. The reference path (and so OT) starts from that start.
- ``dynabarn``: run.py's rules for the DynaBARN worlds (challenge indexes 300-359): start (11, 0, yaw 3.14),
  goal (-9, 0), success within 1 m, 100 s, the clock from 0.1 m of motion; collision on any contact with a
  mover or a wall (the simulator's rule for every world). An imported DynaBARN world already has this start
  and goal and the straight 20 m reference path, so ``apply`` returns it unchanged.

Every number comes from :mod:`barn_eval.protocol`; this module only names their combinations. A plugin adds
a rule set with :func:`register_rules` (a protocol names it: :mod:`barn_eval.bench.protocols`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from barn_eval import protocol as P
from barn_eval.names import unknown_name

WORLD_MARGIN_M = 5.0  # m beyond the outermost obstacle that still counts as inside a world


class RulesError(ValueError):
    """A rule set that does not exist or cannot apply to a world; the message names the field."""


@dataclass(frozen=True)
class RuleSet:
    name: str
    start: tuple[float, float, float] | None  # x, y, yaw of the robot at t = 0; None: the world's own
    goal: tuple[float, float] | None  # None: the world's own
    success_radius: float  # m, success = robot centre within this of the goal
    timeout_s: float  # s on the episode clock
    clock: P.ClockStart  # when the episode clock starts

    def __post_init__(self):
        o = f"rule set {self.name!r}"
        if (self.start is None) != (self.goal is None):
            raise RulesError(f"{o}: give both start and goal, or neither (the world's own)")
        if self.start is not None and (len(self.start) != 3 or not all(math.isfinite(float(v)) for v in self.start)):
            raise RulesError(f"{o}: start must be three finite numbers (x, y, yaw), got {self.start!r}")
        if self.goal is not None and (len(self.goal) != 2 or not all(math.isfinite(float(v)) for v in self.goal)):
            raise RulesError(f"{o}: goal must be two finite numbers (x, y), got {self.goal!r}")
        if not (math.isfinite(self.success_radius) and self.success_radius > 0):
            raise RulesError(f"{o}: success_radius must be > 0 m, got {self.success_radius!r}")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise RulesError(f"{o}: timeout_s must be > 0 s, got {self.timeout_s!r}")
        object.__setattr__(self, "clock", P.ClockStart(self.clock))

    def apply(self, world):
        """``world`` with this rule set's start and goal, and its reference path rebuilt from them (the
        challenge's mapping of the path cells, this start prepended and this goal appended). The world
        itself is returned when nothing changes (always for a rule set that keeps the world's own start
        and goal). RulesError when the start lies in an obstacle or outside the world."""
        if self.start is None:
            return world
        start = np.array(self.start, dtype=np.float64)
        goal = np.array(self.goal, dtype=np.float64)
        if np.array_equal(world.start, start) and np.array_equal(world.goal, goal):
            return world
        check_start(self, world)
        if len(world.path_cells):
            path = P.reference_path_world(world.path_cells, start=self.start[:2], goal=self.goal)
        elif len(world.path) >= 2:
            path = np.vstack([start[None, :2], np.asarray(world.path)[1:-1], goal[None, :]])
        else:
            path = np.vstack([start[None, :2], goal[None, :]])
        return dataclasses.replace(world, start=start, goal=goal, path=path, path_length=P.path_length(path))


def check_start(rules: RuleSet, world) -> None:
    """RulesError naming the field when the start is inside an obstacle or outside the world's extent."""
    x, y = float(rules.start[0]), float(rules.start[1])
    c = np.asarray(world.cylinders)
    if len(c):
        d = np.hypot(c[:, 0] - x, c[:, 1] - y) - c[:, 2]
        if np.any(d <= 0):
            k = int(np.argmin(d))
            raise RulesError(f"rule set {rules.name!r}: start ({x:g}, {y:g}) lies inside obstacle {k} of "
                             f"{world.name} (cylinder at {c[k, 0]:.3f}, {c[k, 1]:.3f}); choose another start")
    b = np.asarray(world.boxes)
    for k in range(len(b)):
        cx, cy, length, width, yaw = b[k]
        u = math.cos(yaw) * (x - cx) + math.sin(yaw) * (y - cy)
        v = -math.sin(yaw) * (x - cx) + math.cos(yaw) * (y - cy)
        if abs(u) <= length / 2 and abs(v) <= width / 2:
            raise RulesError(f"rule set {rules.name!r}: start ({x:g}, {y:g}) lies inside box {k} of {world.name}; "
                             f"choose another start")
    bounds = _obstacle_bounds(world)
    if bounds is not None:
        xmin, ymin, xmax, ymax = bounds
        m = WORLD_MARGIN_M
        if not (xmin - m <= x <= xmax + m and ymin - m <= y <= ymax + m):
            raise RulesError(f"rule set {rules.name!r}: start ({x:g}, {y:g}) lies outside world {world.name} "
                             f"(its obstacles span x {xmin:.1f}..{xmax:.1f}, y {ymin:.1f}..{ymax:.1f})")


def _obstacle_bounds(world):
    pts = []
    c = np.asarray(world.cylinders)
    if len(c):
        pts += [c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3]]
    b = np.asarray(world.boxes)
    if len(b):
        r = 0.5 * np.hypot(b[:, 2], b[:, 3])[:, None]
        pts += [b[:, :2] - r, b[:, :2] + r]
    if not pts:
        return None
    a = np.vstack(pts)
    lo, hi = a.min(0), a.max(0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


# paper and challenge keep each world's own start and goal: a BARN world's are protocol.START_POSE and
# GOAL_XY (today's run.py), a scenario's are its own
RULES: dict[str, RuleSet] = {
    "paper": RuleSet("paper", None, None, P.SUCCESS_RADIUS, P.TIMEOUT_S, P.ClockStart.ZERO),
    "challenge": RuleSet("challenge", None, None, P.SUCCESS_RADIUS, P.TIMEOUT_S, P.ClockStart.MOVED),
    "challenge2022": RuleSet("challenge2022", P.START_POSE_2022, P.GOAL_XY_2022, P.SUCCESS_RADIUS_2022,
                             P.TIMEOUT_S, P.ClockStart.MOVED),
    "dynabarn": RuleSet("dynabarn", P.DYNABARN_START_POSE, P.DYNABARN_GOAL_XY, P.DYNABARN_SUCCESS_RADIUS,
                        P.DYNABARN_TIMEOUT_S, P.ClockStart.MOVED),
}
DEFAULT_RULES = "paper"
_BUILTIN = frozenset(RULES)


def builtin_rules() -> frozenset[str]:
    return _BUILTIN


def register_rules(rules: RuleSet, *, overwrite: bool = False) -> RuleSet:
    """Add rule set ``rules`` under its name (a plugin may, at run time); RulesError if the name is taken
    (unless ``overwrite``; a built-in one is never replaced)."""
    if not isinstance(rules, RuleSet):
        raise RulesError(f"register_rules takes a RuleSet, got {type(rules).__name__}")
    if rules.name in _BUILTIN or (rules.name in RULES and not overwrite):
        raise RulesError(f"rule set {rules.name!r} is already registered; choose another name")
    RULES[rules.name] = rules
    return rules


def unregister_rules(name: str) -> None:
    """Remove a rule set registered at run time (a built-in one stays)."""
    if name not in _BUILTIN:
        RULES.pop(name, None)


def rule_set(name: str) -> RuleSet:
    """The rule set ``name``; RulesError listing the valid names (and the closest) otherwise."""
    try:
        return RULES[name]
    except (KeyError, TypeError):
        raise RulesError(unknown_name("rule set", name, RULES, "rule sets")) from None


__all__ = ["DEFAULT_RULES", "RULES", "RuleSet", "RulesError", "builtin_rules", "check_start", "register_rules",
           "rule_set", "unregister_rules"]
