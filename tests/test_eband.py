"""E-Band: bubble radius from the costmap, the overlap / refinement rules, forces, and whole episodes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from barn_eval import registry
from barn_eval.episode import run_episode
from barn_eval.nav.costmap import LETHAL, Costmap, CostmapParams
from barn_eval.protocol import Status
from barn_eval.sim.testworlds import corridor_world
from barn_eval.world import resolve_world_set
from planners.eband import EBandConfig, _force, bubble_radius, optimize_band, refine_band

P = CostmapParams(inscribed_radius=0.265)


def _cost(values):
    return np.array(values, dtype=np.uint8)


def test_bubble_radius_formula():
    cost = _cost([[0, 177, 252, 253, 254, 100]])
    r = [bubble_radius(cost, 0.0, 0.0, 0.05, 0.025, 0.05 * k + 0.025, 10.0) for k in range(6)]
    assert math.isclose(r[0], -math.log(1 / 252) / 10)  # free: c = 0 counts as 1 -> 0.553 m
    assert math.isclose(r[0], 0.5529429, rel_tol=1e-6)
    assert math.isclose(r[1], -math.log(177 / 252) / 10) and 0.035 < r[1] < 0.0354  # 0.30 m from an obstacle
    assert r[2] == 0.0 and r[3] == 0.0 and r[4] == 0.0  # 252 -> 0; inscribed and lethal are invalid
    assert math.isclose(r[5], -math.log(100 / 252) / 10)
    assert bubble_radius(cost, 0.0, 0.0, 0.05, -1.0, 0.0, 10.0) == 0.0  # off the map


def _free(n=80):
    return np.zeros((n, n), dtype=np.uint8)


def test_refine_deletes_bubbles_between_overlapping_pairs():
    cost = _free()
    rfree = -math.log(1 / 252) / 10
    # 0 and 2 overlap (0.7 m < 0.7 x 2 x 0.553 = 0.774 m): bubble 1 between them goes;
    # 0 and 3 (1.0 m) do not, so 2 stays, and 3 (the end) stays
    xs = np.array([0.5, 0.8, 1.2, 1.5])
    ys = np.full(4, 2.0)
    rs = np.full(4, rfree)
    x2, y2, r2, m, ok = refine_band(xs, ys, rs, 4, cost, 0.0, 0.0, 0.05, 10.0, 0.7, 0.01, 64)
    assert ok and m == 3 and np.allclose(x2[:m], [0.5, 1.2, 1.5])


def test_refine_keeps_needed_bubbles_and_fills_gaps():
    cost = _free()
    rfree = -math.log(1 / 252) / 10
    xs = np.array([0.5, 1.2, 1.9])  # 0.7 m apart: each overlaps its neighbour, 0 and 2 (1.4 m) do not
    x2, y2, r2, m, ok = refine_band(xs, np.full(3, 2.0), np.full(3, rfree), 3, cost, 0.0, 0.0, 0.05, 10.0, 0.7,
                                    0.01, 64)
    assert ok and m == 3
    # two bubbles 3 m apart in free space: midpoints are inserted until every pair overlaps
    x2, y2, r2, m, ok = refine_band(np.array([0.5, 3.5]), np.array([2.0, 2.0]), np.full(2, rfree), 2, cost,
                                    0.0, 0.0, 0.05, 10.0, 0.7, 0.01, 64)
    assert ok and m > 2
    d = np.hypot(np.diff(x2[:m]), np.diff(y2[:m]))
    assert np.all(d < 0.7 * (r2[: m - 1] + r2[1:m]))
    assert np.all(np.diff(x2[:m]) > 0)  # in order
    assert np.allclose(x2[[0, m - 1]], [0.5, 3.5])


def test_refine_breaks_when_a_midpoint_is_in_collision():
    cm = Costmap(4.0, 4.0, (2.0, 2.0), P)
    ys = np.arange(0.0, 4.0, 0.025)
    i, j = cm.world_to_map(np.full_like(ys, 2.0), ys)
    cm.obs[i, j] = LETHAL  # a wall at x = 2 between the two bubbles
    cost = cm.inflate()
    ox, oy = cm.origin
    r = bubble_radius(cost, ox, oy, 0.05, 1.0, 2.0, 10.0)
    x2, y2, r2, m, ok = refine_band(np.array([1.0, 3.0]), np.array([2.0, 2.0]), np.array([r, r]), 2, cost, ox, oy,
                                    0.05, 10.0, 0.7, 0.01, 64)
    assert not ok
    assert m >= 1 and np.all(x2[:m] < 2.0 - 0.265)  # what stays connected is the part before the wall


def test_internal_force_straightens_and_external_force_repels():
    cost = _free()
    # a kinked band in free space: the middle bubble is pulled back towards the line of its neighbours
    fx, fy = _force(cost, 0.0, 0.0, 0.05, 10.0, 2.0, 2.4, 1.5, 2.0, 2.5, 2.0, 1.0, 2.0, 0.01)
    assert abs(fx) < 1e-12 and fy < -1.0  # tangential part removed; u- + u+ points down
    cm = Costmap(4.0, 4.0, (2.0, 2.0), P)
    i, j = cm.world_to_map(np.full(160, 2.0), np.arange(0.0, 4.0, 0.025))
    cm.obs[i, j] = LETHAL  # a wall at x = 2
    cost = cm.inflate()
    ox, oy = cm.origin
    fx, fy = _force(cost, ox, oy, 0.05, 10.0, 1.68, 2.0, 1.68, 1.5, 1.68, 2.5, 1.0, 2.0, 0.01)
    assert fx < -0.15 and abs(fy) < 1e-12  # pushed away from the wall, across the band
    # optimisation moves a bubble near the wall away from it and keeps the band connected
    rs = np.array([bubble_radius(cost, ox, oy, 0.05, 1.68, y, 10.0) for y in (1.9, 2.0, 2.1)])
    xs, ys = np.array([1.68, 1.69, 1.68]), np.array([1.96, 2.0, 2.04])
    assert optimize_band(xs, ys, rs, 3, cost, ox, oy, 0.05, 10.0, 1.0, 2.0, 0.01, 0.7, 0.15, 0.75, 4) >= 1
    assert xs[1] < 1.69


def test_empty_corridor_is_solved():
    r = run_episode(corridor_world(), registry.make("eband"), max_speed=0.5, seed=0)
    assert r.status == Status.SUCCESS and r.min_clearance_m > 0.5
    # free-space speed: 2 x 0.7 x 0.553 x vmax = 0.774 vmax at most
    assert 10.0 / 0.5 < r.time_s < 10.0 / (0.5 * 0.7)


def test_real_barn_world_is_solved():
    w = resolve_world_set("barn_real_sample").load(1)
    r = run_episode(w, registry.make("eband"), max_speed=0.5, seed=0)
    assert r.status == Status.SUCCESS, r


def test_config_bad_values():
    with pytest.raises(ValueError, match="min_relative_overlap"):
        EBandConfig(min_relative_overlap=0.0)
    with pytest.raises(ValueError, match="max_vel_lin"):
        EBandConfig(max_vel_lin=-0.75)
    with pytest.raises(ValueError, match="num_iterations"):
        EBandConfig(num_iterations=-1)
