"""A navfn-style global planner: a wavefront from the goal over the costmap, then descent from the robot.

As ROS navfn does it: each cell's traversal cost is ``50 + int(0.8 c)`` for a
costmap cost ``c < 253`` (capped at 253), unknown cells (255) cost 253 when
``allow_unknown`` and are forbidden otherwise, inscribed and lethal cells
(253, 254) and the map border are forbidden. The potential is propagated from
the goal with navfn's planar-wave update (4 neighbours, its quadratic
approximation of the Eikonal update) in order of increasing potential (a
binary heap: exact Dijkstra order; navfn's own threshold-banded priority
blocks approximate that order and were 3x slower here), and stops once the
robot's cell is settled. The plan is the steepest descent of
the potential over the 8 neighbours from the robot's cell to the goal cell
(navfn interpolates the gradient instead; the cells visited are the same
corridor), as world points of cell centres, the exact goal appended.
Like navfn_ros, the robot's own cell is treated as free.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from barn_eval.nav import wavefront as W
from barn_eval.nav.wavefront import COST_NEUTRAL, COST_OBS, POT_HIGH, _heap_pop, _heap_push

COST_FACTOR = 0.8


def navfn_costs(cost: np.ndarray, allow_unknown: bool = True) -> np.ndarray:
    """navfn's cost array (int16) from a costmap_2d cost array (uint8); border cells forbidden."""
    out = cost_table(allow_unknown)[cost]
    out[0, :] = out[-1, :] = COST_OBS
    out[:, 0] = out[:, -1] = COST_OBS
    return out


@njit(cache=True)
def _potential(costs, gi, gj, si, sj, pot, done, hk, hv):
    """Fill ``pot`` from the goal (gi, gj) in order of increasing potential until the start cell
    (si, sj) is settled; True if it was reached."""
    nx, ny = costs.shape
    pot[:, :] = POT_HIGH
    done[:, :] = False
    pot[gi, gj] = 0.0
    n = _heap_push(hk, hv, 0, 0.0, gi * ny + gj)
    cap = hk.shape[0]
    di = (-1, 1, 0, 0)
    dj = (0, 0, -1, 1)
    while n > 0:
        key, idx, n = _heap_pop(hk, hv, n)
        i = idx // ny
        j = idx - i * ny
        if done[i, j] or key > pot[i, j]:
            continue
        done[i, j] = True
        if i == si and j == sj:
            return True
        for k in range(4):
            a = i + di[k]
            b = j + dj[k]
            if a < 0 or b < 0 or a >= nx or b >= ny or done[a, b] or costs[a, b] >= COST_OBS:
                continue
            p = W._wave(pot, costs, 0, 0, nx, ny, a, b)  # navfn's updateCell
            if p < pot[a, b]:
                pot[a, b] = p
                if n >= cap:  # a cell is pushed at most 4 times: cannot happen, kept as a guard
                    return False
                n = _heap_push(hk, hv, n, p, a * ny + b)
    return False


@njit(cache=True)
def _descend(pot, si, sj, gi, gj, max_len):
    """Steepest descent over 8 neighbours from (si, sj) to (gi, gj); (k, 2) cells, empty on failure."""
    nx, ny = pot.shape
    out = np.empty((max_len, 2), dtype=np.int64)
    i, j = si, sj
    n = 0
    out[0, 0] = i
    out[0, 1] = j
    n = 1
    while not (i == gi and j == gj):
        best = pot[i, j]
        bi, bj = -1, -1
        for a in range(i - 1, i + 2):
            for b in range(j - 1, j + 2):
                if a < 0 or b < 0 or a >= nx or b >= ny or (a == i and b == j):
                    continue
                if pot[a, b] < best:
                    best = pot[a, b]
                    bi, bj = a, b
        if bi < 0 or n >= max_len:
            return out[:0]
        i, j = bi, bj
        out[n, 0] = i
        out[n, 1] = j
        n += 1
    return out[:n]


@njit(cache=True)
def window_costs(cost, x0, x1, y0, y1, table, si, sj):
    """navfn's int16 costs of window [x0, x1) x [y0, y1) of a uint8 costmap (``table`` maps a cost to
    its navfn cost), the window border forbidden and the robot's cell (si, sj) cleared."""
    out = np.empty((x1 - x0, y1 - y0), dtype=np.int16)
    for a in range(x1 - x0):
        for b in range(y1 - y0):
            if a == 0 or b == 0 or a == x1 - x0 - 1 or b == y1 - y0 - 1:
                out[a, b] = COST_OBS
            else:
                out[a, b] = table[cost[x0 + a, y0 + b]]
    if 0 <= si - x0 < x1 - x0 and 0 <= sj - y0 < y1 - y0:
        out[si - x0, sj - y0] = COST_NEUTRAL
    return out


def cost_table(allow_unknown: bool) -> np.ndarray:
    """navfn's cost of each costmap_2d cost 0..255: 50 + int(0.8 c) below 253 (at most 253), inscribed and
    lethal forbidden, unknown 253 when allowed."""
    c = np.arange(256, dtype=np.int32)
    tab = np.full(256, COST_OBS, dtype=np.int16)
    ok = c < 253
    tab[ok] = np.minimum(COST_NEUTRAL + np.floor(COST_FACTOR * c[ok]).astype(np.int32), COST_OBS - 1)
    if allow_unknown:
        tab[255] = COST_OBS - 1
    return tab


class NavFn:
    """Plans on costmap grids of up to ``nx`` x ``ny`` cells. The search is navfn.py's (`_potential`,
    `_descend`), run by :class:`barn_eval.nav.wavefront.Search`, which takes over from the previous
    search whatever it did not change: the same plans (tested against the plain search)."""

    def __init__(self, nx: int, ny: int, allow_unknown: bool = True):
        self.nx, self.ny = nx, ny
        self.allow_unknown = allow_unknown
        self.table = cost_table(allow_unknown)
        self.search = W.Search(nx, ny)
        self._window = (0, 0, nx, ny)

    @property
    def pot(self) -> np.ndarray:
        """The potentials of the last search's window (cells it did not settle: POT_HIGH or tentative)."""
        x0, y0, x1, y1 = self._window
        return self.search.pot[x0:x1, y0:y1]

    def _plan(self, costs: np.ndarray, x0: int, y0: int, start, goal, goal_cost: int) -> np.ndarray | None:
        """Window-local cells from ``start`` to ``goal`` (map-frame cells) on window costs ``costs`` (robot
        cell cleared; ``goal_cost`` the goal's cost before that), or None."""
        w, h = costs.shape
        si, sj = start
        gi, gj = goal
        for name, (a, b) in (("start", (si, sj)), ("goal", (gi, gj))):
            if not (0 <= a - x0 < w and 0 <= b - y0 < h):
                raise ValueError(f"navfn: {name} cell {(a - x0, b - y0)} is off the map {(w, h)}")
        if goal_cost >= COST_OBS:
            return None
        # the start gets a potential only through a 4-neighbour: all forbidden -> no path (known without the flood)
        if all(not (0 <= a - x0 < w and 0 <= b - y0 < h) or costs[a - x0, b - y0] >= COST_OBS
               for a, b in ((si - 1, sj), (si + 1, sj), (si, sj - 1), (si, sj + 1))):
            return None
        self._window = (x0, y0, x0 + w, y0 + h)
        limit = self.search.run(costs, x0, y0, (si, sj), (gi, gj))
        if limit is None:
            return None
        cells = W.descend(self.search.pot, self.search.order, limit, x0, y0, x0 + w, y0 + h, si, sj, gi, gj, w * h)
        return cells if len(cells) else None

    def plan_cells(self, costs: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> np.ndarray | None:
        """Cells (k, 2) from ``start`` to ``goal`` on a navfn cost array, or None if there is no path."""
        nx, ny = costs.shape
        if nx > self.nx or ny > self.ny:
            raise ValueError(f"navfn: cost array {costs.shape} is larger than the planner grid {(self.nx, self.ny)}")
        si, sj = int(start[0]), int(start[1])
        gi, gj = int(goal[0]), int(goal[1])
        c = np.array(costs, dtype=np.int16)
        goal_cost = int(c[gi, gj]) if (0 <= gi < nx and 0 <= gj < ny) else COST_OBS
        if 0 <= si < nx and 0 <= sj < ny:
            c[si, sj] = COST_NEUTRAL  # navfn_ros clears the robot's cell
        return self._plan(c, 0, 0, (si, sj), (gi, gj), goal_cost)

    def plan(self, costmap, start_xy, goal_xy, margin: float = 0.0) -> np.ndarray | None:
        """World path (k, 2) on a :class:`~barn_eval.nav.costmap.Costmap` (its current ``cost``), or None.

        ``margin`` > 0 plans only inside the bounding box of start and goal grown by ``margin`` metres
        (a speed-up; 0 = the whole map, as navfn does)."""
        if costmap.nx > self.nx or costmap.ny > self.ny:
            raise ValueError(f"navfn: costmap {(costmap.nx, costmap.ny)} is larger than the planner grid "
                             f"{(self.nx, self.ny)}")
        si, sj = (int(v) for v in costmap.world_to_map(start_xy[0], start_xy[1]))
        gi, gj = (int(v) for v in costmap.world_to_map(goal_xy[0], goal_xy[1]))
        x0, y0, x1, y1 = 0, 0, costmap.nx, costmap.ny
        if margin > 0:
            m = int(np.ceil(margin / costmap.resolution))
            x0, x1 = max(0, min(si, gi) - m), min(costmap.nx, max(si, gi) + m + 1)
            y0, y1 = max(0, min(sj, gj) - m), min(costmap.ny, max(sj, gj) + m + 1)
        costs = window_costs(costmap.cost, x0, x1, y0, y1, self.table, si, sj)
        inside = x0 < gi < x1 - 1 and y0 < gj < y1 - 1  # not on the window's (forbidden) border, nor off it
        goal_cost = int(self.table[costmap.cost[gi, gj]]) if inside else COST_OBS  # _plan checks the bounds
        cells = self._plan(costs, x0, y0, (si, sj), (gi, gj), goal_cost)
        if cells is None:
            return None
        x, y = costmap.map_to_world(cells[:, 0] + x0, cells[:, 1] + y0)
        path = np.column_stack([x, y])
        path[0] = start_xy[:2]
        return np.vstack([path, np.asarray(goal_xy[:2], dtype=np.float64)[None, :]])


def plan_cells_reference(costs: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> np.ndarray | None:
    """The plain search from scratch (navfn.py's kernels, no log): the oracle of :class:`NavFn`."""
    nx, ny = costs.shape
    si, sj = int(start[0]), int(start[1])
    gi, gj = int(goal[0]), int(goal[1])
    if costs[gi, gj] >= COST_OBS:
        return None
    if all(not (0 <= a < nx and 0 <= b < ny) or costs[a, b] >= COST_OBS
           for a, b in ((si - 1, sj), (si + 1, sj), (si, sj - 1), (si, sj + 1))):
        return None
    costs = costs.copy()
    costs[si, sj] = COST_NEUTRAL
    pot = np.empty((nx, ny))
    done = np.empty((nx, ny), dtype=np.bool_)
    hk = np.empty(4 * nx * ny + 8)
    hv = np.empty(4 * nx * ny + 8, dtype=np.int64)
    if not _potential(costs, gi, gj, si, sj, pot, done, hk, hv):
        return None
    cells = _descend(pot, si, sj, gi, gj, nx * ny)
    return cells if len(cells) else None
