"""A trigger-timed closed-corner scenario (a scripted helper for tests and examples).

The benchmark's scenario protocols (the corner suite with SRob1's fixed sweep, crowds, dynamic BARN)
live in :mod:`barn_eval.scenarios`; this module keeps the older single scenario whose SRob1 starts
when the robot enters a trigger region of its corridor.

``corner_scenario`` builds a T-junction seen from its stem: the robot drives up
a walled corridor (the stem) and turns right into the east arm of a crossing
corridor where its goal is. The walls hide both arms until the robot is at
the junction (a closed corner). A rectangular robot (SRob1) waits in the west
arm and, once the robot has entered the stem's trigger region, drives east
along the crossing corridor at a constant speed (the paper: 1.7 m/s), timed
to reach the junction centre when a robot driving the stem at ``max_speed``
would. A planner that keeps its speed into the corner meets it there; one
that slows at the corner lets it pass and follows it into the east arm.

The geometry (a choice of ours; the paper gives no dimensions) is in the
arguments; everything is in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from barn_eval.sim.moving import MovingObstacle
from barn_eval.worlds.world import World


@dataclass(frozen=True)
class Scenario:
    """A world plus its scripted moving obstacles (run with EpisodeOptions(moving=scenario.moving))."""

    name: str
    world: World
    moving: tuple[MovingObstacle, ...]
    max_speed: float  # m/s the timing was computed for
    junction: tuple[float, float]  # (x, y) where the paths cross
    description: str = ""


def _wall(x0, y0, x1, y1, t):
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    ln = math.hypot(x1 - x0, y1 - y0)
    return (cx, cy, ln + t, t, math.atan2(y1 - y0, x1 - x0))


def corner_scenario(max_speed: float = 1.0, *, width: float = 1.5, stem: float = 8.0, arm: float = 10.0,
                    srob_speed: float = 1.7, srob_length: float = 0.6, srob_width: float = 0.45,
                    srob_start: float = 6.0, trigger_after: float = 1.0, wall: float = 0.1) -> Scenario:
    """The closed-corner scenario for a robot whose speed cap is ``max_speed``.

    width: corridor width. stem: length of the robot's corridor below the junction.
    arm: half length of the crossing corridor. srob_*: SRob1's speed (m/s), size, and how far
    west of the junction centre it waits. trigger_after: SRob1's clock starts when the robot
    has driven this far up the stem.
    """
    for name, v in (("max_speed", max_speed), ("width", width), ("stem", stem), ("arm", arm),
                    ("srob_speed", srob_speed), ("srob_length", srob_length), ("srob_width", srob_width),
                    ("srob_start", srob_start), ("trigger_after", trigger_after), ("wall", wall)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"corner_scenario {name} must be a positive number, got {v!r}")
    if srob_start + srob_length > arm - 0.5 or trigger_after > stem - 2.0:
        raise ValueError("corner_scenario: srob_start / trigger_after do not fit the corridors")
    h = width / 2
    t = wall
    boxes = [
        _wall(-h - t / 2, -stem, -h - t / 2, 0.0, t),  # stem, west side
        _wall(h + t / 2, -stem, h + t / 2, 0.0, t),  # stem, east side
        _wall(-h, -stem - t / 2, h, -stem - t / 2, t),  # stem, closed bottom end
        _wall(-arm, -t / 2, -h - t, -t / 2, t),  # crossing corridor, south side west of the stem
        _wall(h + t, -t / 2, arm, -t / 2, t),  # ... east of the stem (the closed corner)
        _wall(-arm, width + t / 2, arm, width + t / 2, t),  # crossing corridor, north side
        _wall(-arm - t / 2, 0.0, -arm - t / 2, width, t),  # west end
        _wall(arm + t / 2, 0.0, arm + t / 2, width, t),  # east end
    ]
    start_y = -stem + 1.0
    start = (0.0, start_y, math.pi / 2)
    goal = (arm - 3.0, h)
    junction = (0.0, h)
    trigger_y = start_y + trigger_after
    # the robot at max_speed reaches the junction centre (d_robot / max_speed) s after the trigger;
    # SRob1 needs srob_start / srob_speed s from its waiting point: delay its start by the difference
    d_robot = junction[1] - trigger_y
    delay = d_robot / max_speed - srob_start / srob_speed
    if delay < 0:
        raise ValueError(
            f"corner_scenario: SRob1 cannot be timed to meet a robot at {max_speed} m/s; "
            f"lower srob_start or raise trigger_after"
        )
    srob = MovingObstacle(
        waypoints=((-srob_start, h), (arm - 0.5 - srob_length / 2, h)),
        speed=srob_speed, shape="rectangle", length=srob_length, width=srob_width, mode="once",
        start_time=delay, trigger_region=(-h, trigger_y, h, 0.0), name="SRob1",
    )
    path = np.array([start[:2], junction, goal])
    world = World(name=f"scenario/corner_v{max_speed:g}", cylinders=np.zeros((0, 3)), boxes=boxes,
                  start=start, goal=goal, path=path,
                  params={"scenario": "corner", "max_speed": max_speed, "width": width, "stem": stem,
                          "arm": arm, "srob_speed": srob_speed, "srob_start": srob_start,
                          "trigger_after": trigger_after})
    return Scenario(name="corner", world=world, moving=(srob,), max_speed=float(max_speed), junction=junction,
                    description="closed T-corner; SRob1 crosses the junction timed to meet a robot at max speed")
