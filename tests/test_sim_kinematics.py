"""Closed-form checks of the unicycle base: straight line, arc, acceleration limits, timeout."""

import math

import numpy as np
import pytest

from barn_eval.protocol import PHYSICS_DT
from barn_eval.sim import Simulator
from barn_eval.sim.specs import RobotSpec
from barn_eval.worlds.world import World

EMPTY = World(name="empty", cylinders=np.zeros((0, 3)), start=(0.0, 0.0, 0.0), goal=(50.0, 0.0))


def drive(sim, v, w, n):
    for _ in range(n):
        sim.command(v, w)
        sim.step()


def test_straight_line_with_acceleration_ramp():
    sim = Simulator(EMPTY)
    # 20 m/s^2 * 0.01 s = 0.2 m/s per step: v = 0.2, 0.4, ..., 1.0, then 1.0
    drive(sim, 1.0, 0.0, 100)
    x_expected = PHYSICS_DT * (0.2 + 0.4 + 0.6 + 0.8 + 1.0 + 95 * 1.0)
    assert sim.pose[0] == pytest.approx(x_expected, abs=1e-12)
    assert sim.pose[1] == 0.0 and sim.pose[2] == 0.0
    assert sim.velocity[0] == pytest.approx(1.0, abs=1e-12)
    assert sim.time == pytest.approx(1.0)


def test_speed_clipped_to_max_v():
    sim = Simulator(EMPTY)
    drive(sim, 5.0, 9.0, 50)
    assert sim.velocity[0] == pytest.approx(2.0) and sim.velocity[1] == pytest.approx(4.0)


def test_arc_is_a_circle_of_radius_v_over_w():
    sim = Simulator(EMPTY)
    v, w = 1.0, 2.0
    drive(sim, v, w, 10)  # v reaches 1.0 after 5 steps, w reaches 2.0 after 8 (25 rad/s^2)
    assert tuple(sim.velocity) == pytest.approx((v, w), abs=1e-12)
    x0, y0, th0 = sim.pose
    cx, cy = x0 - v / w * math.sin(th0), y0 + v / w * math.cos(th0)  # centre of the turn
    n = 157
    drive(sim, v, w, n)
    x, y, th = sim.pose
    assert math.hypot(x - cx, y - cy) == pytest.approx(v / w, abs=1e-12)
    expected_th = (th0 + w * PHYSICS_DT * n + math.pi) % (2 * math.pi) - math.pi
    assert th == pytest.approx(expected_th, abs=1e-12)
    # the exact arc position
    assert x == pytest.approx(cx + v / w * math.sin(th), abs=1e-12)
    assert y == pytest.approx(cy - v / w * math.cos(th), abs=1e-12)


def test_angular_acceleration_limit():
    sim = Simulator(EMPTY, RobotSpec(max_alpha=10.0))
    sim.command(0.0, 1.0)
    ws = []
    for _ in range(12):
        sim.step()
        ws.append(sim.velocity[1])
    assert ws == pytest.approx([0.1 * (k + 1) for k in range(10)] + [1.0, 1.0], abs=1e-12)


def test_reverse_and_deceleration_limit():
    sim = Simulator(EMPTY)
    drive(sim, 1.0, 0.0, 10)
    sim.command(-1.0, 0.0)
    vs = []
    for _ in range(11):
        sim.step()
        vs.append(sim.velocity[0])
    assert vs == pytest.approx([0.8, 0.6, 0.4, 0.2, 0.0, -0.2, -0.4, -0.6, -0.8, -1.0, -1.0], abs=1e-12)


def test_command_times_out_after_0_25_s():
    sim = Simulator(EMPTY)
    sim.command(1.0, 0.0)
    vs = []
    for _ in range(32):
        sim.step()
        vs.append(round(sim.velocity[0], 12))
    # 25 steps (0.25 s) tracking the command, then deceleration at 20 m/s^2 to rest
    assert vs[:25] == [0.2, 0.4, 0.6, 0.8] + [1.0] * 21
    assert vs[25:] == [0.8, 0.6, 0.4, 0.2, 0.0, 0.0, 0.0]


def test_advance_matches_steps():
    a, b = Simulator(EMPTY), Simulator(EMPTY)
    a.command(0.7, 0.3)
    b.command(0.7, 0.3)
    a.advance(0.2)
    for _ in range(20):
        b.step()
    assert np.array_equal(a.pose, b.pose) and a.time == b.time == pytest.approx(0.2)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf"), "fast", None, True])
def test_bad_command_values(bad):
    sim = Simulator(EMPTY)
    with pytest.raises(ValueError, match="command v"):
        sim.command(bad, 0.0)
    with pytest.raises(ValueError, match="command w"):
        sim.command(0.0, bad)


def test_bad_specs():
    from barn_eval.sim.specs import Footprint, lidar_preset

    with pytest.raises(ValueError, match="footprint length"):
        Footprint(0.0, 0.2)
    with pytest.raises(ValueError, match="footprint width"):
        Footprint(0.4, -1.0)
    with pytest.raises(KeyError, match="unknown LiDAR preset 'velodyne'"):
        lidar_preset("velodyne")
    with pytest.raises(KeyError, match="unknown LiDAR preset"):
        Simulator(EMPTY, lidar="velodyne")
    with pytest.raises(ValueError, match="pose"):
        Simulator(EMPTY).reset((0.0, float("nan"), 0.0))
