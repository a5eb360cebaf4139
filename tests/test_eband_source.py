"""E-Band against eband_local_planner 0.4.0: each behaviour on a hand-built case, with the outcome the
source implies (file:line references in planners/CLASSICAL.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from barn_eval.agents.api import EpisodeContext, Observation
from barn_eval.nav.costmap import LETHAL
from barn_eval.nav.movebase import densify
from barn_eval.sim.specs import RobotSpec, lidar_preset
from planners.eband import EBandConfig, EBandPlanner, bubble_radius, force_sweep

RFREE = -math.log(1 / 252) / 10  # the expansion of a free cell: 0.553 m
INSCRIBED_R = 0.265


def _planner(plan_end=(5.0, 0.0), **cfg) -> EBandPlanner:
    p = EBandPlanner(EBandConfig(**cfg))
    p.reset(EpisodeContext(0, 0.5, RobotSpec(), lidar_preset("paper"), np.array(plan_end)))
    p.mb._init_maps(np.zeros(3))
    p.mb.plan = densify(np.array([[0.0, 0.0], list(plan_end)]), 0.05)
    p.mb.plan_ok = True
    return p


def _wall(p: EBandPlanner, x: float, y0: float = -3.0, y1: float = 3.0) -> None:
    """A lethal wall along x = const in the local costmap, inflated."""
    lc = p.mb.local
    ys = np.arange(y0, y1, 0.025)
    i, j = lc.world_to_map(np.full_like(ys, x), ys)
    lc.obs[i, j] = LETHAL
    lc.inflate()


# ------------------------------------------------------------------ bubble size
def test_expansion_is_the_cost_conversion_not_the_clearance():
    cost = np.array([[0, 177, 252, 253, 254, 255]], dtype=np.uint8)
    r = [bubble_radius(cost, 0.0, 0.0, 0.05, 0.025, 0.05 * k + 0.025, 10.0) for k in range(6)]
    assert math.isclose(r[0], RFREE) and math.isclose(r[5], RFREE)  # free and unknown count as cost 1
    assert math.isclose(r[1], -math.log(177 / 252) / 10)
    assert r[2] == 0.0 and r[3] == 0.0 and r[4] == 0.0
    assert math.isclose(bubble_radius(cost, 0.0, 0.0, 0.05, -1.0, 0.0, 10.0), RFREE)  # off the map: cost 1


def test_expansion_near_a_wall_is_the_distance_beyond_the_inscribed_radius():
    p = _planner()
    _wall(p, 2.0)
    lc = p.mb.local
    wall_cell_x = lc.map_to_world(*lc.world_to_map(2.0, 0.0))[0]
    for d in (0.275, 0.285, 0.295):  # inside the inflation radius (0.30 m): cost = 252 exp(-10 (d - 0.265))
        x = 2.0 - d
        cx = lc.map_to_world(*lc.world_to_map(x, 0.0))[0]
        dist = abs(wall_cell_x - cx)
        r = p._r(x, 0.0)
        # the cost is truncated to an integer: the expansion errs by at most ln(c / (c - 1)) / 10
        assert dist - INSCRIBED_R <= r <= dist - INSCRIBED_R + math.log(253 / 176) / 10 + 1e-9
    assert p._r(2.0 - 0.2, 0.0) == 0.0  # the centre inside the inscribed radius: invalid
    assert math.isclose(p._r(2.0 - 0.45, 0.0), RFREE)  # beyond the inflation: cost 0, counted as 1


# ------------------------------------------------------------------ refinement
def test_remove_and_fill_halves_recursively():
    p = _planner()
    xs = np.arange(6) * 0.25  # overlap limit 0.7 x 2 x 0.553 = 0.774 m
    band = np.column_stack([xs, np.zeros(6), np.zeros(6), np.full(6, RFREE)])
    out, ok = p.refine(band)
    # halves [0..2] -> (0, 0.5), [2..5] -> (0.5, 1.25); 0 and 1.25 do not overlap, so 0.5 stays
    # (a greedy farthest-overlap pass would keep 0.75 instead)
    assert ok and np.allclose(out[:, 0], [0.0, 0.5, 1.25])


def test_fill_gap_inserts_midpoints_with_interpolated_yaw_and_breaks_at_a_wall():
    p = _planner()
    band = np.array([[0.0, 0.0, 0.0, RFREE], [3.0, 0.0, 1.0, RFREE]])
    out, ok = p.refine(band)
    assert ok and len(out) == 5 and np.allclose(out[:, 0], [0.0, 0.75, 1.5, 2.25, 3.0])
    assert np.allclose(out[:, 2], [0.0, 0.25, 0.5, 0.75, 1.0])
    _wall(p, 1.5)
    band[:, 3] = [p._r(x, 0.0) for x in band[:, 0]]
    out, ok = p.refine(band)
    assert not ok and out is band  # broken: the band is left as it was


# ------------------------------------------------------------------ forces
def _sweep(p, band):
    lc, cfg = p.mb.local, p.config
    ox, oy = lc.origin
    xs, ys, ts, rs = (np.ascontiguousarray(band[:, c]) for c in range(4))
    moved = force_sweep(xs, ys, ts, rs, len(band), lc.cost, ox, oy, lc.resolution, cfg.costmap_weight,
                        cfg.internal_force_gain, cfg.external_force_gain, cfg.tiny_bubble_distance,
                        cfg.tiny_bubble_expansion, p.rc, cfg.min_relative_overlap, cfg.significant_force,
                        cfg.equilibrium_relative_overshoot, cfg.equilibrium_max_recursion_depth)
    return moved, np.column_stack([xs, ys, ts, rs])


def test_a_small_force_still_moves_the_bubble():
    p = _planner()
    # a 2 cm kink in free space: internal force ~0.11 < significant_force 0.15, yet applyForces moves it
    band = np.array([[0.0, 0.0, 0.0, RFREE], [0.35, 0.02, 0.0, RFREE], [0.7, 0.0, 0.0, RFREE]])
    moved, out = _sweep(p, band)
    # visited twice (forward, then back): the jump r x F overshoots to -0.043, the reversed force
    # (0.245) is significant, the half step gives -0.0115 (force 0.066 < 0.15: accepted); back:
    # +0.036 jumps to 0.025 and the reversed force (0.14) is not significant: accepted
    assert moved == 2 and abs(out[1, 1] - 0.0249) < 0.001
    # a straight band in free space feels no force and stays
    band[1, 1] = 0.0
    moved, out = _sweep(p, band)
    assert np.allclose(out, band)


def test_external_force_pushes_away_from_a_wall():
    p = _planner()
    _wall(p, 0.9, -3.0, 3.0)  # wall along x = 0.9, band along y at x = 0.5
    band = np.array([[0.5, -0.4, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0], [0.5, 0.4, 0.0, 0.0]])
    band[:, 3] = [p._r(x, y) for x, y in band[:, :2]]
    assert np.all(band[:, 3] > 0)
    moved, out = _sweep(p, band)
    assert moved >= 1 and out[1, 0] < 0.5 and out[1, 3] >= band[1, 3]


def test_the_robot_yaw_couples_into_the_next_bubble():
    """Plan poses carry yaw 0, the robot its own: bubble 1 feels a torque and the tangent has a yaw part."""
    p = _planner()
    band = np.array([[0.0, 0.0, math.pi / 2, RFREE], [0.35, 0.0, 0.0, RFREE], [0.7, 0.0, 0.0, RFREE]])
    _, out = _sweep(p, band)
    assert out[1, 2] > 0.0  # turned towards the robot's yaw


# ------------------------------------------------------------------ setPlan / addFrames
def test_window_is_half_the_local_map_with_the_first_point_beyond():
    p = _planner(plan_end=(8.0, 0.0))
    s, e, counts = p._window(np.zeros(3), len(p.mb.plan))
    half = (200 - 1 + 0.5) * 0.05 / 2  # getSizeInMetersX / 2 of the 10 m map: 4.9875 m
    assert s == 0 and p.mb.plan[e, 0] >= half and p.mb.plan[e - 1, 0] < half
    assert counts == (len(p.mb.plan), len(p.mb.plan) - e)


def test_set_plan_in_collision_resets_the_local_costmap_and_retries():
    p = _planner()
    _wall(p, 2.0, -0.2, 0.2)  # across the plan
    assert p._to_band(p._poses(0, 20)) is not None and p._to_band(p._poses(0, 60)) is None
    assert p.set_plan(np.zeros(3))
    assert p.n_resets == 1 and not p.mb.local.obs.any()  # resetLayers: nothing left in the local map
    assert len(p.band) >= 2 and np.all(p.band[:, 3] > 0)
    p2 = _planner(reset_on_failed_plan=False)
    _wall(p2, 2.0, -0.2, 0.2)
    assert not p2.set_plan(np.zeros(3))  # move_base then aborts the goal


def test_failed_set_plan_aborts_the_goal():
    p = _planner(reset_on_failed_plan=False)
    _wall(p, 2.0, -0.2, 0.2)
    obs = Observation(np.array([5.0, 5.0]), np.array([0.0, 0.1]), np.zeros(3), np.zeros(2), np.array([5.0, 0.0]),
                      np.array([5.0, 0.0]), 0.0)
    assert p._control(obs, True) == (0.0, 0.0) and p.fsm.aborted


def test_robot_connects_to_the_farthest_overlapping_bubble_and_fails_in_collision():
    p = _planner()
    assert p.set_plan(np.zeros(3))
    far = p.band[np.hypot(p.band[:, 0] - 0.3, p.band[:, 1]) < 0.7 * (RFREE + p.band[:, 3])][-1]
    assert p._add_robot(np.array([0.3, 0.0, 0.0]))
    assert np.allclose(p.band[0, :3], [0.3, 0.0, 0.0]) and np.allclose(p.band[1], far)
    _wall(p, 0.5, -1.0, 1.0)  # the robot's centre now 0.2 m from a wall: inscribed, no command
    assert not p._add_robot(np.array([0.3, 0.0, 0.0]))


# ------------------------------------------------------------------ controller
def _straight(p, yaw=0.0, n=8, step=0.7):
    xs = np.arange(n) * step
    p.band = np.column_stack([xs, np.zeros(n), np.zeros(n), np.full(n, RFREE)])
    p.band[0, 2] = yaw


def test_controller_on_a_straight_band_is_the_hand_computation():
    p = _planner()
    _straight(p, yaw=0.2)
    v, w = p._twist()
    assert math.isclose(v, 2.0 * 0.7 * RFREE * 0.5 * math.cos(0.2)) and math.isclose(w, 4.0 * -0.2)
    _straight(p, yaw=1.0)  # beyond atan2(0.7 r1, d1) = 0.505 rad: turn in place at the limit
    assert p._twist() == (0.0, -1.0)


def test_controller_slows_near_the_band_end_but_caps_at_the_full_speed():
    p = _planner()
    _straight(p, n=2, step=0.7)  # the band's end 0.7 m away: vmax halved
    v, _ = p._twist()
    assert math.isclose(v, 2.0 * 0.7 * RFREE * 0.25)
    p.vmax = 1.0
    p.band[:, 3] = 1.2  # a big robot bubble: 2 x 0.7 x 1.2 x 0.5 = 0.84, not capped at the halved 0.5
    p.band[1, 0] = 0.7
    v, _ = p._twist()
    assert math.isclose(v, 0.84)
    p.vmax = 0.2  # below 0.3 m/s the near-goal limit is 0.15 (and the cap stays 0.2)
    v, _ = p._twist()
    assert math.isclose(v, 0.2)
    p.band[:, 3] = RFREE
    v, _ = p._twist()
    assert math.isclose(v, 2.0 * 0.7 * RFREE * 0.15)


def test_controller_final_turn_at_the_goal():
    p = _planner(goal_yaw=0.0)
    p.band = np.array([[0.0, 0.0, 0.5, RFREE], [0.03, 0.0, 0.0, RFREE]])
    v, w = p._twist()
    assert v == 0.0 and math.isclose(w, -1.0) and p.in_final_turn
    p.band[0, 2] = 0.01
    assert p._twist() == (0.0, 0.0) and p.last_choice == "goal"


@pytest.mark.parametrize("bad", [{"xy_goal_tolerance": -0.1}, {"min_in_place_vel_th": -1.0}])
def test_new_fields_are_validated(bad):
    with pytest.raises(ValueError):
        EBandConfig(**bad)
