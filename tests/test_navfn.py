"""The navfn-style global planner on hand-made grids."""

from __future__ import annotations

import heapq
import math

import numpy as np

from barn_eval.nav.costmap import LETHAL, Costmap, CostmapParams
from barn_eval.nav.navfn import COST_OBS, NavFn, navfn_costs

P = CostmapParams(inscribed_radius=0.265)


def test_cost_translation_hand_values():
    c = np.array([[0, 0, 0, 0, 0], [0, 100, 252, 253, 0], [0, 254, 255, 0, 0], [0, 0, 0, 0, 0]], dtype=np.uint8)
    a = navfn_costs(c, allow_unknown=True)
    assert a[1, 1] == 50 + 80 and a[1, 2] == 251  # 50 + int(0.8 c)
    assert a[1, 3] == COST_OBS and a[2, 1] == COST_OBS  # inscribed and lethal forbidden
    assert a[2, 2] == COST_OBS - 1  # unknown allowed at 253
    assert navfn_costs(c, allow_unknown=False)[2, 2] == COST_OBS
    assert np.all(a[0, :] == COST_OBS) and np.all(a[:, -1] == COST_OBS)  # border


def _dijkstra8(costs, start, goal):
    """Slow 8-connected Dijkstra (edge = mean cell cost x step length): an upper bound on the wave potential."""
    nx, ny = costs.shape
    dist = {goal: 0.0}
    pq = [(0.0, goal)]
    while pq:
        d, (i, j) = heapq.heappop(pq)
        if (i, j) == start:
            return d
        if d > dist[(i, j)]:
            continue
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if (di or dj) and 0 <= a < nx and 0 <= b < ny and costs[a, b] < COST_OBS:
                    nd = d + math.hypot(di, dj) * 0.5 * (float(costs[a, b]) + float(costs[i, j]))
                    if nd < dist.get((a, b), math.inf):
                        dist[(a, b)] = nd
                        heapq.heappush(pq, (nd, (a, b)))
    return math.inf


def test_open_grid_potential_is_near_euclidean():
    costs = navfn_costs(np.zeros((60, 60), dtype=np.uint8))
    nf = NavFn(60, 60)
    cells = nf.plan_cells(costs, (10, 10), (50, 40))
    assert cells is not None and tuple(cells[0]) == (10, 10) and tuple(cells[-1]) == (50, 40)
    euclid = 50.0 * math.hypot(40, 30)
    pot = nf.pot[10, 10]
    # the planar-wave update is close to the Eikonal (Euclidean) value, never worse than 8-connected Dijkstra
    assert euclid * 0.97 < pot < euclid * 1.05
    assert pot <= _dijkstra8(costs, (10, 10), (50, 40)) * 1.001
    steps = np.hypot(*np.diff(cells, axis=0).T)
    assert np.all(steps <= math.sqrt(2) + 1e-9)
    assert steps.sum() < 1.1 * math.hypot(40, 30)


def test_plan_goes_through_the_gap_and_avoids_forbidden_cells():
    cm = Costmap(4.0, 4.0, (0.0, 0.0), P)
    # a wall across y = 0 with a 0.8 m gap at x in [0.8, 1.6]
    xs = np.arange(-2.0, 2.0, 0.025)
    wall = xs[(xs < 0.8) | (xs > 1.6)]
    i, j = cm.world_to_map(wall, np.zeros_like(wall))
    cm.obs[i, j] = LETHAL
    cm.inflate()
    nf = NavFn(cm.nx, cm.ny)
    path = nf.plan(cm, (-1.0, -1.2), (-1.0, 1.2))
    assert path is not None
    assert np.allclose(path[0], (-1.0, -1.2)) and np.allclose(path[-1], (-1.0, 1.2))
    crossing = path[np.argmin(np.abs(path[:, 1]))]
    assert 0.8 + 0.265 <= crossing[0] <= 1.6 - 0.265  # through the gap, clear of the inscribed zones
    pi, pj = cm.world_to_map(path[1:-1, 0], path[1:-1, 1])
    assert np.all(cm.cost[pi, pj] < 253)
    # the same search restricted to a box that excludes the gap finds nothing
    assert nf.plan(cm, (-1.0, -1.2), (-1.0, 1.2), margin=0.5) is None


def test_sealed_goal_has_no_plan_and_unknown_policy():
    cm = Costmap(3.0, 3.0, (0.0, 0.0), P)
    ring = np.linspace(0, 2 * math.pi, 400)
    i, j = cm.world_to_map(0.6 * np.cos(ring), 0.6 * np.sin(ring))
    cm.obs[i, j] = LETHAL
    cm.inflate()
    nf = NavFn(cm.nx, cm.ny)
    assert nf.plan(cm, (-1.2, -1.2), (0.0, 0.0)) is None
    # a goal inside an obstacle: no plan
    assert nf.plan(cm, (-1.2, -1.2), (0.6, 0.0)) is None
    # unknown cells (255) are crossed at cost 253 when allowed, refused otherwise
    cm2 = Costmap(3.0, 3.0, (0.0, 0.0), P)
    cm2.inflate()
    cm2.cost[:, 28:32] = 255
    assert NavFn(cm2.nx, cm2.ny, allow_unknown=True).plan(cm2, (0.0, -1.0), (0.0, 1.0)) is not None
    assert NavFn(cm2.nx, cm2.ny, allow_unknown=False).plan(cm2, (0.0, -1.0), (0.0, 1.0)) is None


def test_plan_prefers_low_cost_cells():
    # a band of cost-252 cells (251 each instead of 50) across the direct line, open beyond rows 12..28:
    # crossing costs about 4 x 201 = 804 extra, going round about 5.6 cells x 50 = 280 extra
    c = np.zeros((40, 40), dtype=np.uint8)
    c[12:29, 18:22] = 252
    nf = NavFn(40, 40)
    cells = nf.plan_cells(navfn_costs(c), (20, 5), (20, 35))
    assert cells is not None
    on_costly = np.sum((cells[:, 1] >= 18) & (cells[:, 1] < 22) & (cells[:, 0] >= 12) & (cells[:, 0] < 29))
    assert on_costly == 0
