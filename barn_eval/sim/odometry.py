"""The odom-frame pose estimate of the ``gazebo`` profile: wheel odometry fused with a noisy gyro.

On the Gazebo Jackal a planner never sees the true pose. jackal_velocity_controller integrates the
wheels (forward speed, and a yaw rate computed with the 1.5 wheel-separation multiplier, i.e. the
yaw rate the wheels were told to make); robot_localization's EKF fuses that with the hector IMU's
gyro in the odom frame, with no absolute correction, so the estimate drifts. This model keeps the
parts that make it drift, each from the profile (barn_eval.specs.SimProfile):

- forward speed: the wheels' (``SkidSteerBase.wheel_v``), so a slipping wheel overstates the motion;
- yaw rate: ``gyro_weight * gyro + (1 - gyro_weight) * wheels``, where gyro = the body's true yaw
  rate + white noise (``gyro_noise`` per sample at ``imu_rate_hz``, scaled to the physics step so
  that the integrated angle random walk is the sampled one) + a bias that is a first-order
  Gauss-Markov process (stationary std ``gyro_drift``, correlation time ``gyro_drift_tau_s``, zero at
  the start as in hector's sensor model);
- the pose integrates (speed, yaw rate) exactly along arcs each physics step, from the true start.

All noise comes from the generator it is given (the simulator seeds it from the episode's identity).
"""

from __future__ import annotations

import math

import numpy as np

from barn_eval.sim.robot import arc_step, wrap_angle


class OdomEstimate:
    """Mutable odom-frame estimate: x, y, yaw and the measured (v, w)."""

    __slots__ = ("x", "y", "yaw", "v", "w", "bias", "_dt", "_gw", "_noise", "_decay", "_bias_kick", "_rng",
                 "_buf", "_bi")

    def __init__(self, profile, dt: float, rng: np.random.Generator):
        self._dt = float(dt)
        self._gw = float(profile.gyro_weight)
        # white noise of one sample sigma at rate f has angle-random-walk variance sigma^2 / f per second;
        # the same per physics step of dt: sigma_step^2 * dt^2 = sigma^2 * dt / f
        self._noise = profile.gyro_noise * math.sqrt(1.0 / (profile.imu_rate_hz * dt))
        self._decay = math.exp(-dt / profile.gyro_drift_tau_s)
        self._bias_kick = profile.gyro_drift * math.sqrt(1.0 - self._decay ** 2)
        self._rng = rng
        self._buf = np.zeros(0)
        self._bi = 0
        self.reset(0.0, 0.0, 0.0)

    def reset(self, x: float, y: float, yaw: float) -> None:
        self.x, self.y, self.yaw = float(x), float(y), wrap_angle(float(yaw))
        self.v = self.w = 0.0
        self.bias = 0.0
        if self._noise > 0.0 or self._bias_kick > 0.0:  # the first block now, not inside a step
            self._buf = self._rng.standard_normal(1024)
        self._bi = 0

    def _normal(self) -> float:
        # standard normals drawn in blocks of 1024 (two a step: about one generator call per 512 steps)
        if self._bi >= len(self._buf):
            self._buf = self._rng.standard_normal(1024)
            self._bi = 0
        z = self._buf[self._bi]
        self._bi += 1
        return float(z)

    def step(self, wheel_v: float, wheel_w: float, body_w: float) -> None:
        """Advance one physics step given the wheels' (v, w) and the body's true yaw rate."""
        if self._bias_kick > 0.0:
            self.bias = self.bias * self._decay + self._bias_kick * self._normal()
        gyro = body_w + self.bias
        if self._noise > 0.0:
            gyro += self._noise * self._normal()
        w = self._gw * gyro + (1.0 - self._gw) * wheel_w
        v = wheel_v
        self.v, self.w = v, w
        self.x, self.y, self.yaw = arc_step(self.x, self.y, self.yaw, v, w, self._dt)
