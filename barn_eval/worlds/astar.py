"""The A* reference paths of the BARN generator (rule 6 of :mod:`barn_eval.worlds.generator`).

:func:`barn_astar` reproduces BARN's own search step for step; :func:`astar` is a textbook,
cost-optimal variant of the same rules. Both search the C-space grid, 8-connected, with turns
limited to 45 degrees per step and the near-obstacle penalty.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from barn_eval import protocol as P
from barn_eval.worlds import metrics as M

# ----------------------------------------------------------------------------
# A* with 45-degree turn limits and the near-obstacle penalty
# ----------------------------------------------------------------------------
_MOVES = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))  # circular order
_START_DIR = 8  # "no heading yet": any first move



def _ends_and_distances(cs, start, goal, dist):
    """(C-space as bool, its distance map) for a search from ``start`` to ``goal``; (None, None) when
    either end is an obstacle cell; ValueError when either is off the grid."""
    cs = np.asarray(cs, dtype=bool)
    rows, cols = cs.shape
    for name, (r, c) in (("start", start), ("goal", goal)):
        if not (0 <= r < rows and 0 <= c < cols):
            raise ValueError(f"A* {name} {(r, c)} outside the {rows} x {cols} grid")
        if cs[r, c]:
            return None, None
    return cs, (M.distance_map(cs) if dist is None else dist)

def near_obstacle_penalty(dist_cells: float) -> float:
    """BARN's cost for entering a cell at ``dist_cells`` from the nearest C-space obstacle."""
    limit = round(P.ASTAR_NEAR_OBSTACLE_M / P.CELL_SIZE)  # 2 cells
    if 0 < dist_cells <= limit:
        return P.ASTAR_NEAR_OBSTACLE_GAIN / dist_cells
    return 0.0


def astar(
    cs: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    dist: np.ndarray | None = None,
    penalty: bool = True,
) -> list[tuple[int, int]] | None:
    """Least-cost cell path from ``start`` to ``goal`` (inclusive) on the C-space, or None.

    State = (cell, heading); from a heading the next move is straight or 45 degrees
    left/right; the first move is free. Cost = step length (+ near-obstacle penalty).
    Ties are broken by insertion order, so the result is deterministic.
    """
    cs, dist = _ends_and_distances(cs, start, goal, dist)
    if cs is None:
        return None
    rows, cols = cs.shape
    limit = round(P.ASTAR_NEAR_OBSTACLE_M / P.CELL_SIZE)
    dist = np.asarray(dist, dtype=float)
    near = penalty & (dist > 0) & (dist <= limit)
    pen = np.where(near, P.ASTAR_NEAR_OBSTACLE_GAIN / np.where(near, dist, 1.0), 0.0).tolist()
    csl = cs.tolist()
    gr, gc = goal
    sq2 = math.sqrt(2.0)
    best: dict[tuple[int, int, int], float] = {(start[0], start[1], _START_DIR): 0.0}
    parent: dict[tuple[int, int, int], tuple[int, int, int] | None] = {
        (start[0], start[1], _START_DIR): None
    }
    heap = [(math.hypot(start[0] - gr, start[1] - gc), 0, 0.0, (start[0], start[1], _START_DIR))]
    seq = 0
    closed = set()
    while heap:
        _f, _s, g, state = heapq.heappop(heap)
        if state in closed:
            continue
        closed.add(state)
        r, c, d = state
        if (r, c) == (gr, gc):
            path = []
            s = state
            while s is not None:
                path.append((s[0], s[1]))
                s = parent[s]
            return path[::-1]
        dirs = range(8) if d == _START_DIR else ((d - 1) % 8, d, (d + 1) % 8)
        for nd in dirs:
            dr, dc = _MOVES[nd]
            rr, cc = r + dr, c + dc
            if not (0 <= rr < rows and 0 <= cc < cols) or csl[rr][cc]:
                continue
            if dr and dc and csl[r + dr][c] and csl[r][c + dc]:
                continue  # no squeezing between two diagonal blocks
            ng = g + (sq2 if dr and dc else 1.0) + pen[rr][cc]
            ns = (rr, cc, nd)
            if ns in closed or ng >= best.get(ns, math.inf):
                continue
            best[ns] = ng
            parent[ns] = state
            seq += 1
            heapq.heappush(heap, (ng + math.hypot(rr - gr, cc - gc), seq, ng, ns))
    return None


def barn_astar(
    cs: np.ndarray, start: tuple[int, int], goal: tuple[int, int], dist: np.ndarray | None = None
) -> list[tuple[int, int]] | None:
    """The BARN dataset's own A* search, reproduced step for step (it regenerates the real path files).

    Differences from a textbook A* (all kept on purpose, they define the dataset's paths):
    the closed set is per cell (not per heading); the open list is scanned in
    insertion order and the first node of least priority wins; a new node's
    priority is g + penalty (no heuristic), an improved node's is g + h + penalty;
    the penalty (5 / d within 2 cells) enters the priority only, never g; the
    heading of a node is taken from its current parent. Returns the cells from
    ``start`` to ``goal`` inclusive, or None when the search runs dry (BARN then
    discards the world).
    """
    cs, dist = _ends_and_distances(cs, start, goal, dist)
    if cs is None:
        return None
    rows, cols = cs.shape
    limit = float(round(P.ASTAR_NEAR_OBSTACLE_M / P.CELL_SIZE))
    csl = cs.tolist()
    dl = np.asarray(dist, dtype=float).tolist()
    start, goal = (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))
    gr, gc = goal
    # open node per cell: [parent cell, g, priority, insertion number]
    nodes: dict[tuple[int, int], list] = {start: [None, 0.0, 0.0, 0]}
    heap = [(0.0, 0, start)]  # (priority, insertion number, cell); stale entries skipped
    closed: set[tuple[int, int]] = set()
    seq = 0
    while heap:
        f, s, cell = heapq.heappop(heap)
        node = nodes[cell]
        if cell in closed or node[2] != f or node[3] != s:
            continue
        closed.add(cell)
        if cell == goal:
            path = [cell]
            while node[0] is not None:
                path.append(node[0])
                node = nodes[node[0]]
            return path[::-1]
        r, c = cell
        if node[0] is None:
            dirs = range(8)
        else:
            d = _MOVES.index((r - node[0][0], c - node[0][1]))
            dirs = ((d - 1) % 8, d, (d + 1) % 8)
        for nd in dirs:
            dr, dc = _MOVES[nd]
            rr, cc = r + dr, c + dc
            if not (0 <= rr < rows and 0 <= cc < cols) or csl[rr][cc]:
                continue
            if dr and dc and csl[r + dr][c] and csl[r][c + dc]:
                continue
            child = (rr, cc)
            if child in closed:
                continue
            g = node[1] + math.sqrt(dr * dr + dc * dc)
            dc_ = dl[rr][cc]
            pen = P.ASTAR_NEAR_OBSTACLE_GAIN / dc_ if dc_ <= limit else 0.0
            other = nodes.get(child)
            if other is not None:
                if g < other[1]:
                    h = math.sqrt((rr - gr) ** 2 + (cc - gc) ** 2)
                    other[0], other[1], other[2] = cell, g, g + h + pen
                    heapq.heappush(heap, (other[2], other[3], child))
            else:
                seq += 1
                nodes[child] = [cell, g, g + pen, seq]
                heapq.heappush(heap, (g + pen, seq, child))
    return None
