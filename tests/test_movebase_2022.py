"""The challenge's move_base as it ran (navigation 1.16.7): each behaviour on a hand-built case.

Footprint clearing against a plain transcription of convexFillCells, LineIterator's tie rule, the
unscaled occdist on a hand computation, the escape rollout over a lethal cell, move_base's state
machine (recoveries in order, the no-op resets, the abort), and the rule sets.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from barn_eval import registry
from barn_eval.agents.api import EpisodeContext, Observation, Planner
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.nav.costmap import LETHAL, Costmap, CostmapParams
from barn_eval.nav.footprint import fill_polygon, fill_polygon_reference, line_cost
from barn_eval.nav.movebase import MoveBase
from barn_eval.nav.movebase_fsm import RECOVERIES, MoveBaseFSM
from barn_eval.protocol import Status
from barn_eval.rules import RulesError, RuleSet, rule_set
from barn_eval.sim.specs import RobotSpec, lidar_preset
from barn_eval.sim.testworlds import corridor_world
from barn_eval.worlds.world import World
from planners.dwa import DWAConfig, score_rollouts

PADDED = np.array([[0.31, 0.265], [-0.31, 0.265], [-0.31, -0.265], [0.31, -0.265]])


# ---------------------------------------------------------------- rasterisation
def test_line_iterator_breaks_ties_as_the_source():
    cost = np.zeros((5, 5), dtype=np.uint8)
    # LineIterator (0,0)->(2,1): num starts at 1, +1 reaches den 2 at the first step: (0,0) (1,1) (2,1)
    cost[1, 0] = LETHAL  # where a textbook Bresenham (err < 0 rule) would step
    assert line_cost(cost, 0, 0, 2, 1) == 0
    cost[1, 0], cost[1, 1] = 0, LETHAL
    assert line_cost(cost, 0, 0, 2, 1) == -1
    cost[1, 1] = 200
    assert line_cost(cost, 0, 0, 2, 1) == 200


@pytest.mark.parametrize("seed", range(4))
def test_fill_polygon_equals_the_plain_transcription(seed):
    rng = np.random.default_rng(np.random.SeedSequence([seed, 18]))
    for _ in range(50):
        x, y, th = rng.uniform(1.0, 4.0), rng.uniform(1.0, 4.0), rng.uniform(-math.pi, math.pi)
        corners = PADDED * rng.uniform(0.3, 1.5)
        mask = np.zeros((100, 100), dtype=np.uint8)
        n = fill_polygon(mask, 0.0, 0.0, 0.05, corners, x, y, th)
        ref = fill_polygon_reference((100, 100), 0.0, 0.0, 0.05, corners, x, y, th)
        assert np.array_equal(mask, ref)
        assert n == int(ref.sum())
    # a corner off the map: nothing is filled (setConvexPolygonCost returns false)
    mask = np.zeros((20, 20), dtype=np.uint8)
    assert fill_polygon(mask, 0.0, 0.0, 0.05, PADDED, 0.1, 0.5, 0.0) == -1 and not mask.any()


def test_footprint_clearing_wipes_the_padded_polygon_and_nothing_outside():
    cm = Costmap(4.0, 4.0, (0.0, 0.0), CostmapParams(inscribed_radius=0.265))
    # robot at the map centre heading +x: the padded footprint spans x +-0.31, y +-0.265
    inside = cm.world_to_map(0.28, 0.24)  # near the front-left corner, inside
    outside = cm.world_to_map(0.36, 0.0)  # one cell beyond the front edge (x = 0.31)
    centre = cm.world_to_map(0.0, 0.0)
    for c in (inside, outside, centre):
        cm.obs[c] = LETHAL
    n = cm.clear_footprint((0.0, 0.0, 0.0), PADDED)
    assert n == 2
    assert cm.obs[inside] == 0 and cm.obs[centre] == 0
    assert cm.obs[outside] == LETHAL
    # the wiped cells are exactly the filled polygon
    cm.obs[:] = LETHAL
    cm.clear_footprint((0.0, 0.0, 0.3), PADDED)
    ox, oy = cm.origin
    ref = fill_polygon_reference(cm.obs.shape, ox, oy, 0.05, PADDED, 0.0, 0.0, 0.3)
    assert np.array_equal(cm.obs == 0, ref.astype(bool))


# ---------------------------------------------------------------- DWA scoring
def test_unscaled_occdist_changes_the_choice_as_a_hand_computation_says():
    # cost 100 on a band at x in [1.2, 1.3): a 2 s rollout at 0.5 m/s ends with its front edge
    # (x + 0.31) on the band, one at 0.1 m/s does not; the goal distance falls by one per cell in x
    cost = np.zeros((80, 80), dtype=np.uint8)
    ox = oy = -2.0
    cost[int((1.2 - ox) / 0.05):int((1.3 - ox) / 0.05), :] = 100
    pd = np.zeros(cost.shape)
    gd = np.repeat((200.0 - np.arange(80))[:, None], 80, axis=1)
    sv, sw = np.array([0.5, 0.1]), np.array([0.0, 0.0])
    out = {}
    for occ_scale in (0.1 * 0.05, 0.1):  # scaled by the resolution (older reading), unscaled (1.16.7)
        costs, ends = np.empty(2), np.zeros((2, 3))
        score_rollouts(cost, ox, oy, 0.05, pd, gd, PADDED, 0.0, 0.0, 0.0, 0.0, 0.0, sv, sw, 10.0, 20.0, 2.0,
                       0.02, 0.02, 0.75 * 0.05, 1.0 * 0.05, occ_scale, costs, ends)
        for k in range(2):  # the hand computation: gdist at the last scored point, 100 on the band or 0
            i = int(math.floor((ends[k, 0] - ox) / 0.05))
            occ = 100.0 if ends[k, 0] + 0.31 >= 1.2 else 0.0
            assert costs[k] == pytest.approx(0.05 * gd[i, 40] + occ_scale * occ, abs=1e-12)
        out[occ_scale] = int(np.argmin(costs))
    assert out[0.1 * 0.05] == 0  # scaled: 0.005 x 100 = 0.5 does not outweigh 16 cells of progress (0.8)
    assert out[0.1] == 1  # unscaled: 10 does: the slow sample wins


def test_a_point_with_no_path_to_the_goal_is_impossible_at_once():
    cost = np.zeros((60, 60), dtype=np.uint8)
    d = np.zeros(cost.shape)
    g = np.zeros(cost.shape)
    g[int((0.5 - -1.5) / 0.05), :] = cost.size  # an impossible cell on the way, the end beyond it reachable
    costs, ends = np.empty(1), np.zeros((1, 3))
    score_rollouts(cost, -1.5, -1.5, 0.05, d, g, PADDED, 0.0, 0.0, 0.0, 0.5, 0.0, np.array([0.5]), np.array([0.0]),
                   10.0, 20.0, 2.0, 0.02, 0.02, 0.0375, 0.05, 0.1, costs, ends)
    assert costs[0] == -2.0  # generateTrajectory checks every point, not only the end


# ---------------------------------------------------------------- the escape and move_base
def _dwa_at_origin(overrides=None):
    from barn_eval.nav.movebase import densify

    p = registry.make("dwa", overrides or {})
    p.reset(EpisodeContext(0, 0.5, RobotSpec(), lidar_preset("paper"), np.array([5.0, 0.0])))
    p.mb._init_maps(np.zeros(3))
    p.mb.plan = densify(np.array([[0.0, 0.0], [5.0, 0.0]]), 0.05)
    p.mb.plan_ok = True
    return p


def test_the_escape_rollout_is_taken_across_a_lethal_cell():
    # a lethal cell on the padded outline behind the robot (x = -0.32; the rear edge is at -0.31): every
    # rollout is invalid from its first point, the backup's too; base_local_planner backs up anyway
    obs = Observation(ranges=np.zeros(2), angles=np.zeros(2), pose=np.zeros(3), velocity=np.zeros(2),
                      goal=np.array([5.0, 0.0]), goal_robot=np.array([5.0, 0.0]), time=0.0)
    cmds = {}
    for blind in (True, False):
        p = _dwa_at_origin({"blind_backup": blind})
        lc = p.mb.local
        lc.obs[lc.world_to_map(-0.32, 0.0)] = LETHAL
        lc.inflate()
        cmds[blind] = p._control(obs, True)
        assert np.all(p.last_costs[:-1] == -1.0) and p.last_costs[-1] == -1.0
    assert cmds[True] == (DWAConfig().escape_vel, 0.0)  # the source: escape at -0.5 m/s into the cell
    assert cmds[False] == (0.0, 0.0)  # the deviation: the unpadded body would reach it within 0.2 m: wait
    assert DWAConfig().blind_backup and not DWAConfig().scale_occdist  # the source's behaviour by default


class _StubMaps:
    """MoveBase's interface for the state machine: real costmaps, a navfn that never finds a path."""

    def __init__(self, cfg):
        ctx = EpisodeContext(0, 0.5, RobotSpec(), lidar_preset("paper"), np.array([0.0, 10.0]))
        self.mb = MoveBase(cfg, ctx)
        self.mb._init_maps(np.zeros(3))
        for cm in (self.mb.local, self.mb.global_):
            i, j = cm.world_to_map(np.array([2.0, 2.05, -1.5]), np.array([0.0, 0.0, 1.0]))
            cm.obs[i, j] = LETHAL
            cm.inflate()
        self.corners = self.mb.corners
        self.local, self.global_ = self.mb.local, self.mb.global_
        self.wiped_cells = 0

    def update_maps(self, obs):
        pass

    def replan(self, pose):
        return False


def test_boxed_in_robot_runs_the_recoveries_in_order_then_aborts():
    cfg = DWAConfig()
    stub = _StubMaps(cfg)
    fsm = MoveBaseFSM(cfg, stub)
    before = (stub.local.obs.copy(), stub.global_.obs.copy())
    yaw, t, turned, cmds = 0.0, 0.0, 0.0, []
    for _ in range(int(60 / 0.05)):
        obs = Observation(ranges=np.zeros(2), angles=np.zeros(2), pose=np.array([0.0, 0.0, yaw]),
                          velocity=np.zeros(2), goal=np.array([0.0, 10.0]), goal_robot=np.zeros(2), time=t)
        v, w = fsm.step(obs, lambda o, fresh: None)
        cmds.append((t, v, w))
        yaw += w * 0.05
        turned += abs(w) * 0.05
        t = round(t + 0.05, 10)
    names = [e for _, e in fsm.events]
    assert names == [*RECOVERIES, "abort"]
    times = [tt for tt, _ in fsm.events]
    assert 5.0 < times[0] < 5.2  # planner_patience, then the recovery
    assert all(b - a > 5.0 for a, b in zip(times[1:], times[2:]))  # 5 s of failed planning between them
    assert turned == pytest.approx(2 * 2 * math.pi, abs=2 * cfg.recovery_yaw_tolerance + 0.2)  # two full turns
    assert all(abs(w) <= cfg.recovery_max_vel_theta + 1e-12 and v == 0.0 for _, v, w in cmds)
    assert fsm.aborted and all(v == 0.0 and w == 0.0 for tt, v, w in cmds if tt > times[-1])
    # the two clear-costmap resets clear a layer this configuration does not have: nothing changed
    assert np.array_equal(before[0], stub.local.obs) and np.array_equal(before[1], stub.global_.obs)
    assert fsm.info() == {"recoveries": 4, "reversal_m": 0.0, "wiped_cells": 0, "aborted": 1}


def test_rotate_recovery_stops_at_a_lethal_cell_under_the_turning_outline():
    cfg = DWAConfig()
    stub = _StubMaps(cfg)
    i, j = stub.local.world_to_map(0.2, 0.37)  # inside the circle the padded corners sweep (r = 0.408)
    stub.local.obs[i, j] = LETHAL
    stub.local.inflate()
    from barn_eval.nav.movebase_fsm import RotateRecovery

    assert RotateRecovery(cfg, 0.0).step(stub, np.zeros(3)) is None
    j2 = stub.local.world_to_map(0.2, 0.7)[1]  # beyond the swept circle: the turn goes ahead
    stub.local.obs[i, j] = 0
    stub.local.obs[i, j2] = LETHAL
    stub.local.inflate()
    assert RotateRecovery(cfg, 0.0).step(stub, np.zeros(3)) == pytest.approx(cfg.recovery_max_vel_theta)


def test_move_base_columns_reach_the_episode_record():
    r = run_episode(corridor_world(), registry.make("dwa"), max_speed=0.5, seed=0)
    assert r.status == Status.SUCCESS
    assert r.info["planner_info"] == {"recoveries": 0, "reversal_m": 0.0, "wiped_cells": 0, "aborted": 0}


@pytest.mark.parametrize("kw,msg", [({"controller_patience": -1.0}, "controller_patience.*>= 0"),
                                    ({"planner_patience": math.nan}, "planner_patience"),
                                    ({"recovery_max_vel_theta": 0.0}, "recovery_max_vel_theta.*> 0"),
                                    ({"recovery_min_vel_theta": 2.0}, "recovery_min_vel_theta")])
def test_recovery_options_out_of_range(kw, msg):
    with pytest.raises(ValueError, match=msg):
        DWAConfig(**kw)


# ---------------------------------------------------------------- rule sets
class _StopShort(Planner):
    """Drives straight at the goal and stops 0.7 m before it."""

    name = "stop_short"

    def act(self, obs):
        d = float(np.hypot(*(obs.goal - obs.pose[:2])))
        return (0.5 if d > 0.7 else 0.0), 2.0 * math.remainder(math.atan2(*(obs.goal - obs.pose[:2])[::-1])
                                                               - obs.pose[2], 2 * math.pi)


def _run(rules: RuleSet):
    w = rules.apply(corridor_world())
    opts = EpisodeOptions(clock_start=rules.clock, timeout_s=30.0, success_radius=rules.success_radius,
                          record_trajectory=False)
    return run_episode(w, _StopShort(), max_speed=0.5, seed=0, options=opts), w


def test_a_run_that_stops_0_7_m_short_fails_under_2022_and_succeeds_today():
    ok, w_today = _run(rule_set("challenge"))
    short, w_2022 = _run(rule_set("challenge2022"))
    assert ok.status == Status.SUCCESS
    assert short.status == Status.TIMEOUT
    assert tuple(w_2022.start) == (-2.0, 3.0, 1.57) and tuple(w_2022.goal) == (-2.0, 13.0)
    assert tuple(w_today.start[:2]) == (-2.25, 3.0)


def test_challenge2022_reference_path_starts_at_its_start():
    from barn_eval.worlds.world import resolve_world_set

    w = resolve_world_set("barn_real_sample").load(1)
    w22 = rule_set("challenge2022").apply(w)
    assert tuple(w22.path[0]) == (-2.0, 3.0) and tuple(w22.path[-1]) == (-2.0, 13.0)
    assert np.array_equal(w22.path[1:-1], w.path[1:-1])
    first = math.hypot(*(w.path[1] - (-2.0, 3.0))) - math.hypot(*(w.path[1] - w.path[0]))
    last = math.hypot(*(w.path[-2] - (-2.0, 13.0))) - math.hypot(*(w.path[-2] - w.path[-1]))
    assert w22.path_length == pytest.approx(w.path_length + first + last, abs=1e-9)
    assert rule_set("paper").apply(w) is w


def test_bad_rule_sets_name_the_field():
    with pytest.raises(RulesError, match="valid rule sets: paper, challenge, challenge2022"):
        rule_set("nope")
    with pytest.raises(RulesError, match="success_radius must be > 0"):
        RuleSet("r", (-2.0, 3.0, 1.57), (-2.0, 13.0), 0.0, 100.0, "moved")
    blocked = World(name="test/blocked", cylinders=np.array([[-2.0, 3.0, 0.075]]))
    with pytest.raises(RulesError, match="start .* lies inside obstacle 0"):
        rule_set("challenge2022").apply(blocked)
    far = RuleSet("far", (50.0, 3.0, 0.0), (-2.0, 13.0), 0.5, 100.0, "moved")
    with pytest.raises(RulesError, match="start .* lies outside world"):
        far.apply(World(name="test/one", cylinders=np.array([[0.0, 5.0, 0.075]])))


def test_cli_refuses_an_unknown_rule_set(capsys):
    from barn_eval.cli.app import main

    assert main(["run", "--planner", "dwa", "--world", "barn_real_sample:1", "--speed", "0.5",
                 "--rules", "nope"]) == 2
    err = capsys.readouterr().err
    assert "unknown rule set 'nope'" in err and "challenge2022" in err and len(err.strip().splitlines()) == 1


def test_2022_odometry_anchors_yaw_to_the_imu_and_keeps_position_from_the_wheels():
    from barn_eval.sim.odometry import OdomEstimate
    from barn_eval.sim.specs import profile_preset

    g = profile_preset("gazebo")
    assert g.yaw_from_imu and g.heading_noise == 0.005 and g.heading_drift == 0.005  # jackal.gazebo's hector IMU
    # a gyro with a large bias spins for 60 s: the IMU-anchored yaw stays within a few of its noise sigmas
    # of the truth, while the fused-gyro yaw (the drifting variant) walks away by bias x time
    for anchored in (True, False):
        prof = g.replace(yaw_from_imu=anchored, gyro_drift=0.0, gyro_noise=0.0)
        est = OdomEstimate(prof, 0.01, np.random.default_rng(0))
        est.reset(0.0, 0.0, 0.0)
        yaw = 0.0
        for _ in range(6000):
            yaw = math.remainder(yaw + 0.5 * 0.01, 2 * math.pi)
            est.bias = 0.01  # rad/s of gyro bias
            est.step(0.2, 0.5, 0.5, yaw)
        err = abs(math.remainder(est.yaw - yaw, 2 * math.pi))
        if anchored:
            assert err < 5 * 0.005 + 0.02
        else:
            assert err > 0.3
    # position from the wheels along the yaw, vy = 0: driving straight along +x moves x only
    est = OdomEstimate(g.replace(heading_noise=0.0, heading_drift=0.0), 0.01, np.random.default_rng(0))
    est.reset(0.0, 0.0, 0.0)
    for _ in range(100):
        est.step(1.0, 0.0, 0.0, 0.0)
    assert est.x == pytest.approx(1.0, abs=1e-12) and est.y == 0.0


def test_a_replan_on_unchanged_costs_from_the_same_cell_equals_a_fresh_navfn_search():
    from barn_eval.worlds.world import resolve_world_set

    w = resolve_world_set("barn_real_sample").load(1)
    p = registry.make("dwa")
    run_episode(w, p, max_speed=0.5, seed=0, options=EpisodeOptions(timeout_s=3.0, record_trajectory=False))
    mb = p.mb
    pose = np.array([mb.plan[0, 0] + 0.004, mb.plan[0, 1] - 0.003, 1.0])
    mb.replan(pose)
    cached = mb.plan.copy()
    mb._plan_key = None  # forget the search: navfn runs again on the same costs
    mb.replan(pose)
    assert np.array_equal(cached, mb.plan) and np.array_equal(mb.plan[0], pose[:2])
