"""The simulator as the learned planners' trainers see it, under a simulator profile.

Shared by the three training environments (planners/drl_nsuo/train_env.py and
planners/e2e/train_env.py, which planners/drl_vo/train.py reuses):

- ``ideal`` (the default of every shipped training run): the exact simulator;
  the policy is fed the true pose and velocity, every episode of a world reuses
  that world's simulator with seed 0 (no noise stream is drawn, so the shipped
  trainings reproduce unchanged).
- any other profile (``gazebo``): the Jackal body, drive, odometry and timing
  of the profile (barn_eval.specs); the policy is fed what the robot believes
  (:meth:`Simulator.observe`: the odom-frame estimate, the measured velocity,
  the latest scan), as at test time in barn_eval.episode; contact, the goal and
  the reward's progress use the true pose (the reward is a training signal,
  not an observation). Each episode reseeds the simulator's noise streams from
  the training robot's own generator, so episodes differ and a seeded training
  run stays reproducible.
"""

from __future__ import annotations

import math

import numpy as np

from barn_eval.sim import Simulator
from barn_eval.specs import LidarSpec, RobotSpec, SimProfile, profile_preset


def training_profile(name: str) -> SimProfile:
    """The profile a training config names (KeyError listing the profiles if unknown)."""
    return profile_preset(name)


def check_training_lidar(profile_name: str, lidar_name: str) -> None:
    """ValueError unless the training LiDAR preset is the one the profile simulates (if it imposes one)."""
    own = training_profile(profile_name).lidar
    if own is not None and lidar_name != own:
        raise ValueError(f"profile {profile_name!r} simulates the {own!r} LiDAR but the training config "
                         f"names {lidar_name!r}; set the LiDAR to {own!r} (barn-eval train --profile "
                         f"{profile_name} does)")


class TrainSim:
    """One world's simulator for a training robot and what its policy is shown."""

    def __init__(self, world, robot: RobotSpec, lidar: LidarSpec, profile: SimProfile):
        self.sim = Simulator(world, robot=robot, lidar=lidar, seed=0, profile=profile)
        self.noisy = profile.name != "ideal"

    def begin(self, rng: np.random.Generator) -> None:
        """Start an episode at the pose the simulator was last reset to (a fresh noise seed if noisy)."""
        if self.noisy:
            self.sim.reset(self.sim.pose.copy(), seed=int(rng.integers(2 ** 31 - 1)))

    def observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(scan, believed pose (3,), measured velocity (2,)): the exact ones under ``ideal``."""
        sim = self.sim
        if not self.noisy:
            return sim.scan(), sim.pose, sim.velocity
        scan, pose, vel = sim.observe()
        return scan, np.asarray(pose, dtype=np.float64), np.asarray(vel, dtype=np.float64)


def goal_in_frame(goal, pose) -> np.ndarray:
    """The goal (x, y) in the frame of ``pose`` (x forward, y left)."""
    x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
    dx, dy = float(goal[0]) - x, float(goal[1]) - y
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * dx + s * dy, -s * dx + c * dy])


def profile_lidar(profile_name: str) -> str:
    """The LiDAR preset a training run under ``profile_name`` uses: the profile's own, else ``paper``."""
    return training_profile(profile_name).lidar or "paper"
