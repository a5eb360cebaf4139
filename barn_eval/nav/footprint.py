"""Footprint rasterisation as navigation 1.16.7 does it (numba kernels).

- :func:`footprint_cost` is base_local_planner's ``CostmapModel::footprintCost``: the highest cost on
  the cells of the footprint's edges, each edge rasterised by base_local_planner's ``LineIterator``
  from corner cell to corner cell (the closing edge included); -1 as soon as an edge cell is lethal
  (254) or unknown (255), or a corner lies off the map (``worldToMap`` fails).
- :func:`fill_polygon` is costmap_2d's ``Costmap2D::convexFillCells`` (the cells ObstacleLayer's
  footprint clearing sets free, ``setConvexPolygonCost``): the outline cells of the polygon by
  costmap_2d's ``raytraceLine`` (Bresenham with both ends), sorted by x as its gnome sort does
  (stably), then every column from its lowest to its highest outline cell.

Both break ties between two equally near cells the way their sources do (the minor coordinate
steps when the accumulated error reaches the major delta), which a textbook Bresenham does not.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from barn_eval.nav.raytrace import raytrace_cells

_UNBOUNDED = 1e18  # raytraceLine's default max_length (UINT_MAX): the whole segment


@njit(cache=True)
def line_cost(cost, x0, y0, x1, y1):
    """CostmapModel::lineCost over LineIterator(x0, y0, x1, y1): the highest cost, -1 on a lethal or
    unknown cell (or a cell off the map)."""
    nx, ny = cost.shape
    dx = abs(x1 - x0)
    dy = abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    if dx >= dy:
        den, num, numadd, npix = dx, dx // 2, dy, dx
    else:
        den, num, numadd, npix = dy, dy // 2, dx, dy
    x, y = x0, y0
    best = 0
    for _ in range(npix + 1):
        if x < 0 or y < 0 or x >= nx or y >= ny:
            return -1
        c = cost[x, y]
        if c >= 254:
            return -1
        if c > best:
            best = c
        num += numadd
        if num >= den:
            num -= den
            if dx >= dy:
                y += sy
            else:
                x += sx
        if dx >= dy:
            x += sx
        else:
            y += sy
    return best


@njit(cache=True)
def corner_cells_cs(nx, ny, ox, oy, res, corners, x, y, c, s, mx, my):
    """The map cells (mx, my) of the polygon's corners at pose (x, y) with heading cosine / sine (c, s),
    by Costmap2D::worldToMap (truncation from the origin); False as soon as one lies off the map."""
    for k in range(corners.shape[0]):
        wx = x + c * corners[k, 0] - s * corners[k, 1]
        wy = y + s * corners[k, 0] + c * corners[k, 1]
        if wx < ox or wy < oy:
            return False
        mx[k] = int((wx - ox) / res)
        my[k] = int((wy - oy) / res)
        if mx[k] >= nx or my[k] >= ny:
            return False
    return True


@njit(cache=True)
def corner_cells(nx, ny, ox, oy, res, corners, x, y, th, mx, my):
    """:func:`corner_cells_cs` at heading ``th``."""
    return corner_cells_cs(nx, ny, ox, oy, res, corners, x, y, math.cos(th), math.sin(th), mx, my)


@njit(cache=True)
def edges_cost(cost, mx, my):
    """The highest lineCost over the polygon's edges between corner cells (mx, my); -1 on a lethal cell."""
    n = mx.shape[0]
    best = 0
    for k in range(n):
        j = k + 1 if k + 1 < n else 0
        lc = line_cost(cost, mx[k], my[k], mx[j], my[j])
        if lc < 0:
            return -1
        if lc > best:
            best = lc
    return best


@njit(cache=True)
def footprint_cost(cost, ox, oy, res, corners, x, y, th):
    """CostmapModel::footprintCost of the polygon ``corners`` (robot frame) at pose (x, y, th) on the
    map of origin (ox, oy): -1 when an edge touches a lethal / unknown cell or a corner is off the map."""
    nx, ny = cost.shape
    n = corners.shape[0]
    mx = np.empty(n, dtype=np.int64)
    my = np.empty(n, dtype=np.int64)
    if not corner_cells(nx, ny, ox, oy, res, corners, x, y, th, mx, my):
        return -1
    return edges_cost(cost, mx, my)


@njit(cache=True)
def fill_polygon(mask, ox, oy, res, corners, x, y, th):
    """Costmap2D::setConvexPolygonCost(polygon, FREE) on a 0/1 mask: mask = 1 on the cells that
    convexFillCells yields for the polygon ``corners`` (robot frame) at pose (x, y, th). Returns the
    number of cells marked, or -1 (nothing marked) when a corner lies off the map, as the source
    then fills nothing."""
    return _fill_polygon(mask, ox, oy, res, corners, x, y, th, np.empty(4, dtype=np.int64))


@njit(cache=True)
def _fill_polygon(mask, ox, oy, res, corners, x, y, th, box):
    """:func:`fill_polygon`, with the corner cells' bounds (i0, i1, j0, j1, inclusive: they hold every
    marked cell) written to ``box`` when the corners lie on the map."""
    nx, ny = mask.shape
    n = corners.shape[0]
    mx = np.empty(n, dtype=np.int64)
    my = np.empty(n, dtype=np.int64)
    if not corner_cells(nx, ny, ox, oy, res, corners, x, y, th, mx, my):
        return -1
    box[0], box[1], box[2], box[3] = mx.min(), mx.max(), my.min(), my.max()
    if n < 3:
        return 0
    cap = 0
    for k in range(n):
        j = k + 1 if k + 1 < n else 0
        cap += max(abs(mx[j] - mx[k]), abs(my[j] - my[k])) + 1
    xs = np.empty(cap, dtype=np.int64)
    ys = np.empty(cap, dtype=np.int64)
    m = 0
    for k in range(n):
        j = k + 1 if k + 1 < n else 0
        m = raytrace_cells(mx[k], my[k], mx[j], my[j], _UNBOUNDED, xs, ys, m)
    # the source's sort: swap neighbours out of x order, step back after a swap (stable)
    i = 0
    while i < m - 1:
        if xs[i] > xs[i + 1]:
            tx, ty = xs[i], ys[i]
            xs[i], ys[i] = xs[i + 1], ys[i + 1]
            xs[i + 1], ys[i + 1] = tx, ty
            if i > 0:
                i -= 1
        else:
            i += 1
    count = 0
    for k in range(m):  # the outline cells themselves
        if mask[xs[k], ys[k]] == 0:
            mask[xs[k], ys[k]] = 1
            count += 1
    i = 0
    min_x = xs[0]
    max_x = xs[m - 1]
    for col in range(min_x, max_x + 1):
        if i >= m - 1:
            break
        if ys[i] < ys[i + 1]:
            lo_x, lo_y, hi_y = xs[i], ys[i], ys[i + 1]
        else:
            lo_x, lo_y, hi_y = xs[i + 1], ys[i + 1], ys[i]
        i += 2
        while i < m and xs[i] == col:
            if ys[i] < lo_y:
                lo_y = ys[i]
            elif ys[i] > hi_y:
                hi_y = ys[i]
            i += 1
        for yy in range(lo_y, hi_y):  # the source fills (col, y) for y in [min, max) of the column
            if mask[col, yy] == 0:
                mask[col, yy] = 1
                count += 1
        _ = lo_x
    return count


@njit(cache=True)
def clear_polygon(obs, mask, ox, oy, res, corners, x, y, th, box):
    """Footprint clearing on an obstacle grid: :func:`fill_polygon` on the scratch ``mask`` (all 0), then
    obs = 0 on its cells and the mask reset there. ``box`` gets the corner cells' bounds (i0, i1, j0,
    j1, inclusive), which hold every marked cell. Returns how many cells of 254 or more it freed."""
    if _fill_polygon(mask, ox, oy, res, corners, x, y, th, box) <= 0:
        return 0
    i0, i1, j0, j1 = box[0], box[1], box[2], box[3]
    wiped = 0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            if mask[i, j]:
                if obs[i, j] >= 254:
                    wiped += 1
                obs[i, j] = 0
                mask[i, j] = 0
    return wiped


def fill_polygon_reference(shape, ox, oy, res, corners, x, y, th) -> np.ndarray:
    """The same cells by a slow, plain transcription of convexFillCells (lists, no numba): the oracle
    of the tests."""
    nx, ny = shape
    c, s = math.cos(th), math.sin(th)
    poly = []
    for cx, cy in corners:
        wx, wy = x + c * cx - s * cy, y + s * cx + c * cy
        if wx < ox or wy < oy:
            return np.zeros(shape, dtype=np.uint8)
        mxx, myy = int((wx - ox) / res), int((wy - oy) / res)
        if mxx >= nx or myy >= ny:
            return np.zeros(shape, dtype=np.uint8)
        poly.append((mxx, myy))
    cells = []

    def ray(a, b):
        (x0, y0), (x1, y1) = a, b
        dx, dy = x1 - x0, y1 - y0
        sgx, sgy = (1 if dx > 0 else -1), (1 if dy > 0 else -1)
        px, py = x0, y0
        if abs(dx) >= abs(dy):
            e = abs(dx) // 2
            for _ in range(abs(dx)):
                cells.append((px, py))
                px += sgx
                e += abs(dy)
                if e >= abs(dx):
                    py += sgy
                    e -= abs(dx)
        else:
            e = abs(dy) // 2
            for _ in range(abs(dy)):
                cells.append((px, py))
                py += sgy
                e += abs(dx)
                if e >= abs(dy):
                    px += sgx
                    e -= abs(dy)
        cells.append((px, py))

    for k in range(len(poly)):
        ray(poly[k], poly[(k + 1) % len(poly)])
    outline = sorted(cells, key=lambda p: p[0])  # Python's sort is stable, as the source's is
    out = list(outline)
    i = 0
    for col in range(outline[0][0], outline[-1][0] + 1):
        if i >= len(outline) - 1:
            break
        a, b = outline[i], outline[i + 1]
        lo, hi = (a, b) if a[1] < b[1] else (b, a)
        i += 2
        while i < len(outline) and outline[i][0] == col:
            if outline[i][1] < lo[1]:
                lo = outline[i]
            elif outline[i][1] > hi[1]:
                hi = outline[i]
            i += 1
        out += [(col, yy) for yy in range(lo[1], hi[1])]
    mask = np.zeros(shape, dtype=np.uint8)
    for px, py in out:
        mask[px, py] = 1
    return mask


def _warm_up() -> None:
    cost = np.zeros((16, 16), dtype=np.uint8)
    sq = np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]])
    footprint_cost(cost, 0.0, 0.0, 0.05, sq, 0.4, 0.4, 0.3)
    fill_polygon(np.zeros((16, 16), np.uint8), 0.0, 0.0, 0.05, sq, 0.4, 0.4, 0.3)


_warm_up()

__all__ = ["fill_polygon", "fill_polygon_reference", "footprint_cost", "line_cost"]
