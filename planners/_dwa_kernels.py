"""DWA's numba kernels (base_local_planner 1.16.7 with ``dwa: true``, as planners/dwa.py describes): the
4-connected distance grids (MapGrid), the footprint cells, the velocity samples and the rollout scoring.
cost is the local costmap, (ox, oy) its origin, res its cell size. Compiled (and cached) at import."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from barn_eval.nav.footprint import corner_cells_cs, edges_cost


@njit(cache=True)
def grid_distance(cost, seeds_x, seeds_y, out, queue, within):
    """MapGrid: 4-connected BFS distance (cells) from the seed cells; inscribed/lethal/unknown cells get
    nx*ny (obstacle) and are not expanded, unless marked in ``within`` (the cells under the robot, which
    findBestPath exempts in the path map); unreached cells keep nx*ny + 1. (Flat indexing.)"""
    grid_distance_box(cost, seeds_x, seeds_y, out, queue, within, 0, -1, 0, -1)


@njit(cache=True)
def grid_distance_box(cost, seeds_x, seeds_y, out, queue, within, i0, i1, j0, j1):
    """grid_distance, stopped once every expandable cell (cost < 253 or ``within``) of the box
    [i0, i1] x [j0, j1] has its distance (an empty box: never stopped early).

    The BFS is first-in first-out over unit steps, so a cell's distance is final when it is first
    reached: on the box's expandable cells the values equal the full search's, and every other box cell
    is >= nx*ny in both (obstacle, or not reached yet: both read as impossible). If an expandable box
    cell cannot be reached at all, the search runs to its end, as grid_distance. Cells outside the box
    may be left unreached: for a reader of the box only (the path map's rollouts)."""
    nx, ny = cost.shape
    n = nx * ny
    c = cost.ravel()
    wr = within.ravel()
    o = out.ravel()
    obstacle = float(n)
    unreached = obstacle + 1.0
    for k in range(n):
        o[k] = unreached
    i0, i1, j0, j1 = max(i0, 0), min(i1, nx - 1), max(j0, 0), min(j1, ny - 1)
    boxed = i0 <= i1 and j0 <= j1
    need = 0  # expandable box cells without a distance yet
    if boxed:
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                idx = i * ny + j
                if c[idx] < 253 or wr[idx] != 0:
                    need += 1
    head = 0
    tail = 0
    for k in range(seeds_x.shape[0]):
        i = seeds_x[k]
        j = seeds_y[k]
        if 0 <= i < nx and 0 <= j < ny:
            idx = i * ny + j
            if c[idx] != 255 and o[idx] != 0.0:
                o[idx] = 0.0
                queue[tail] = idx
                tail += 1
                if boxed and i0 <= i <= i1 and j0 <= j <= j1 and (c[idx] < 253 or wr[idx] != 0):
                    need -= 1
    if boxed and need == 0:
        return
    while head < tail:
        idx = queue[head]
        head += 1
        d = o[idx] + 1.0
        i = idx // ny
        j = idx - i * ny
        for m in range(4):
            if m == 0:
                if i == 0:
                    continue
                a = idx - ny
            elif m == 1:
                if i == nx - 1:
                    continue
                a = idx + ny
            elif m == 2:
                if j == 0:
                    continue
                a = idx - 1
            else:
                if j == ny - 1:
                    continue
                a = idx + 1
            if o[a] == unreached:
                if c[a] >= 253 and wr[a] == 0:
                    o[a] = obstacle
                else:
                    o[a] = d
                    queue[tail] = a
                    tail += 1
                    if boxed:
                        ai = a // ny
                        aj = a - ai * ny
                        if i0 <= ai <= i1 and j0 <= aj <= j1:
                            need -= 1
                            if need == 0:
                                return


@njit(cache=True)
def mark_footprint_cells(mask, ox, oy, res, corners, x, y, th):
    """mask = 1 on the cells of the filled footprint at (x, y, th): cell centres inside the rectangle
    ``corners`` (robot frame, centred) plus the cells of its corners (getFootprintCells with fill)."""
    nx, ny = mask.shape
    c = math.cos(th)
    s = math.sin(th)
    hx = 0.0
    hy = 0.0
    for k in range(corners.shape[0]):
        hx = max(hx, abs(corners[k, 0]))
        hy = max(hy, abs(corners[k, 1]))
    r = math.hypot(hx, hy) + res
    i0 = max(0, int(math.floor((x - r - ox) / res)))
    i1 = min(nx - 1, int(math.floor((x + r - ox) / res)))
    j0 = max(0, int(math.floor((y - r - oy) / res)))
    j1 = min(ny - 1, int(math.floor((y + r - oy) / res)))
    for i in range(i0, i1 + 1):
        px = ox + (i + 0.5) * res - x
        for j in range(j0, j1 + 1):
            py = oy + (j + 0.5) * res - y
            u = c * px + s * py
            v = -s * px + c * py
            if abs(u) <= hx + 0.5 * res and abs(v) <= hy + 0.5 * res:
                mask[i, j] = 1


@njit(cache=True)
def nonzero_table_box(cost, bi0, bi1, bj0, bj1):
    """Summed-area table of (cost != 0) on the window cost[bi0:bi1 + 1, bj0:bj1 + 1] (clipped to the map):
    sat[i, j] = number of non-zero cells in cost[bi0:bi0 + i, bj0:bj0 + j]; returns (sat, bi0, bj0) clipped."""
    nx, ny = cost.shape
    bi0, bj0 = max(bi0, 0), max(bj0, 0)
    bi1, bj1 = min(bi1, nx - 1), min(bj1, ny - 1)
    mi, mj = max(bi1 - bi0 + 1, 0), max(bj1 - bj0 + 1, 0)
    sat = np.zeros((mi + 1, mj + 1), dtype=np.int32)
    for i in range(mi):
        row = 0
        for j in range(mj):
            if cost[bi0 + i, bj0 + j] != 0:
                row += 1
            sat[i + 1, j + 1] = sat[i, j + 1] + row
    return sat, bi0, bj0


@njit(cache=True)
def _all_free(sat, bi0, bj0, ox, oy, res, x, y, r):
    """True if every cell within the square of half-side r around (x, y) lies in the window of ``sat``
    (nonzero_table_box's, from cell (bi0, bj0): on the map) and costs 0. False otherwise, also when the
    square leaves the window: the caller then rasterises the footprint (the exact answer either way)."""
    i0 = int(math.floor((x - r - ox) / res)) - bi0
    i1 = int(math.floor((x + r - ox) / res)) - bi0
    j0 = int(math.floor((y - r - oy) / res)) - bj0
    j1 = int(math.floor((y + r - oy) / res)) - bj0
    if i0 < 0 or j0 < 0 or i1 + 1 >= sat.shape[0] or j1 + 1 >= sat.shape[1]:
        return False
    return sat[i1 + 1, j1 + 1] - sat[i0, j1 + 1] - sat[i1 + 1, j0] + sat[i0, j0] == 0


@njit(cache=True)
def _new_vel(vg, vi, a, dt):
    if vg >= vi:
        return min(vg, vi + a * dt)
    return max(vg, vi - a * dt)


@njit(cache=True)
def score_rollouts(cost, ox, oy, res, pdist, gdist, corners, x, y, th, vx, vth, samp_v, samp_w,
                   acc_x, acc_th, sim_time, sim_gran, ang_gran, pscale, gscale, oscale, out_cost, out_end):
    """generateTrajectory for every sample; out_cost: >= 0 cost, -1 off the map or footprint on a lethal cell,
    -2 a point whose path or goal distance is impossible (each checked at every step, in that order).

    A pose whose whole circumscribing square holds only zero-cost cells (a summed-area-table query)
    scores footprint cost 0 without rasterising the footprint, and a pose whose corner cells are the last
    costed pose's reuses its cost (footprintCost is a function of the corner cells): the same values,
    found faster."""
    score_rollouts_pruned(cost, ox, oy, res, pdist, gdist, corners, x, y, th, vx, vth, samp_v, samp_w, acc_x,
                          acc_th, sim_time, sim_gran, ang_gran, pscale, gscale, oscale, out_cost, out_end, -1)


@njit(cache=True)
def score_rollouts_pruned(cost, ox, oy, res, pdist, gdist, corners, x, y, th, vx, vth, samp_v, samp_w,
                          acc_x, acc_th, sim_time, sim_gran, ang_gran, pscale, gscale, oscale, out_cost, out_end,
                          n_fwd):
    """score_rollouts, leaving unfinished the rollouts that cannot be chosen (``n_fwd`` >= 0: the samples
    are ``n_fwd`` forward ones, then in-place rotations, then the backup, as sample_grid orders them).

    A cost is pdist + gdist + oscale * occ with every term >= 0 and occ a running maximum, so
    ``oscale * occ`` bounds it from below as soon as it is known (float addition of non-negative terms
    is monotone). findBestPath takes a forward sample only if it costs strictly less than every earlier
    one, and a rotation only if it costs no more than the best so far, which is at most the best
    forward cost. So a forward rollout stops, scoring +inf, once its bound reaches the lowest valid
    forward cost before it; a rotation once its bound exceeds the lowest valid forward cost; the
    backup (the last sample, whose -1 / -2 decides the escape) is always finished. Every finished cost
    equals score_rollouts'; the chosen sample is the same (``n_fwd`` = -1: nothing is pruned)."""
    nx, ny = cost.shape
    impossible = float(nx * ny)
    rc = 0.0
    for k in range(corners.shape[0]):
        rc = max(rc, math.hypot(corners[k, 0], corners[k, 1]))
    rc += res
    # the zero-cost shortcut's table only where a rollout can go: no pose is farther from (x, y) than
    # sim_time x the fastest speed of its ramp (between vx and the sample's), plus the square's half-side
    vfast = abs(vx)
    for s in range(samp_v.shape[0]):
        vfast = max(vfast, abs(samp_v[s]))
    reach = sim_time * vfast + rc + 2.0 * res
    sat, bi0, bj0 = nonzero_table_box(cost, int(math.floor((x - reach - ox) / res)),
                                      int(math.floor((x + reach - ox) / res)),
                                      int(math.floor((y - reach - oy) / res)),
                                      int(math.floor((y + reach - oy) / res)))
    nc = corners.shape[0]
    mx = np.empty(nc, dtype=np.int64)
    my = np.empty(nc, dtype=np.int64)
    pmx = np.full(nc, -1, dtype=np.int64)  # the corner cells of the last footprint costed, and its cost
    pmy = np.full(nc, -1, dtype=np.int64)
    pfc = 0
    best = math.inf  # the lowest valid forward cost so far
    last = samp_v.shape[0] - 1
    for s in range(samp_v.shape[0]):
        vs = samp_v[s]
        ws = samp_w[s]
        steps = int(max(abs(vs) * sim_time / sim_gran, abs(ws) / ang_gran) + 0.5)
        if steps == 0:
            steps = 1
        dt = sim_time / steps
        xi, yi, ti = x, y, th
        vi, wi = vx, vth
        occ = 0.0
        pd = 0.0
        gd = 0.0
        result = 0.0
        prune = n_fwd >= 0 and s != last and best < math.inf
        forward = s < n_fwd
        for _ in range(steps):
            ci = int(math.floor((xi - ox) / res))
            cj = int(math.floor((yi - oy) / res))
            if ci < 0 or cj < 0 or ci >= nx or cj >= ny:
                result = -1.0
                break
            ct = math.cos(ti)  # one cosine and sine a pose, for the footprint and the motion alike
            st = math.sin(ti)
            if _all_free(sat, bi0, bj0, ox, oy, res, xi, yi, rc):
                fc = 0
            elif not corner_cells_cs(nx, ny, ox, oy, res, corners, xi, yi, ct, st, mx, my):
                fc = -1
            else:  # the cost is a function of the corner cells: consecutive poses often share them
                same = True
                for k in range(nc):
                    if mx[k] != pmx[k] or my[k] != pmy[k]:
                        same = False
                if not same:
                    pfc = edges_cost(cost, mx, my)
                    pmx[:] = mx
                    pmy[:] = my
                fc = pfc
            if fc < 0:
                result = -1.0
                break
            occ = max(occ, float(fc), float(cost[ci, cj]))
            if prune:
                bound = oscale * occ
                if bound > best or (forward and bound == best):
                    result = math.inf
                    break
            pd = pdist[ci, cj]
            gd = gdist[ci, cj]
            if pd >= impossible or gd >= impossible:  # a point with no clear path to the goal
                result = -2.0
                break
            out_end[s, 0] = xi
            out_end[s, 1] = yi
            out_end[s, 2] = ti
            vi = _new_vel(vs, vi, acc_x, dt)
            wi = _new_vel(ws, wi, acc_th, dt)
            xi += vi * ct * dt
            yi += vi * st * dt
            ti += wi * dt
        if result != 0.0:  # -1, -2, or +inf (pruned)
            out_cost[s] = result
        else:
            c = pscale * pd + gscale * gd + oscale * occ
            out_cost[s] = c
            if forward and c < best:
                best = c


@njit(cache=True)
def sample_grid(min_vx, dvx, nvx, min_vth, dth, nth, min_in_place, escape_vel, forward):
    """createTrajectories' samples: per vx = min_vx + i dvx, w = 0 first, then min_vth + j dth for j < nth - 1
    (when ``forward``); then the in-place rotations min_vth + i dth, raised to min_in_place in magnitude;
    then the backup. Returns (v, w, number of forward samples, the raw rotation speeds)."""
    n_fwd = nvx * nth if forward else 0
    sv = np.empty(n_fwd + nth + 1)
    sw = np.empty(n_fwd + nth + 1)
    rot = np.empty(nth)
    k = 0
    if forward:
        for i in range(nvx):
            vx = min_vx + i * dvx
            sv[k] = vx
            sw[k] = 0.0
            k += 1
            for j in range(nth - 1):
                sv[k] = vx
                sw[k] = min_vth + j * dth
                k += 1
    for i in range(nth):
        th = min_vth + i * dth
        rot[i] = th
        sv[k] = 0.0
        sw[k] = max(th, min_in_place) if th > 0 else min(th, -min_in_place)
        k += 1
    sv[k] = escape_vel
    sw[k] = 0.0
    return sv, sw, n_fwd, rot


def _warm_up() -> None:
    cost = np.zeros((16, 16), dtype=np.uint8)
    d = np.zeros((16, 16))
    grid_distance(cost, np.array([3]), np.array([3]), d, np.empty(256, dtype=np.int64), np.zeros((16, 16), np.uint8))
    grid_distance_box(cost, np.array([3]), np.array([3]), d, np.empty(256, dtype=np.int64), np.zeros((16, 16), np.uint8),
                      2, 5, 2, 5)
    mark_footprint_cells(np.zeros((16, 16), np.uint8), 0.0, 0.0, 0.05, np.array([[0.1, 0.1], [-0.1, 0.1],
                         [-0.1, -0.1], [0.1, -0.1]]), 0.4, 0.4, 0.3)
    sample_grid(0.0, 0.1, 2, -1.0, 0.5, 3, 0.3, -0.5, True)
    corners = np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]])
    score_rollouts(cost, 0.0, 0.0, 0.05, d, d, corners, 0.4, 0.4, 0.0, 0.0, 0.0, np.array([0.1]), np.array([0.0]),
                   10.0, 20.0, 0.1, 0.02, 0.02, 1.0, 1.0, 1.0, np.zeros(1), np.zeros((1, 3)))
    score_rollouts_pruned(cost, 0.0, 0.0, 0.05, d, d, corners, 0.4, 0.4, 0.0, 0.0, 0.0, np.array([0.1, -0.1]),
                          np.array([0.0, 0.0]), 10.0, 20.0, 0.1, 0.02, 0.02, 1.0, 1.0, 1.0, np.zeros(2),
                          np.zeros((2, 3)), 1)


_warm_up()
