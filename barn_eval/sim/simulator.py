"""The Simulator: one robot in one world, stepped at protocol.PHYSICS_DT.

Knows nothing of planners, rewards or Gymnasium (see barn_eval/episode.py and
barn_eval/env.py for those).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from barn_eval.api import TrackedObstacle
from barn_eval.protocol import PHYSICS_DT
from barn_eval.sim.collision import RobotCollider, clearance_kernel, moving_object, set_object_pose
from barn_eval.sim.lidar import Lidar
from barn_eval.sim.moving import MovingObstacle, MovingPath
from barn_eval.sim.robot import UnicycleBase
from barn_eval.specs import LidarSpec, RobotSpec, lidar_preset
from barn_eval.world import World


class SimError(RuntimeError):
    """The simulation cannot proceed (e.g. the start pose is inside an obstacle)."""


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


class _MovingState:
    __slots__ = ("ob", "path", "obj", "trigger_t", "x", "y", "yaw", "vx", "vy")

    def __init__(self, ob: MovingObstacle):
        self.ob = ob
        self.path = MovingPath(ob)
        self.obj = moving_object(ob.shape, ob.size)
        self.reset()

    def reset(self):
        self.trigger_t = None if self.ob.trigger_region is not None else 0.0
        self.update(0.0)

    def update(self, t: float):
        if self.trigger_t is None:
            tau = -1.0
        else:
            tau = t - self.trigger_t - self.ob.start_time
        self.x, self.y, self.yaw, self.vx, self.vy = self.path.state(tau)
        set_object_pose(self.obj, self.x, self.y, self.yaw)


class Simulator:
    """Jackal-like unicycle in a World with a planar LiDAR and fcl contact.

    Args:
        world: the World (static cylinders and boxes, start, goal).
        robot: limits and footprint (RobotSpec).
        lidar: a LidarSpec, or the name of a preset ("paper", "ust10").
        moving: scripted moving obstacles.
        seed: seed of the LiDAR noise stream (restored by every reset).
    """

    def __init__(self, world: World, robot: RobotSpec | None = None,
                 lidar: LidarSpec | str | None = None, moving: Sequence[MovingObstacle] = (),
                 seed: int = 0):
        if not isinstance(world, World):
            raise TypeError(f"world must be a barn_eval.world.World, got {type(world).__name__}")
        robot = RobotSpec() if robot is None else robot
        if not isinstance(robot, RobotSpec):
            raise TypeError(f"robot must be a RobotSpec, got {type(robot).__name__}")
        if lidar is None:
            lidar = lidar_preset("paper")
        elif isinstance(lidar, str):
            lidar = lidar_preset(lidar)
        for m in moving:
            if not isinstance(m, MovingObstacle):
                raise TypeError(f"moving obstacles must be MovingObstacle, got {type(m).__name__}")
        self.world = world
        self.robot = robot
        self.lidar_spec = lidar
        self.dt = PHYSICS_DT
        self.seed = _check_seed(seed)
        self._base = UnicycleBase(robot, self.dt)
        self._lidar = Lidar(lidar)
        self._col = RobotCollider(world, robot.footprint)
        self._hl = 0.5 * robot.footprint.length
        self._hw = 0.5 * robot.footprint.width
        self._moving = [_MovingState(m) for m in moving]
        self._cyl = np.ascontiguousarray(world.cylinders, dtype=np.float64)
        self._box = np.ascontiguousarray(world.boxes, dtype=np.float64)
        self._ready = False
        try:
            self.reset()
        except SimError:
            pass  # reported again by the caller's reset() or first step()

    # ------------------------------------------------------------------ state
    def reset(self, pose=None, seed: int | None = None) -> None:
        """Place the robot (default world.start), zero velocity, time 0, obstacles to their start.

        Raises SimError if the robot would start in contact with an obstacle.
        """
        if pose is None:
            pose = self.world.start
        p = np.asarray(pose, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"pose must be finite (x, y, yaw), got {pose!r}")
        if seed is not None:
            self.seed = _check_seed(seed)
        self._rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0x11DA4]))
        self._ready = False
        self._base.reset(p[0], p[1], p[2])
        self._k = 0
        for m in self._moving:
            m.reset()
        self.collided = False
        self._col.set_pose(p[0], p[1], p[2])
        if self._in_contact():
            raise SimError(
                f"world {self.world.name!r}: the robot's start pose ({p[0]:.3f}, {p[1]:.3f}, "
                f"{p[2]:.3f}) is inside an obstacle; move the start or the obstacle"
            )
        self._ready = True

    @property
    def pose(self) -> np.ndarray:
        b = self._base
        return np.array([b.x, b.y, b.yaw])

    @property
    def velocity(self) -> np.ndarray:
        return np.array([self._base.v, self._base.w])

    @property
    def time(self) -> float:
        return self._k * self.dt

    @property
    def steps(self) -> int:
        return self._k

    @property
    def lidar(self) -> Lidar:
        return self._lidar

    # --------------------------------------------------------------- stepping
    def command(self, v, w) -> None:
        """Set the (v, w) command (m/s, rad/s); it expires after robot.cmd_timeout s."""
        self._base.command(v, w)

    def _in_contact(self) -> bool:
        if self._col.hits_static():
            return True
        if self._moving:
            b = self._base
            col = self._col
            for m in self._moving:
                if math.hypot(m.x - b.x, m.y - b.y) <= col.bound + m.ob.bounding_radius + 1e-9:
                    if col.hits_object(m.obj):
                        return True
        return False

    def step(self) -> bool:
        """One physics step; True if the robot is in contact afterwards (``collided`` then stays True)."""
        if not self._ready:
            self.reset()  # raises the SimError explaining why
        b = self._base
        b.step()
        self._k += 1
        if self._moving:
            t = self._k * self.dt
            for m in self._moving:
                if m.trigger_t is None:
                    r = m.ob.trigger_region
                    if r[0] <= b.x <= r[2] and r[1] <= b.y <= r[3]:
                        m.trigger_t = t
                m.update(t)
        self._col.set_pose(b.x, b.y, b.yaw)
        hit = self._in_contact()
        if hit:
            self.collided = True
        return hit

    def advance(self, duration: float) -> bool:
        """Step for ``duration`` s (rounded to whole steps) or until a collision; returns collided."""
        if not (math.isfinite(duration) and duration >= 0):
            raise ValueError(f"duration must be a finite number of seconds >= 0, got {duration!r}")
        for _ in range(int(round(duration / self.dt))):
            if self.step():
                return True
        return self.collided

    # ---------------------------------------------------------------- sensing
    def _obstacle_arrays(self):
        cyl, box = self._cyl, self._box
        if self._moving:
            mc = [(m.x, m.y, m.ob.radius) for m in self._moving if m.ob.shape == "circle"]
            mb = [(m.x, m.y, m.ob.length, m.ob.width, m.yaw) for m in self._moving
                  if m.ob.shape == "rectangle"]
            if mc:
                cyl = np.vstack([cyl, np.array(mc)])
            if mb:
                box = np.vstack([box, np.array(mb)])
        return cyl, box

    def scan(self) -> np.ndarray:
        """(n_beams,) ranges of the current state; misses read range_max."""
        if not self._ready:
            self.reset()
        b = self._base
        cyl, box = self._obstacle_arrays()
        return self._lidar.scan(b.x, b.y, b.yaw, cyl, box, self._rng)

    def clearance(self) -> float:
        """Min distance from the footprint to any obstacle (static and moving); 0 when touching."""
        b = self._base
        cyl, box = self._obstacle_arrays()
        return float(clearance_kernel(b.x, b.y, b.yaw, self._hl, self._hw, cyl, box))

    def tracks(self, max_range: float) -> tuple[TrackedObstacle, ...]:
        """Ground truth of moving obstacles whose nearest point is within max_range of the robot centre."""
        b = self._base
        out = []
        for m in self._moving:
            if math.hypot(m.x - b.x, m.y - b.y) - m.ob.bounding_radius <= max_range:
                out.append(TrackedObstacle(position=np.array([m.x, m.y]),
                                           velocity=np.array([m.vx, m.vy]),
                                           radius=m.ob.bounding_radius))
        return tuple(out)

    def moving_states(self) -> np.ndarray:
        """(k, 5) x, y, yaw, vx, vy of every moving obstacle (for records and plots)."""
        return np.array([[m.x, m.y, m.yaw, m.vx, m.vy] for m in self._moving]).reshape(-1, 5)
