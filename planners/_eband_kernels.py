"""E-Band's numba kernels (eband_local_planner 0.4.0, src/eband_local_planner.cpp): a band is four
arrays (x, y, yaw, expansion); cost is the local costmap, (ox, oy) its origin, res its cell size."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _norm(a):
    return math.atan2(math.sin(a), math.cos(a))


@njit(cache=True)
def bubble_radius(cost, ox, oy, res, x, y, weight):
    """calcObstacleKinematicDistance: expansion from the cost of the cell at (x, y); 0 = invalid."""
    nx, ny = cost.shape
    i = int(math.floor((x - ox) / res))
    j = int(math.floor((y - oy) / res))
    c = 1 if (i < 0 or j < 0 or i >= nx or j >= ny) else int(cost[i, j])
    if c == 253 or c == 254:
        return 0.0
    if c == 0 or c == 255:
        c = 1
    return -math.log(c / 252.0) / weight


@njit(cache=True)
def bubble_radii(cost, ox, oy, res, xs, ys, weight):
    """bubble_radius of every point (xs[k], ys[k]): one call for a whole band or plan window."""
    out = np.empty(xs.shape[0])
    for k in range(xs.shape[0]):
        out[k] = bubble_radius(cost, ox, oy, res, xs[k], ys[k], weight)
    return out


@njit(cache=True)
def _overlap(x1, y1, r1, x2, y2, r2, k):
    return math.hypot(x2 - x1, y2 - y1) < k * (r1 + r2)


@njit(cache=True)
def _forces(xs, ys, ts, i, px, py, pt, pr, cost, ox, oy, res, w, kint, kext, tiny_d, tiny_e, rc):
    """getForcesAt: internal + external force on bubble i placed at (px, py, pt, pr), tangential part removed."""
    fx = fy = tz = 0.0
    for k in (i - 1, i + 1):
        dx, dy, dt = xs[k] - px, ys[k] - py, _norm(ts[k] - pt) * rc
        d = math.hypot(dx, dy)
        if d <= tiny_d:
            d = 1e6
        fx += kint * dx / d
        fy += kint * dy / d
        tz += kint * dt / d
    div = 2.0 * (tiny_e if pr <= tiny_e else pr)
    fx += kext * (bubble_radius(cost, ox, oy, res, px + pr, py, w) - bubble_radius(cost, ox, oy, res, px - pr, py, w)) / div
    fy += kext * (bubble_radius(cost, ox, oy, res, px, py + pr, w) - bubble_radius(cost, ox, oy, res, px, py - pr, w)) / div
    dx, dy, dt = xs[i - 1] - xs[i + 1], ys[i - 1] - ys[i + 1], _norm(ts[i - 1] - ts[i + 1]) * rc
    dd = dx * dx + dy * dy + dt * dt
    if dd > 0.0:
        p = (fx * dx + fy * dy + tz * dt) / dd
        fx -= p * dx
        fy -= p * dy
        tz -= p * dt
    return fx, fy, tz


@njit(cache=True)
def _fill(ax, ay, at, ar, bx, by, bt, br, cost, ox, oy, res, w, k, tiny_e, cap):
    """fillGap between a and b: the inserted bubbles in order (x, y, yaw, r, m) and whether it succeeded."""
    out = np.empty((cap, 4))
    st = np.empty((64, 4))
    m = 0
    st[0, 0], st[0, 1], st[0, 2], st[0, 3] = bx, by, bt, br
    top = 1
    cx, cy, ct, cr = ax, ay, at, ar
    while top > 0:
        tx, ty, tt, tr = st[top - 1, 0], st[top - 1, 1], st[top - 1, 2], st[top - 1, 3]
        if _overlap(cx, cy, cr, tx, ty, tr, k):
            top -= 1
            if top > 0:  # the inserted bubble (b itself is not part of the output)
                if m >= cap:
                    return out, m, False
                out[m, 0], out[m, 1], out[m, 2], out[m, 3] = tx, ty, tt, tr
                m += 1
            cx, cy, ct, cr = tx, ty, tt, tr
        else:
            mx, my = 0.5 * (cx + tx), 0.5 * (cy + ty)
            mt = _norm(ct + 0.5 * _norm(tt - ct))
            mr = bubble_radius(cost, ox, oy, res, mx, my, w)
            if mr <= tiny_e or top >= 64:
                return out, m, False
            st[top, 0], st[top, 1], st[top, 2], st[top, 3] = mx, my, mt, mr
            top += 1
    return out, m, True


@njit(cache=True)
def _reachable(ax, ay, ar, bx, by, br, cost, ox, oy, res, w, k, tiny_e):
    if _overlap(ax, ay, ar, bx, by, br, k):
        return True
    _, _, ok = _fill(ax, ay, 0.0, ar, bx, by, 0.0, br, cost, ox, oy, res, w, k, tiny_e, 256)
    return ok


@njit(cache=True)
def _apply(xs, ys, ts, rs, i, fx, fy, tz, cost, ox, oy, res, w, kint, kext, tiny_d, tiny_e, rc, k, sig, over,
           depth_max):
    """applyForces (with moveApproximateEquilibrium): move bubble i by r x force if the band stays valid."""
    r = rs[i]
    jx, jy, jt = r * fx, r * fy, _norm(r / rc * tz)
    nx_, ny_, nt = xs[i] + jx, ys[i] + jy, _norm(ts[i] + jt)
    nr = bubble_radius(cost, ox, oy, res, nx_, ny_, w)
    if nr <= tiny_e:
        return False
    gx, gy, gt = _forces(xs, ys, ts, i, nx_, ny_, nt, nr, cost, ox, oy, res, w, kint, kext, tiny_d, tiny_e, rc)
    if gx * fx + gy * fy + gt * tz < 0.0:
        a_new = math.sqrt(gx * gx + gy * gy + gt * gt)
        if a_new > over * math.sqrt(2.0 * fx * fx + tz * tz) and a_new > sig:
            cx, cy, ct, cfx, cfy, cft = xs[i], ys[i], ts[i], fx, fy, tz
            sx, sy, st = 0.5 * jx, 0.5 * jy, 0.5 * jt
            depth = 0
            while True:
                qx, qy, qt = cx + sx, cy + sy, _norm(ct + st)
                qr = bubble_radius(cost, ox, oy, res, qx, qy, w)
                if qr == 0.0:
                    break
                nx_, ny_, nt, nr = qx, qy, qt, qr
                if depth >= depth_max:
                    break
                hx, hy, ht = _forces(xs, ys, ts, i, qx, qy, qt, qr, cost, ox, oy, res, w, kint, kext, tiny_d,
                                     tiny_e, rc)
                if hx * cfx + hy * cfy + ht * cft < 0.0:
                    a_new = math.sqrt(hx * hx + hy * hy + ht * ht)
                    if not (a_new > over * math.sqrt(2.0 * cfx * cfx + cft * cft) and a_new > sig):
                        break
                    sx, sy, st = -0.5 * sx, -0.5 * sy, -0.5 * st
                else:
                    sx, sy, st = 0.5 * sx, 0.5 * sy, 0.5 * st
                cx, cy, ct, cfx, cfy, cft = qx, qy, qt, hx, hy, ht
                depth += 1
    if not _reachable(xs[i - 1], ys[i - 1], rs[i - 1], nx_, ny_, nr, cost, ox, oy, res, w, k, tiny_e):
        return False
    if not _reachable(nx_, ny_, nr, xs[i + 1], ys[i + 1], rs[i + 1], cost, ox, oy, res, w, k, tiny_e):
        return False
    xs[i], ys[i], ts[i], rs[i] = nx_, ny_, nt, nr
    return True


@njit(cache=True)
def force_sweep(xs, ys, ts, rs, n, cost, ox, oy, res, w, kint, kext, tiny_d, tiny_e, rc, k, sig, over, depth_max):
    """modifyBandArtificialForce: bubbles 1 .. n-2 then n-2 .. 1, each moved in turn; the number moved."""
    moved = 0
    if n <= 2:
        return 0
    order = np.concatenate((np.arange(1, n - 1), np.arange(n - 2, 0, -1)))
    for i in order:
        fx, fy, tz = _forces(xs, ys, ts, i, xs[i], ys[i], ts[i], rs[i], cost, ox, oy, res, w, kint, kext, tiny_d,
                             tiny_e, rc)
        if _apply(xs, ys, ts, rs, i, fx, fy, tz, cost, ox, oy, res, w, kint, kext, tiny_d, tiny_e, rc, k, sig, over,
                  depth_max):
            moved += 1
    return moved


def _warm_up() -> None:
    cost = np.zeros((16, 16), dtype=np.uint8)
    b = np.array([[0.1, 0.4, 0.0, 0.3], [0.4, 0.45, 0.0, 0.3], [0.7, 0.4, 0.0, 0.3]])
    force_sweep(b[:, 0].copy(), b[:, 1].copy(), b[:, 2].copy(), b[:, 3].copy(), 3, cost, 0.0, 0.0, 0.05, 10.0,
                1.0, 2.0, 0.01, 0.01, 0.4, 0.7, 0.15, 0.75, 4)
    _fill(0.1, 0.4, 0.0, 0.1, 0.7, 0.4, 0.0, 0.1, cost, 0.0, 0.0, 0.05, 10.0, 0.7, 0.01, 16)
    bubble_radii(cost, 0.0, 0.0, 0.05, b[:, 0].copy(), b[:, 1].copy(), 10.0)


_warm_up()
