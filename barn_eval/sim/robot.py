"""Unicycle (differential-drive) base: tracks (v, w) commands like the Jackal.

Each physics step the base first moves its velocities towards the commanded
ones by at most ``max_acc * dt`` and ``max_alpha * dt`` (the command is
clipped to ``max_v`` / ``max_w``), then integrates the pose exactly along the
arc of constant (v, w) for ``dt``. A command expires ``cmd_timeout`` seconds
after it was given (counted in whole physics steps); then the base
decelerates to rest, as the Jackal's base controller does when cmd_vel stops.
"""

from __future__ import annotations

import math

from barn_eval.sim.specs import RobotSpec

_TWO_PI = 2.0 * math.pi


def check_command(v, w) -> tuple[float, float]:
    """(v, w) as finite floats, else ValueError naming the bad component."""
    out = []
    for name, x in (("v", v), ("w", w)):
        if isinstance(x, bool):
            raise ValueError(f"command {name} must be a finite number, got {x!r}")
        try:
            fx = float(x)
        except (TypeError, ValueError):
            raise ValueError(f"command {name} must be a finite number, got {x!r}") from None
        if not math.isfinite(fx):
            raise ValueError(f"command {name} must be finite, got {fx!r}")
        out.append(fx)
    return out[0], out[1]


def wrap_angle(a: float) -> float:
    """Angle in [-pi, pi)."""
    return (a + math.pi) % _TWO_PI - math.pi


def arc_step(x: float, y: float, th: float, v: float, w: float, dt: float) -> tuple[float, float, float]:
    """The pose after ``dt`` along the arc of constant (v, w): exact, midpoint rule when nearly straight."""
    dth = w * dt
    th1 = th + dth
    if abs(dth) > 1e-9:
        r = v / w
        x += r * (math.sin(th1) - math.sin(th))
        y -= r * (math.cos(th1) - math.cos(th))
    else:  # second-order midpoint for a (nearly) straight step
        thm = th + 0.5 * dth
        x += v * dt * math.cos(thm)
        y += v * dt * math.sin(thm)
    if th1 >= math.pi or th1 < -math.pi:
        th1 = wrap_angle(th1)
    return x, y, th1


class UnicycleBase:
    """Mutable state of the base: pose (x, y, yaw), velocity (v, w), last command and its age."""

    __slots__ = ("spec", "dt", "x", "y", "yaw", "v", "w", "cmd_v", "cmd_w", "cmd_age",
                 "_timeout_steps", "_dv", "_dw")

    def __init__(self, spec: RobotSpec, dt: float):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"physics dt must be positive and finite, got {dt!r}")
        self.spec = spec
        self.dt = float(dt)
        # number of steps a command stays active (0.25 s / 0.01 s = 25)
        self._timeout_steps = max(1, int(round(spec.cmd_timeout / dt)))
        self._dv = spec.max_acc * dt
        self._dw = spec.max_alpha * dt
        self.reset(0.0, 0.0, 0.0)

    def reset(self, x: float, y: float, yaw: float) -> None:
        self.x, self.y, self.yaw = float(x), float(y), wrap_angle(float(yaw))
        self.v = self.w = 0.0
        self.cmd_v = self.cmd_w = 0.0
        self.cmd_age = self._timeout_steps  # no command yet: expired

    def command(self, v, w) -> None:
        v, w = check_command(v, w)
        s = self.spec
        self.cmd_v = min(max(v, -s.max_v), s.max_v)
        self.cmd_w = min(max(w, -s.max_w), s.max_w)
        self.cmd_age = 0

    def _limit(self) -> None:
        """The controller's limiter: (v, w) one step towards the live command (zero once it expired)."""
        if self.cmd_age < self._timeout_steps:
            tv, tw = self.cmd_v, self.cmd_w
        else:
            tv = tw = 0.0
        self.cmd_age += 1
        dv, dw = self._dv, self._dw
        self.v += min(max(tv - self.v, -dv), dv)
        self.w += min(max(tw - self.w, -dw), dw)

    def step(self) -> None:
        self._limit()
        self._integrate(self.v, self.w)

    def _integrate(self, v: float, w: float) -> None:
        """Move the pose along the arc of constant (v, w) for one step."""
        self.x, self.y, self.yaw = arc_step(self.x, self.y, self.yaw, v, w, self.dt)


class SkidSteerBase(UnicycleBase):
    """The Jackal's skid-steer body behind jackal_velocity_controller (the ``gazebo`` profile's drive).

    The controller's limiter is :class:`UnicycleBase`'s (``v``, ``w``: what the wheels are told); the
    wheels reach it through a first-order lag per axis (``wheel_v``, ``wheel_w``, time constants
    ``lag_v_s`` / ``lag_w_s``, None = at once); the body then moves at ``body_v = (1 - wheel_slip) *
    wheel_v * (1 + e_v)`` and ``body_w = (1 - turn_slip) * wheel_w * (1 + e_w)`` (skidding loses part
    of the commanded turn; ``e_v``, ``e_w``: Gauss-Markov disturbances of std ``drive_noise``, from the
    generator given to :meth:`seed_noise`), and slides sideways at ``-icr_offset_m * body_w`` (its
    centre of rotation lies ``icr_offset_m`` ahead of the base centre).
    """

    __slots__ = ("wheel_v", "wheel_w", "body_v", "body_w", "_kv", "_kw", "_sv", "_sw", "_icr",
                 "_noise", "_na", "_nb", "_ev", "_ew", "_rng", "_buf", "_bi")

    def __init__(self, spec: RobotSpec, dt: float, profile):
        super().__init__(spec, dt)
        self._kv = 1.0 if profile.lag_v_s is None else 1.0 - math.exp(-dt / profile.lag_v_s)
        self._kw = 1.0 if profile.lag_w_s is None else 1.0 - math.exp(-dt / profile.lag_w_s)
        self._sv = 1.0 - profile.wheel_slip
        self._sw = 1.0 - profile.turn_slip
        self._icr = float(profile.icr_offset_m)
        self._noise = float(profile.drive_noise) > 0.0
        self._na = math.exp(-dt / profile.drive_noise_tau_s)  # Gauss-Markov: e <- a e + b N(0, 1)
        self._nb = float(profile.drive_noise) * math.sqrt(1.0 - self._na ** 2)
        self._rng = None
        self.wheel_v = self.wheel_w = self.body_v = self.body_w = 0.0
        self._ev = self._ew = 0.0

    def reset(self, x: float, y: float, yaw: float) -> None:
        super().reset(x, y, yaw)
        self.wheel_v = self.wheel_w = self.body_v = self.body_w = 0.0
        self._ev = self._ew = 0.0

    def seed_noise(self, rng) -> None:
        """The generator of the drive disturbance (a new episode: the disturbance starts at 0)."""
        self._rng = rng
        self._ev = self._ew = 0.0
        self._buf = None
        self._bi = 0

    def _normals(self) -> tuple[float, float]:
        if self._buf is None or self._bi >= len(self._buf):
            self._buf = self._rng.standard_normal((512, 2))
            self._bi = 0
        e = self._buf[self._bi]
        self._bi += 1
        return float(e[0]), float(e[1])

    def step(self) -> None:
        self._limit()
        self.wheel_v = self.v if self._kv == 1.0 else self.wheel_v + self._kv * (self.v - self.wheel_v)
        self.wheel_w = self.w if self._kw == 1.0 else self.wheel_w + self._kw * (self.w - self.wheel_w)
        self.body_v = self._sv * self.wheel_v
        self.body_w = self._sw * self.wheel_w
        if self._noise:
            if self._rng is None:
                raise RuntimeError("SkidSteerBase: drive_noise needs seed_noise(rng) before stepping")
            nv, nw = self._normals()
            self._ev = self._na * self._ev + self._nb * nv
            self._ew = self._na * self._ew + self._nb * nw
            self.body_v *= 1.0 + self._ev
            self.body_w *= 1.0 + self._ew
        self._integrate(self.body_v, self.body_w)
        if self._icr != 0.0:  # the sideways slide of a centre of rotation off the base centre
            lat = -self._icr * self.body_w * self.dt
            self.x -= math.sin(self.yaw) * lat
            self.y += math.cos(self.yaw) * lat
