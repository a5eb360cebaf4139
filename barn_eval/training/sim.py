"""The simulator as the learned planners' trainers see it, under a simulator profile.

Below the one vector training env (barn_eval/training/vec_env.py), which every trainer uses:

- ``ideal`` (the default of every shipped training run): the exact simulator;
  the policy is fed the true pose and velocity, every episode of a world reuses
  that world's simulator with seed 0 (no noise stream is drawn, so the shipped
  trainings reproduce unchanged).
- any other profile (``gazebo``): the Jackal body, drive, odometry and timing
  of the profile (barn_eval.sim.specs); the policy is fed what the robot believes
  (:meth:`Simulator.observe`: the odom-frame estimate, the measured velocity,
  the latest scan), as at test time in barn_eval.episode.loop; contact, the goal and
  the reward's progress use the true pose (the reward is a training signal,
  not an observation). Each episode reseeds the simulator's noise streams from
  the training robot's own generator, so episodes differ and a seeded training
  run stays reproducible.

A training step is the episode's step (:meth:`TrainSim.hold`: barn_eval.episode.step.StepJudge, shared
with run_episode and BarnNav-v0): the command held for ``Simulator.control_period(nominal)`` physics
steps, contact then the goal checked after each. Under ``ideal`` the period is ``nominal`` (the shipped
trainings are unchanged); under a profile with period jitter (``period_jitter_s > 0``; the shipped
``gazebo`` preset has none, so its trainings are unchanged too) the jitter now reaches training as it
reaches the episodes (before issue 19 the trainers stepped a fixed ``nominal``).
"""

from __future__ import annotations

import math

import numpy as np

from barn_eval import protocol as P
from barn_eval.episode.step import StepJudge
from barn_eval.protocol import Status
from barn_eval.sim import SimError, Simulator
from barn_eval.sim.specs import LidarSpec, RobotSpec, SimProfile, profile_preset, resolve_lidar


def training_profile(name: str) -> SimProfile:
    """The profile a training config names (KeyError listing the profiles if unknown)."""
    return profile_preset(name)


def check_training_lidar(profile_name: str, lidar: LidarSpec | str) -> None:
    """ValueError unless the training LiDAR (a preset name or spec) is the one the profile simulates, if it
    imposes one (the episodes' rule, :func:`barn_eval.sim.specs.resolve_lidar`)."""
    try:
        resolve_lidar(training_profile(profile_name), lidar)
    except ValueError as e:
        raise ValueError(f"{e} (training: barn-eval train --profile {profile_name} sets the profile's LiDAR)") from None


class TrainSim:
    """One world's simulator for a training robot and what its policy is shown."""

    def __init__(self, world, robot: RobotSpec, lidar: LidarSpec, profile: SimProfile):
        self.sim = Simulator(world, robot=robot, lidar=lidar, seed=0, profile=profile)
        self.noisy = profile.name != "ideal"
        self.goal = np.array(world.goal, dtype=np.float64)
        self.judge: StepJudge | None = None

    def begin(self, rng: np.random.Generator, goal=None, success_radius: float = P.SUCCESS_RADIUS) -> None:
        """Start an episode at the pose the simulator was last reset to (a fresh noise seed if noisy),
        towards ``goal`` (default the world's) with success within ``success_radius``."""
        if self.noisy:
            self.sim.reset(self.sim.pose.copy(), seed=int(rng.integers(2 ** 31 - 1)))
        if goal is not None:
            self.goal = np.array(goal, dtype=np.float64)
        self.judge = StepJudge(self.sim, self.goal, success_radius)  # contact and goal: no clock, no tracking

    def hold(self, v: float, w: float, nominal: int) -> Status | None:
        """The episode's step: hold (v, w) for one control period -> COLLISION, SUCCESS or None."""
        if self.judge is None:
            raise RuntimeError("TrainSim.hold before begin(): begin the episode first")
        return self.judge.hold(v, w, nominal)

    def goal_dist(self) -> float:
        """m from the true robot centre to the goal (the reward's progress: a training signal)."""
        b = self.sim._base
        return math.hypot(self.goal[0] - b.x, self.goal[1] - b.y)

    def observe(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(scan, believed pose (3,), measured velocity (2,)): :meth:`Simulator.observe`, as the episode loop
        gives a planner (the true pose and velocity under ``ideal``)."""
        scan, pose, vel = self.sim.observe()
        return scan, np.asarray(pose, dtype=np.float64), np.asarray(vel, dtype=np.float64)


def profile_lidar(profile_name: str) -> str:
    """The LiDAR preset a training run under ``profile_name`` uses: the profile's own, else ``paper``."""
    return training_profile(profile_name).lidar or "paper"


class TrainSims:
    """A training robot's simulators, one :class:`TrainSim` per world it visits (built at the first visit)."""

    def __init__(self, robot: RobotSpec, lidar: LidarSpec, profile: SimProfile):
        self.robot, self.lidar, self.profile = robot, lidar, profile
        self._by_name: dict[str, TrainSim] = {}

    def __getitem__(self, world) -> TrainSim:
        ts = self._by_name.get(world.name)
        if ts is None:
            ts = TrainSim(world, self.robot, self.lidar, self.profile)
            self._by_name[world.name] = ts
        return ts


def reset_on_path(sim: Simulator, path: np.ndarray, start, rng: np.random.Generator, *, start_prob: float,
                  path_frac: float, yaw_noise: float, clearance: float = 0.02) -> bool:
    """Reset ``sim`` for a training episode of a BARN-like world -> True if at ``start``.

    With probability ``1 - start_prob`` (and a path of 3 points or more) at a random point of the leading
    ``path_frac`` of the reference ``path``, heading along it plus uniform +-``yaw_noise``, the first of 20
    tries that is free with ``clearance`` m to spare; else (or if none is) at ``start``.
    """
    if rng.random() >= start_prob and len(path) >= 3:
        k_max = max(1, int(path_frac * (len(path) - 1)))
        for _ in range(20):
            k = int(rng.integers(0, k_max))
            d = path[k + 1] - path[k]
            yaw = math.atan2(d[1], d[0]) + rng.uniform(-yaw_noise, yaw_noise)
            try:
                sim.reset((float(path[k][0]), float(path[k][1]), yaw))
            except SimError:
                continue
            if sim.clearance() >= clearance:
                return False
    sim.reset(start)
    return True


class TrainRobotBase:
    """The episode state every training robot keeps, over the episode's step; the vector env's robot
    (barn_eval.training.vec_env.TrainRobot) adds its generator, simulators and the trainer's hooks.

    After :meth:`begin_episode` and each :meth:`advance`: ``scan``, ``seen_pose``, ``seen_vel`` (what the
    policy may see, :meth:`TrainSim.observe`), ``dist`` (true distance to the goal, m), ``steps`` (control
    steps of the episode), ``sim`` and ``goal``.
    """

    def begin_episode(self, ts: TrainSim, rng: np.random.Generator, goal, success_radius: float) -> None:
        """Begin an episode on ``ts`` (already reset at its start pose) towards ``goal``."""
        self._ts, self.sim = ts, ts.sim
        self.goal = np.array(goal, dtype=np.float64)
        ts.begin(rng, self.goal, success_radius)
        self.steps = 0
        self.scan, self.seen_pose, self.seen_vel = ts.observe()
        self.dist = ts.goal_dist()

    def advance(self, v: float, w: float, nominal: int) -> tuple[Status | None, float]:
        """Hold (v, w) for one control period (the episode's step), then observe -> (COLLISION, SUCCESS or
        None; progress towards the goal in m)."""
        status = self._ts.hold(v, w, nominal)
        self.scan, self.seen_pose, self.seen_vel = self._ts.observe()
        d_prev, self.dist = self.dist, self._ts.goal_dist()
        self.steps += 1
        return status, d_prev - self.dist
