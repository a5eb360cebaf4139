"""The corner scenario (the paper's Env2, barn_eval.scenarios.corner, its one home): geometry, SRob1 timing,
the corner selection of v_c."""

import math

import numpy as np
import pytest

from barn_eval.agents.api import Planner, PlannerConfig
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.scenarios import region_change_rate
from barn_eval.scenarios.corner import CORNER, CORNER_RADIUS, EAST_X, SROB1, corner_world, srob1_at
from barn_eval.sim import Simulator
from barn_eval.sim.moving import MovingPath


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
    for arrive in (1.0, 7.3, 30.0):
        ob = srob1_at(6.8, arrive, 0.0)
        path = MovingPath(ob)
        x, y, _, vx, vy = path.state(arrive - ob.start_time)
        assert (x, y) == pytest.approx((0.0, 6.8), abs=1e-9)
        assert (vx, vy) == pytest.approx((-SROB1["speed"], 0.0))
        assert ob.waypoints[0][0] <= EAST_X


class _Straight(Planner):
    """Drives straight at a fixed speed (no sensing): must meet SRob1 when it is timed to."""

    name = "straight"

    def act(self, obs):
        return 0.5, 0.0


def test_blind_robot_is_hit_when_timed_and_missed_when_not():
    w = corner_world()
    # straight up the corridor at 0.5 m/s: centre at y = 6.8 after 13.6 s; SRob1 at x = 0 then
    hit = run_episode(w, _Straight(PlannerConfig()), max_speed=0.5, seed=0,
                      options=EpisodeOptions(moving=(srob1_at(6.8, 13.6, 0.0),)))
    assert hit.status.value == "collision" and 13.0 < hit.time_s < 14.0
    early = run_episode(w, _Straight(PlannerConfig()), max_speed=0.5, seed=0,
                        options=EpisodeOptions(moving=(srob1_at(6.8, 6.0, 0.0),)))
    assert early.status.value == "collision" and early.time_s > 15.0  # the top wall, later


def test_region_change_rate_selects_steps_near_the_corner():
    class R:  # a stand-in EpisodeResult
        class trajectory:
            pose = np.array([[0, 0, 0], [1, 5.5, 0], [1.2, 6.2, 0], [5, 7, 0]], float)

        change_rate = np.array([0.9, 1.3, 1.1])

    # rates[i] lies between poses i and i + 1: poses 1 and 2 are within 1.5 m of the corner, pose 3 is not
    assert np.hypot(1 - CORNER[0], 5.5 - CORNER[1]) < CORNER_RADIUS
    assert region_change_rate(R, (*CORNER, CORNER_RADIUS)) == pytest.approx(np.mean([0.9, 1.3]))
    assert math.isnan(region_change_rate(R, None))
