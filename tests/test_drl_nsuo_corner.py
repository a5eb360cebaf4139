"""The corner scenario (the paper's Env2): geometry, SRob1 timing, the corner selection of v_c."""

import math

import numpy as np
import pytest

from barn_eval.agents.api import Planner, PlannerConfig
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.sim import Simulator
from barn_eval.sim.moving import MovingPath
from planners.drl_nsuo.corner import CORNER, CornerConfig, corner_rates, corner_world, srob1


def test_world_start_free_and_corner_closed():
    w = corner_world()
    sim = Simulator(w)
    sim.reset()
    # back wall face at y = -0.95, robot rear at y = -0.21 (sides: 1 - 0.05 - 0.105 = 0.845)
    assert sim.clearance() == pytest.approx(0.74, abs=1e-6)
    # the east arm is hidden from the vertical corridor: the beam from (0, 4) towards (5, 7) is blocked
    sim.reset((0.0, 4.0, math.atan2(3.0, 5.0)))
    r = sim.scan()
    assert r[len(r) // 2] < math.hypot(5.0, 3.0) - 1.0


def test_srob1_reaches_the_meeting_point_on_time():
    cfg = CornerConfig()
    for arrive in (1.0, 7.3, 30.0):
        ob = srob1(cfg, arrive, 0.0, 6.8)
        path = MovingPath(ob)
        x, y, _, vx, vy = path.state(arrive - ob.start_time)
        assert (x, y) == pytest.approx((0.0, 6.8), abs=1e-9)
        assert (vx, vy) == pytest.approx((-1.7, 0.0))
        assert ob.waypoints[0][0] <= cfg.srob_x_start_max
    # the lane keeps SRob1 off the walls
    assert srob1(cfg, 5.0, 0.0, 7.95).waypoints[0][1] == pytest.approx(8.0 - 0.2 - 0.05 - 0.05)


class _Straight(Planner):
    """Drives straight at a fixed speed (no sensing): must meet SRob1 when it is timed to."""

    name = "straight"

    def act(self, obs):
        return 0.5, 0.0


def test_blind_robot_is_hit_when_timed_and_missed_when_not():
    cfg = CornerConfig()
    w = corner_world()
    # straight up the corridor at 0.5 m/s: centre at y = 6.8 after 13.6 s; SRob1 at x = 0 then
    hit = run_episode(w, _Straight(PlannerConfig()), max_speed=0.5, seed=0,
                      options=EpisodeOptions(moving=(srob1(cfg, 13.6, 0.0, 6.8),)))
    assert hit.status.value == "collision" and 13.0 < hit.time_s < 14.0
    early = run_episode(w, _Straight(PlannerConfig()), max_speed=0.5, seed=0,
                        options=EpisodeOptions(moving=(srob1(cfg, 6.0, 0.0, 6.8),)))
    assert early.status.value == "collision" and early.time_s > 15.0  # the top wall, later


def test_corner_rates_selects_steps_near_the_corner():
    class R:  # a stand-in EpisodeResult
        class trajectory:
            pose = np.array([[0, 0, 0], [1, 5.5, 0], [1.2, 6.2, 0], [5, 7, 0]], float)

        change_rate = np.array([0.9, 1.3, 1.1])

    # rates[i] lies between poses i and i + 1: pose 1 and 2 are within 1.5 m of (1, 6)
    assert np.hypot(1 - CORNER[0], 5.5 - CORNER[1]) < 1.5
    np.testing.assert_array_equal(corner_rates(R, CornerConfig()), [0.9, 1.3])
