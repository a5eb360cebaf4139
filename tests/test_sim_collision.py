"""Contact: no tunnelling at 2 m/s, fcl contact agrees with the exact clearance, moving obstacles."""

import math

import numpy as np
import pytest

from barn_eval.protocol import CYLINDER_RADIUS, PHYSICS_DT
from barn_eval.sim import MovingObstacle, SimError, Simulator
from barn_eval.sim.specs import RobotSpec
from barn_eval.sim.testworlds import cylinder_field, sealed_world
from barn_eval.worlds.world import World

HALF_L = 0.21  # half the 0.42 m Jackal footprint


def _drive_until_contact(sim, v, max_steps=1000):
    for k in range(max_steps):
        sim.command(v, 0.0)
        if sim.step():
            return k + 1
    return None


def test_no_tunnelling_through_a_cylinder_at_2_mps():
    # cylinder 3 m ahead of the robot centre along +x
    cx = 3.0
    w = World(name="one", cylinders=[(cx, 0.0, CYLINDER_RADIUS)], start=(0, 0, 0), goal=(10, 0))
    sim = Simulator(w)
    k = _drive_until_contact(sim, 2.0)
    assert k is not None and sim.collided
    # exact first step at which the front face reaches the cylinder: ramp 0.2 m/s per step to 2 m/s
    xs, x, v = [], 0.0, 0.0
    while x + HALF_L < cx - CYLINDER_RADIUS:
        v = min(v + 0.2, 2.0)
        x += v * PHYSICS_DT
        xs.append(x)
    assert k == len(xs)
    assert sim.pose[0] == pytest.approx(xs[-1], abs=1e-12)
    # penetration is at most one step of travel
    assert 0 <= sim.pose[0] + HALF_L - (cx - CYLINDER_RADIUS) <= 2.0 * PHYSICS_DT + 1e-12


def test_no_tunnelling_through_a_thin_wall_at_2_mps():
    # a 1 cm thick wall across the path, much thinner than one step's travel would need
    w = World(name="thin", cylinders=np.zeros((0, 3)), boxes=[(2.0, 0.0, 0.01, 2.0, 0.0)],
              start=(0, 0, 0), goal=(10, 0))
    sim = Simulator(w)
    k = _drive_until_contact(sim, 2.0)
    assert k is not None
    assert sim.pose[0] + HALF_L >= 2.0 - 0.005
    # once in contact, the flag stays set
    sim.command(-1.0, 0.0)
    sim.step()
    assert sim.collided


def test_contact_flag_agrees_with_exact_clearance():
    """fcl says contact exactly when the exact planar distance is 0 (within 1e-7 m)."""
    w = cylinder_field(150, seed=3)
    w = World(name="mix", cylinders=w.cylinders, boxes=[(-2.0, 7.0, 1.0, 0.2, 0.5), (-3.5, 5.5, 0.3, 0.6, -1.0)],
              start=(-2.25, 3.0, 0.0), goal=(-2.25, 13.0))
    sim = Simulator(w)
    rng = np.random.default_rng(12345)
    n_contact = 0
    for _ in range(600):
        pose = (rng.uniform(-4.5, 0.0), rng.uniform(4.0, 9.5), rng.uniform(-math.pi, math.pi))
        sim._base.reset(*pose)
        sim._col.set_pose(*pose)
        contact = sim._in_contact()
        d = sim.clearance()
        if contact:
            n_contact += 1
            assert d <= 1e-7, (pose, d)
        else:
            assert d > 0, (pose, d)
    assert 50 < n_contact < 550  # both cases exercised


@pytest.mark.parametrize("profile", ["ideal", "gazebo"])
def test_step_asks_fcl_only_near_obstacles_and_judges_as_fcl(profile):
    """Simulator.step measures the exact clearance first and skips fcl beyond CONTACT_MARGIN: on poses
    drawn near obstacles (many within a few mm, many touching) its verdict is fcl's every time, fcl never
    reports a contact beyond the margin, and clearance() after the step is the kernel's value."""
    from barn_eval.sim.simulator import CONTACT_MARGIN

    w = cylinder_field(150, seed=5)
    w = World(name="mix", cylinders=w.cylinders, boxes=[(-2.0, 7.0, 1.0, 0.2, 0.5), (-3.5, 5.5, 0.3, 0.6, -1.0)],
              start=(-2.25, 3.0, 0.0), goal=(-2.25, 13.0))
    sim = Simulator(w, profile=profile)
    rng = np.random.default_rng(7)
    near = n_contact = 0
    for _ in range(1500):
        pose = (rng.uniform(-4.5, 0.0), rng.uniform(4.0, 9.5), rng.uniform(-math.pi, math.pi))
        sim._base.reset(*pose)
        d = sim.clearance()
        if 0 < d < 0.05:  # slide towards the nearest obstacle's edge: 0-5 mm, or touching
            c, s = math.cos(pose[2]), math.sin(pose[2])
            for t in np.linspace(0, 0.06, 61):
                q = (pose[0] + t * c, pose[1] + t * s, pose[2])
                sim._base.reset(*q)
                if sim.clearance() < 0.005:
                    pose = q
                    break
        sim._base.reset(*pose)
        sim.collided, sim.contact = False, None
        got = sim.step()  # zero velocity, zero command: the pose stays (the rigid drive: to its rounding)
        if sim.profile.exact_drive:
            assert tuple(sim.pose) == pose  # the exact unicycle: bit for bit
        assert np.allclose(sim.pose, pose, rtol=0.0, atol=1e-12)
        sim._col.set_pose(*sim.pose)
        want = sim._in_contact()  # fcl's verdict at the pose the step judged
        assert got == want, (pose, sim.clearance())
        d = sim.clearance()
        if d > CONTACT_MARGIN:
            assert not want
        near += 0 < d < 0.005
        n_contact += want
    assert near > 30 and n_contact > 50


def test_start_inside_an_obstacle_is_an_error():
    w = World(name="bad_start", cylinders=[(0.1, 0.0, 0.2)], start=(0, 0, 0), goal=(5, 0))
    sim = Simulator(w)  # construction is allowed; using it is not
    with pytest.raises(SimError, match="bad_start.*start pose.*inside an obstacle"):
        sim.reset()
    with pytest.raises(SimError, match="inside an obstacle"):
        sim.step()


def test_sealed_box_contains_the_robot():
    sim = Simulator(sealed_world())
    assert 0 < sim.clearance() < 0.8
    assert _drive_until_contact(sim, 1.0, 500) is not None


def test_moving_obstacle_hits_a_parked_robot():
    # a 0.2 m disc crossing the robot's position at 1.5 m/s from 2 m to its left, starting at t = 0.503 s (no exact tie)
    ob = MovingObstacle(waypoints=((0.0, 2.0), (0.0, -2.0)), speed=1.5, radius=0.2, start_time=0.503)
    w = World(name="park", cylinders=np.zeros((0, 3)), start=(0, 0, 0), goal=(5, 0))
    sim = Simulator(w, moving=[ob])
    hit_step = None
    for k in range(400):
        if sim.step():
            hit_step = k + 1
            break
    assert hit_step is not None
    # contact when the disc's edge reaches the robot's left side (y = +0.105): 2 - 0.2 - 0.105 m at 1.5 m/s
    t_contact = 0.503 + (2.0 - 0.2 - 0.105) / 1.5
    assert hit_step == math.ceil(round(t_contact / PHYSICS_DT, 9))
    assert np.array_equal(sim.pose, [0.0, 0.0, 0.0])  # the robot never moved


def test_moving_rectangle_trigger_region_and_tracks():
    ob = MovingObstacle(waypoints=((5.0, 1.0), (5.0, -1.0)), speed=1.0, shape="rectangle", length=0.6,
                        width=0.3, mode="back_and_forth", trigger_region=(1.0, -1.0, 2.0, 1.0))
    w = World(name="trig", cylinders=np.zeros((0, 3)), start=(0, 0, 0), goal=(9, 0))
    sim = Simulator(w, moving=[ob])
    # parked until the robot enters x in [1, 2]
    sim.advance(0.5)
    assert sim.moving_states()[0, :2].tolist() == [5.0, 1.0]
    tr = sim.tracks(30.0)
    assert len(tr) == 1 and tr[0].velocity.tolist() == [0.0, 0.0]
    assert sim.tracks(4.0) == ()
    k_enter = None
    for _ in range(400):
        sim.command(1.0, 0.0)
        sim.step()
        if sim.pose[0] >= 1.0:
            k_enter = sim.steps
            break
    assert k_enter is not None
    sim.command(0.0, 0.0)
    sim.advance(0.5)
    st = sim.moving_states()[0]
    elapsed = (sim.steps - k_enter) * PHYSICS_DT
    assert st[1] == pytest.approx(1.0 - elapsed, abs=1e-9)
    assert st[4] == pytest.approx(-1.0) and st[2] == pytest.approx(-math.pi / 2)
    # the scan sees a parked rectangle
    sim2 = Simulator(w, moving=[MovingObstacle(waypoints=((5.0, 0.0),), shape="rectangle", length=0.6,
                                               width=0.3)])
    sim2.command(0.0, 0.0)
    r = sim2.scan()
    mid = len(r) // 2  # beam 540 of 1080 is at +0.125 deg
    a = sim2.lidar.angles[mid]
    assert r[mid] == pytest.approx((5.0 - 0.3) / math.cos(a), abs=1e-12)  # parked along +x: half length 0.3


def test_moving_obstacle_path_modes():
    from barn_eval.sim.moving import MovingPath

    sq = ((0.0, 0.0), (2.0, 0.0), (2.0, 2.0))
    once = MovingPath(MovingObstacle(waypoints=sq, speed=(1.0, 2.0)))
    assert once.period == pytest.approx(3.0)
    assert once.state(1.5)[:2] == pytest.approx((1.5, 0.0))
    assert once.state(2.5)[:2] == pytest.approx((2.0, 1.0))
    assert once.state(2.5)[3:] == pytest.approx((0.0, 2.0))
    assert once.state(99.0) == pytest.approx((2.0, 2.0, math.pi / 2, 0.0, 0.0))
    loop = MovingPath(MovingObstacle(waypoints=sq, speed=1.0, mode="loop"))
    assert loop.period == pytest.approx(4.0 + math.sqrt(8.0))
    assert loop.state(loop.period + 0.5)[:2] == pytest.approx((0.5, 0.0))
    bf = MovingPath(MovingObstacle(waypoints=sq, speed=1.0, mode="back_and_forth"))
    assert bf.state(4.5)[:2] == pytest.approx((2.0, 1.5))  # returning: 0.5 s back from the end
    assert bf.state(4.5)[3:] == pytest.approx((0.0, -1.0))
    assert bf.state(8.25)[:2] == pytest.approx((0.25, 0.0))  # second lap


@pytest.mark.parametrize("kw, msg", [
    (dict(waypoints=()), "waypoints"),
    (dict(waypoints=((0, 0), (1, 0)), speed=0.0), "speed"),
    (dict(waypoints=((0, 0), (1, 0)), speed=(1.0, 2.0)), "2 values for 1 segments"),
    (dict(waypoints=((0, 0),), shape="triangle"), "shape"),
    (dict(waypoints=((0, 0),), mode="bounce"), "mode"),
    (dict(waypoints=((0, 0),), radius=-1.0), "radius"),
    (dict(waypoints=((0, 0),), trigger_region=(1, 1, 0, 0)), "trigger_region"),
])
def test_moving_obstacle_bad_input(kw, msg):
    with pytest.raises(ValueError, match=msg):
        MovingObstacle(**kw)


def test_robot_spec_footprint_is_used():
    from barn_eval.sim.specs import footprint_preset

    wide = RobotSpec(footprint=footprint_preset("barn_costmap"))
    w = World(name="side", cylinders=[(0.0, 0.3, 0.075)], start=(0, 0, 0), goal=(5, 0))
    assert Simulator(w).clearance() == pytest.approx(0.3 - 0.105 - 0.075)
    assert Simulator(w, wide).clearance() == pytest.approx(0.3 - 0.165 - 0.075)
