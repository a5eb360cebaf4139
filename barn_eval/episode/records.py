"""The record of one episode, as the episode loop returns it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from barn_eval.protocol import Status


@dataclass(frozen=True)
class Trajectory:
    """Sampled at each planner control step."""

    t: np.ndarray  # (k,) s
    pose: np.ndarray  # (k, 3) x, y, yaw
    cmd: np.ndarray  # (k, 2) commanded v, w
    vel: np.ndarray  # (k, 2) actual v, w


@dataclass(frozen=True)
class EpisodeResult:
    status: Status
    time_s: float  # episode time by the clock rule (s)
    distance_m: float  # distance travelled
    min_clearance_m: float  # smallest footprint-to-obstacle distance seen
    trajectory: Trajectory
    change_rate: np.ndarray  # (k-1,) environment change rate v_c between consecutive scans
    planner_ms_mean: float  # mean wall time of one act() call
    error: str = ""  # reason when status is ERROR
    info: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == Status.SUCCESS

    @property
    def mean_change_rate(self) -> float:
        return float(np.mean(self.change_rate)) if len(self.change_rate) else float("nan")
