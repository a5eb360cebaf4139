"""Exact 2D LiDAR ranges against cylinders (circles) and oriented rectangles.

One implementation (numba). For each obstacle the kernel bounds the angular
interval it subtends from the sensor (for a cylinder: a fast bearing, within
1.5e-5 rad, and tan >= the half-angle, widened by twice the bearing's error;
for a rectangle: its corners' bearings, plus one beam each side), tests only the
beams in that interval with the exact ray intersection, and keeps the per-beam
minimum: the interval only chooses candidates, so the ranges are exact.
Everything is computed in the sensor frame, so the beam directions (cos, sin of
``LidarSpec.angles``) are computed once per sensor.

Range semantics: the distance along the beam to the first point of the closed
obstacle set, so a beam that starts inside an obstacle reads 0; a beam with no
obstacle within ``range_max`` reads ``range_max``; readings are then clipped to
[range_min, range_max] (after noise, if any).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from barn_eval.sim.specs import LidarSpec

_TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy", inline="always")
def _window(lo_ang, hi_ang, k, da, n):
    """Beam indices [lo, hi] covering [lo_ang, hi_ang] (rad from beam 0) shifted by (k - 1) 2 pi,
    with one beam of margin each side (k = 0, 1, 2 covers the wrap-around)."""
    s = (k - 1) * _TWO_PI
    lo = int(math.floor((lo_ang + s) / da)) - 1
    hi = int(math.ceil((hi_ang + s) / da)) + 1
    return max(lo, 0), min(hi, n - 1)


# rad: over twice the largest error of _atan2_fast against math.atan2 (1.15e-5; tests/test_lidar.py measures it)
_ATAN_ERR = 4e-5


@njit(cache=True, error_model="numpy", inline="always")
def _atan2_fast(y, x):
    """atan2(y, x) within 1.5e-5 rad: the octant's ratio in [0, 1] into the degree-9 odd polynomial of
    Abramowitz & Stegun 4.4.49 (|error| about 1e-5), then the octant's symmetry. For choosing candidate
    beams only, never for a range."""
    ax = abs(x)
    ay = abs(y)
    if ax >= ay:
        if ax == 0.0:
            return 0.0
        a = ay / ax
    else:
        a = ax / ay
    q = a * a
    t = a * (0.9998660 + q * (-0.3302995 + q * (0.1801410 + q * (-0.0851330 + q * 0.0208351))))
    if ay > ax:
        t = 0.5 * math.pi - t
    if x < 0.0:
        t = math.pi - t
    if y < 0.0:
        t = -t
    return t


@njit(cache=True, error_model="numpy")
def scan_kernel(sx, sy, syaw, cyl, boxes, ca, sa, a0, da, rmax, out):
    """Min-update ``out`` (n,) with exact ranges from sensor (sx, sy, syaw).

    cyl: (k, 3) x, y, r. boxes: (m, 5) cx, cy, length, width, yaw (world).
    ca, sa: cos/sin of the beam angles in the sensor frame; a0, da: first beam
    angle and spacing (used only to pick candidate beams). Hits farther than
    rmax are ignored.
    """
    n = out.shape[0]
    c0 = math.cos(syaw)
    s0 = math.sin(syaw)
    inv_da = 1.0 / da
    for j in range(cyl.shape[0]):
        dxw = cyl[j, 0] - sx
        dyw = cyl[j, 1] - sy
        r = cyl[j, 2]
        mx = c0 * dxw + s0 * dyw  # centre in the sensor frame
        my = -s0 * dxw + c0 * dyw
        d2 = mx * mx + my * my
        r2 = r * r
        if d2 <= r2:  # sensor inside: every beam starts in the obstacle
            for i in range(n):
                out[i] = 0.0
            continue
        if math.sqrt(d2) - r > rmax:
            continue
        # the candidate beams: those whose angle lies within alpha of the centre's bearing, alpha an upper
        # bound of the half-angle asin(r / d) it subtends (tan >= the angle) plus the fast bearing's error
        # bound (which also covers the beam angles' rounding), so the exact intersections below find
        # every beam that can hit (a superset of the old windows' hits: tests/legacy_lidar.py)
        phi = _atan2_fast(my, mx) - a0
        alpha = min(r / math.sqrt(d2 - r2) + _ATAN_ERR, math.pi)
        for k in range(3):
            sh = (k - 1) * _TWO_PI
            lo = max(int(math.ceil((phi - alpha + sh) * inv_da)), 0)
            hi = min(int(math.floor((phi + alpha + sh) * inv_da)), n - 1)
            for i in range(lo, hi + 1):  # branch-free, so that it vectorises
                b = mx * ca[i] + my * sa[i]
                h = mx * sa[i] - my * ca[i]
                disc = r2 - h * h
                t = b - math.sqrt(max(disc, 0.0))
                ok = (b > 0.0) & (disc >= 0.0) & (t <= rmax) & (t < out[i])
                out[i] = t if ok else out[i]
    for j in range(boxes.shape[0]):
        dxw = boxes[j, 0] - sx
        dyw = boxes[j, 1] - sy
        hl = 0.5 * boxes[j, 2]
        hw = 0.5 * boxes[j, 3]
        mx = c0 * dxw + s0 * dyw  # box centre in the sensor frame
        my = -s0 * dxw + c0 * dyw
        rel = boxes[j, 4] - syaw  # box yaw in the sensor frame
        cb = math.cos(rel)
        sb = math.sin(rel)
        # sensor origin in the box frame: R(-rel) (0 - m)
        ox = -(cb * mx + sb * my)
        oy = -(-sb * mx + cb * my)
        if abs(ox) <= hl and abs(oy) <= hw:
            for i in range(n):
                out[i] = 0.0
            continue
        if math.sqrt(mx * mx + my * my) - math.sqrt(hl * hl + hw * hw) > rmax:
            continue
        phic = math.atan2(my, mx)
        lo = 1e300
        hi = -1e300
        for q in range(4):
            px = hl if q < 2 else -hl
            py = hw if (q % 2) == 0 else -hw
            cx = mx + cb * px - sb * py  # corner in the sensor frame
            cy = my + sb * px + cb * py
            dd = math.atan2(cy, cx) - phic
            if dd > math.pi:
                dd -= _TWO_PI
            elif dd < -math.pi:
                dd += _TWO_PI
            lo = min(lo, dd)
            hi = max(hi, dd)
        for k in range(3):
            i0, i1 = _window(phic - a0 + lo, phic - a0 + hi, k, da, n)
            for i in range(i0, i1 + 1):
                ux = cb * ca[i] + sb * sa[i]  # beam direction in the box frame
                uy = -sb * ca[i] + cb * sa[i]
                tmin = 0.0
                tmax = 1e300
                if ux != 0.0:
                    t1 = (-hl - ox) / ux
                    t2 = (hl - ox) / ux
                    if t1 > t2:
                        t1, t2 = t2, t1
                    tmin = max(tmin, t1)
                    tmax = min(tmax, t2)
                elif abs(ox) > hl:
                    continue
                if uy != 0.0:
                    t1 = (-hw - oy) / uy
                    t2 = (hw - oy) / uy
                    if t1 > t2:
                        t1, t2 = t2, t1
                    tmin = max(tmin, t1)
                    tmax = min(tmax, t2)
                elif abs(oy) > hw:
                    continue
                if tmin <= tmax and tmin <= rmax and tmin < out[i]:
                    out[i] = tmin


@njit(cache=True)
def _add_clip(out, z, std, lo, hi):
    """out = clip(out + (0 + std z), lo, hi), in place, z standard normals: numpy's ``out += rng.normal(0.0,
    std, n); np.clip(out, lo, hi, out=out)`` (its normal is loc + scale x a standard normal)."""
    for i in range(out.shape[0]):
        out[i] = min(max(out[i] + (0.0 + std * z[i]), lo), hi)


class NoiseBlocks:
    """The LiDAR's range noise drawn ahead in blocks: ``take()`` gives the next scan's n standard normals,
    which ``std`` scales into exactly what ``rng.normal(0.0, std, n)`` would give scan after scan (numpy's
    normal is loc + scale x one standard normal per value, drawn in order), for a generator nothing else
    draws from."""

    BLOCK = 64  # scans per draw at most; the first draw is one scan's, each next one twice the last

    def __init__(self, rng: np.random.Generator, std: float, n: int):
        self._rng, self._std, self._n = rng, float(std), int(n)
        self._buf = np.zeros(0)
        self._i = 0
        self._block = 1

    @property
    def std(self) -> float:
        return self._std

    def take(self) -> np.ndarray:
        if self._i >= len(self._buf):
            self._buf = self._rng.standard_normal(self._n * self._block)
            self._block = min(2 * self._block, self.BLOCK)
            self._i = 0
        i = self._i
        self._i = i + self._n
        return self._buf[i:i + self._n]


@njit(cache=True)
def _scan_from_pose(x, y, yaw, mount, cyl, boxes, ca, sa, a0, da, rmax):
    """scan_kernel from the robot pose: the sensor at ``mount`` (x, y in the robot frame), as
    Lidar.sensor_pose places it (the same arithmetic), into a fresh array of range_max."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    out = np.full(ca.shape[0], rmax)
    scan_kernel(x + c * mount[0] - s * mount[1], y + s * mount[0] + c * mount[1], yaw, cyl, boxes, ca, sa, a0, da,
                rmax, out)
    return out


_EMPTY_CYL = np.zeros((0, 3))
_EMPTY_BOX = np.zeros((0, 5))


class Lidar:
    """A LidarSpec bound to precomputed beam directions."""

    def __init__(self, spec: LidarSpec):
        if not isinstance(spec, LidarSpec):
            raise TypeError(f"lidar must be a LidarSpec, got {type(spec).__name__}")
        self.spec = spec
        self.angles = spec.angles
        self.angles.setflags(write=False)
        self._ca = np.cos(self.angles)
        self._sa = np.sin(self.angles)
        self._a0 = float(self.angles[0])
        self._da = float(spec.fov / (spec.n_beams - 1))
        self._mount = np.array([spec.offset_x, spec.offset_y], dtype=np.float64)

    def sensor_pose(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        s = self.spec
        c, sn = math.cos(yaw), math.sin(yaw)
        return x + c * s.offset_x - sn * s.offset_y, y + sn * s.offset_x + c * s.offset_y, yaw

    def exact(self, x, y, yaw, cylinders=_EMPTY_CYL, boxes=_EMPTY_BOX) -> np.ndarray:
        """Noise-free ranges from robot pose (x, y, yaw), before range_min clipping; misses = range_max."""
        return _scan_from_pose(float(x), float(y), float(yaw), self._mount, cylinders, boxes, self._ca, self._sa,
                               self._a0, self._da, self.spec.range_max)

    def scan(self, x, y, yaw, cylinders=_EMPTY_CYL, boxes=_EMPTY_BOX, rng=None) -> np.ndarray:
        """Ranges as the sensor reports them: exact, plus noise (rng) if noise_std > 0, clipped."""
        out = self.exact(x, y, yaw, cylinders, boxes)
        s = self.spec
        if s.noise_std > 0:
            if rng is None:
                raise ValueError("lidar noise_std > 0 needs an rng")
            out += rng.normal(0.0, s.noise_std, out.shape)
        if s.noise_std > 0 or s.range_min > 0:
            np.clip(out, s.range_min, s.range_max, out=out)
        return out

    def scan_noised(self, x, y, yaw, cylinders, boxes, noise: NoiseBlocks | None) -> np.ndarray:
        """:meth:`scan` with its noise from ``noise`` (the same values as ``scan`` given that generator)."""
        s = self.spec
        if s.noise_std > 0:
            if noise is None:
                raise ValueError("lidar noise_std > 0 needs its noise blocks")
            out = self.exact(x, y, yaw, cylinders, boxes)
            _add_clip(out, noise.take(), noise.std, s.range_min, s.range_max)
            return out
        return self.scan(x, y, yaw, cylinders, boxes)
