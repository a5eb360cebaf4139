"""The DRL-NSUO observation, in numpy: shared by the planner and the training environment.

One function builds the vector the networks read, so training and evaluation can
never disagree on it. Layout (``ObsSpec.dim`` = n_sectors + 5 values)::

    [0 : n_sectors]   min-pooled LiDAR ranges, metres (the network applies the
                      inverse perception 1 / (d - beta) itself, beta trainable)
                      over n_sectors equal angular sectors of the field of view: the
                      trained 1080 beams in windows of 36; another beam count over the
                      same field of view by the angle rule of planners._sectors (720
                      beams: windows of 24)
    [n_sectors + 0]   goal distance / goal_scale, clipped to [0, goal_clip]
    [n_sectors + 1]   goal bearing / pi, in [-1, 1] (robot frame, x forward, CCW)
    [n_sectors + 2]   measured v / vmax
    [n_sectors + 3]   measured w / wmax
    [n_sectors + 4]   vmax / speed_scale: the speed the policy is conditioned on
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from planners._sectors import sector_min


@dataclass(frozen=True)
class ObsSpec:
    """How a scan and the robot state become the network input."""

    n_beams: int = 1080  # beams of the LiDAR the policy is trained with (the paper's 270 deg / 0.25 deg)
    n_sectors: int = 30  # N, min-pooled values (window k = n_beams / n_sectors = 36)
    range_clip: float = 30.0  # m, ranges are clipped here before pooling (the paper's LiDAR range)
    goal_scale: float = 10.0  # m, goal distance divisor
    goal_clip: float = 2.0  # the scaled goal distance is clipped to [0, goal_clip]
    speed_scale: float = 1.0  # m/s, divisor of the vmax input

    def __post_init__(self):
        if self.n_sectors < 1 or self.n_beams % self.n_sectors:
            raise ValueError(
                f"n_beams ({self.n_beams}) must be a positive multiple of n_sectors ({self.n_sectors})"
            )
        for name in ("range_clip", "goal_scale", "goal_clip", "speed_scale"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ObsSpec.{name} must be positive, got {getattr(self, name)!r}")

    @property
    def window(self) -> int:
        """k, beams per min-pooling window."""
        return self.n_beams // self.n_sectors

    @property
    def dim(self) -> int:
        return self.n_sectors + 5

    def to_dict(self) -> dict:
        return asdict(self)


def min_pool(ranges: np.ndarray, n_sectors: int) -> np.ndarray:
    """(..., n) ranges -> (..., n_sectors) minimum over consecutive windows of n / n_sectors beams."""
    ranges = np.asarray(ranges, dtype=np.float64)
    n = ranges.shape[-1]
    if n % n_sectors:
        raise ValueError(f"{n} beams cannot be min-pooled into {n_sectors} equal windows")
    return ranges.reshape(*ranges.shape[:-1], n_sectors, n // n_sectors).min(axis=-1)


def build_observation(
    spec: ObsSpec,
    ranges: np.ndarray,
    goal_robot: np.ndarray,
    velocity: np.ndarray,
    vmax: float,
    wmax: float,
) -> np.ndarray:
    """The network input (float32, shape (spec.dim,)) of one robot at one control step.

    ranges: (n,) metres over the trained field of view: n = spec.n_beams (the trained LiDAR,
    equal windows) or any other n >= spec.n_sectors (angular sectors, planners._sectors; the
    caller checks the field of view); goal_robot: (2,) goal in the robot frame; velocity: (2,) v, w.
    Raises ValueError on a scan with fewer beams than sectors or any non-finite input.
    """
    ranges = np.asarray(ranges, dtype=np.float64)
    if ranges.ndim != 1 or len(ranges) < spec.n_sectors:
        raise ValueError(
            f"scan has shape {ranges.shape}, the policy (trained with {spec.n_beams} beams) needs "
            f"at least {spec.n_sectors} beams, one per sector"
        )
    goal_robot = np.asarray(goal_robot, dtype=np.float64)
    velocity = np.asarray(velocity, dtype=np.float64)
    if not (np.all(np.isfinite(ranges)) and np.all(np.isfinite(goal_robot))
            and np.all(np.isfinite(velocity))):
        bad = "scan" if not np.all(np.isfinite(ranges)) else (
            "goal" if not np.all(np.isfinite(goal_robot)) else "velocity")
        raise ValueError(f"non-finite value (NaN or inf) in the {bad} observation")
    out = np.empty(spec.dim, dtype=np.float32)
    clipped = np.minimum(ranges, spec.range_clip)
    if len(ranges) == spec.n_beams:  # the trained LiDAR: equal windows, as trained
        out[: spec.n_sectors] = min_pool(clipped, spec.n_sectors)
    else:  # same field of view, other beam count: the same angular sectors
        out[: spec.n_sectors] = sector_min(clipped, spec.n_sectors)
    n = spec.n_sectors
    dist = math.hypot(goal_robot[0], goal_robot[1])
    out[n] = min(dist / spec.goal_scale, spec.goal_clip)
    out[n + 1] = math.atan2(goal_robot[1], goal_robot[0]) / math.pi
    out[n + 2] = velocity[0] / vmax
    out[n + 3] = velocity[1] / wmax
    out[n + 4] = vmax / spec.speed_scale
    return out


def action_to_command(action: np.ndarray, vmax: float, wmax: float) -> tuple[float, float]:
    """Squashed action in [-1, 1]^2 -> (v in [0, vmax], w in [-wmax, wmax])."""
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return float((a[0] + 1.0) * 0.5 * vmax), float(a[1] * wmax)


# ---------------------------------------------------------------------------
# The training env's hooks (barn_eval.training.vec_env.VecTrainEnv)
# ---------------------------------------------------------------------------
class NSUOCommand:
    """The action as the training robot's command: :func:`action_to_command` at the episode's vmax."""

    def __init__(self, wmax: float):
        self.wmax = wmax

    def __call__(self, rb, action: np.ndarray) -> tuple[float, float]:
        return action_to_command(action, rb.vmax, self.wmax)


class NSUOObserver:
    """A training robot's observation (:func:`build_observation`): the scan, the goal in the believed
    frame and the measured velocity, at the episode's vmax."""

    def __init__(self, spec: ObsSpec, wmax: float):
        self.spec, self.wmax = spec, wmax

    def reset(self, rb) -> np.ndarray:
        from barn_eval.agents.api import to_robot_frame

        return build_observation(self.spec, rb.scan, to_robot_frame(rb.goal, rb.seen_pose), rb.seen_vel,
                                 rb.vmax, self.wmax)

    def step(self, rb, action: np.ndarray) -> np.ndarray:
        return self.reset(rb)
