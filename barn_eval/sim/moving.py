"""Scripted kinematic moving obstacles: circles or rectangles following waypoints.

An obstacle waits at its first waypoint until it starts, then follows the
polyline of waypoints at the given speed(s): ``once`` (stops at the last
waypoint), ``loop`` (closes the polygon back to the first waypoint and repeats)
or ``back_and_forth`` (returns along the same path and repeats). It starts at
sim time ``start_time``, or, with a ``trigger_region``, ``start_time`` seconds
after the robot's centre first enters that region. A rectangle is oriented
along its direction of travel. Its state is a pure function of the time since
it started, so replays are exact.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

MODES = ("once", "loop", "back_and_forth")
SHAPES = ("circle", "rectangle")


def _finite_pos(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"moving obstacle {name} must be a positive finite number, got {v!r}")


@dataclass(frozen=True)
class TrackedObstacle:
    """Ground truth of a moving obstacle within sensor range (for tracking planners)."""

    position: np.ndarray  # (2,) world x, y, m
    velocity: np.ndarray  # (2,) world vx, vy, m/s
    radius: float  # m, radius of the enclosing circle



@dataclass(frozen=True)
class MovingObstacle:
    """One scripted obstacle (all lengths in metres, world frame)."""

    waypoints: tuple  # ((x, y), ...) m; it starts at the first; one waypoint = a parked obstacle
    speed: float | tuple = 1.0  # m/s, one value, or one per segment (n-1; n for "loop")
    shape: str = "circle"  # "circle" or "rectangle"
    radius: float = 0.2  # m, circle radius
    length: float = 0.5  # m, rectangle size along its direction of travel
    width: float = 0.3  # m, rectangle size across it
    mode: str = "once"  # "once" | "loop" | "back_and_forth"
    start_time: float = 0.0  # s, sim time it starts (or delay after the trigger region is entered)
    trigger_region: tuple | None = None  # (xmin, ymin, xmax, ymax): start when the robot centre enters it
    name: str = ""  # label for records

    def __post_init__(self):
        wp = np.asarray(self.waypoints, dtype=np.float64)
        if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 1 or not np.all(np.isfinite(wp)):
            raise ValueError(
                f"moving obstacle waypoints must be a non-empty sequence of finite (x, y), got {self.waypoints!r}"
            )
        object.__setattr__(self, "waypoints", tuple(map(tuple, wp.tolist())))
        if self.shape not in SHAPES:
            raise ValueError(f"moving obstacle shape must be one of {SHAPES}, got {self.shape!r}")
        if self.mode not in MODES:
            raise ValueError(f"moving obstacle mode must be one of {MODES}, got {self.mode!r}")
        if self.shape == "circle":
            _finite_pos("radius", self.radius)
        else:
            _finite_pos("length", self.length)
            _finite_pos("width", self.width)
        n_seg = self.n_segments
        sp = self.speed
        if isinstance(sp, (list, tuple, np.ndarray)):
            sp = tuple(float(s) for s in sp)
            if len(sp) != n_seg:
                raise ValueError(
                    f"moving obstacle speed: {len(sp)} values for {n_seg} segments (mode {self.mode!r})"
                )
            for s in sp:
                _finite_pos("speed", s)
            object.__setattr__(self, "speed", sp)
        else:
            _finite_pos("speed", sp)
        if not (isinstance(self.start_time, (int, float)) and math.isfinite(self.start_time)
                and self.start_time >= 0):
            raise ValueError(f"moving obstacle start_time must be >= 0 s, got {self.start_time!r}")
        if self.trigger_region is not None:
            r = tuple(float(v) for v in self.trigger_region)
            if len(r) != 4 or not (r[0] < r[2] and r[1] < r[3]) or not all(map(math.isfinite, r)):
                raise ValueError(
                    f"moving obstacle trigger_region must be (xmin, ymin, xmax, ymax), got {self.trigger_region!r}"
                )
            object.__setattr__(self, "trigger_region", r)

    @property
    def n_segments(self) -> int:
        n = len(self.waypoints)
        if n < 2:
            return 0
        return n if self.mode == "loop" else n - 1

    @property
    def size(self) -> tuple[float, float]:
        return (self.radius, self.radius) if self.shape == "circle" else (self.length, self.width)

    @property
    def bounding_radius(self) -> float:
        return self.radius if self.shape == "circle" else 0.5 * math.hypot(self.length, self.width)


class MovingPath:
    """Precomputed timing of a MovingObstacle: pose and velocity at any time since it started."""

    def __init__(self, ob: MovingObstacle):
        self.ob = ob
        pts = np.asarray(ob.waypoints, dtype=np.float64)
        if ob.mode == "loop" and len(pts) >= 2:
            pts = np.vstack([pts, pts[:1]])
        self.pts = pts
        n_seg = len(pts) - 1
        speeds = ob.speed if isinstance(ob.speed, tuple) else (float(ob.speed),) * max(n_seg, 0)
        self.seg = []  # (t0, duration, p0, unit dir, speed, heading)
        t = 0.0
        heading = 0.0
        for k in range(n_seg):
            d = pts[k + 1] - pts[k]
            ln = float(math.hypot(d[0], d[1]))
            if ln == 0.0:
                continue
            u = d / ln
            heading = math.atan2(u[1], u[0])
            dur = ln / speeds[k]
            self.seg.append((t, dur, pts[k].copy(), u, speeds[k], heading))
            t += dur
        self.period = t
        self.t0s = [s[0] for s in self.seg]
        self.first_heading = self.seg[0][5] if self.seg else 0.0
        self.last_heading = heading

    def _forward(self, tau: float):
        if not self.seg or tau <= 0.0:
            p = self.pts[0]
            return float(p[0]), float(p[1]), self.first_heading, 0.0, 0.0
        if tau >= self.period:
            p = self.pts[-1]
            return float(p[0]), float(p[1]), self.last_heading, 0.0, 0.0
        k = bisect.bisect_right(self.t0s, tau) - 1
        t0, _dur, p0, u, sp, hd = self.seg[k]
        s = (tau - t0) * sp
        return float(p0[0] + u[0] * s), float(p0[1] + u[1] * s), hd, float(u[0] * sp), float(u[1] * sp)

    def state(self, tau: float):
        """(x, y, yaw, vx, vy) at ``tau`` seconds after it started moving (tau < 0: waiting)."""
        mode = self.ob.mode
        T = self.period
        if tau <= 0.0 or T == 0.0 or mode == "once":
            return self._forward(tau)
        if mode == "loop":
            return self._forward(math.fmod(tau, T))
        p = math.fmod(tau, 2.0 * T)
        if p <= T:
            return self._forward(p)
        x, y, hd, vx, vy = self._forward(2.0 * T - p)
        hd = hd + math.pi if hd <= 0 else hd - math.pi
        return x, y, hd, -vx, -vy
