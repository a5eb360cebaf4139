"""navfn's wavefront, resumable: the search of :func:`barn_eval.nav.navfn._potential`, logged so that the
next search on nearly the same costs starts where the two searches part, with the same result.

Why this is exact. The search settles cells in heap order, and each settle reads the navfn costs of
the 4 neighbours of the cell it settles, nothing else of the inputs (the potentials it reads are its
own state). Two searches from the same goal therefore do the same heap operations, pop for pop,
until the first settle of a cell next to a cell whose cost differs between them (the cost arrays
compared in the map's cell frame, a cell outside a search window counting as forbidden, the robot's
cleared cell counting as cleared). Before that settle, D, their whole state (potentials, settled
cells, heap) is identical. So a search is logged: the settle order of every cell, each potential
write with the value it replaced, and a copy of the heap every ``CHECKPOINT`` settles. The next
search finds D by comparing its costs with the logged ones, rolls the state back to the last heap copy
at or before D (undoing the writes after it) and runs on from there with its own costs: the same
pops, the same writes, the same potentials as a search from scratch. When its start was settled
before D, no search runs at all: the steepest descent sees only cells settled before the start
(every other cell's potential is at least the start's), so it is taken over the logged potentials
masked to those cells. Tested against the plain search on random and on real BARN costmap sequences
(tests/test_navfn_incremental.py).

The heap is the one of navfn.py (same push and pop code, so the same order among equal keys); the
search runs in the map's cell frame (``I, J``) inside a window ``[x0, x1) x [y0, y1)``, whose costs
are a window-local int16 array, its border forbidden as navfn.py does it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

COST_NEUTRAL = 50
COST_OBS = 254  # forbidden in the navfn cost array
POT_HIGH = 1.0e10
NOT_SET = np.iinfo(np.int32).max  # order of a cell not settled
CHECKPOINT = 512  # settles between two heap copies

@njit(cache=True)
def _heap_push(hk, hv, n, key, val):
    """Push (key, val) on the binary min-heap hk/hv of size n; the size after. The sift moves a hole up
    instead of swapping: the same array as swapping parent and child while the parent is larger."""
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= key:
            break
        hk[i] = hk[p]
        hv[i] = hv[p]
        i = p
    hk[i] = key
    hv[i] = val
    return n + 1


@njit(cache=True)
def _heap_pop(hk, hv, n):
    """(key, val, size after) of the heap's top. The last entry sifts down as a hole (the same array as
    swapping it with its smaller child, the right one only when strictly smaller, while it is larger)."""
    key = hk[0]
    val = hv[0]
    n -= 1
    lk = hk[n]
    lv = hv[n]
    i = 0
    while True:
        lft = 2 * i + 1
        if lft >= n:
            break
        m = lft
        if lft + 1 < n and hk[lft + 1] < hk[lft]:
            m = lft + 1
        if lk <= hk[m]:
            break
        hk[i] = hk[m]
        hv[i] = hv[m]
        i = m
    hk[i] = lk
    hv[i] = lv
    return key, val, n


# status codes of _run
REACHED, EXHAUSTED, FULL = 0, 1, 2


@njit(cache=True)
def _wave(pot, costs, x0, y0, x1, y1, a, b):
    """navfn's updateCell: the planar-wave potential of cell (a, b) from its 4 neighbours, in the map
    frame, window [x0, x1) x [y0, y1) (costs window-local)."""
    lft = pot[a - 1, b] if a > x0 else POT_HIGH
    rgt = pot[a + 1, b] if a < x1 - 1 else POT_HIGH
    dwn = pot[a, b - 1] if b > y0 else POT_HIGH
    up_ = pot[a, b + 1] if b < y1 - 1 else POT_HIGH
    tc = min(lft, rgt)
    ta = min(dwn, up_)
    hf = float(costs[a - x0, b - y0])
    dc = tc - ta
    if dc < 0:
        dc = -dc
        ta = tc
    if dc >= hf:
        return ta + hf
    d = dc / hf
    v = -0.2301 * d * d + 0.5307 * d + 0.7040
    return ta + hf * v


@njit(cache=True)
def _expand(costs, x0, y0, x1, y1, i, j, pot, order, hk, hv, n, ny_map, w_cell, w_prev, nw):
    """The neighbour updates of settled cell (i, j): navfn.py's inner loop, each write logged.
    Returns (heap size, write count); write count -1 when a buffer is full."""
    for k in range(4):
        if k == 0:
            a, b = i - 1, j
        elif k == 1:
            a, b = i + 1, j
        elif k == 2:
            a, b = i, j - 1
        else:
            a, b = i, j + 1
        if a < x0 or b < y0 or a >= x1 or b >= y1 or order[a, b] != NOT_SET or costs[a - x0, b - y0] >= COST_OBS:
            continue
        p = _wave(pot, costs, x0, y0, x1, y1, a, b)
        if p < pot[a, b]:
            if n >= hk.shape[0] or nw >= w_cell.shape[0]:
                return n, -1
            w_cell[nw] = a * ny_map + b
            w_prev[nw] = pot[a, b]
            nw += 1
            pot[a, b] = p
            n = _heap_push(hk, hv, n, p, a * ny_map + b)
    return n, nw


@njit(cache=True)
def _run(costs, x0, y0, x1, y1, si, sj, pot, order, hk, hv, n, nset, ny_map, pops, wstart, w_cell, w_prev, nw,
         snap_k, snap_v, snap_off, snap_n, nsnap, expand_i, expand_j):
    """Run the search on from its state (heap of size n, nset cells settled, nw writes, nsnap heap
    copies) until (si, sj) is settled or the heap is empty. ``expand_i >= 0``: first do the neighbour
    updates of that cell, settled last (a search resumed where it stopped).

    Returns (status, n, nset, nw, nsnap)."""
    if expand_i >= 0:
        n, nw = _expand(costs, x0, y0, x1, y1, expand_i, expand_j, pot, order, hk, hv, n, ny_map,
                        w_cell, w_prev, nw)
        if nw < 0:
            return FULL, n, nset, nw, nsnap
        if nset % CHECKPOINT == 0:
            nsnap = _snapshot(nset, hk, hv, n, snap_k, snap_v, snap_off, snap_n, nsnap)
    while n > 0:
        key, idx, n = _heap_pop(hk, hv, n)
        i = idx // ny_map
        j = idx - i * ny_map
        if order[i, j] != NOT_SET or key > pot[i, j]:
            continue
        order[i, j] = nset
        pops[nset] = idx
        wstart[nset] = nw  # the writes of this settle's expansion start here
        nset += 1
        if i == si and j == sj:
            return REACHED, n, nset, nw, nsnap
        n, nw = _expand(costs, x0, y0, x1, y1, i, j, pot, order, hk, hv, n, ny_map, w_cell, w_prev, nw)
        if nw < 0:
            return FULL, n, nset, nw, nsnap
        if nset % CHECKPOINT == 0:
            nsnap = _snapshot(nset, hk, hv, n, snap_k, snap_v, snap_off, snap_n, nsnap)
    return EXHAUSTED, n, nset, nw, nsnap


@njit(cache=True)
def _snapshot(nset, hk, hv, n, snap_k, snap_v, snap_off, snap_n, nsnap):
    """A heap copy as the state before settle ``nset`` when nset is a multiple of CHECKPOINT (copy
    number nset // CHECKPOINT); none when the copy buffer is full (a later resume starts earlier)."""
    if nset % CHECKPOINT != 0 or nset // CHECKPOINT != nsnap:
        return nsnap
    off = snap_off[nsnap]
    if nsnap + 1 >= snap_off.shape[0] or off + n > snap_k.shape[0]:
        return nsnap
    snap_k[off:off + n] = hk[:n]
    snap_v[off:off + n] = hv[:n]
    snap_n[nsnap] = n
    snap_off[nsnap + 1] = off + n
    return nsnap + 1


@njit(cache=True)
def _rollback(c, pot, order, pops, nset, wstart, w_cell, w_prev, nw, ny_map):
    """Undo the settles from ``c`` on and the writes they made; returns the write count left."""
    keep = wstart[c] if c < nset else nw
    while nw > keep:
        nw -= 1
        idx = w_cell[nw]
        i = idx // ny_map
        pot[i, idx - i * ny_map] = w_prev[nw]
    for k in range(c, nset):
        idx = pops[k]
        i = idx // ny_map
        order[i, idx - i * ny_map] = NOT_SET
    return nw


@njit(cache=True)
def _clear(pot, order, pops, nset, w_cell, nw, ny_map):
    """Every cell the logged search touched back to untouched (POT_HIGH, not settled)."""
    for k in range(nw):
        idx = w_cell[k]
        i = idx // ny_map
        pot[i, idx - i * ny_map] = POT_HIGH
    for k in range(nset):
        idx = pops[k]
        i = idx // ny_map
        order[i, idx - i * ny_map] = NOT_SET
        pot[i, idx - i * ny_map] = POT_HIGH


@njit(cache=True)
def _near(order, a, b, d):
    """min(d, the settle numbers of the 4 neighbours of cell (a, b))."""
    nxm, nym = order.shape
    if a > 0 and order[a - 1, b] < d:
        d = order[a - 1, b]
    if a < nxm - 1 and order[a + 1, b] < d:
        d = order[a + 1, b]
    if b > 0 and order[a, b - 1] < d:
        d = order[a, b - 1]
    if b < nym - 1 and order[a, b + 1] < d:
        d = order[a, b + 1]
    return d


@njit(cache=True)
def _outside(costs, x0, y0, ix0, iy0, ix1, iy1, order, d):
    """``d`` lowered by the cells of window costs ``costs`` at (x0, y0) outside the rectangle
    [ix0, ix1) x [iy0, iy1) that are not forbidden (forbidden in the other search: changed)."""
    w, h = costs.shape
    for u in range(w):
        a = x0 + u
        inside_a = ix0 <= a < ix1
        for v in range(h):
            if inside_a and iy0 <= y0 + v < iy1:
                continue
            if costs[u, v] != COST_OBS:
                d = _near(order, a, y0 + v, d)
    return d


@njit(cache=True)
def first_divergence(old, ox0, oy0, ox1, oy1, new, nx0, ny0, nx1, ny1, order):
    """D: the first settle of the logged search (``order``) next to a cell whose cost differs between
    the logged window costs ``old`` and the new ``new`` (outside its window a cell is forbidden);
    NOT_SET when none does."""
    d = NOT_SET
    ix0, iy0 = max(ox0, nx0), max(oy0, ny0)
    ix1, iy1 = min(ox1, nx1), min(oy1, ny1)
    for a in range(ix0, ix1):
        for b in range(iy0, iy1):
            if old[a - ox0, b - oy0] != new[a - nx0, b - ny0]:
                d = _near(order, a, b, d)
    if ix0 >= ix1 or iy0 >= iy1:  # no overlap: every cell of either window is outside the other
        ix0 = ix1 = iy0 = iy1 = 0
    d = _outside(old, ox0, oy0, ix0, iy0, ix1, iy1, order, d)
    return _outside(new, nx0, ny0, ix0, iy0, ix1, iy1, order, d)


@njit(cache=True)
def descend(pot, order, limit, x0, y0, x1, y1, si, sj, gi, gj, max_len):
    """navfn.py's _descend over the cells settled at or before ``limit`` (any other cell counts as
    POT_HIGH), in the map frame inside the window; (k, 2) window-local cells, empty on failure."""
    out = np.empty((max_len, 2), dtype=np.int64)
    i, j = si, sj
    out[0, 0] = i - x0
    out[0, 1] = j - y0
    n = 1
    while not (i == gi and j == gj):
        best = pot[i, j] if order[i, j] <= limit else POT_HIGH
        bi, bj = -1, -1
        for a in range(i - 1, i + 2):
            for b in range(j - 1, j + 2):
                if a < x0 or b < y0 or a >= x1 or b >= y1 or (a == i and b == j):
                    continue
                p = pot[a, b] if order[a, b] <= limit else POT_HIGH
                if p < best:
                    best = p
                    bi, bj = a, b
        if bi < 0 or n >= max_len:
            return out[:0]
        i, j = bi, bj
        out[n, 0] = i - x0
        out[n, 1] = j - y0
        n += 1
    return out[:n]


class Search:
    """The logged search of one map frame (nx x ny cells) and the state it leaves, for the next one."""

    def __init__(self, nx: int, ny: int):
        self.nx, self.ny = nx, ny
        n = nx * ny
        self.pot = np.full((nx, ny), POT_HIGH)
        self.order = np.full((nx, ny), NOT_SET, dtype=np.int32)
        self.hk = np.empty(4 * n + 8, dtype=np.float64)
        self.hv = np.empty(4 * n + 8, dtype=np.int64)
        self.pops = np.empty(n, dtype=np.int64)
        self.w_cell = np.empty(0, dtype=np.int64)
        self.w_prev = np.empty(0, dtype=np.float64)
        self.wstart = np.empty(n + 1, dtype=np.int64)  # per settle: the write count its expansion starts at
        self.snap_k = np.empty(1 << 19, dtype=np.float64)
        self.snap_v = np.empty(1 << 19, dtype=np.int64)
        self.snap_off = np.zeros(n // CHECKPOINT + 2, dtype=np.int64)
        self.snap_n = np.zeros(n // CHECKPOINT + 2, dtype=np.int64)
        self.held = False  # whether a logged search is held
        self.costs = None  # its window costs, window (x0, y0, x1, y1), goal cell, status and counters
        self.window = (0, 0, 0, 0)
        self.goal = (-1, -1)
        self.status = EXHAUSTED
        self.n = self.nset = self.nw = self.nsnap = 0
        self.reused = 0  # settles taken over from the log instead of recomputed (a statistic)

    def _reserve(self, cells: int) -> None:
        need = 4 * cells + 8
        if self.w_cell.shape[0] < need:
            for name, dt in (("w_cell", np.int64), ("w_prev", np.float64)):
                old = getattr(self, name)
                new = np.empty(need, dtype=dt)
                new[:self.nw] = old[:self.nw]
                setattr(self, name, new)

    def _fresh(self, gi: int, gj: int) -> None:
        _clear(self.pot, self.order, self.pops, self.nset, self.w_cell, self.nw, self.ny)
        self.w_cell[0] = gi * self.ny + gj
        self.w_prev[0] = POT_HIGH
        self.pot[gi, gj] = 0.0
        self.n = _heap_push(self.hk, self.hv, 0, 0.0, gi * self.ny + gj)
        self.nset, self.nw, self.nsnap = 0, 1, 0
        self.nsnap = _snapshot(0, self.hk, self.hv, self.n, self.snap_k, self.snap_v, self.snap_off,
                               self.snap_n, 0)

    def _restore(self, cp: int) -> None:
        c = cp * CHECKPOINT
        self.reused += c
        self.nw = _rollback(c, self.pot, self.order, self.pops, self.nset, self.wstart, self.w_cell, self.w_prev,
                            self.nw, self.ny)
        off, n = int(self.snap_off[cp]), int(self.snap_n[cp])
        self.hk[:n] = self.snap_k[off:off + n]
        self.hv[:n] = self.snap_v[off:off + n]
        self.n, self.nset, self.nsnap = n, c, cp + 1

    def run(self, costs: np.ndarray, x0: int, y0: int, start: tuple[int, int], goal: tuple[int, int]) -> int | None:
        """The search from ``goal`` until ``start`` is settled (map-frame cells) on window costs ``costs``
        (int16, robot cell cleared) at (x0, y0); the settle number of the start, or None if it is
        never reached. Afterwards :func:`descend` with that limit gives the plan."""
        w, h = costs.shape
        x1, y1 = x0 + w, y0 + h
        si, sj = start
        gi, gj = goal
        expand_i = expand_j = -1
        if self.held and (gi, gj) == self.goal:
            d = first_divergence(self.costs, *self.window, costs, x0, y0, x1, y1, self.order)
            o = int(self.order[si, sj])
            if o != NOT_SET and o <= d:  # settled before the searches part: nothing to run
                self.reused += o
                return o
            if self.status == REACHED and d >= self.nset - 1:  # run on from where it stopped
                self.reused += self.nset
                k = int(self.pops[self.nset - 1])
                expand_i, expand_j = k // self.ny, k % self.ny
            elif self.status == EXHAUSTED and d >= self.nset:  # the same search: the start is unreachable
                self.reused += self.nset
                return None
            else:
                self._restore(min(int(min(d, self.nset)) // CHECKPOINT, self.nsnap - 1))
            self._reserve(w * h)
        else:
            self._reserve(w * h)
            self._fresh(gi, gj)
        self.held = False
        status, self.n, self.nset, self.nw, self.nsnap = _run(
            costs, x0, y0, x1, y1, si, sj, self.pot, self.order, self.hk, self.hv, self.n, self.nset, self.ny,
            self.pops, self.wstart, self.w_cell, self.w_prev, self.nw, self.snap_k, self.snap_v, self.snap_off,
            self.snap_n, self.nsnap, expand_i, expand_j)
        if status == FULL:  # cannot happen (buffers hold 4 writes a cell): fail loudly rather than guess
            raise RuntimeError("navfn wavefront: a search buffer overflowed")
        self.held = True
        self.costs, self.window, self.goal, self.status = costs, (x0, y0, x1, y1), (gi, gj), status
        return int(self.nset - 1) if status == REACHED else None
