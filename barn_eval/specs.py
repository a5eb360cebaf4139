"""Typed, frozen descriptions of the robot and its LiDAR.

They are shared by the simulator (which enforces them) and the planners (which
are told them at ``reset``: a planner knows its own body and sensor, never the
map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from barn_eval import protocol as P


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
    # The Gazebo Jackal's Hokuyo UST-10: 720 beams, 0.1-30 m, sigma 1 mm, 6.5 cm behind centre.
    "ust10": LidarSpec(
        fov=math.radians(270.0),
        n_beams=720,
        range_min=0.1,
        range_max=30.0,
        noise_std=0.001,
        offset_x=-0.065,
    ),
}


def lidar_preset(name: str) -> LidarSpec:
    try:
        return LIDAR_PRESETS[name]
    except KeyError:
        raise KeyError(
            f"unknown LiDAR preset {name!r}; valid presets: {sorted(LIDAR_PRESETS)}"
        ) from None
