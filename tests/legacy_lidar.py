"""The LiDAR kernel as it was before the fast cylinder pass (barn_eval.sim.lidar, commit bf9816d): the
frozen reference the fast one must equal bit for bit (tests/test_lidar.py)."""

import math

from numba import njit

_TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy", inline="always")
def _window(lo_ang, hi_ang, k, da, n):
    """Beam indices [lo, hi] covering [lo_ang, hi_ang] (rad from beam 0) shifted by (k - 1) 2 pi,
    with one beam of margin each side (k = 0, 1, 2 covers the wrap-around)."""
    s = (k - 1) * _TWO_PI
    lo = int(math.floor((lo_ang + s) / da)) - 1
    hi = int(math.ceil((hi_ang + s) / da)) + 1
    return max(lo, 0), min(hi, n - 1)


@njit(cache=True, error_model="numpy")
def scan_kernel_reference(sx, sy, syaw, cyl, boxes, ca, sa, a0, da, rmax, out):
    """Min-update ``out`` (n,) with exact ranges from sensor (sx, sy, syaw).

    cyl: (k, 3) x, y, r. boxes: (m, 5) cx, cy, length, width, yaw (world).
    ca, sa: cos/sin of the beam angles in the sensor frame; a0, da: first beam
    angle and spacing (used only to pick candidate beams). Hits farther than
    rmax are ignored.
    """
    n = out.shape[0]
    c0 = math.cos(syaw)
    s0 = math.sin(syaw)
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
        d = math.sqrt(d2)
        if d - r > rmax:
            continue
        phi = math.atan2(my, mx) - a0
        alpha = math.asin(r / d)
        for k in range(3):
            lo, hi = _window(phi - alpha, phi + alpha, k, da, n)
            for i in range(lo, hi + 1):
                b = mx * ca[i] + my * sa[i]
                if b <= 0.0:
                    continue
                h = mx * sa[i] - my * ca[i]
                disc = r2 - h * h
                if disc < 0.0:
                    continue
                t = b - math.sqrt(disc)
                if t <= rmax and t < out[i]:
                    out[i] = t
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
