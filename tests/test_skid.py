"""The rigid-body skid-steer drive (barn_eval.sim.skid): its friction solve checked against the optimality
conditions of the contact problem, its responses against hand-derived values, and its profile's checks."""

import math

import numpy as np
import pytest

from barn_eval.sim.skid import PGS_ITERATIONS, RigidBody, RigidSkidBase, skid_steps
from barn_eval.sim.specs import (
    GAZEBO_TRACK,
    GAZEBO_WHEEL_MU,
    GAZEBO_WHEELBASE,
    GRAVITY,
    ODE_STEP_S,
    RobotSpec,
    profile_preset,
)


def rigid_profile(**extra):
    """The gazebo preset, which drives with the rigid body (checked here, so the tests test the shipped drive)."""
    p = profile_preset("gazebo").replace(**extra)
    assert p.wheel_mu == GAZEBO_WHEEL_MU and p.lag_v_s is None and p.turn_slip == 0.0 and p.icr_offset_m == 0.0
    return p


def rows(body, yaw):
    """The eight constraint rows (J over (vx, vy, w) of the centre of mass), wheel by wheel: rolling, across."""
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for px, py in body.rho:
        rx, ry = c * px - s * py, s * px + c * py
        for ex, ey in ((c, s), (-s, c)):
            out.append((ex, ey, rx * ey - ry * ex))
    return np.array(out)


def check_optimal(body, st0, st1, lam, u_left, u_right, tol=1e-9):
    """The step's velocities are *the* solution of the contact problem: the minimiser of the strictly convex
    0.5 (v - v0)' M (v - v0) + sum_i bound_i |slip_i(v)| (maximal dissipation under box friction), which is
    certified by impulses lam with M (v - v0) = J' lam, |lam_i| <= bound_i, lam_i = -bound_i sign(slip_i)
    where a contact slides, and slip_i = 0 where its impulse is inside the bound."""
    J = rows(body, st0[2])
    v0, v1 = st0[3:], st1[3:]
    mass = np.diag([body.mass, body.mass, body.izz])
    lam = lam.reshape(-1)
    np.testing.assert_allclose(mass @ (v1 - v0), J.T @ lam, atol=1e-12)
    bound = np.repeat(body.bound, 2)
    target = np.array([u_left, 0.0, u_right, 0.0, u_left, 0.0, u_right, 0.0])
    slip = J @ v1 - target
    assert np.all(np.abs(lam) <= bound + 1e-15)
    for li, bi, si in zip(lam, bound, slip):
        if abs(si) > tol:
            assert li == pytest.approx(-bi * math.copysign(1.0, si), abs=1e-12)
        if abs(li) < bi - 1e-12:
            assert abs(si) <= tol


def test_each_step_solves_the_contact_problem_exactly():
    """Random states and wheel speeds (sticking, sliding and mixed contacts): every step meets the
    optimality conditions, so its velocities are the unique answer of ODE's friction model."""
    body = RigidBody(GAZEBO_WHEEL_MU)
    rng = np.random.default_rng(7)
    inv_m, inv_i = 1.0 / body.mass, 1.0 / body.izz
    kinds = set()
    for _ in range(400):
        st = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi),
                       *rng.normal(0, 0.3, 2), rng.normal(0, 1.0)])
        u_left, u_right = rng.normal(0, 0.6, 2)
        lam = rng.normal(0, 0.02, (4, 2))  # a warm start from some other step
        st0 = st.copy()
        used = skid_steps(st, lam, body.rho, body.bound, inv_m, inv_i, u_left, u_right, ODE_STEP_S, 1, 1000, 1e-15)
        assert used < 1000
        check_optimal(body, st0, st, lam, u_left, u_right)
        np.testing.assert_allclose(st[:3], st0[:3] + ODE_STEP_S * st[3:], atol=1e-15)
        kinds.add(tuple(np.isclose(np.abs(lam.reshape(-1)), np.repeat(body.bound, 2))))
    assert len(kinds) > 5  # the cases covered more than one pattern of sliding contacts


def test_default_iterations_converge_on_a_driven_episode():
    """With the solver's own iteration budget, the steps of a drive with every kind of command still meet
    the optimality conditions (to 1e-7 m/s of slip)."""
    body = RigidBody(GAZEBO_WHEEL_MU)
    st, lam = np.zeros(6), np.zeros((4, 2))
    rng = np.random.default_rng(3)
    for _ in range(300):
        v, w = rng.uniform(-0.5, 0.5), rng.uniform(-1.57, 1.57)
        half = 0.5 * body.separation * w
        for _ in range(10):
            st0 = st.copy()
            skid_steps(st, lam, body.rho, body.bound, 1 / body.mass, 1 / body.izz, v - half, v + half,
                       ODE_STEP_S, 1, PGS_ITERATIONS, 1e-12)
            check_optimal(body, st0, st, lam, v - half, v + half, tol=1e-7)


def drive(base, v, w, seconds):
    out = []
    for _ in range(int(round(seconds / base.dt))):
        base.command(v, w)
        base.step()
        out.append((base.x, base.y, base.yaw, base.body_v, base.body_w))
    return np.array(out)


def test_turning_in_place_over_rotates_by_the_separation_multiplier_about_the_front_axle():
    """Box friction: the wheels roll without slipping and the axles slide across, so the body turns at the
    wheels' speed over the geometric half-track, u / b = 1.5 w; the heavier front axle (centre of mass
    12 mm ahead) holds, so the body pivots about the front axle's midpoint."""
    base = RigidSkidBase(RobotSpec(), 0.01, GAZEBO_WHEEL_MU)
    for w in (0.314, 1.0, -1.57):
        base.reset(1.0, 2.0, 0.3)
        out = drive(base, 0.0, w, 3.0)
        assert out[-1, 4] == pytest.approx(1.5 * w, rel=1e-9)
        # the front axle's midpoint stays where it settled (to the explicit 1 ms position step's creep)
        front = out[-100:, :2] + GAZEBO_WHEELBASE / 2 * np.c_[np.cos(out[-100:, 2]), np.sin(out[-100:, 2])]
        assert np.ptp(front, axis=0).max() < 1e-3
        centre = out[-100:, :2]
        assert np.ptp(centre, axis=0).max() > 0.05  # while the base centre swings round it
        # the base centre swings sideways (at 0.131 m x the yaw rate), hardly forward
        assert abs(out[-1, 3]) < 0.01 * GAZEBO_WHEELBASE / 2 * abs(out[-1, 4])


def test_a_step_command_is_followed_at_mu_g():
    """From rest, the wheels told 0.5 m/s slide until the body catches up: it accelerates at mu g (4.9
    m/s^2), reaching 0.5 m/s in 0.102 s, then rolls at 0.5 m/s."""
    base = RigidSkidBase(RobotSpec(), 0.01, GAZEBO_WHEEL_MU)
    base.reset(0.0, 0.0, 0.0)
    out = drive(base, 0.5, 0.0, 0.5)
    a = GAZEBO_WHEEL_MU * GRAVITY
    for k in range(10):
        assert out[k, 3] == pytest.approx(a * 0.01 * (k + 1), rel=1e-9)
    assert out[-1, 3] == pytest.approx(0.5, rel=1e-12)
    assert np.abs(out[:, 1]).max() < 1e-12 and np.abs(out[:, 2]).max() < 1e-12  # straight


def test_the_odometry_sees_the_wheels_not_the_slide():
    """wheel_v / wheel_w are the commanded (v, w) (the encoders of held wheels); the body turns faster."""
    base = RigidSkidBase(RobotSpec(), 0.01, GAZEBO_WHEEL_MU)
    base.reset(0.0, 0.0, 0.0)
    drive(base, 0.4, 0.5, 2.0)
    assert (base.wheel_v, base.wheel_w) == pytest.approx((0.4, 0.5))
    assert base.body_w == pytest.approx(0.75, rel=1e-6)


def test_the_rigid_profile_drives_the_simulator():
    from barn_eval.sim.simulator import Simulator
    from barn_eval.sim.testworlds import corridor_world

    prof = rigid_profile()
    sim = Simulator(corridor_world(), profile=prof, seed=1)
    start = sim.pose.copy()
    for _ in range(200):
        sim.command(0.5, 0.0)
        sim.step()
    assert not sim.collided
    moved = sim.pose[:2] - start[:2]
    # 2 s of commands, the first acting after the planning latency; the wheels reach 0.5 m/s at mu g
    expected = 0.5 * (2.0 - prof.plan_latency_s) - 0.5 * 0.5 / (2 * GAZEBO_WHEEL_MU * GRAVITY)
    assert float(np.hypot(*moved)) == pytest.approx(expected, abs=0.01)


def test_bad_rigid_profiles_name_the_field():
    with pytest.raises(ValueError, match="wheel_mu"):
        rigid_profile().replace(wheel_mu=0.0)
    with pytest.raises(ValueError, match="turn_slip"):
        profile_preset("gazebo").replace(turn_slip=0.2)
    with pytest.raises(ValueError, match="lag_v_s, lag_w_s"):
        profile_preset("gazebo").replace(lag_v_s=0.15, lag_w_s=0.15)
    kinematic = profile_preset("gazebo").replace(wheel_mu=None, lag_v_s=0.15, lag_w_s=0.15, turn_slip=0.2)
    assert kinematic.exact_drive is False


def test_the_track_is_the_sources():
    body = RigidBody(GAZEBO_WHEEL_MU)
    assert body.separation == pytest.approx(1.5 * GAZEBO_TRACK)
    assert body.loads.sum() == pytest.approx(body.mass * GRAVITY)
    assert body.loads[0] > body.loads[2]  # the front carries more
