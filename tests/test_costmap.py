"""The scan-built costmap: inflation values against the costmap_2d formula, marking/clearing, rolling window."""

from __future__ import annotations

import math

import numpy as np
import pytest

from barn_eval.nav.costmap import (
    INSCRIBED,
    LETHAL,
    Costmap,
    CostmapParams,
    inflation_cost,
    inflation_kernel,
    sensor_pose,
)

P = CostmapParams(inscribed_radius=0.265)  # the BARN footprint (+-0.21 x +-0.165) with 0.1 m padding


def test_inflation_formula_hand_values():
    # 254 on the obstacle, 253 within the inscribed radius, 252 exp(-10 (d - 0.265)) out to 0.30 m, then 0
    d = np.array([0.0, 0.05, 0.25, 0.265, 5 ** 0.5 * 0.05 * 2.4, 0.30, 0.3001, 1.0])
    got = inflation_cost(d, 0.265, 10.0, 0.30)
    assert got[0] == LETHAL
    assert got[1] == got[2] == got[3] == INSCRIBED
    assert got[4] == int(252 * math.exp(-10 * (d[4] - 0.265)))
    assert got[5] == 177  # 252 e^{-0.35} = 177.58 -> 177
    assert got[6] == 0 and got[7] == 0


def test_kernel_radius_and_symmetry():
    k = inflation_kernel(0.05, 0.265, 10.0, 0.30)
    assert k.shape == (13, 13)  # ceil(0.30 / 0.05) = 6 cells each side
    assert k[6, 6] == LETHAL and k[6, 0] == 177 and k[0, 0] == 0
    assert np.array_equal(k, k.T) and np.array_equal(k, k[::-1])
    # sqrt(29) * 0.05 = 0.269 m: just beyond the inscribed radius
    assert k[6 + 5, 6 + 2] == int(252 * math.exp(-10 * (29 ** 0.5 * 0.05 - 0.265)))


def _slow_inflation(obs, params):
    """Brute force: every cell's distance to every lethal cell, then the formula."""
    res = params.resolution
    lethal = np.argwhere(obs >= LETHAL)
    ii, jj = np.mgrid[0 : obs.shape[0], 0 : obs.shape[1]]
    if len(lethal) == 0:
        return np.zeros(obs.shape, dtype=np.uint8)
    d2 = (ii[..., None] - lethal[:, 0]) ** 2 + (jj[..., None] - lethal[:, 1]) ** 2
    d = np.sqrt(d2.min(axis=-1)) * res
    return inflation_cost(d, params.inscribed_radius, params.cost_scaling, params.inflation_radius)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_inflation_matches_brute_force(seed):
    rng = np.random.default_rng(np.random.SeedSequence([seed, 41]))
    cm = Costmap(2.0, 1.5, (0.0, 0.0), P)
    cm.obs[rng.random(cm.obs.shape) < 0.03] = LETHAL
    cm.obs[10:18, 5:9] = LETHAL  # a solid blob, so interior cells occur
    assert np.array_equal(cm.inflate(), _slow_inflation(cm.obs, P))
    # a window recomputes exactly the same values inside it
    full = cm.cost.copy()
    cm.cost[:] = 0
    cm.inflate((5, 25, 3, 20))
    assert np.array_equal(cm.cost[5:25, 3:20], full[5:25, 3:20])


def _exact_circle_scan(sensor, angles, circles, range_max):
    """Slow, exact ray-circle intersections (the oracle of a synthetic scan)."""
    out = np.full(len(angles), range_max)
    for k, a in enumerate(angles):
        u = np.array([math.cos(a), math.sin(a)])
        for cx, cy, r in circles:
            f = np.asarray(sensor) - (cx, cy)
            b = f @ u
            disc = b * b - (f @ f - r * r)
            if disc >= 0:
                t = -b - math.sqrt(disc)
                if 0 <= t < out[k]:
                    out[k] = t
    return out


def test_marking_only_within_obstacle_range_and_misses_dropped():
    circles = [(1.0, 0.0, 0.075), (0.0, 2.8, 0.075), (-1.5, -1.5, 0.075)]
    angles = np.linspace(-math.pi, math.pi, 2000, endpoint=False)
    ranges = _exact_circle_scan((0.0, 0.0), angles, circles, 30.0)
    cm = Costmap(10.0, 10.0, (0.0, 0.0), P, rolling=True)
    cm.update_scan((0.0, 0.0), ranges, angles, 0.0, 30.0)
    hit = ranges < 30.0
    hx, hy = ranges[hit] * np.cos(angles[hit]), ranges[hit] * np.sin(angles[hit])
    near = np.hypot(hx, hy) < 2.5
    ix, iy = cm.world_to_map(hx[near], hy[near])
    expected = np.zeros_like(cm.obs)
    expected[ix, iy] = LETHAL
    # every marked cell is the cell of a return closer than 2.5 m, and all such cells are marked
    assert np.array_equal(cm.obs, expected)
    # the cylinder 2.8 m away was seen (cleared up to 3 m) but not marked
    i, j = cm.world_to_map(0.0, 2.8 - 0.075)
    assert cm.obs[i, j] == 0


def test_clearing_by_raytrace_up_to_three_metres():
    cm = Costmap(10.0, 10.0, (0.0, 0.0), P, rolling=True)
    # stale obstacles along +x at 1.0, 2.9 and 3.2 m; a return at 4 m clears the first two only
    for x in (1.0, 2.9, 3.2):
        i, j = cm.world_to_map(x, 0.01)
        cm.obs[i, j] = LETHAL
    cm.update_scan((0.0, 0.01), np.array([4.0]), np.array([0.0]), 0.0, 30.0)
    got = [cm.obs[tuple(cm.world_to_map(x, 0.01))] for x in (1.0, 2.9, 3.2)]
    assert got == [0, 0, LETHAL]
    # a miss (range_max) clears nothing
    i, j = cm.world_to_map(1.0, 0.01)
    cm.obs[i, j] = LETHAL
    cm.update_scan((0.0, 0.01), np.array([30.0]), np.array([0.0]), 0.0, 30.0)
    assert cm.obs[i, j] == LETHAL
    # clearing happens before marking: a return at 1.0 m keeps its own cell lethal
    cm.update_scan((0.0, 0.01), np.array([1.0, 2.0]), np.array([0.0, 0.0]), 0.0, 30.0)
    assert cm.obs[i, j] == LETHAL


def test_rolling_window_keeps_world_cells_and_forgets_what_leaves():
    cm = Costmap(4.0, 4.0, (0.0, 0.0), P, rolling=True)
    i, j = cm.world_to_map(0.52, -0.33)
    cm.obs[i, j] = LETHAL
    far_i, far_j = cm.world_to_map(-1.9, 0.0)
    cm.obs[far_i, far_j] = LETHAL
    cm.update_origin((1.03, 0.51))
    # origin stays on the world grid of pitch 0.05
    ox, oy = cm.origin
    assert abs(ox / 0.05 - round(ox / 0.05)) < 1e-9 and abs(oy / 0.05 - round(oy / 0.05)) < 1e-9
    i2, j2 = cm.world_to_map(0.52, -0.33)
    assert cm.obs[i2, j2] == LETHAL and int(cm.obs.sum()) == LETHAL  # the far cell left the window
    # a global map on the same grid agrees cell for cell
    g = Costmap(20.0, 20.0, (3.0, 3.0), P)
    gi, gj = g.world_to_map(0.52, -0.33)
    wx, wy = g.map_to_world(gi, gj)
    assert cm.world_to_map(wx, wy) == (i2, j2)


def test_sensor_pose_offset():
    x, y, th = sensor_pose(np.array([1.0, 2.0, math.pi / 2]), -0.065, 0.0)
    assert (round(x, 9), round(y, 9), th) == (1.0, round(2.0 - 0.065, 9), math.pi / 2)


def test_bad_params():
    with pytest.raises(ValueError, match="resolution"):
        CostmapParams(resolution=0.0)
    with pytest.raises(ValueError, match="inflation_radius"):
        CostmapParams(inflation_radius=-1.0)


def test_inflating_only_what_changed_equals_inflating_everything():
    # real scans of a real BARN world folded into a global map from a drive along its path: after each
    # update, the costs of inflate_changed() equal those of a full inflation of the same obstacles
    from barn_eval.nav.costmap import Costmap, CostmapParams
    from barn_eval.sim import Simulator
    from barn_eval.sim.specs import RobotSpec, lidar_preset
    from barn_eval.worlds.world import resolve_world_set

    w = resolve_world_set("barn_real_sample").load(1)
    sim = Simulator(w, RobotSpec(), lidar_preset("paper"), seed=0)
    sim.reset()
    cm = Costmap(40.0, 40.0, (-2.25, 8.0), CostmapParams(inscribed_radius=0.265))
    full = Costmap(40.0, 40.0, (-2.25, 8.0), CostmapParams(inscribed_radius=0.265))
    corners = np.array([[0.31, 0.265], [-0.31, 0.265], [-0.31, -0.265], [0.31, -0.265]])
    ang = sim.lidar.angles
    for k, (x, y) in enumerate(w.path[::3]):
        pose = (float(x), float(y), 1.57 + 0.3 * np.sin(k))
        sim._base.x, sim._base.y, sim._base.yaw = pose
        scan, _, _ = sim.observe()
        for m in (cm, full):
            m.update_scan(pose[:2], scan, pose[2] + ang, 0.0, 30.0)
            m.clear_footprint(pose, corners)
        assert np.array_equal(cm.inflate_changed(), full.inflate().copy())
    assert (cm.cost >= 253).sum() > 50  # the map saw obstacles


@pytest.mark.parametrize("res, step", [(0.05, 3), (0.05, 1), (0.1, 7)])
def test_rolling_map_inflating_only_what_changed_equals_inflating_everything(res, step):
    # the local map rolls with the robot: the costs move with the cells, and inflate_changed() recomputes
    # only the cells that entered, the band next to the edge the others left from and the scan's
    # changes; after each update they equal a full inflation of the same obstacles (real BARN scans)
    from barn_eval.nav.costmap import Costmap, CostmapParams
    from barn_eval.sim import Simulator
    from barn_eval.sim.specs import RobotSpec, lidar_preset
    from barn_eval.worlds.world import resolve_world_set

    w = resolve_world_set("barn_real_sample").load(151)
    sim = Simulator(w, RobotSpec(), lidar_preset("paper"), seed=0)
    sim.reset()
    p = CostmapParams(resolution=res, inscribed_radius=0.265)
    x0, y0 = (float(v) for v in w.path[0])
    cm = Costmap(4.0, 4.0, (x0, y0), p, rolling=True)
    full = Costmap(4.0, 4.0, (x0, y0), p, rolling=True)
    corners = np.array([[0.31, 0.265], [-0.31, 0.265], [-0.31, -0.265], [0.31, -0.265]])
    ang = sim.lidar.angles
    path = np.vstack([w.path[::step], w.path[::-step][:10]])  # forwards, then a jump and backwards
    wiped = 0
    for k, (x, y) in enumerate(path):
        # off the path by up to 0.6 m, so that the footprint often covers cells marked a moment before
        pose = (float(x) + 0.6 * np.sin(1.3 * k), float(y), 1.57 + 0.3 * np.sin(k))
        sim._base.x, sim._base.y, sim._base.yaw = pose
        scan, _, _ = sim.observe()
        for m in (cm, full):
            m.update_origin(pose[:2])
            m.update_scan(pose[:2], scan, pose[2] + ang, 0.0, 30.0)
        wiped += cm.clear_footprint(pose, corners)
        full.clear_footprint(pose, corners)
        assert np.array_equal(cm.inflate_changed(), full.inflate().copy()), k
    assert (cm.cost >= 253).sum() > 20  # the map saw obstacles
    assert wiped > 0  # and footprint clearing wiped some
