"""costmap_2d's ObstacleLayer scan update as numba kernels: ray-traced clearing, then marking.

:func:`_scan_update` is ``ObstacleLayer::updateBounds`` for one scan (``raytraceFreespace``, then the
marking loop); :func:`raytrace_cells` is costmap_2d's ``raytraceLine`` (its cells), :func:`_raytrace_clear`
the same with a ``MarkCell(FREE)`` action; :func:`_raytrace_clear_legacy` the textbook Bresenham barn-eval used before issue 18
(``CostmapParams.legacy_raytrace``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def raytrace_cells(x0, y0, x1, y1, max_length, xs, ys, m):
    """The cells of costmap_2d's ``raytraceLine(at, x0, y0 -> x1, y1, max_length)`` (bresenham2D: both
    ends, the minor axis stepping when the error reaches the major delta, at most (unsigned)(scale *
    |d_major|) steps with scale = min(1, max_length / hypot(dx, dy))), written to (xs, ys) from index m;
    returns the index after the last cell. The one Bresenham of costmap_2d's, for the ray tracing and
    the footprint outline of convexFillCells alike."""
    dx = x1 - x0
    dy = y1 - y0
    adx = abs(dx)
    ady = abs(dy)
    sx = 1 if dx > 0 else -1  # costmap_2d's sign(): -1 for 0 (never used then: no step along it)
    sy = 1 if dy > 0 else -1
    if adx >= ady:  # (major delta, minor delta, the major step, the minor step)
        da, db, ax, ay, bx, by = adx, ady, sx, 0, 0, sy
    else:
        da, db, ax, ay, bx, by = ady, adx, 0, sy, sx, 0
    dist = math.hypot(dx, dy)
    scale = 1.0 if dist == 0.0 else min(1.0, max_length / dist)
    end = min(int(scale * da), da)
    err = da // 2
    x, y = x0, y0
    for _ in range(end):
        xs[m] = x
        ys[m] = y
        m += 1
        x += ax
        y += ay
        err += db
        if err >= da:
            x += bx
            y += by
            err -= da
    xs[m] = x
    ys[m] = y
    return m + 1


@njit(cache=True)
def _set(obs, x, y, v, box):
    """obs[x, y] = v, growing ``box`` (i0, i1, j0, j1, inclusive) by the cell when that changes it."""
    if obs[x, y] != v:
        obs[x, y] = v
        if x < box[0]:
            box[0] = x
        if x > box[1]:
            box[1] = x
        if y < box[2]:
            box[2] = y
        if y > box[3]:
            box[3] = y


@njit(cache=True)
def _raytrace_clear(obs, x0, y0, x1, y1, max_length, xs, ys, box):
    """costmap_2d's raytraceLine(MarkCell(FREE), x0, y0 -> x1, y1, max_length); both ends lie on the map;
    (xs, ys) are scratch of at least max_length + 1 cells; ``box`` grows by every cell it changes."""
    n = raytrace_cells(x0, y0, x1, y1, max_length, xs, ys, 0)
    for k in range(n):
        _set(obs, xs[k], ys[k], 0, box)


@njit(cache=True)
def _raytrace_clear_legacy(obs, x0, y0, x1, y1, max_cells, box):
    """Bresenham from cell (x0, y0) to (x1, y1) (both included), at most max_cells steps; stop off the map
    (the ray tracing before issue 18; CostmapParams.legacy_raytrace)."""
    nx, ny = obs.shape
    dx = abs(x1 - x0)
    dy = abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    x, y = x0, y0
    if dx >= dy:
        err = dx // 2
        n = min(dx, max_cells)
        for _ in range(n):
            if x < 0 or y < 0 or x >= nx or y >= ny:
                return
            _set(obs, x, y, 0, box)
            x += sx
            err -= dy
            if err < 0:
                y += sy
                err += dx
    else:
        err = dy // 2
        n = min(dy, max_cells)
        for _ in range(n):
            if x < 0 or y < 0 or x >= nx or y >= ny:
                return
            _set(obs, x, y, 0, box)
            y += sy
            err -= dx
            if err < 0:
                x += sx
                err += dy
    if 0 <= x < nx and 0 <= y < ny:
        _set(obs, x, y, 0, box)


@njit(cache=True)
def _scan_update(obs, ci, cj, res, sx, sy, ranges, world_angles, range_min, range_max, mark_range, clear_range,
                 legacy, box):
    """ObstacleLayer::updateBounds for one scan: raytraceFreespace (every valid return's ray, its end
    clipped to the map as the source clips it, at most ceil(clear_range / res) cells), then marking
    (returns nearer than mark_range whose cell is on the map). ``box`` (i0, i1, j0, j1) grows by every
    cell whose value it changes."""
    # cell of a world point = floor(x / res) - ci: the same rounding in every map sharing the world grid
    nx, ny = obs.shape
    ox = ci * res
    oy = cj * res
    ex_max = ox + nx * res
    ey_max = oy + ny * res
    cx0 = int(math.floor(sx / res)) - ci
    cy0 = int(math.floor(sy / res)) - cj
    max_cells = int(math.ceil(clear_range / res))
    xs = np.empty(max_cells + 1, dtype=np.int64)  # the cells of one ray
    ys = np.empty(max_cells + 1, dtype=np.int64)
    inside = 0 <= cx0 < nx and 0 <= cy0 < ny
    n = ranges.shape[0]
    if inside:  # costmap_2d cannot raytrace from a sensor outside its map
        for k in range(n):
            r = ranges[k]
            if not (r >= range_min and r < range_max):
                continue
            if legacy:
                rc = min(r, clear_range)
                cx1 = int(math.floor((sx + rc * math.cos(world_angles[k])) / res)) - ci
                cy1 = int(math.floor((sy + rc * math.sin(world_angles[k])) / res)) - cj
                _raytrace_clear_legacy(obs, cx0, cy0, cx1, cy1, max_cells, box)
                continue
            wx = sx + r * math.cos(world_angles[k])
            wy = sy + r * math.sin(world_angles[k])
            a = wx - sx
            b = wy - sy
            if wx < ox:
                t = (ox - sx) / a
                wx = ox
                wy = sy + b * t
            if wy < oy:
                t = (oy - sy) / b
                wx = sx + a * t
                wy = oy
            if wx > ex_max:
                t = (ex_max - sx) / a
                wx = ex_max - 0.001
                wy = sy + b * t
            if wy > ey_max:
                t = (ey_max - sy) / b
                wx = sx + a * t
                wy = ey_max - 0.001
            cx1 = int(math.floor(wx / res)) - ci
            cy1 = int(math.floor(wy / res)) - cj
            if not (0 <= cx1 < nx and 0 <= cy1 < ny):
                continue
            _raytrace_clear(obs, cx0, cy0, cx1, cy1, max_cells, xs, ys, box)
    for k in range(n):
        r = ranges[k]
        if not (r >= range_min and r < range_max and r < mark_range):
            continue
        ex = sx + r * math.cos(world_angles[k])
        ey = sy + r * math.sin(world_angles[k])
        cx1 = int(math.floor(ex / res)) - ci
        cy1 = int(math.floor(ey / res)) - cj
        if 0 <= cx1 < nx and 0 <= cy1 < ny:
            _set(obs, cx1, cy1, 254, box)
