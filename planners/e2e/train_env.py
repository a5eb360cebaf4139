"""Training robots for the E2E and DRL-VO trainers: BARN-like worlds of ``worlds/train``.

Each :class:`NavRobot` drives one simulated robot (barn_eval.sim.Simulator) in a
world drawn from the training set (generated with another seed than the test
set; the test sets ``worlds/barn_real`` and ``worlds/barn300`` are refused,
by name and by content hash: ``barn_eval.worlds.heldout``). An episode starts at the BARN start with
probability ``start_prob``, else at a random point of the leading
``path_frac`` of the world's collision-free reference path (``path_centers``),
heading along the path plus uniform noise, so that the agent also sees the
later, harder parts of a world early in training. The goal is the world's goal;
success is the protocol's SUCCESS_RADIUS. A step is the episode's step
(barn_eval.episode.step via barn_eval.training.sim.TrainSim.hold): the command held for
``Simulator.control_period(period)`` physics steps (``period`` under ``ideal``, the shipped
weights: training unchanged; jittered, as in the episodes, under a profile with period_jitter_s > 0,
which the shipped ``gazebo`` preset leaves at 0), contact then the goal checked after every physics step. Each trainer builds its own observation
and reward on top of the (crashed, reached, progress) the robot reports, from
what the robot believes (``scan``, ``seen_pose``, ``seen_vel``, ``goal_robot()``:
exact under the default ``ideal`` profile, the odom estimate under ``gazebo``;
barn_eval/training/sim.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.agents.api import to_robot_frame
from barn_eval.protocol import Status
from barn_eval.sim.specs import LidarSpec, RobotSpec
from barn_eval.training.sim import (
    TrainRobotBase,
    TrainSims,
    check_training_lidar,
    reset_on_path,
    training_profile,
)
from barn_eval.worlds.heldout import refuse_test_worlds
from barn_eval.worlds.world import World, WorldError, resolve_world_set

FORBIDDEN_SETS = ("barn300", "barn_real", "barn_real_sample")  # test sets: never trained on


@dataclass(frozen=True)
class WorldsConfig:
    """Where training episodes happen."""

    world_set: str = "train"  # world set name under worlds/ or a folder (never the test set barn300)
    world_ids: tuple[int, ...] = ()  # subset of the set; () = all
    start_prob: float = 0.5  # chance an episode starts at the BARN start (else on the reference path)
    path_frac: float = 0.7  # random starts lie on this leading fraction of the reference path
    yaw_noise: float = 0.5  # rad, uniform +- noise on the heading of a random start
    speeds: tuple[float, ...] = (0.5, 1.0)  # m/s, the run's maximal speed is drawn from these per episode
    profile: str = "ideal"  # simulator profile of the training robots (barn_eval.sim.specs.PROFILES)

    def __post_init__(self):
        if Path(self.world_set).name in FORBIDDEN_SETS:
            raise ValueError(f"WorldsConfig.world_set {self.world_set!r} is the test set; train on 'train'")
        if not 0.0 <= self.start_prob <= 1.0:
            raise ValueError(f"WorldsConfig.start_prob must be in [0, 1], got {self.start_prob}")
        if not 0.0 < self.path_frac <= 1.0:
            raise ValueError(f"WorldsConfig.path_frac must be in (0, 1], got {self.path_frac}")
        if not self.speeds or any(not (s > 0) for s in self.speeds):
            raise ValueError(f"WorldsConfig.speeds must be positive m/s values, got {self.speeds!r}")
        training_profile(self.profile)  # KeyError listing the profiles


def load_train_worlds(cfg: WorldsConfig) -> list[World]:
    """The training worlds (refusing the test set)."""
    ws = resolve_world_set(cfg.world_set)
    if ws.name in FORBIDDEN_SETS or ws.root.name in FORBIDDEN_SETS:
        raise WorldError(f"{ws.root}: {ws.name!r} is the test set; never train on it")
    ids = cfg.world_ids or tuple(ws.ids)
    worlds = [ws.load(i) for i in ids]
    refuse_test_worlds(ws, worlds)  # by content hash: a renamed copy or subset of a test set too
    return worlds


class NavRobot(TrainRobotBase):
    """One training robot: a simulator per world it visits and its episode state."""

    def __init__(self, cfg: WorldsConfig, worlds: list[World], rng: np.random.Generator,
                 robot: RobotSpec, lidar: LidarSpec, control_rate: float, max_steps: int):
        if not worlds:
            raise ValueError("NavRobot needs at least one world")
        self.cfg, self.worlds, self.rng = cfg, worlds, rng
        self.robot, self.lidar = robot, lidar
        self.profile = training_profile(cfg.profile)
        check_training_lidar(cfg.profile, lidar)
        period = 1.0 / (control_rate * P.PHYSICS_DT)
        if abs(period - round(period)) > 1e-6:
            raise ValueError(f"control_rate {control_rate} Hz is not a whole number of {P.PHYSICS_DT} s steps")
        self.period = int(round(period))
        self.max_steps = int(max_steps)
        self._sims = TrainSims(robot, lidar, self.profile)
        self.world: World | None = None

    def reset(self) -> None:
        cfg, rng = self.cfg, self.rng
        world = self.worlds[int(rng.integers(len(self.worlds)))]
        ts = self._sims[world]
        self.from_start = reset_on_path(ts.sim, world.path_centers(), world.start, rng, start_prob=cfg.start_prob,
                                        path_frac=cfg.path_frac, yaw_noise=cfg.yaw_noise)
        self.world = world
        self.vmax = float(cfg.speeds[int(rng.integers(len(cfg.speeds)))])
        self.begin_episode(ts, rng, world.goal, P.SUCCESS_RADIUS)

    def goal_dist(self) -> float:
        """m from the true robot centre to the goal."""
        return self._ts.goal_dist()

    def goal_robot(self) -> np.ndarray:
        """The goal in the frame of the believed pose."""
        return to_robot_frame(self.goal, self.seen_pose)

    def step(self, v: float, w: float) -> tuple[bool, bool, float]:
        """Hold (v, w) for one control period -> (crashed, reached, progress m)."""
        status, progress = self.advance(float(np.clip(v, -self.vmax, self.vmax)), float(w), self.period)
        return status == Status.COLLISION, status == Status.SUCCESS, progress

    @property
    def truncated(self) -> bool:
        return self.steps >= self.max_steps
