"""The planner interface: what every planner, classical or learned, implements.

A planner is constructed from its typed config, told about the episode with
:meth:`Planner.reset`, then called with :meth:`Planner.act` at its own
``control_rate``; the simulator holds the last command in between. A planner
sees only :class:`Observation` values: its scan, its odometry, the goal and the
time (and, if it asks, ground-truth tracks of moving obstacles within sensor
range). It never sees the map.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from barn_eval.sim.moving import TrackedObstacle  # noqa: F401 - part of the planner API (Observation.tracks)
from barn_eval.sim.specs import LidarSpec, RobotSpec


def to_robot_frame(point, pose) -> np.ndarray:
    """(2,) ``point`` (x, y, world frame) in the frame of ``pose`` (x, y, yaw): x forward, y left.

    The one home of the transform behind :attr:`Observation.goal_robot` (the episode loop, the warm-up
    and the trainers use it)."""
    x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
    dx, dy = float(point[0]) - x, float(point[1]) - y
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * dx + s * dy, -s * dx + c * dy])


@dataclass(frozen=True)
class Observation:
    """What a planner sees at one control step.

    ranges: (n,) metres, one per beam of ``EpisodeContext.lidar``; misses read range_max.
    angles: (n,) beam angles in the sensor frame, radians (x forward, counter-clockwise).
    pose: (3,) odometry x, y, yaw in the world frame (noise-free).
    velocity: (2,) measured (v, w), m/s and rad/s.
    goal: (2,) goal in the world frame.
    goal_robot: (2,) goal in the robot frame (x forward, y left).
    time: seconds since the episode started.
    tracks: moving obstacles within sensor range, if the planner set ``wants_tracks``.
    """

    ranges: np.ndarray
    angles: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    goal: np.ndarray
    goal_robot: np.ndarray
    time: float
    tracks: tuple[TrackedObstacle, ...] | None = None

    @property
    def goal_distance(self) -> float:
        return float(np.hypot(*self.goal_robot))

    @property
    def goal_bearing(self) -> float:
        return float(np.arctan2(self.goal_robot[1], self.goal_robot[0]))


@dataclass(frozen=True)
class EpisodeContext:
    """What a planner is told at the start of an episode."""

    seed: int  # the episode's seed: all of a planner's randomness derives from it
    max_speed: float  # m/s, the run's linear velocity cap (0.5 or 1.0 in the benchmark)
    robot: RobotSpec  # its own footprint and limits
    lidar: LidarSpec  # its own sensor
    goal: np.ndarray  # (2,) world goal


@dataclass(frozen=True)
class PlannerConfig:
    """Base of every planner config: typed, frozen, validated in ``__post_init__``."""

    def validate(self) -> None:  # override to check values
        pass

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.type in (float, "float") and isinstance(v, bool):
                raise TypeError(f"{type(self).__name__}.{f.name} must be a number, got {v!r}")
        self.validate()


class PlannerError(RuntimeError):
    """A planner cannot act (broken observation, missing weights, ...)."""


class Planner(abc.ABC):
    """Base class of all planners.

    Class attributes every planner sets:
        name: registry name, as in the results table (e.g. ``"dwa"``).
        Config: its :class:`PlannerConfig` subclass.
        uses_global_path: whether it plans a global path (Table I column).
        learned: whether it is DRL-based (Table I column).
        wants_tracks: whether its observations carry moving-obstacle tracks.
    """

    name: ClassVar[str] = ""
    Config: ClassVar[type[PlannerConfig]] = PlannerConfig
    uses_global_path: ClassVar[bool] = False
    learned: ClassVar[bool] = False
    wants_tracks: ClassVar[bool] = False
    default_control_rate: ClassVar[float] = 20.0  # Hz

    def __init__(self, config: PlannerConfig | None = None):
        self.config = config if config is not None else self.Config()
        if not isinstance(self.config, self.Config):
            raise TypeError(f"{self.name}: config must be {self.Config.__name__}, got {type(self.config).__name__}")

    @property
    def control_rate(self) -> float:
        """Hz; a config field ``control_rate`` overrides the class default."""
        return float(getattr(self.config, "control_rate", self.default_control_rate))

    def reset(self, ctx: EpisodeContext) -> None:
        """Start an episode. Subclasses call ``super().reset(ctx)``."""
        self.ctx = ctx

    @abc.abstractmethod
    def act(self, obs: Observation) -> tuple[float, float]:
        """Return the command (v [m/s], w [rad/s])."""

    def close(self) -> None:  # noqa: B027 - an optional hook, a no-op by default
        """Release resources (optional)."""
