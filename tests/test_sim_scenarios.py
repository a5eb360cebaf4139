"""The closed-corner scenario: a speed-keeping robot meets SRob1 at the corner; a patient one does not."""

import math

import pytest

from barn_eval.agents.api import Planner, PlannerConfig
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.protocol import Status
from barn_eval.sim.scenarios import corner_scenario


class WaypointFollower(Planner):
    """Drives through the given waypoints at full speed; optionally waits `wait_s` before the junction."""

    name = "test_waypoints"

    def __init__(self, waypoints, wait_at=None, wait_s=0.0):
        super().__init__(PlannerConfig())
        self.waypoints = [tuple(w) for w in waypoints]
        self.wait_at, self.wait_s = wait_at, wait_s

    def reset(self, ctx):
        super().reset(ctx)
        self.k = 0
        self.wait_until = None

    def act(self, obs):
        x, y, yaw = obs.pose
        if self.k < len(self.waypoints) - 1 and math.dist((x, y), self.waypoints[self.k]) < 0.4:
            self.k += 1
        if self.wait_at is not None and y >= self.wait_at and self.k == 0:
            if self.wait_until is None:
                self.wait_until = obs.time + self.wait_s
            if obs.time < self.wait_until:
                return (0.0, 0.0)
        tx, ty = self.waypoints[self.k]
        b = math.atan2(ty - y, tx - x) - yaw
        b = (b + math.pi) % (2 * math.pi) - math.pi
        return (self.ctx.max_speed * max(0.0, math.cos(b)) ** 4, 3.0 * b)


@pytest.mark.parametrize("speed", [0.5, 1.0])
def test_speed_keeper_meets_srob1_at_the_corner(speed):
    sc = corner_scenario(speed)
    wp = [sc.junction, tuple(sc.world.goal)]
    opts = EpisodeOptions(moving=sc.moving)
    res = run_episode(sc.world, WaypointFollower(wp), max_speed=speed, seed=0, options=opts)
    assert res.status == Status.COLLISION
    x, y = res.trajectory.pose[-1, :2]
    assert math.dist((x, y), sc.junction) < 1.0  # at the corner
    mt = res.info["moving_trajectory"]  # SRob1 recorded with the trajectory rows: it is there too
    assert mt.shape == (len(res.trajectory.t), 1, 5)
    assert math.dist(mt[-1, 0, :2], (x, y)) < 0.8 and mt[-1, 0, 3] == pytest.approx(1.7)
    # without SRob1 the same driver gets through
    free = run_episode(sc.world, WaypointFollower(wp), max_speed=speed, seed=0)
    assert free.status == Status.SUCCESS
    # a driver that waits 4 s before the junction lets SRob1 pass and then follows it
    wait = run_episode(sc.world, WaypointFollower(wp, wait_at=-1.5, wait_s=4.0), max_speed=speed, seed=0,
                       options=opts)
    assert wait.status == Status.SUCCESS


def test_bad_scenario_arguments():
    with pytest.raises(ValueError, match="max_speed"):
        corner_scenario(0.0)
    with pytest.raises(ValueError, match="cannot be timed"):
        corner_scenario(3.0, trigger_after=5.5)
