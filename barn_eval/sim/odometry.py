"""The odom-frame pose estimate of the ``gazebo`` profile: wheel odometry fused with a noisy gyro.

On the Gazebo Jackal a planner never sees the true pose. jackal_velocity_controller integrates the
wheels (forward speed, and a yaw rate computed with the 1.5 wheel-separation multiplier, i.e. the
yaw rate the wheels were told to make); robot_localization's EKF fuses that with the hector IMU's
gyro in the odom frame, with no absolute correction, so the estimate drifts. This model keeps the
parts that make it drift, each from the profile (barn_eval.sim.specs.SimProfile):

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
                 "_buf", "_bi", "_imu_yaw", "_h_noise", "_h_kick", "hbias", "_t_imu", "_imu_dt", "_h_sample")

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
        # the 2022 EKF: yaw from the IMU's orientation (hector's heading model: white noise per sample,
        # a Gauss-Markov drift of stationary std heading_drift with the gyro's correlation time)
        self._imu_yaw = bool(profile.yaw_from_imu)
        self._h_noise = float(profile.heading_noise)
        self._h_kick = profile.heading_drift * math.sqrt(1.0 - self._decay ** 2)
        self._imu_dt = 1.0 / profile.imu_rate_hz
        self.reset(0.0, 0.0, 0.0)

    def reset(self, x: float, y: float, yaw: float) -> None:
        self.x, self.y, self.yaw = float(x), float(y), wrap_angle(float(yaw))
        self.v = self.w = 0.0
        self.bias = 0.0
        self.hbias = 0.0
        self._t_imu = 0.0
        self._h_sample = 0.0
        if self._noise > 0.0 or self._bias_kick > 0.0 or (self._imu_yaw and (self._h_noise > 0.0 or self._h_kick > 0.0)):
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

    def step(self, wheel_v: float, wheel_w: float, body_w: float, true_yaw: float = 0.0) -> None:
        """Advance one physics step given the wheels' (v, w), the body's true yaw rate and (for the
        IMU-anchored yaw of ``yaw_from_imu``) its true yaw."""
        if self._imu_yaw:
            self._step_imu_yaw(wheel_v, body_w, true_yaw)
            return
        if self._bias_kick > 0.0:
            self.bias = self.bias * self._decay + self._bias_kick * self._normal()
        gyro = body_w + self.bias
        if self._noise > 0.0:
            gyro += self._noise * self._normal()
        w = self._gw * gyro + (1.0 - self._gw) * wheel_w
        v = wheel_v
        self.v, self.w = v, w
        self.x, self.y, self.yaw = arc_step(self.x, self.y, self.yaw, v, w, self._dt)

    def _step_imu_yaw(self, wheel_v: float, body_w: float, true_yaw: float) -> None:
        """The March 2022 EKF: yaw = the IMU's orientation (the true yaw plus hector's heading error,
        resampled at the IMU rate), position = the wheels' forward speed along it with vy = 0 (sideways
        slides unseen)."""
        self._t_imu += self._dt
        if self._t_imu >= self._imu_dt - 1e-12:
            self._t_imu -= self._imu_dt
            if self._h_kick > 0.0:
                self.hbias = self.hbias * self._decay ** (self._imu_dt / self._dt) + self._h_kick * self._normal()
            self._h_sample = self._h_noise * self._normal() if self._h_noise > 0.0 else 0.0
        self.v, self.w = wheel_v, body_w
        # along the arc from the last estimate (the truth's own update when the heading is exact)
        self.x, self.y, _ = arc_step(self.x, self.y, self.yaw, wheel_v, body_w, self._dt)
        self.yaw = wrap_angle(true_yaw + self.hbias + self._h_sample)
