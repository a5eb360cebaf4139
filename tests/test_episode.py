"""The episode loop: the three verdicts, errors from planners, determinism, the record."""

import math
import time

import numpy as np
import pytest

from barn_eval import protocol as P
from barn_eval.agents.api import Planner, PlannerConfig
from barn_eval.episode.change_rate import change_rate
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.protocol import ClockStart, Status
from barn_eval.sim import MovingObstacle, SimError
from barn_eval.sim.testworlds import corridor_world, cylinder_field, sealed_world, wall_world
from barn_eval.worlds.world import World


class GoalSeeker(Planner):
    """Turn towards the goal, drive at max speed; optionally stop when something is close ahead."""

    name = "test_goal_seeker"

    def __init__(self, stop_distance=0.0, rate=20.0):
        super().__init__(PlannerConfig())
        self.stop_distance = stop_distance
        self.rate = rate
        self.calls = 0

    @property
    def control_rate(self):
        return self.rate

    def act(self, obs):
        self.calls += 1
        bearing = obs.goal_bearing
        front = obs.ranges[np.abs(obs.angles) < math.radians(30)]
        v = self.ctx.max_speed if front.min() > self.stop_distance else 0.0
        return v * max(0.0, math.cos(bearing)), 2.0 * bearing


class Straight(Planner):
    name = "test_straight"

    def act(self, obs):
        return (1.0, 0.0)


class Scripted(Planner):
    """Returns the given outputs in turn (the last forever)."""

    name = "test_scripted"

    def __init__(self, outputs, sleep=0.0, spin=0.0):
        super().__init__(PlannerConfig())
        self.outputs = list(outputs)
        self.sleep = sleep
        self.spin = spin  # s of CPU time burnt per call

    def act(self, obs):
        if self.sleep:
            time.sleep(self.sleep)
        t0 = time.thread_time()
        while time.thread_time() - t0 < self.spin:
            pass
        out = self.outputs.pop(0) if len(self.outputs) > 1 else self.outputs[0]
        if isinstance(out, Exception):
            raise out
        return out


def test_empty_corridor_success():
    res = run_episode(corridor_world(), GoalSeeker(), max_speed=1.0, seed=0)
    assert res.status == Status.SUCCESS, res.error
    # 9 m to the success circle at 1 m/s; the 0.05 s ramp costs 0.02 m: 9.02 s (+1 step of rounding)
    assert res.time_s == pytest.approx(9.02, abs=0.011)
    assert res.distance_m == pytest.approx(9.0, abs=0.011)
    assert math.hypot(*(res.trajectory.pose[-1, :2] - P.GOAL_XY)) <= P.SUCCESS_RADIUS
    assert res.min_clearance_m == pytest.approx(1.0 - 0.105 - 0.05, abs=1e-9)  # half corridor - half width - wall
    # change rate: one per pair of consecutive control-step scans
    n_ctrl = res.info["control_steps"]
    assert len(res.change_rate) == n_ctrl - 1
    assert len(res.trajectory.t) == n_ctrl + 1  # plus the final state
    assert res.planner_ms_mean >= 0


def test_wall_ahead_collision():
    res = run_episode(wall_world(3.0), Straight(), max_speed=2.0, seed=0)
    assert res.status == Status.COLLISION
    assert res.min_clearance_m == 0.0
    y_front = res.trajectory.pose[-1, 1] + 0.21
    assert 3.0 + 3.0 - 0.05 <= y_front <= 3.0 + 3.0 - 0.05 + 0.0101  # the wall face, within one step
    assert res.time_s < 3.0


class Reverse(Planner):
    name = "test_reverse"

    def act(self, obs):
        return (-0.5, 0.0)


def test_contact_velocity_tells_forward_from_reversing():
    """A collision records the body's true (v, w) at contact: +1 m/s into the wall ahead (the run's speed
    reached under the default limits), -0.5 m/s backing into the wall 0.5 m behind the start."""
    ahead = run_episode(wall_world(3.0), Straight(), max_speed=1.0, seed=0)
    assert ahead.status == Status.COLLISION
    assert ahead.info["contact_velocity"] == pytest.approx((1.0, 0.0), abs=1e-12)
    behind = World(name="test/wall_behind", cylinders=np.zeros((0, 3)),
                   boxes=[(P.START_POSE[0], P.START_POSE[1] - 0.5, 2.0, 0.1, 0.0)])
    back = run_episode(behind, Reverse(), max_speed=1.0, seed=0)
    assert back.status == Status.COLLISION
    assert back.info["contact_velocity"] == pytest.approx((-0.5, 0.0), abs=1e-12)
    # the robot's rear (0.21 m behind the centre) is at the wall's face (0.05 m thick each side), within a step
    assert P.START_POSE[1] - 0.5 + 0.05 - 0.006 <= back.trajectory.pose[-1, 1] - 0.21 <= P.START_POSE[1] - 0.45
    free = run_episode(corridor_world(), Straight(), max_speed=1.0, seed=0)
    assert "contact_velocity" not in free.info


def test_sealed_world_timeout():
    res = run_episode(sealed_world(), GoalSeeker(stop_distance=0.5), max_speed=1.0, seed=0)
    assert res.status == Status.TIMEOUT
    assert res.time_s == P.TIMEOUT_S
    assert res.info["sim_time_s"] == pytest.approx(P.TIMEOUT_S)
    assert res.min_clearance_m > 0


def test_short_timeout_and_moved_clock():
    opts = EpisodeOptions(timeout_s=3.0, clock_start=ClockStart.MOVED)
    res = run_episode(sealed_world(), GoalSeeker(stop_distance=0.5), max_speed=1.0, seed=0, options=opts)
    assert res.status == Status.TIMEOUT and res.time_s == 3.0
    # the moved clock starts 0.1 m into the run: the corridor takes ~0.1 s less than with the zero clock
    zero = run_episode(corridor_world(), GoalSeeker(), max_speed=1.0, seed=0)
    moved = run_episode(corridor_world(), GoalSeeker(), max_speed=1.0, seed=0,
                        options=EpisodeOptions(clock_start="moved"))
    assert moved.status == Status.SUCCESS
    assert zero.time_s - moved.time_s == pytest.approx(0.13, abs=0.011)  # 0.1 m at 1 m/s after a 0.05 s ramp


def test_control_rate_holds_the_command():
    p = GoalSeeker(rate=5.0)
    res = run_episode(corridor_world(), p, max_speed=0.5, seed=0, options=EpisodeOptions(timeout_s=2.0))
    assert res.status == Status.TIMEOUT
    assert p.calls == 10 and res.info["control_period_steps"] == 20
    assert np.allclose(np.diff(res.trajectory.t[:-1]), 0.2)
    assert np.all(res.trajectory.cmd[:, 0] <= 0.5)


def test_speed_limit_is_applied():
    res = run_episode(corridor_world(), Straight(), max_speed=0.5, seed=0, options=EpisodeOptions(timeout_s=2.0))
    assert np.all(res.trajectory.cmd[:, 0] == 0.5)
    assert res.trajectory.vel[:, 0].max() == pytest.approx(0.5)


@pytest.mark.parametrize("out, reason", [
    ((float("nan"), 0.0), "non-finite"),
    ((0.1, float("inf")), "non-finite"),
    ((0.1, 0.2, 0.3), "shape"),
    ("go", "(v, w)"),
    (None, "(v, w)"),
    (RuntimeError("boom"), "RuntimeError: boom"),
])
def test_planner_bad_output_is_an_error_status(out, reason):
    res = run_episode(corridor_world(), Scripted([(0.5, 0.0)] * 3 + [out]), max_speed=1.0, seed=0)
    assert res.status == Status.ERROR
    assert reason in res.error
    assert res.info["control_steps"] == 4  # act() calls made, the failing one included


def test_hanging_planner_is_interrupted():
    t0 = time.perf_counter()
    res = run_episode(corridor_world(), Scripted([(0.5, 0.0)], sleep=5.0), max_speed=1.0, seed=0,
                      options=EpisodeOptions(act_budget_s=0.2))
    assert res.status == Status.ERROR and "budget" in res.error
    assert time.perf_counter() - t0 < 2.0


def test_start_inside_obstacle_raises():
    w = World(name="blocked", cylinders=[(-2.25, 3.0, 0.1)])
    with pytest.raises(SimError, match="blocked.*inside an obstacle"):
        run_episode(w, Straight(), max_speed=1.0, seed=0)


def test_bad_arguments():
    with pytest.raises(ValueError, match="max_speed"):
        run_episode(corridor_world(), Straight(), max_speed=float("nan"), seed=0)
    with pytest.raises(ValueError, match="seed"):
        run_episode(corridor_world(), Straight(), max_speed=1.0, seed=-1)
    with pytest.raises(ValueError, match="timeout_s"):
        EpisodeOptions(timeout_s=0.0)
    with pytest.raises(ValueError):
        EpisodeOptions(clock_start="sometimes")


def _same(a, b):
    assert a.status == b.status and a.time_s == b.time_s and a.distance_m == b.distance_m
    assert a.min_clearance_m == b.min_clearance_m and a.error == b.error
    for f in ("t", "pose", "cmd", "vel"):
        assert np.array_equal(getattr(a.trajectory, f), getattr(b.trajectory, f))
    assert np.array_equal(a.change_rate, b.change_rate)


def test_seeded_rollouts_are_identical():
    from barn_eval.sim.specs import lidar_preset

    w = cylinder_field(120, seed=5)
    opts = EpisodeOptions(lidar=lidar_preset("ust10"), timeout_s=20.0,
                          moving=(MovingObstacle(waypoints=((-3.5, 6.0), (-1.0, 6.0)), speed=0.8,
                                                 mode="back_and_forth"),))
    a = run_episode(w, GoalSeeker(stop_distance=0.3), max_speed=1.0, seed=7, options=opts)
    b = run_episode(w, GoalSeeker(stop_distance=0.3), max_speed=1.0, seed=7, options=opts)
    _same(a, b)
    c = run_episode(w, GoalSeeker(stop_distance=0.3), max_speed=1.0, seed=8, options=opts)
    assert not np.array_equal(a.change_rate, c.change_rate)  # different noise stream


def test_change_rate_formula():
    assert change_rate([1.0, 1.0], [1.0, 1.0]) == 1.0
    # S 2 -> 3: (1.5 - 1) * 10 + 1 = 6
    assert change_rate([1.0, 1.0], [1.0, 2.0]) == pytest.approx(6.0)
    # beams 1..2 only, clipped at range_max 1.5: S 2 -> 0.5 + 1.5 = 2 (unclipped it would be 9.5)
    assert change_rate([9.0, 1.0, 1.0], [0.0, 0.5, 9.0], n1=1, n2=2, range_max=1.5) == 1.0
    assert change_rate([9.0, 1.0, 1.0], [0.0, 0.5, 9.0], n1=1) == pytest.approx((9.5 / 2 - 1) * 10 + 1)
    assert change_rate([1.0, 1.0], [0.5, 0.5], c1=1.0, c2=10.0) == pytest.approx(-4.0)
    with pytest.raises(ValueError, match="shapes"):
        change_rate([1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="n1"):
        change_rate([1.0, 1.0], [1.0, 1.0], n1=1, n2=5)


def test_an_outer_alarm_is_left_alone():
    """With another real-time timer armed, the loop does not steal SIGALRM; it checks the budget afterwards."""
    import signal

    fired = []
    old = signal.signal(signal.SIGALRM, lambda *a: fired.append(1))
    signal.setitimer(signal.ITIMER_REAL, 30.0)
    try:
        res = run_episode(corridor_world(), Scripted([(0.5, 0.0)], spin=0.3), max_speed=1.0, seed=0,
                          options=EpisodeOptions(act_budget_s=0.1))
        remaining = signal.getitimer(signal.ITIMER_REAL)[0]
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)
    assert res.status == Status.ERROR and "over its budget" in res.error
    assert 25.0 < remaining <= 30.0 and not fired


class Scribbler(GoalSeeker):
    """Overwrites its observation's ranges in place (allowed: the record must not change)."""

    def act(self, obs):
        out = super().act(obs)
        obs.ranges[:] = 0.0
        return out


def test_change_rate_record_matches_scans_and_survives_a_mutating_planner():
    from barn_eval.episode.change_rate import change_rates
    from barn_eval.sim import Simulator

    w = cylinder_field(120, seed=2)
    opts = EpisodeOptions(timeout_s=3.0)
    a = run_episode(w, GoalSeeker(stop_distance=0.3), max_speed=1.0, seed=0, options=opts)
    b = run_episode(w, Scribbler(stop_distance=0.3), max_speed=1.0, seed=0, options=opts)
    assert np.array_equal(a.change_rate, b.change_rate)
    # recompute from scans at the recorded poses
    sim = Simulator(w)
    scans = []
    for pose in a.trajectory.pose[:-1]:
        sim._base.reset(*pose)
        scans.append(sim.scan())
    assert np.allclose(a.change_rate, change_rates(np.array(scans), range_max=30.0), rtol=0, atol=1e-9)
