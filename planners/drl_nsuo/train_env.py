"""The DRL-NSUO training environment: several robots stepped together on barn_eval.sim.Simulator.

Two kinds of training world, mixed per episode (``EnvConfig.barn_fraction``):

- ``paper``: the paper's Env1 stand-in, a 10 x 10 m room (box walls) with random
  cylinders and boxes; a pool of ``n_maps`` such rooms is drawn once from the
  seed; each episode picks a room and a random collision-free start (random yaw)
  and goal at least ``min_goal_dist`` apart; at most ``max_steps`` (200) control
  steps at 5 Hz; success within ``goal_radius`` of the goal.
- ``barn``: BARN-like worlds of ``worlds/train`` (generated with a different seed
  from the test set; the test sets ``worlds/barn_real`` and ``worlds/barn300``
  are refused, by name and by content hash: ``barn_eval.worlds.heldout``). The start is the BARN start
  in the containment box with probability ``barn_start_prob``, else a random point
  of the first ``barn_path_frac`` of the world's reference path, heading along
  the path plus noise; the goal is the BARN goal; success within the protocol's
  SUCCESS_RADIUS; at most TIMEOUT_S of control steps.

Every episode also draws the maximal speed vmax from ``speeds`` (the one policy
is conditioned on it). Collisions end the episode (terminated), so does the
goal; the step limit truncates. A step is the episode's step (barn_eval.episode.step via
barn_eval.training.sim.TrainSim.hold): the action held for ``Simulator.control_period`` physics
steps (``physics_per_control`` under ``ideal``, the shipped weights: training unchanged; jittered, as
in the episodes, under a profile with period_jitter_s > 0, which the shipped ``gazebo`` preset leaves
at 0), contact then the goal checked after every physics step.

:func:`make_env` builds them as the one vector env (barn_eval.training.vec_env.VecTrainEnv:
``n_envs`` robots with independent seeded generators, auto-reset, so the trainer calls the
policy once per step on a batch of observations): this module's reset distribution
(:func:`nsuo_episodes`), obs.NSUOObserver / NSUOCommand and rewards.CurriculumReward.

``profile`` (default ``ideal``) trains under a simulator profile, e.g. the
calibrated ``gazebo`` Jackal: see barn_eval/training/sim.py for what the policy
is then shown (the odom estimate, the measured velocity, the latest scan).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.sim import SimError, Simulator
from barn_eval.sim.specs import RobotSpec, lidar_preset
from barn_eval.training.sim import check_training_lidar
from barn_eval.training.vec_env import EpisodeStart, VecTrainEnv
from barn_eval.training.worlds import FORBIDDEN_SETS, barn_episodes, load_train_worlds
from barn_eval.worlds.world import World

from .obs import NSUOCommand, NSUOObserver, ObsSpec
from .rewards import CurriculumReward, RewardConfig


@dataclass(frozen=True)
class EnvConfig:
    """The training worlds and episodes."""

    control_rate: float = 5.0  # Hz, the paper's controller frequency
    speeds: tuple[float, ...] = (0.5, 1.0)  # m/s, vmax is drawn from these per episode
    wmax: float = math.pi / 2  # rad/s, angular velocity limit (the paper's training value)
    barn_fraction: float = 0.5  # share of episodes in BARN-like worlds (0: only the 10 x 10 room)
    barn_set: str = "train"  # world set of BARN-like training worlds (name under worlds/ or path)
    barn_start_prob: float = 0.5  # chance a BARN episode starts at the BARN start (else on the path)
    barn_path_frac: float = 0.7  # random BARN starts lie on this leading fraction of the path
    barn_yaw_noise: float = 0.5  # rad, uniform +- noise on the heading of a random BARN start
    barn_max_steps: int = 0  # control steps of a BARN episode; 0 = TIMEOUT_S * control_rate
    map_size: float = 10.0  # m, side of the square room (the paper's Env1)
    n_maps: int = 64  # rooms in the pool, drawn once from the seed
    n_cylinders: tuple[int, ...] = (6, 14)  # inclusive range of cylinders per room
    cylinder_radius: tuple[float, ...] = (0.1, 0.35)  # m, range of cylinder radii
    n_boxes: tuple[int, ...] = (4, 10)  # inclusive range of boxes per room
    box_length: tuple[float, ...] = (0.3, 2.0)  # m
    box_width: tuple[float, ...] = (0.1, 0.6)  # m
    wall_thickness: float = 0.1  # m, the room's walls
    max_steps: int = 200  # control steps of a room episode (the paper's T_max)
    goal_radius: float = 0.5  # m, success radius in the room
    min_goal_dist: float = 2.0  # m, start-goal distance at least this in the room
    spawn_clearance: float = 0.25  # m, free space around a room start or goal
    lidar: str = "paper"  # LiDAR preset (1080 beams, 270 deg, 30 m); a profile's own under a profile
    profile: str = "ideal"  # simulator profile of the training robots (barn_eval.sim.specs.PROFILES)

    def __post_init__(self):
        if not self.speeds or any(not (s > 0) for s in self.speeds):
            raise ValueError(f"EnvConfig.speeds must be positive m/s values, got {self.speeds!r}")
        if not 0.0 <= self.barn_fraction <= 1.0:
            raise ValueError(f"EnvConfig.barn_fraction must be in [0, 1], got {self.barn_fraction}")
        if Path(self.barn_set).name in FORBIDDEN_SETS and self.barn_fraction > 0:
            raise ValueError(
                f"EnvConfig.barn_set {self.barn_set!r} is a test set; train on worlds/train"
            )
        for name in ("n_cylinders", "cylinder_radius", "n_boxes", "box_length", "box_width"):
            v = getattr(self, name)
            if len(v) != 2 or v[0] > v[1] or v[0] < 0:
                raise ValueError(f"EnvConfig.{name} must be a (low, high) range, got {v!r}")
        check_training_lidar(self.profile, self.lidar)
        step = 1.0 / (self.control_rate * P.PHYSICS_DT)
        if abs(step - round(step)) > 1e-6:
            raise ValueError(
                f"EnvConfig.control_rate {self.control_rate} Hz is not a whole number of "
                f"{P.PHYSICS_DT} s physics steps"
            )

    @property
    def physics_per_control(self) -> int:
        """Nominal physics steps of a control period (Simulator.control_period jitters it under a profile
        with period_jitter_s > 0)."""
        return int(round(1.0 / (self.control_rate * P.PHYSICS_DT)))

    @property
    def barn_steps(self) -> int:
        return self.barn_max_steps or int(round(P.TIMEOUT_S * self.control_rate))

    def to_dict(self) -> dict:
        return asdict(self)


# ---------------------------------------------------------------------------
# The 10 x 10 m room
# ---------------------------------------------------------------------------
def room_world(cfg: EnvConfig, seed: int, index: int) -> World:
    """One random room of the pool (deterministic in (seed, index))."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, index, 0x900D]))
    s, t = cfg.map_size, cfg.wall_thickness
    boxes = [
        (s / 2, -t / 2, s + 2 * t, t, 0.0), (s / 2, s + t / 2, s + 2 * t, t, 0.0),
        (-t / 2, s / 2, t, s, 0.0), (s + t / 2, s / 2, t, s, 0.0),
    ]
    nb = int(rng.integers(cfg.n_boxes[0], cfg.n_boxes[1] + 1))
    for _ in range(nb):
        boxes.append((rng.uniform(0.5, s - 0.5), rng.uniform(0.5, s - 0.5),
                      rng.uniform(*cfg.box_length), rng.uniform(*cfg.box_width),
                      rng.uniform(-math.pi, math.pi)))
    nc = int(rng.integers(cfg.n_cylinders[0], cfg.n_cylinders[1] + 1))
    cyl = [(rng.uniform(0.3, s - 0.3), rng.uniform(0.3, s - 0.3), rng.uniform(*cfg.cylinder_radius))
           for _ in range(nc)]
    return World(name=f"room/{seed}/{index}", cylinders=np.array(cyl).reshape(-1, 3),
                 boxes=np.array(boxes), start=(1.0, 1.0, 0.0), goal=(s - 1.0, s - 1.0),
                 params={"kind": "room", "seed": seed, "index": index})


def load_barn_worlds(set_name: str) -> list[World]:
    """The BARN-like training worlds (refusing the test sets: barn_eval.training.worlds)."""
    return load_train_worlds(set_name)


# ---------------------------------------------------------------------------
# The reset distribution and the vector env
# ---------------------------------------------------------------------------
def _free(sim: Simulator, x: float, y: float, yaw: float, clearance: float) -> bool:
    try:
        sim.reset((x, y, yaw))
    except SimError:
        return False
    return sim.clearance() >= clearance


def nsuo_episodes(cfg: EnvConfig, rooms: list[World], barn: list[World]):
    """The DRL-NSUO reset distribution: a BARN episode with probability ``barn_fraction`` (drawn only when
    there are BARN worlds; barn_eval.training.worlds.barn_episodes on the reference ``path``), else a room of
    the pool with a random free goal, then a random free start (random yaw) ``min_goal_dist`` away."""
    barn_draw = barn_episodes(barn, start_prob=cfg.barn_start_prob, path_frac=cfg.barn_path_frac,
                              yaw_noise=cfg.barn_yaw_noise, max_steps=cfg.barn_steps, path="path") if barn else None

    def room(rb) -> EpisodeStart:
        rng = rb.rng
        world = rooms[int(rng.integers(len(rooms)))]
        sim = rb.sims[world].sim
        lo, hi = 0.5, cfg.map_size - 0.5
        for _ in range(1000):
            gx, gy = rng.uniform(lo, hi, 2)
            if _free(sim, gx, gy, 0.0, cfg.spawn_clearance):
                break
        for _ in range(1000):
            sx, sy = rng.uniform(lo, hi, 2)
            yaw = rng.uniform(-math.pi, math.pi)
            if math.hypot(sx - gx, sy - gy) >= cfg.min_goal_dist and _free(sim, sx, sy, yaw, cfg.spawn_clearance):
                return EpisodeStart(world, np.array([gx, gy]), cfg.goal_radius, cfg.max_steps, False, "room")
        raise SimError(f"{world.name}: found no free start and goal; lower the obstacle counts")

    def draw(rb) -> EpisodeStart:
        return barn_draw(rb) if barn_draw is not None and rb.rng.random() < cfg.barn_fraction else room(rb)

    return draw


def make_env(cfg: EnvConfig, obs_spec: ObsSpec, reward: RewardConfig, n_envs: int, seed: int,
             barn_worlds: list[World] | None = None, robot: RobotSpec | None = None) -> VecTrainEnv:
    """``n_envs`` DRL-NSUO training robots: the one vector env with the rooms (drawn once from ``seed``) and
    the BARN-like worlds mixed per ``cfg``, the DRL-NSUO observation and the curriculum's reward."""
    lidar = lidar_preset(cfg.lidar)
    if lidar.n_beams != obs_spec.n_beams:
        raise ValueError(f"LiDAR preset {cfg.lidar!r} has {lidar.n_beams} beams, ObsSpec wants "
                         f"{obs_spec.n_beams}; set obs.n_beams={lidar.n_beams}")
    rooms = [room_world(cfg, seed, i) for i in range(cfg.n_maps)] if cfg.barn_fraction < 1 else []
    if barn_worlds is None:
        barn_worlds = load_barn_worlds(cfg.barn_set) if cfg.barn_fraction > 0 else []
    return VecTrainEnv(n_envs, seed=seed, stream=0xE5, draw=nsuo_episodes(cfg, rooms, barn_worlds),
                       command=NSUOCommand(cfg.wmax), observer=lambda: NSUOObserver(obs_spec, cfg.wmax),
                       reward=lambda: CurriculumReward(reward), speeds=cfg.speeds,
                       control_rate=cfg.control_rate, lidar=lidar, robot=robot, profile=cfg.profile)


def set_c(env: VecTrainEnv, c: float, first_c: float) -> None:
    """The curriculum's c (and its first value) in every robot's reward."""
    for rb in env.robots:
        rb.reward.c, rb.reward.first_c = c, first_c
