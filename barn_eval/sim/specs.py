"""Typed, frozen descriptions of the robot and its LiDAR.

They are shared by the simulator (which enforces them) and the planners (which
are told them at ``reset``: a planner knows its own body and sensor, never the
map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from barn_eval import protocol as P
from barn_eval.names import unknown_name


@dataclass(frozen=True)
class Footprint:
    """A rectangle centred between the wheels, x forward."""

    length: float = P.JACKAL_LENGTH  # m, along x
    width: float = P.JACKAL_WIDTH  # m, along y

    def __post_init__(self):
        for name in ("length", "width"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(
                    f"footprint {name} must be a positive finite number of metres, got {v!r}"
                )

    @property
    def half_diagonal(self) -> float:
        return math.hypot(self.length / 2, self.width / 2)

    @property
    def inscribed_radius(self) -> float:
        return min(self.length, self.width) / 2


FOOTPRINTS = {
    "jackal": Footprint(P.JACKAL_LENGTH, P.JACKAL_WIDTH),
    "barn_costmap": Footprint(P.JACKAL_COSTMAP_LENGTH, P.JACKAL_COSTMAP_WIDTH),
}


def footprint_preset(name: str) -> Footprint:
    try:
        return FOOTPRINTS[name]
    except KeyError:
        raise KeyError(
            f"unknown footprint preset {name!r}; valid presets: {sorted(FOOTPRINTS)}"
        ) from None


@dataclass(frozen=True)
class RobotSpec:
    """Differential-drive limits and footprint (Jackal defaults)."""

    footprint: Footprint = field(default_factory=Footprint)
    max_v: float = P.JACKAL_MAX_V  # m/s
    max_acc: float = P.JACKAL_MAX_ACC  # m/s^2
    max_w: float = P.JACKAL_MAX_W  # rad/s
    max_alpha: float = P.JACKAL_MAX_ALPHA  # rad/s^2
    cmd_timeout: float = P.JACKAL_CMD_TIMEOUT_S  # s

    def __post_init__(self):
        for name in ("max_v", "max_acc", "max_w", "max_alpha", "cmd_timeout"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"robot {name} must be positive and finite, got {v!r}")


@dataclass(frozen=True)
class LidarSpec:
    """A planar LiDAR. Beams are evenly spread over ``fov`` centred on the robot's x axis.

    Beam i has angle ``-fov/2 + i * fov/(n_beams - 1)`` in the sensor frame
    (the ROS LaserScan convention angle_min..angle_max inclusive). Misses read
    ``range_max``; ranges are clipped to [range_min, range_max].
    """

    fov: float = math.radians(270.0)  # rad
    n_beams: int = 1080
    range_min: float = 0.0  # m
    range_max: float = 30.0  # m
    noise_std: float = 0.0  # m, Gaussian range noise
    offset_x: float = 0.0  # m, sensor position in the robot frame (x forward)
    offset_y: float = 0.0  # m

    def __post_init__(self):
        if not (isinstance(self.n_beams, int) and self.n_beams >= 2):
            raise ValueError(f"lidar n_beams must be an integer >= 2, got {self.n_beams!r}")
        if not (0 < self.fov <= 2 * math.pi):
            raise ValueError(f"lidar fov must be in (0, 2 pi] rad, got {self.fov!r}")
        if not (0 <= self.range_min < self.range_max and math.isfinite(self.range_max)):
            raise ValueError(
                f"lidar ranges must satisfy 0 <= range_min < range_max < inf, got "
                f"{self.range_min!r}, {self.range_max!r}"
            )
        if not (self.noise_std >= 0):
            raise ValueError(f"lidar noise_std must be >= 0, got {self.noise_std!r}")

    @property
    def angles(self):
        import numpy as np

        return np.linspace(-self.fov / 2, self.fov / 2, self.n_beams)


LIDAR_PRESETS = {
    # The DRL-NSUO paper's LiDAR: 270 deg, 0.25 deg (1080 beams), 30 m.
    "paper": LidarSpec(),
    # The Gazebo Jackal's Hokuyo UST-10 (jackal_description hokuyo_ust10.urdf.xacro): 720 beams over
    # 270 deg, 0.1-30 m, Gaussian noise sigma 1 mm; on the front mount, about 0.055 m ahead of the base
    # centre (../shared/gazebo_dwa_calibration/README.md).
    "ust10": LidarSpec(
        fov=math.radians(270.0),
        n_beams=720,
        range_min=0.1,
        range_max=30.0,
        noise_std=0.001,
        offset_x=0.055,
    ),
}


def lidar_preset(name: str) -> LidarSpec:
    try:
        return LIDAR_PRESETS[name]
    except KeyError:
        raise KeyError(
            f"unknown LiDAR preset {name!r}; valid presets: {sorted(LIDAR_PRESETS)}"
        ) from None


# ---------------------------------------------------------------------------
# Simulator profiles
# ---------------------------------------------------------------------------
# Facts of the Gazebo Jackal of the BARN challenge. Sources: jackal_description/urdf/jackal.urdf.xacro
# (geometry), jackal_control/config/control.yaml (jackal_velocity_controller), jackal.gazebo (hector IMU
# plugin), accessories/hokuyo_ust10.urdf.xacro (the LiDAR), ../shared/gazebo_dwa_calibration/README.md.
GAZEBO_CHASSIS = (0.0, 0.0, 0.42, 0.31)  # chassis collision box: centre x, y, length, width (m)
GAZEBO_WHEELBASE = 0.262  # m, front-rear wheel axle distance (wheels at x = +-0.131)
GAZEBO_TRACK = 0.37559  # m, left-right wheel distance (wheels at y = +-0.1878)
GAZEBO_WHEEL_RADIUS = 0.098  # m
GAZEBO_WHEEL_WIDTH = 0.040  # m
# the rigid-body drive (barn_eval.sim.skid): jackal.urdf.xacro's inertials, jackal.gazebo's wheel friction,
# control.yaml's wheel_separation_multiplier, the BARN worlds' physics block and Gazebo's gravity
GAZEBO_BASE_MASS = 16.523  # kg, chassis_link (base_link carries no mass)
GAZEBO_BASE_COM = (0.012, 0.002)  # m, chassis_link's centre of mass in the base frame (x, y)
GAZEBO_BASE_IZZ = 0.4485  # kg m^2, chassis_link's yaw inertia about its centre of mass
GAZEBO_WHEEL_MASS = 0.477  # kg, each wheel link
GAZEBO_WHEEL_IZZ = 0.0013  # kg m^2, a wheel's inertia about the vertical axis
GAZEBO_WHEEL_MU = 0.5  # mu1 = mu2 of the wheel links (jackal.gazebo), smaller than the ground's 100 / 50
GAZEBO_WHEEL_SEPARATION_MULTIPLIER = 1.5  # jackal_velocity_controller (control.yaml)
GRAVITY = 9.8  # m/s^2, the worlds' <gravity>0 0 -9.8</gravity>
ODE_STEP_S = 0.001  # s, the worlds' <max_step_size> (ODE, real_time_update_rate 1000)


# the kinematic drive's effects (SimProfile fields) and the values that switch each off: the rigid drive
# (wheel_mu) requires them all off, and an exact drive has them off and no wheel_mu
KINEMATIC_DRIVE_OFF = {"lag_v_s": None, "lag_w_s": None, "turn_slip": 0.0, "icr_offset_m": 0.0, "wheel_slip": 0.0,
                       "drive_noise": 0.0}


def _gazebo_body() -> tuple[tuple[float, float, float, float], ...]:
    wheels = tuple((sx * GAZEBO_WHEELBASE / 2, sy * GAZEBO_TRACK / 2, 2 * GAZEBO_WHEEL_RADIUS, GAZEBO_WHEEL_WIDTH)
                   for sx in (1.0, -1.0) for sy in (1.0, -1.0))
    return (GAZEBO_CHASSIS, *wheels)


def _check_range(owner: str, name: str, v, lo: float, hi: float, lo_open: bool, hi_open: bool) -> None:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    ok = ok and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise ValueError(f"{owner}.{name} must be in {rng}, got {v!r}")


@dataclass(frozen=True)
class SimProfile:
    """How the simulated robot departs from an exact unicycle: one frozen value per profile.

    Every effect is a named field and can be turned off on its own (``None`` or 0); a profile
    with every effect off is the ``ideal`` simulator step for step.
    """

    name: str
    # body: rectangles (centre x, centre y, length, width) in the robot frame whose union is the
    # collision shape; None = the RobotSpec footprint (the design card's 0.42 x 0.21 m box).
    body: tuple[tuple[float, float, float, float], ...] | None = None
    lidar: str | None = None  # LiDAR preset the profile imposes (None: the episode's own choice)
    # drive: the skid-steer body's response after jackal_velocity_controller's limits
    lag_v_s: float | None = None  # s, first-order time constant of the forward speed (None: obeyed at once)
    lag_w_s: float | None = None  # s, first-order time constant of the yaw rate
    turn_slip: float = 0.0  # fraction of the wheels' yaw rate the body loses by skidding, in [0, 1)
    # m, how far ahead of the base centre the skid-steer's instantaneous centre of rotation lies: the body
    # then slides sideways at -icr_offset_m x yaw rate (ICR kinematics of skid-steer robots, Martinez et
    # al. 2005), which wheel odometry never sees; in [-0.2, 0.2]
    icr_offset_m: float = 0.0
    drive_noise: float = 0.0  # relative std of a slowly varying disturbance of body speed and yaw rate, in [0, 0.5]
    drive_noise_tau_s: float = 0.5  # s, its correlation time (Gauss-Markov)
    # the rigid-body drive (barn_eval.sim.skid): the wheels' friction coefficient (ODE's pyramid, mu1 = mu2);
    # None: the kinematic response above. Its response comes from the physics, so the kinematic fields
    # (lags, slips, ICR offset, drive noise) must then be off
    wheel_mu: float | None = None
    # odometry: what the planner is told of its own pose and velocity
    odometry: bool = False  # planners see the odom-frame estimate (else the true pose)
    wheel_slip: float = 0.0  # fraction of the wheels' forward speed the body loses, in [0, 1)
    gyro_noise: float = 0.0  # rad/s, white noise of one gyro sample
    gyro_drift: float = 0.0  # rad/s, stationary std of the gyro bias (Gauss-Markov)
    gyro_drift_tau_s: float = 3600.0  # s, correlation time of the gyro bias
    imu_rate_hz: float = 50.0  # Hz, gyro sample rate (sets the per-step noise)
    gyro_weight: float = 1.0  # EKF weight of the gyro's yaw rate against the wheels', in [0, 1]
    # the March 2022 EKF fused the IMU's absolute yaw: the estimate's yaw is the IMU's orientation (true yaw +
    # hector's heading error), position from the wheels with vy = 0; false: the drifting gyro + wheel yaw
    yaw_from_imu: bool = False
    heading_noise: float = 0.0  # rad, white noise of one IMU orientation sample (hector headingGaussianNoise)
    heading_drift: float = 0.0  # rad, stationary std of the heading error's drift (hector headingDrift)
    # timing
    scan_rate_hz: float | None = None  # Hz, LiDAR update rate: scans are this old (None: taken at the tick)
    plan_latency_s: float = 0.0  # s, from the scan's use to the command acting (move_base's planning time)
    period_jitter_s: float = 0.0  # s, std of the control period's jitter

    def __post_init__(self):
        o = f"profile {self.name!r}"
        if self.body is not None:
            body = tuple(tuple(float(x) for x in r) for r in self.body)
            if not body or any(len(r) != 4 or not all(math.isfinite(x) for x in r) or r[2] <= 0 or r[3] <= 0
                               for r in body):
                raise ValueError(f"{o}.body must be rectangles (cx, cy, length > 0, width > 0), got {self.body!r}")
            object.__setattr__(self, "body", body)
        if self.lidar is not None and self.lidar not in LIDAR_PRESETS:
            raise ValueError(f"{o}.lidar: unknown preset {self.lidar!r}; valid: {sorted(LIDAR_PRESETS)}")
        for f in ("lag_v_s", "lag_w_s"):
            v = getattr(self, f)
            if v is not None:
                _check_range(o, f, v, 0.0, 5.0, True, False)
        for f in ("turn_slip", "wheel_slip"):
            _check_range(o, f, getattr(self, f), 0.0, 1.0, False, True)
        _check_range(o, "icr_offset_m", self.icr_offset_m, -0.2, 0.2, False, False)
        _check_range(o, "drive_noise", self.drive_noise, 0.0, 0.5, False, False)
        _check_range(o, "drive_noise_tau_s", self.drive_noise_tau_s, 0.0, 100.0, True, False)
        if self.wheel_mu is not None:
            _check_range(o, "wheel_mu", self.wheel_mu, 0.0, 5.0, True, False)
            on = self.kinematic_fields_on()
            if on:
                raise ValueError(f"{o}: the rigid drive (wheel_mu) takes its response from its physics; switch off "
                                 f"{', '.join(on)} (None for a lag, 0 for the others), or set wheel_mu=none for the kinematic drive")
        for f in ("gyro_noise", "gyro_drift"):
            _check_range(o, f, getattr(self, f), 0.0, 1.0, False, False)
        _check_range(o, "gyro_drift_tau_s", self.gyro_drift_tau_s, 0.0, 1e7, True, False)
        _check_range(o, "imu_rate_hz", self.imu_rate_hz, 0.0, 1e4, True, False)
        _check_range(o, "gyro_weight", self.gyro_weight, 0.0, 1.0, False, False)
        for f in ("heading_noise", "heading_drift"):
            _check_range(o, f, getattr(self, f), 0.0, 1.0, False, False)
        if self.scan_rate_hz is not None:
            _check_range(o, "scan_rate_hz", self.scan_rate_hz, 0.0, 1e4, True, False)
        _check_range(o, "plan_latency_s", self.plan_latency_s, 0.0, 1.0, False, False)
        _check_range(o, "period_jitter_s", self.period_jitter_s, 0.0, 1.0, False, False)

    def kinematic_fields_on(self) -> list[str]:
        """The kinematic drive's effects that are on (not at their KINEMATIC_DRIVE_OFF value), in field order."""
        return [f for f, off in KINEMATIC_DRIVE_OFF.items() if getattr(self, f) != off]

    @property
    def exact_drive(self) -> bool:
        return not self.kinematic_fields_on() and self.wheel_mu is None

    def replace(self, **fields) -> SimProfile:
        """This profile with some fields changed (validated); unknown field names are an error."""
        import dataclasses

        names = {f.name for f in dataclasses.fields(self)}
        bad = sorted(set(fields) - names)
        if bad:
            raise ValueError(f"profile {self.name!r} has no field {bad[0]!r}; fields: {', '.join(sorted(names))}")
        return dataclasses.replace(self, **fields)


# The one fitted value of ``gazebo`` (the planning latency) comes from `make calibrate` (barn-eval calibrate)
# on the challenge's Gazebo DWA log (results/calibration/); every other value from the sources above.
PROFILES = {
    "ideal": SimProfile("ideal"),
    "gazebo": SimProfile(
        "gazebo",
        body=_gazebo_body(),  # chassis box + 4 wheels (jackal.urdf.xacro)
        lidar="ust10",  # Hokuyo UST-10 on the front mount (hokuyo_ust10.urdf.xacro)
        # drive: the rigid body on four wheels at the controller's speeds, moved by their ODE friction
        # (barn_eval.sim.skid); the kinematic lag/slip/ICR fit of issues 9 and 18 it replaced:
        # results/calibration/issue18_kinematic
        wheel_mu=GAZEBO_WHEEL_MU,
        odometry=True,  # robot_localization EKF in the odom frame
        wheel_slip=0.0,  # off: the rigid drive's wheels do not slip along their rolling direction below mu g
        gyro_noise=0.005,  # hector IMU rateGaussianNoise (jackal.gazebo)
        gyro_drift=0.005,  # hector IMU rateDrift (jackal.gazebo)
        gyro_drift_tau_s=3600.0,  # hector's default drift frequency, 1/3600 Hz
        imu_rate_hz=50.0,  # hector IMU updateRate (jackal.gazebo)
        # EKF: wheel yaw-rate variance 0.03 (control.yaml twist_covariance_diagonal) against the gyro's
        # 0.005^2: the filter's gain on the gyro is 0.03 / (0.03 + 0.005^2)
        gyro_weight=0.03 / (0.03 + 0.005**2),
        # the EKF of March 2022 (the log's) fused the IMU's absolute yaw (gazebo_dwa_calibration, "Corrections")
        yaw_from_imu=True,
        heading_noise=0.005,  # hector IMU headingGaussianNoise (jackal.gazebo)
        heading_drift=0.005,  # hector IMU headingDrift (jackal.gazebo)
        scan_rate_hz=50.0,  # UST-10 update_rate (hokuyo_ust10.urdf.xacro)
        plan_latency_s=0.05,  # fitted, the one fitted value (issue 18: 0, 0.05, 0.1 searched; results/calibration)
        period_jitter_s=0.0,  # not fitted (no source; left off within the calibration budget)
    ),
}


_BUILTIN_PROFILES = frozenset(PROFILES)


def builtin_profiles() -> frozenset[str]:
    return _BUILTIN_PROFILES


def register_profile(profile: SimProfile, *, overwrite: bool = False) -> SimProfile:
    """Add simulator profile ``profile`` under its name (a plugin may, at run time: ``--profile NAME`` then
    offers it); ValueError if the name is taken (unless ``overwrite``; a built-in one is never replaced)."""
    if not isinstance(profile, SimProfile):
        raise TypeError(f"register_profile takes a SimProfile, got {type(profile).__name__}")
    if profile.name in _BUILTIN_PROFILES or (profile.name in PROFILES and not overwrite):
        raise ValueError(f"simulator profile {profile.name!r} is already registered; choose another name")
    PROFILES[profile.name] = profile
    return profile


def unregister_profile(name: str) -> None:
    """Remove a profile registered at run time (a built-in one stays)."""
    if name not in _BUILTIN_PROFILES:
        PROFILES.pop(name, None)


def profile_preset(name: str) -> SimProfile:
    try:
        return PROFILES[name]
    except (KeyError, TypeError):
        raise KeyError(unknown_name("simulator profile", name, PROFILES, "profiles")) from None


def make_profile(name: str, overrides=()) -> SimProfile:
    """The profile ``name`` with fields overridden from text ``(field, value)`` pairs (as given on a
    command line: numbers, ``none`` for an effect that is off, ``true``/``false``); every value is
    checked against its field's range (ValueError naming field and range)."""
    import dataclasses

    base = profile_preset(name)
    fields = {f.name: f for f in dataclasses.fields(SimProfile)}
    changes = {}
    for key, text in dict(overrides).items():
        f = fields.get(key)
        if f is None or key == "name":
            settable = ", ".join(k for k in fields if k != "name")
            raise ValueError(f"profile field {key!r} cannot be set; fields: {settable}")
        t = str(text).strip().lower()
        current = getattr(base, key)
        if key == "body":  # a shape is not typed on a command line: only back to the RobotSpec footprint
            if t != "none":
                raise ValueError(f"profile field body takes only 'none' (the robot's footprint box), got {text!r}")
            changes[key] = None
        elif isinstance(current, bool) or key == "odometry":
            if t not in ("true", "false"):
                raise ValueError(f"profile field {key} takes true or false, got {text!r}")
            changes[key] = t == "true"
        elif key == "lidar":
            changes[key] = None if t in ("none", "") else str(text).strip()
        elif t in ("none", "off"):
            if "None" not in str(f.type):
                raise ValueError(f"profile field {key} cannot be turned off with {text!r}; give a number")
            changes[key] = None
        else:
            try:
                changes[key] = float(t)
            except ValueError:
                raise ValueError(f"profile field {key} takes a number, got {text!r}") from None
    return base.replace(**changes) if changes else base


def resolve_lidar(profile: SimProfile, lidar: LidarSpec | str | None) -> LidarSpec:
    """The LiDAR of an episode: the one asked for, else the profile's, else the paper's (the Simulator
    resolves its own with this).

    A profile that imposes a LiDAR (``gazebo``: the UST-10) refuses a different one."""
    if isinstance(lidar, str):
        lidar = lidar_preset(lidar)
    if lidar is not None and not isinstance(lidar, LidarSpec):
        raise TypeError(f"lidar must be a LidarSpec or a preset name, got {type(lidar).__name__}")
    if profile.lidar is None:
        return lidar_preset("paper") if lidar is None else lidar
    own = lidar_preset(profile.lidar)
    if lidar is not None and lidar != own:
        raise ValueError(f"profile {profile.name!r} simulates the {profile.lidar!r} LiDAR; drop the LiDAR "
                         f"option or choose profile 'ideal' for another sensor")
    return own
