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

:class:`VecTrainEnv` owns ``n_envs`` such robots with independent seeded
generators and auto-resets them, so the trainer calls the policy once per step
on a batch of observations.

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
from barn_eval.agents.api import to_robot_frame
from barn_eval.protocol import Status
from barn_eval.sim import SimError, Simulator
from barn_eval.sim.specs import LidarSpec, RobotSpec, SimProfile, lidar_preset
from barn_eval.training.sim import (
    TrainRobotBase,
    TrainSims,
    check_training_lidar,
    reset_on_path,
    training_profile,
)
from barn_eval.worlds.heldout import refuse_test_worlds
from barn_eval.worlds.world import World, WorldError, resolve_world_set

from .obs import ObsSpec, action_to_command, build_observation
from .rewards import RewardConfig, step_reward

FORBIDDEN_SETS = ("barn300", "barn_real", "barn_real_sample")  # test sets: never trained on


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
    """The BARN-like training worlds (refusing the test set)."""
    ws = resolve_world_set(set_name)
    if ws.name in FORBIDDEN_SETS or ws.root.name in FORBIDDEN_SETS:
        raise WorldError(f"{ws.root}: {ws.name!r} is a test set; never train on it")
    worlds = [ws.load(i) for i in ws.ids]
    refuse_test_worlds(ws, worlds)  # by content hash: a renamed copy or subset of a test set too
    return worlds


# ---------------------------------------------------------------------------
# One robot
# ---------------------------------------------------------------------------
@dataclass
class EpisodeStats:
    kind: str
    world: str
    vmax: float
    ret: float = 0.0
    length: int = 0
    status: str = ""
    v_c_sum: float = 0.0
    v_c_n: int = 0
    v_sum: float = 0.0
    from_start: bool = False  # a BARN episode from the BARN start in the containment box


class TrainRobot(TrainRobotBase):
    """One robot: a simulator per world it visits, its episode state and its reward."""

    def __init__(self, cfg: EnvConfig, obs_spec: ObsSpec, reward: RewardConfig,
                 rooms: list[World], barn: list[World], rng: np.random.Generator,
                 robot: RobotSpec, lidar: LidarSpec, profile: SimProfile):
        self.cfg, self.spec, self.reward = cfg, obs_spec, reward
        self.rooms, self.barn, self.rng = rooms, barn, rng
        self.robot, self.lidar, self.profile = robot, lidar, profile
        self._sims = TrainSims(robot, lidar, profile)
        self.c = 1.5
        self.first_c = 1.5

    def _sim(self, world: World) -> Simulator:
        return self._sims[world].sim

    def _free(self, sim: Simulator, x: float, y: float, yaw: float, clearance: float) -> bool:
        try:
            sim.reset((x, y, yaw))
        except SimError:
            return False
        return sim.clearance() >= clearance

    def _reset_room(self):
        cfg, rng = self.cfg, self.rng
        world = self.rooms[int(rng.integers(len(self.rooms)))]
        sim = self._sim(world)
        lo, hi = 0.5, cfg.map_size - 0.5
        for _ in range(1000):
            gx, gy = rng.uniform(lo, hi, 2)
            if self._free(sim, gx, gy, 0.0, cfg.spawn_clearance):
                break
        for _ in range(1000):
            sx, sy = rng.uniform(lo, hi, 2)
            yaw = rng.uniform(-math.pi, math.pi)
            if math.hypot(sx - gx, sy - gy) >= cfg.min_goal_dist and self._free(
                    sim, sx, sy, yaw, cfg.spawn_clearance):
                return world, sim, np.array([gx, gy]), cfg.goal_radius, cfg.max_steps, False
        raise SimError(f"{world.name}: found no free start and goal; lower the obstacle counts")

    def _reset_barn(self):
        cfg, rng = self.cfg, self.rng
        world = self.barn[int(rng.integers(len(self.barn)))]
        sim = self._sim(world)
        goal = np.array(world.goal, dtype=float)
        from_start = reset_on_path(sim, world.path, world.start, rng, start_prob=cfg.barn_start_prob,
                                   path_frac=cfg.barn_path_frac, yaw_noise=cfg.barn_yaw_noise)
        return world, sim, goal, P.SUCCESS_RADIUS, cfg.barn_steps, from_start

    def reset(self) -> np.ndarray:
        barn = self.barn and self.rng.random() < self.cfg.barn_fraction
        world, _sim, goal, radius, max_steps, from_start = (
            self._reset_barn() if barn else self._reset_room())
        self.world = world
        self.radius, self.max_steps = radius, max_steps
        self.vmax = float(self.cfg.speeds[int(self.rng.integers(len(self.cfg.speeds)))])
        self.begin_episode(self._sims[world], self.rng, goal, radius)
        self.stats = EpisodeStats("barn" if barn else "room", world.name, self.vmax,
                                  from_start=from_start)
        return self.observation()

    def observation(self) -> np.ndarray:
        """What the policy sees: the scan, the goal in the believed frame and the measured velocity."""
        return build_observation(self.spec, self.scan, to_robot_frame(self.goal, self.seen_pose),
                                 self.seen_vel, self.vmax, self.cfg.wmax)

    def step(self, action: np.ndarray):
        """Apply one action for one control period -> (obs, reward, terminated, truncated)."""
        v, w = action_to_command(action, self.vmax, self.cfg.wmax)
        prev_scan, d_prev = self.scan, self.dist
        status, _ = self.advance(v, w, self.cfg.physics_per_control)  # the episode's step, then observe
        crashed, reached = status == Status.COLLISION, status == Status.SUCCESS
        v_meas = float(self.sim.velocity[0])
        rw = step_reward(self.reward, d_prev=d_prev, d_next=self.dist, reached=reached,
                         crashed=crashed, prev_ranges=prev_scan, ranges=self.scan,
                         range_max=self.lidar.range_max, v=v_meas, c=self.c, first_c=self.first_c)
        st = self.stats
        st.ret += rw.total
        st.length += 1
        st.v_sum += v_meas
        if math.isfinite(rw.v_c):
            st.v_c_sum += rw.v_c
            st.v_c_n += 1
        terminated = crashed or reached
        truncated = not terminated and self.steps >= self.max_steps
        if terminated or truncated:
            st.status = "collision" if crashed else ("success" if reached else "timeout")
        return self.observation(), rw.total, terminated, truncated


class VecTrainEnv:
    """``n_envs`` TrainRobots with seeded generators, stepped together, auto-resetting."""

    def __init__(self, cfg: EnvConfig, obs_spec: ObsSpec, reward: RewardConfig, n_envs: int,
                 seed: int, barn_worlds: list[World] | None = None,
                 robot: RobotSpec | None = None):
        self.cfg = cfg
        lidar = lidar_preset(cfg.lidar)
        if lidar.n_beams != obs_spec.n_beams:
            raise ValueError(f"LiDAR preset {cfg.lidar!r} has {lidar.n_beams} beams, ObsSpec wants "
                             f"{obs_spec.n_beams}")
        robot = robot or RobotSpec()
        profile = training_profile(cfg.profile)
        rooms = [room_world(cfg, seed, i) for i in range(cfg.n_maps)] if cfg.barn_fraction < 1 else []
        if barn_worlds is None:
            barn_worlds = load_barn_worlds(cfg.barn_set) if cfg.barn_fraction > 0 else []
        self.robots = [
            TrainRobot(cfg, obs_spec, reward, rooms, barn_worlds,
                       np.random.default_rng(np.random.SeedSequence([seed, i, 0xE5])), robot, lidar,
                       profile)
            for i in range(n_envs)
        ]
        self.n = n_envs

    def set_c(self, c: float, first_c: float) -> None:
        for r in self.robots:
            r.c, r.first_c = c, first_c

    def reset(self) -> np.ndarray:
        return np.stack([r.reset() for r in self.robots])

    def step(self, actions: np.ndarray):
        """-> (next_obs for storage, rewards, terminated, obs to act on next, finished episode stats)."""
        n = self.n
        next_obs = np.empty((n, self.robots[0].spec.dim), dtype=np.float32)
        obs = np.empty_like(next_obs)
        rew = np.empty(n, dtype=np.float32)
        term = np.zeros(n, dtype=bool)
        finished: list[EpisodeStats] = []
        for i, r in enumerate(self.robots):
            o, rw, te, tr = r.step(actions[i])
            next_obs[i], rew[i], term[i] = o, rw, te
            if te or tr:
                finished.append(r.stats)
                obs[i] = r.reset()
            else:
                obs[i] = o
        return next_obs, rew, term, obs, finished
