"""Keyframed kinematic movers: obstacles animated exactly as Gazebo's ``common::PoseAnimation`` moves them.

A :class:`KeyframedObstacle` is a circle whose world position is a pure function of the sim time: the
time plus the world's animation clock offset (``clock_offset_s``), wrapped modulo the loop length
``loop_s``, then a Catmull-Rom cubic Hermite spline through the keyframes (gazebo-classic Entity.cc /
Animation.cc, ignition-math Spline.cc, as ../shared/dynabarn/README.md transcribes them). On segment i,
``u = (t - t_i) / (t_{i+1} - t_i)``::

    p(u) = h00 p_i + h01 p_{i+1} + h10 m_i + h11 m_{i+1}
    h00 = 2u^3 - 3u^2 + 1, h01 = -2u^3 + 3u^2, h10 = u^3 - 2u^2 + u, h11 = u^3 - u^2

with tangents ``m_i = (p_{i+1} - p_{i-1}) / 2`` inside; at the ends of an open path ``m_0 = (p_1 - p_0) / 2``
and ``m_last = (p_last - p_{last-1}) / 2``; on a closed path (first point = last point)
``m_0 = m_last = (p_1 - p_{n-2}) / 2``. Nothing is smoothed or clamped: short segments give the speed
spikes Gazebo gives, an open path jumps back to its first point when the time wraps, and the movers pass
through walls and through each other (they are moved kinematically; only the robot collides).

The simulator moves them beside the scripted :class:`barn_eval.sim.moving.MovingObstacle` (one
``_MovingState`` each; :func:`motion` picks the motion model of either kind).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from barn_eval.worlds.keyframes import KeyframeError, check_keyframes  # noqa: F401 - the movers' own check


@dataclass(frozen=True)
class KeyframedObstacle:
    """One keyframed kinematic cylinder (lengths in m, times in s, world frame)."""

    keyframes: tuple  # ((t, x, y), ...), t from 0 to loop_s
    loop_s: float  # the animation's length; the time wraps modulo it
    radius: float = 0.5  # m
    clock_offset_s: float = 0.0  # the world's animation time when the episode's sim time is 0 (its phase)
    name: str = ""

    shape = "circle"
    trigger_region = None  # always moving: the animation runs on the world's clock
    start_time = 0.0

    def __post_init__(self):
        object.__setattr__(self, "keyframes", check_keyframes(self.name, self.keyframes, self.loop_s))
        object.__setattr__(self, "loop_s", float(self.loop_s))
        r, off = self.radius, self.clock_offset_s
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
            raise KeyframeError(f"mover {self.name!r}: radius must be a positive finite number of m, got {r!r}")
        if isinstance(off, bool) or not isinstance(off, (int, float)) or not math.isfinite(off):
            raise KeyframeError(f"mover {self.name!r}: clock_offset_s must be a finite number of s, got {off!r}")

    @property
    def closed(self) -> bool:
        return self.keyframes[0][1:] == self.keyframes[-1][1:]

    @property
    def waypoints(self) -> tuple:
        """The keyframes' points (for plots)."""
        return tuple((x, y) for _t, x, y in self.keyframes)

    @property
    def size(self) -> tuple[float, float]:
        return (self.radius, self.radius)

    @property
    def bounding_radius(self) -> float:
        return self.radius


def tangents(pts: np.ndarray, closed: bool) -> np.ndarray:
    """Catmull-Rom tangents of ignition-math's Spline (tension 0) with Gazebo's end rules."""
    n = len(pts)
    m = np.empty_like(pts)
    if n == 2:
        m[:] = 0.5 * (pts[1] - pts[0])
        return m
    m[1:-1] = 0.5 * (pts[2:] - pts[:-2])
    if closed:
        m[0] = m[-1] = 0.5 * (pts[1] - pts[-2])
    else:
        m[0] = 0.5 * (pts[1] - pts[0])
        m[-1] = 0.5 * (pts[-1] - pts[-2])
    return m


class KeyframePath:
    """The animation of a KeyframedObstacle: state at any episode sim time."""

    def __init__(self, ob: KeyframedObstacle):
        self.ob = ob
        kf = np.asarray(ob.keyframes, dtype=np.float64)
        self.t = kf[:, 0].copy()
        self.pts = kf[:, 1:].copy()
        self.m = tangents(self.pts, ob.closed)
        self.times = self.t.tolist()
        self.loop = ob.loop_s
        self.offset = float(ob.clock_offset_s)
        # per segment, as Python floats (the hot path reads them without numpy scalars)
        pts, m = self.pts.tolist(), self.m.tolist()
        self._seg = [(self.times[i + 1] - self.times[i], *pts[i], *pts[i + 1], *m[i], *m[i + 1])
                     for i in range(len(pts) - 1)]
        self._first, self._last = tuple(pts[0]), tuple(pts[-1])

    def anim_time(self, t: float) -> float:
        """The animation's time at episode sim time ``t``: (t + the clock offset) modulo the loop."""
        a = math.fmod(t + self.offset, self.loop)
        return a + self.loop if a < 0 else a

    def at(self, a: float) -> tuple[float, float, float, float]:
        """(x, y, vx, vy) at animation time ``a`` in [0, loop_s)."""
        times = self.times
        i = bisect.bisect_right(times, a) - 1
        if i < 0:  # before the first keyframe (its time > 0): Gazebo holds the first pose
            return self._first[0], self._first[1], 0.0, 0.0
        if i >= len(times) - 1:  # at or past the last keyframe (only when t_last < loop_s)
            return self._last[0], self._last[1], 0.0, 0.0
        dt, p0x, p0y, p1x, p1y, m0x, m0y, m1x, m1y = self._seg[i]
        u = (a - times[i]) / dt
        u2, u3 = u * u, u * u * u
        h00, h01 = 2 * u3 - 3 * u2 + 1, -2 * u3 + 3 * u2
        h10, h11 = u3 - 2 * u2 + u, u3 - u2
        x = h00 * p0x + h01 * p1x + h10 * m0x + h11 * m1x
        y = h00 * p0y + h01 * p1y + h10 * m0y + h11 * m1y
        d00, d01 = 6 * u2 - 6 * u, -6 * u2 + 6 * u
        d10, d11 = 3 * u2 - 4 * u + 1, 3 * u2 - 2 * u
        vx = (d00 * p0x + d01 * p1x + d10 * m0x + d11 * m1x) / dt
        vy = (d00 * p0y + d01 * p1y + d10 * m0y + d11 * m1y) / dt
        return x, y, vx, vy

    def state(self, tau: float):
        """(x, y, yaw, vx, vy) at episode sim time ``tau`` (yaw 0: the animation has no rotation)."""
        x, y, vx, vy = self.at(self.anim_time(tau))
        return x, y, 0.0, vx, vy

    def positions(self, times) -> np.ndarray:
        """(k, 2) positions at episode sim times ``times`` (for plots and checks)."""
        return np.array([self.state(float(t))[:2] for t in np.asarray(times, dtype=float).ravel()]).reshape(-1, 2)
