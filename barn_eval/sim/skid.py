"""The Jackal's skid-steer body as Gazebo's ODE moves it: a rigid body on four wheels with Coulomb friction.

Gazebo (ODE, 1 ms steps, ``quick`` solver) drives the Jackal through jackal_velocity_controller: each wheel
joint is held at the speed the controller asks (a joint motor of unlimited force), and the body moves only
through the wheels' contact with the ground. Each contact has ODE's friction pyramid (Gazebo's default
``pyramid_model``): the force along the wheel's rolling direction (``fdir1 "1 0 0"``) is bounded by
``mu1 N``, the force across it by ``mu2 N``, each on its own (a box, not a disc), with ``mu1 = mu2 = 0.5``
(jackal.gazebo; the ground's mu 100 / 50, Gazebo takes the smaller).

This module solves that contact problem in the plane. The body is rigid (mass and yaw inertia of the
lumped base_link and the four wheels, jackal.urdf.xacro); each wheel touches the ground at one point under
its axle with the static load the centre of mass puts on it; every 1 ms the wheels' friction impulses are
found by projected Gauss-Seidel on the velocity-level constraints (a contact sticks where the bounds allow,
slides at the bound where they do not), as ODE's solver does. What it leaves out, on purpose: the normal
forces' transfer under acceleration, pitch and roll, and the contact's softness (kp 1e7 / kd 1).

What the physics gives, with no value fitted:
- turning in place the wheels roll without slipping and the axles slide sideways, so the body turns at
  the wheels' rate over the *geometric* track, 1.5 x the command (the controller's wheel_separation
  multiplier 1.5 is for the real Jackal's carpet; Gazebo's box friction over-rotates);
- on an arc the body slides sideways (its centre of rotation is not the base centre), unseen by the wheel
  odometry;
- the body's speed follows the wheels' at most at mu g (4.9 m/s^2): the response lag of a step command.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from barn_eval.sim.robot import UnicycleBase, wrap_angle
from barn_eval.sim.specs import (
    GAZEBO_BASE_COM,
    GAZEBO_BASE_IZZ,
    GAZEBO_BASE_MASS,
    GAZEBO_TRACK,
    GAZEBO_WHEEL_IZZ,
    GAZEBO_WHEEL_MASS,
    GAZEBO_WHEEL_SEPARATION_MULTIPLIER,
    GAZEBO_WHEELBASE,
    GRAVITY,
    ODE_STEP_S,
    RobotSpec,
)

PGS_ITERATIONS = 50  # ODE quickstep's iterations (Gazebo's default); the solve stops early once converged
PGS_TOL = 1e-12  # N s: an iteration that moves no impulse by more than this ends the solve


class RigidBody:
    """The constants of the planar skid-steer: masses, loads, the wheels' contact points about the centre of
    mass, and the controller's wheel separation."""

    def __init__(self, mu: float):
        m_base, m_wheel = GAZEBO_BASE_MASS, GAZEBO_WHEEL_MASS
        wheels = np.array([(sx * GAZEBO_WHEELBASE / 2, sy * GAZEBO_TRACK / 2)
                           for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1))])  # FL, FR, RL, RR
        base_com = np.array(GAZEBO_BASE_COM)
        self.mass = m_base + 4 * m_wheel
        self.com = (m_base * base_com + m_wheel * wheels.sum(axis=0)) / self.mass  # in the base frame
        # yaw inertia about the centre of mass: the base's own (about its centre of mass) and the wheels'
        self.izz = (GAZEBO_BASE_IZZ + m_base * float(np.sum((base_com - self.com) ** 2))
                    + 4 * GAZEBO_WHEEL_IZZ + m_wheel * float(np.sum((wheels - self.com) ** 2)))
        # static loads of a rigid rectangle on four supports (the centre of mass's lever in x and y)
        a, b = GAZEBO_WHEELBASE / 2, GAZEBO_TRACK / 2
        w = self.mass * GRAVITY
        self.loads = np.array([w * (0.25 + self.com[0] * x / (4 * a * a) + self.com[1] * y / (4 * b * b))
                               for x, y in wheels])
        self.rho = np.ascontiguousarray(wheels - self.com)  # contact points about the centre of mass
        self.bound = mu * self.loads * ODE_STEP_S  # N s: the friction impulse bound of one contact, one step
        self.separation = GAZEBO_WHEEL_SEPARATION_MULTIPLIER * GAZEBO_TRACK


@njit(cache=True)
def skid_steps(st, lam, rho, bound, inv_m, inv_i, u_left, u_right, h, n, iters, tol):
    """``n`` ODE steps of ``h`` s. ``st`` = (x, y, yaw, vx, vy, w) of the centre of mass (world frame),
    updated in place; ``lam`` (4, 2) the last step's impulses (warm start, updated); ``u_left`` /
    ``u_right`` the wheels' surface speeds (m/s). Returns the iterations of the last step's solve."""
    used = 0
    for _ in range(n):
        c = math.cos(st[2])
        s = math.sin(st[2])
        vx, vy, w = st[3], st[4], st[5]
        # the warm start: last step's impulses, clipped to this step's bounds, applied first
        for i in range(4):
            rx = c * rho[i, 0] - s * rho[i, 1]
            ry = s * rho[i, 0] + c * rho[i, 1]
            for j in range(2):
                ex, ey = (c, s) if j == 0 else (-s, c)
                li = min(max(lam[i, j], -bound[i]), bound[i])
                lam[i, j] = li
                vx += li * ex * inv_m
                vy += li * ey * inv_m
                w += li * (rx * ey - ry * ex) * inv_i
        used = 0
        for _it in range(iters):
            used += 1
            moved = 0.0
            for i in range(4):
                rx = c * rho[i, 0] - s * rho[i, 1]
                ry = s * rho[i, 0] + c * rho[i, 1]
                u = u_left if (i & 1) == 0 else u_right
                for j in range(2):
                    if j == 0:
                        ex, ey, target = c, s, u
                    else:
                        ex, ey, target = -s, c, 0.0
                    rxe = rx * ey - ry * ex
                    slip = ex * vx + ey * vy + w * rxe - target
                    k = inv_m + rxe * rxe * inv_i
                    old = lam[i, j]
                    new = min(max(old - slip / k, -bound[i]), bound[i])
                    d = new - old
                    if d != 0.0:
                        lam[i, j] = new
                        vx += d * ex * inv_m
                        vy += d * ey * inv_m
                        w += d * rxe * inv_i
                        if abs(d) > moved:
                            moved = abs(d)
            if moved <= tol:
                break
        st[0] += vx * h
        st[1] += vy * h
        st[2] += w * h
        st[3], st[4], st[5] = vx, vy, w
    return used


class RigidSkidBase(UnicycleBase):
    """The ``gazebo`` profile's drive when ``wheel_mu`` is set: jackal_velocity_controller's limiter
    (:class:`UnicycleBase`: ``v``, ``w`` are what the wheels are told), the wheels held at that speed, the
    body moved by their friction (:func:`skid_steps`, ten ODE steps per physics step).

    ``wheel_v`` / ``wheel_w`` are what the wheel encoders report (diff_drive_controller's odometry, with the
    separation multiplier: the commanded (v, w) once the wheels hold it); ``body_v`` / ``body_w`` the base
    centre's true forward speed and yaw rate; the sideways slide shows only in the pose.
    """

    __slots__ = ("wheel_v", "wheel_w", "body_v", "body_w", "body", "_st", "_lam", "_n", "_inv_m", "_inv_i",
                 "_cx", "_cy")

    def __init__(self, spec: RobotSpec, dt: float, mu: float):
        super().__init__(spec, dt)
        n = dt / ODE_STEP_S
        if abs(n - round(n)) > 1e-9:
            raise ValueError(f"the rigid drive needs a physics step that is a whole number of ODE steps "
                             f"({ODE_STEP_S} s), got {dt!r}")
        self._n = int(round(n))
        self.body = RigidBody(mu)
        self._inv_m = 1.0 / self.body.mass
        self._inv_i = 1.0 / self.body.izz
        self._cx, self._cy = float(self.body.com[0]), float(self.body.com[1])
        self._st = np.zeros(6)
        self._lam = np.zeros((4, 2))
        self.reset(0.0, 0.0, 0.0)

    def reset(self, x: float, y: float, yaw: float) -> None:
        super().reset(x, y, yaw)
        if not hasattr(self, "_st"):
            return  # UnicycleBase.__init__'s call, before the body exists
        self.wheel_v = self.wheel_w = self.body_v = self.body_w = 0.0
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        self._st[:] = (self.x + c * self._cx - s * self._cy, self.y + s * self._cx + c * self._cy, self.yaw,
                       0.0, 0.0, 0.0)
        self._lam[:] = 0.0

    def step(self) -> None:
        self._limit()
        half = 0.5 * self.body.separation * self.w
        st = self._st
        skid_steps(st, self._lam, self.body.rho, self.body.bound, self._inv_m, self._inv_i,
                   self.v - half, self.v + half, ODE_STEP_S, self._n, PGS_ITERATIONS, PGS_TOL)
        yaw = float(st[2])
        c, s = math.cos(yaw), math.sin(yaw)
        self.x = float(st[0]) - (c * self._cx - s * self._cy)
        self.y = float(st[1]) - (s * self._cx + c * self._cy)
        if yaw >= math.pi or yaw < -math.pi:
            yaw = wrap_angle(yaw)
            st[2] = yaw
        self.yaw = yaw
        w = float(st[5])
        # the base centre's velocity: the centre of mass's, less w x (its offset)
        vx = float(st[3]) + w * (s * self._cx + c * self._cy)
        vy = float(st[4]) - w * (c * self._cx - s * self._cy)
        self.body_v = c * vx + s * vy
        self.body_w = w
        self.wheel_v, self.wheel_w = self.v, self.w
