"""The closed-corner family (the seed paper's Env2 and its real-world REnv1 to REnv3), made concrete.

Geometry (metres, world frame; the paper gives no dimensions, these are ours): the robot starts at
(0, 0) heading +y in a vertical corridor x in [-1, 1] (walls 0.1 m thick centred on the lines); at
y = 6 it opens into a horizontal corridor y in [6, 8] running from x = -6 to x = 10; the goal
(6, 7) is down the east arm, so the robot turns right round the closed corner at (1, 6), whose wall
hides the east arm until the robot is in the junction. The reference path (for OT) is the
corridors' centre line with the corner cut at 45 degrees: (0, 0), (0, 6.6), (0.4, 7), (6, 7).

Timing, fixed in the scenario (never from a run of the planner under test): the *meeting point* M
is the reference path's point at x = ``MEET_X`` (1.5, just past the closed corner, in the east arm),
reached at T = s_M / max_speed by the nominal robot (the reference path at the run's maximal
speed). An instance's moving obstacle is on its lane at x = MEET_X at T (1 + f), for a sweep of
factors f (a planner slower than nominal meets it at larger f; at f < 0 it has passed before a
nominal robot arrives). At 0.5 m/s, T = 16.5 s and f = -0.15 .. 0.3 is -2.5 .. +5 s; at 1 m/s
-1.2 .. +2.5 s.

Variants (instance ids in this order; see ``CORNER_INSTANCES``):

- ``env2/static``: Env2 with no moving obstacle (the paper's change-rate chart; a control);
- ``env2``: SRob1, 0.6 x 0.4 m at 1.7 m/s (the paper's), driving west along the horizontal corridor
  through the junction, over 3 lanes (y = 6.5, 7.0, 7.5) x 4 timings: 12 instances;
- ``renv1``: a 0.5 x 0.5 m box robot at 0.8 m/s driving straight west through the junction, 4 timings;
- ``renv2``: renv1 (its box robot on the north lane y = 7.4) plus a pedestrian (circle, r = 0.25 m,
  1.0 m/s) walking the other way: west along y = 6.5 from the east arm, round the corner and down the
  robot's corridor (x = -0.5), timed to pass the robot in it; 4 timings;
- ``renv3``: renv1 with a static 0.6 x 0.6 m box at the inner corner (x 1.15..1.75, y 6.1..6.7),
  leaving a 1.25 m passage that the box robot drives through; 4 timings.

Marked region (the environment change rate of the row): the robot centre within 1.5 m of the corner.
"""

from __future__ import annotations

import math

import numpy as np

from barn_eval.scenarios import (
    ScenarioInstance,
    ScenarioSet,
    arc_lengths,
    make_obstacle,
    timed_obstacle,
    wall,
)
from barn_eval.worlds.world import World

WALL = 0.1  # m, wall thickness
CORNER = (1.0, 6.0)  # the closed corner the robot turns round
CORNER_RADIUS = 1.5  # m, the marked region: robot centre within this of CORNER
START = (0.0, 0.0, math.pi / 2)
GOAL = (6.0, 7.0)
REF_PATH = ((0.0, 0.0), (0.0, 6.6), (0.4, 7.0), (6.0, 7.0))
REF_PATH_RENV3 = ((0.0, 0.0), (0.0, 6.8), (0.4, 7.25), (2.2, 7.25), (6.0, 7.0))
MEET_X = 1.5  # m, the meeting point's x in the east arm
SROB1 = {"length": 0.6, "width": 0.4, "speed": 1.7}  # the paper's SRob1
BOX_ROBOT = {"length": 0.5, "width": 0.5, "speed": 0.8}  # REnv1's square robot
PEDESTRIAN = {"radius": 0.25, "speed": 1.0}
RENV3_BOX = (1.45, 6.4, 0.6, 0.6, 0.0)  # the static box at the corner (cx, cy, length, width, yaw)
EAST_X, WEST_X = 9.5, -5.5  # m, the moving robots' furthest start and their last waypoint

ENV2_LANES = (6.5, 7.0, 7.5)
ENV2_FACTORS = (-0.15, 0.0, 0.15, 0.3)
RENV_FACTORS = (-0.1, 0.1, 0.3, 0.5)
RENV1_LANES = (6.85, 7.15, 6.85, 7.15)  # renv1's lane per timing
RENV2_LANE = 7.4  # renv2: the box robot keeps to the north half, the pedestrian to the south (y = 6.5)
RENV3_LANE = 7.3  # renv3: the box robot in the passage beside the static box


def _instances() -> tuple[tuple, ...]:
    out = [("env2/static", None, None)]
    out += [(f"env2/lane{lane:.1f}/f{f:+.2f}", lane, f) for lane in ENV2_LANES for f in ENV2_FACTORS]
    out += [(f"renv1/lane{lane:.2f}/f{f:+.2f}", lane, f) for lane, f in zip(RENV1_LANES, RENV_FACTORS)]
    out += [(f"renv2/lane{RENV2_LANE:.2f}/f{f:+.2f}", RENV2_LANE, f) for f in RENV_FACTORS]
    out += [(f"renv3/lane{RENV3_LANE:.2f}/f{f:+.2f}", RENV3_LANE, f) for f in RENV_FACTORS]
    return tuple(out)


CORNER_INSTANCES = _instances()  # (name, lane y, timing factor f)


def corner_boxes(renv3: bool = False) -> list[tuple]:
    boxes = [
        wall(-1.0, -1.0, 1.0, -1.0, WALL),  # back
        wall(-1.0, -1.0, -1.0, 6.0, WALL),  # vertical corridor, left
        wall(1.0, -1.0, 1.0, 6.0, WALL),  # vertical corridor, right (the closed corner's wall)
        wall(-6.0, 6.0, -1.0, 6.0, WALL),  # horizontal corridor, bottom-left
        wall(1.0, 6.0, 10.0, 6.0, WALL),  # horizontal corridor, bottom-right (hides the east arm)
        wall(-6.0, 8.0, 10.0, 8.0, WALL),  # top
        wall(-6.0, 6.0, -6.0, 8.0, WALL),  # west end
        wall(10.0, 6.0, 10.0, 8.0, WALL),  # east end
    ]
    if renv3:
        boxes.append(RENV3_BOX)
    return boxes


def corner_world(start: tuple = START[:2], *, renv3: bool = False, name: str = "corner/env2") -> World:
    """The closed T-junction corner (box walls only), the robot at ``start`` heading +y."""
    path = np.array(REF_PATH_RENV3 if renv3 else REF_PATH, dtype=float)
    path[0] = start
    return World(name=name, cylinders=np.zeros((0, 3)), boxes=np.array(corner_boxes(renv3)),
                 start=(float(start[0]), float(start[1]), math.pi / 2), goal=GOAL, path=path,
                 params={"kind": "corner", "corner": list(CORNER), "renv3": bool(renv3)})


def meet_arc(path) -> float:
    """Arc length of the reference path's point at x = MEET_X (in the east arm)."""
    path = np.asarray(path, dtype=float)
    cum = arc_lengths(path)
    for k in range(len(path) - 1):
        (x0, _), (x1, _) = path[k], path[k + 1]
        if x0 <= MEET_X <= x1 and x1 > x0:
            return float(cum[k] + (MEET_X - x0) / (x1 - x0) * (cum[k + 1] - cum[k]))
    raise ValueError("the reference path never reaches the meeting point")


def westbound(scenario: str, index: int, lane: float, t_meet: float, spec: dict, name: str):
    """A rectangle robot driving west along y = lane, at x = MEET_X at ``t_meet`` s (waits at x <=
    EAST_X until it must start)."""
    x0 = min(EAST_X, MEET_X + spec["speed"] * t_meet)
    pts = np.array([[x0, lane], [WEST_X, lane]])
    return timed_obstacle(scenario, index, pts, x0 - MEET_X, t_meet, spec["speed"], shape="rectangle",
                          length=spec["length"], width=spec["width"], mode="once", name=name)


class CornerSet(ScenarioSet):
    """The built-in corner suite: ``len(CORNER_INSTANCES)`` instances (25) per speed."""

    def __init__(self):
        super().__init__("corner", "corner", len(CORNER_INSTANCES))

    @property
    def trace_ids(self) -> tuple[int, ...]:
        names = [n for n, _, _ in CORNER_INSTANCES]
        first = lambda v: next(i for i, n in enumerate(names) if n.startswith(v))  # noqa: E731
        return (0, first("env2/lane7.0/f+0.00"), first("renv1/"), first("renv3/"))

    def instance(self, i: int, max_speed: float, seed: int) -> ScenarioInstance:
        i = self._check_id(i)
        label, lane, f = CORNER_INSTANCES[i]
        variant = label.split("/")[0]
        name = f"corner/{label}"
        world = corner_world(renv3=variant == "renv3", name=name)
        region = (CORNER[0], CORNER[1], CORNER_RADIUS)
        if lane is None:
            return ScenarioInstance(name, variant, world, (), region)
        t_nom = meet_arc(world.path) / float(max_speed)
        t_meet = t_nom * (1.0 + f)
        moving = []
        if variant == "env2":
            moving.append(westbound(name, 0, lane, t_meet, SROB1, "SRob1"))
        else:
            moving.append(westbound(name, 0, lane, t_meet, BOX_ROBOT, "box_robot"))
        if variant == "renv2":
            # the pedestrian walks west along y = 6.5 from the east arm, round the corner and down
            # the robot's corridor along x = -0.5, passing the robot halfway up it (nominal robot
            # at y = 3 at 3 / max_speed s; the pedestrian there then)
            pts = np.array([[5.0, 6.5], [-0.3, 6.5], [-0.5, 6.3], [-0.5, 0.8]])
            s_pass = float(arc_lengths(pts)[2] + 3.3)  # along the path to y = 3.0
            t_pass = 3.0 / float(max_speed) * (1.0 + f)
            moving.append(timed_obstacle(name, 1, pts, s_pass, t_pass, PEDESTRIAN["speed"], shape="circle",
                                         radius=PEDESTRIAN["radius"], mode="once", name="pedestrian"))
        notes = {"t_nominal_s": t_nom, "t_meet_s": t_meet, "lane_y": lane, "factor": f}
        return ScenarioInstance(name, variant, world, tuple(moving), region, notes)


def srob1_at(lane: float, t_meet: float, meet_x: float = MEET_X):
    """SRob1 driving west along y = lane with its centre at (meet_x, lane) at ``t_meet`` s."""
    x0 = min(EAST_X, meet_x + SROB1["speed"] * t_meet)
    pts = np.array([[x0, lane], [WEST_X, lane]])
    return timed_obstacle("corner", 0, pts, x0 - meet_x, t_meet, SROB1["speed"], shape="rectangle",
                          length=SROB1["length"], width=SROB1["width"], mode="once", name="SRob1")


__all__ = ["CORNER", "CORNER_INSTANCES", "CORNER_RADIUS", "CornerSet", "corner_world", "make_obstacle",
           "srob1_at"]
