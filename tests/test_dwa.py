"""DWA / Fast-DWA: distance grids and rollouts against slow oracles, and whole episodes with known outcomes."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from barn_eval import registry
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.nav.costmap import LETHAL, Costmap, CostmapParams
from barn_eval.protocol import Status
from barn_eval.sim.testworlds import _wall, corridor_world
from barn_eval.worlds.world import World, resolve_world_set
from planners.dwa import DWAConfig, DWAPlanner, footprint_cost, grid_distance, score_rollouts
from planners.fast_dwa import FastDWAConfig

P = CostmapParams(inscribed_radius=0.265)
CORNERS = np.array([[0.31, 0.265], [-0.31, 0.265], [-0.31, -0.265], [0.31, -0.265]])


def _slow_bfs(cost, seeds, within=None):
    nx, ny = cost.shape
    within = np.zeros(cost.shape, bool) if within is None else within
    obstacle, unreached = nx * ny, nx * ny + 1
    out = np.full(cost.shape, float(unreached))
    q = deque()
    for s in seeds:
        out[s] = 0.0
        q.append(s)
    while q:
        i, j = q.popleft()
        for a, b in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
            if 0 <= a < nx and 0 <= b < ny and out[a, b] == unreached:
                if cost[a, b] >= 253 and not within[a, b]:
                    out[a, b] = obstacle
                else:
                    out[a, b] = out[i, j] + 1
                    q.append((a, b))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_grid_distance_matches_slow_bfs(seed):
    rng = np.random.default_rng(np.random.SeedSequence([seed, 5]))
    cost = np.where(rng.random((40, 30)) < 0.25, 253, 0).astype(np.uint8)
    seeds = [(3, 4), (3, 5), (20, 20)]
    for s in seeds:
        cost[s] = 0
    out = np.empty(cost.shape)
    sx, sy = np.array([s[0] for s in seeds]), np.array([s[1] for s in seeds])
    q = np.empty(cost.size, dtype=np.int64)
    grid_distance(cost, sx, sy, out, q, np.zeros(cost.shape, np.uint8))
    assert np.array_equal(out, _slow_bfs(cost, seeds))
    # cells under the robot are exempt from being obstacles in the path map
    within = np.zeros(cost.shape, np.uint8)
    within[10:16, 8:14] = 1
    grid_distance(cost, sx, sy, out, q, within)
    assert np.array_equal(out, _slow_bfs(cost, seeds, within.astype(bool)))


@pytest.mark.parametrize("seed", range(4))
def test_grid_distance_box_equals_the_slow_bfs_on_its_box(seed):
    """The path map stopped early: every expandable cell of the box has the full search's distance, every
    other box cell reads as impossible (>= nx*ny) in both; an unreachable free box cell runs it to the end."""
    from planners.dwa import grid_distance_box

    rng = np.random.default_rng(np.random.SeedSequence([seed, 9]))
    stopped = 0
    for trial in range(30):
        cost = np.where(rng.random((60, 50)) < rng.choice([0.1, 0.25, 0.4]), 253, 0).astype(np.uint8)
        cost[rng.random(cost.shape) < 0.05] = 254
        seeds = [tuple(rng.integers(0, 40, size=2)) for _ in range(rng.integers(1, 30))]
        within = np.zeros(cost.shape, np.uint8)
        wi, wj = rng.integers(5, 45, size=2)
        within[wi:wi + 6, wj:wj + 6] = 1
        ref = _slow_bfs(cost, [s for s in dict.fromkeys(seeds) if cost[s] != 255], within.astype(bool))
        i0, j0 = rng.integers(-3, 50, size=2)
        i1, j1 = i0 + rng.integers(0, 25), j0 + rng.integers(0, 25)
        out = np.empty(cost.shape)
        q = np.empty(cost.size, dtype=np.int64)
        sx, sy = np.array([s[0] for s in seeds]), np.array([s[1] for s in seeds])
        grid_distance_box(cost, sx, sy, out, q, within, i0, i1, j0, j1)
        box = (slice(max(i0, 0), i1 + 1), slice(max(j0, 0), j1 + 1))
        n = cost.size
        free = (cost[box] < 253) | (within[box] != 0) | (ref[box] == 0)
        assert np.array_equal(out[box][free], ref[box][free]), trial
        assert np.all((out[box][~free] >= n) == (ref[box][~free] >= n)), trial
        stopped += int(np.sum(out == n + 1) > np.sum(ref == n + 1))  # left cells unreached: stopped early
    assert stopped > 0
    # an empty box is the full search
    grid_distance_box(cost, sx, sy, out, q, within, 0, -1, 0, -1)
    assert np.array_equal(out, ref)


def test_footprint_cells_cover_the_rectangle():
    from planners.dwa import mark_footprint_cells

    m = np.zeros((40, 40), np.uint8)
    mark_footprint_cells(m, 0.0, 0.0, 0.05, CORNERS, 1.0, 1.0, 0.0)
    ii, jj = np.nonzero(m)
    # 0.62 x 0.53 m at 0.05 m: cell centres within half a cell of it
    assert (ii.min(), ii.max(), jj.min(), jj.max()) == (13, 26, 14, 25)


def test_footprint_cost_edges_only_and_lethal_invalidates():
    cost = np.zeros((60, 60), dtype=np.uint8)
    # robot at (1.5, 1.5) heading +x; padded footprint reaches x = 1.81
    cost[int(1.85 / 0.05), 30] = LETHAL  # just outside the front edge
    assert footprint_cost(cost, 0.0, 0.0, 0.05, CORNERS, 1.5, 1.5, 0.0) == 0
    assert footprint_cost(cost, 0.0, 0.0, 0.05, CORNERS, 1.55, 1.5, 0.0) == -1  # front edge on it
    cost[:] = 0
    cost[30, 30] = LETHAL  # under the centre: the perimeter alone is checked, as CostmapModel does
    assert footprint_cost(cost, 0.0, 0.0, 0.05, CORNERS, 1.5, 1.5, 0.0) == 0
    cost[30, 35] = 200  # on the left edge (y = 1.765 is in cell 35)
    assert footprint_cost(cost, 0.0, 0.0, 0.05, CORNERS, 1.5, 1.5, 0.0) == 200
    assert footprint_cost(cost, 0.0, 0.0, 0.05, CORNERS, 0.1, 1.5, 0.0) == -1  # off the map


def test_rollout_into_a_wall_is_invalid_a_short_one_is_not():
    cm = Costmap(6.0, 6.0, (0.0, 0.0), P)
    ys = np.arange(-3.0, 3.0, 0.02)
    i, j = cm.world_to_map(np.full_like(ys, 1.2), ys)
    cm.obs[i, j] = LETHAL  # a wall at x = 1.2, the robot at x = 0 heading +x
    cost = cm.inflate()
    ox, oy = cm.origin
    d = np.zeros(cost.shape)
    sv = np.array([0.5, 0.3, 0.1, 0.0])
    sw = np.array([0.0, 0.0, 0.0, 1.0])
    out, ends = np.empty(4), np.zeros((4, 3))
    score_rollouts(cost, ox, oy, 0.05, d, d, CORNERS, 0.0, 0.0, 0.0, 0.0, 0.0, sv, sw, 10.0, 20.0, 2.0,
                   0.02, 0.02, 0.0375, 0.05, 0.1, out, ends)
    # 2 s at 0.5 m/s puts the front edge (x + 0.31) beyond the wall; 0.3 m/s ends at 0.6 + 0.31 = 0.91 < 1.2
    assert out[0] == -1.0
    assert out[1] >= 0 and out[2] >= 0 and out[3] >= 0
    assert abs(ends[2, 0] - 0.2) < 0.03  # the last scored pose of 2 s at 0.1 m/s
    # occupancy term: 0.3 m/s ends with its front edge 0.29 m from the wall (cost 0), 0.1 * max cost = 0
    assert out[2] == 0.0
    # an unreachable end cell is impossible (-2)
    d2 = np.full(cost.shape, float(cost.size))
    score_rollouts(cost, ox, oy, 0.05, d2, d, CORNERS, 0.0, 0.0, 0.0, 0.0, 0.0, sv[1:2], sw[1:2], 10.0, 20.0,
                   2.0, 0.02, 0.02, 0.0375, 0.05, 0.1, out[:1], ends[:1])
    assert out[0] == -2.0


def _closed_box(front: float = 2.0) -> World:
    """The start boxed in: side walls 1 m away, a back wall, and a wall ``front`` m ahead (goal beyond)."""
    x0, x1, y0, y1 = -3.25, -1.25, 2.0, 3.0 + front
    boxes = [_wall(x0, y0, x0, y1), _wall(x1, y0, x1, y1), _wall(x0, y0, x1, y0), _wall(x0, y1, x1, y1)]
    return World(name="test/closed_box", cylinders=np.zeros((0, 3)), boxes=boxes)


@pytest.mark.parametrize("name", ["dwa", "fast_dwa"])
@pytest.mark.slow
def test_empty_corridor_is_solved(name):
    r = run_episode(corridor_world(), registry.make(name), max_speed=0.5, seed=0)
    assert r.status == Status.SUCCESS
    assert r.time_s < 30.0  # 10 m at up to 0.5 m/s
    assert r.min_clearance_m > 0.5


@pytest.mark.parametrize("name", ["dwa", "fast_dwa"])
@pytest.mark.slow
def test_real_barn_world_is_solved(name):
    w = resolve_world_set("barn_real_sample").load(1)
    r = run_episode(w, registry.make(name), max_speed=0.5, seed=0)
    assert r.status == Status.SUCCESS, r


@pytest.mark.slow
def test_dwa_stops_or_turns_before_a_wall():
    # a 12 m wall 2 m ahead of the start: the robot drives up to it and turns along it, never into it
    wall = World(name="test/long_wall", cylinders=np.zeros((0, 3)), boxes=[_wall(-8.25, 5.0, 3.75, 5.0)])
    opts = EpisodeOptions(timeout_s=20.0)
    r = run_episode(wall, registry.make("dwa"), max_speed=0.5, seed=0, options=opts)
    assert r.status == Status.TIMEOUT  # still going round the wall after 20 s, and no collision
    assert r.min_clearance_m > 0.05
    y = r.trajectory.pose[:, 1]
    assert y.max() > 3.8  # it did drive towards the wall
    assert y.max() < 5.0 - 0.05 - 0.21  # the front of the body never reached the wall face
    assert np.ptp(r.trajectory.pose[:, 0]) > 1.0  # and turned to drive along it


@pytest.mark.slow
def test_boxed_in_dwa_stops_and_move_base_recovers():
    # sealed box: once the walls are seen navfn finds no path and every rollout (the escape's too) has
    # an impossible goal distance: the controller fails, move_base stops the robot and, after its
    # planner patience, runs the recovery behaviours; nothing backs into the unseen back wall
    p = registry.make("dwa")
    r = run_episode(_closed_box(2.0), p, max_speed=0.5, seed=0, options=EpisodeOptions(timeout_s=12.0))
    assert r.status == Status.TIMEOUT and r.min_clearance_m > 0.05
    assert p.fsm.recoveries >= 2 and p.fsm.events[0][1] == "conservative_reset"
    assert np.min(r.trajectory.cmd[:, 0]) >= 0.0  # never reversed


@pytest.mark.slow
def test_dwa_episode_is_deterministic():
    a = run_episode(corridor_world(), registry.make("dwa"), max_speed=1.0, seed=3)
    b = run_episode(corridor_world(), registry.make("dwa"), max_speed=1.0, seed=3)
    assert a.status == b.status and a.time_s == b.time_s
    assert np.array_equal(a.trajectory.pose, b.trajectory.pose)


def test_velocity_window_samples():
    p = DWAPlanner()
    from barn_eval.agents.api import EpisodeContext
    from barn_eval.sim.specs import RobotSpec, lidar_preset

    p.reset(EpisodeContext(0, 0.5, RobotSpec(), lidar_preset("paper"), np.array([0.0, 10.0])))
    sv, sw, n_fwd, rot = p._samples(0.0, 0.0, 10.0)
    assert n_fwd == 6 * 20 and len(rot) == 20 and len(sv) == 6 * 20 + 20 + 1
    assert np.allclose(np.unique(sv[:n_fwd]), [0.1, 0.18, 0.26, 0.34, 0.42, 0.5])
    assert np.isclose(sw[1], -1.0) and np.isclose(sw[19], -1.0 + 18 * 2.0 / 19)  # w window of +-1 rad/s
    assert np.all(np.abs(sw[n_fwd:-1]) >= 0.314) and sv[-1] == -0.5
    # close to the goal the window is capped at distance / sim_time
    sv, *_ = p._samples(0.0, 0.0, 0.4)
    assert np.isclose(sv[: 6 * 20].max(), 0.2)


def test_configs_and_bad_values():
    assert DWAConfig().vx_samples == 6 and FastDWAConfig().vx_samples == 12
    assert FastDWAConfig().max_vel_x == 1.0
    diff = [f for f in DWAConfig.__dataclass_fields__ if getattr(DWAConfig(), f) != getattr(FastDWAConfig(), f)]
    assert sorted(diff) == ["max_vel_x", "vx_samples"]  # the fast_dwa branch changes exactly these two
    for kw, msg in [({"vx_samples": 0}, "vx_samples"), ({"max_vel_x": -0.5}, "max_vel_x"),
                    ({"vtheta_samples": 1}, "vtheta_samples"), ({"sim_time": 0.0}, "sim_time"),
                    ({"escape_vel": 0.3}, "escape_vel"), ({"control_rate": math.nan}, "control_rate")]:
        with pytest.raises(ValueError, match=msg):
            DWAConfig(**kw)
