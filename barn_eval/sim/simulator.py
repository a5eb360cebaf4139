"""The Simulator: one robot in one world, stepped at protocol.PHYSICS_DT.

Knows nothing of planners, rewards or Gymnasium (see barn_eval/episode/loop.py and
barn_eval/envs/barn_nav.py for those).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from barn_eval.protocol import PHYSICS_DT
from barn_eval.sim.collision import (
    RobotCollider,
    body_clearance_kernel,
    clearance_kernel,
)
from barn_eval.sim.keyframes import KeyframedObstacle
from barn_eval.sim.lidar import Lidar, NoiseBlocks
from barn_eval.sim.movers import MoverSet
from barn_eval.sim.moving import MovingObstacle, TrackedObstacle
from barn_eval.sim.odometry import OdomEstimate
from barn_eval.sim.robot import SkidSteerBase, UnicycleBase, check_command
from barn_eval.sim.specs import LidarSpec, RobotSpec, SimProfile, profile_preset, resolve_lidar
from barn_eval.worlds.world import World

# m: a body whose exact planar clearance (clearance_kernel) exceeds this touches nothing, so step() asks
# fcl only nearer. fcl's answers are exact to ~1e-9 m on these shapes (boxes and cylinders of one height):
# the margin only keeps fcl the judge of every near case (tests/test_sim_collision.py checks the two agree)
CONTACT_MARGIN = 1e-3


class SimError(RuntimeError):
    """The simulation cannot proceed (e.g. the start pose is inside an obstacle)."""


def _check_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


class Simulator:
    """Jackal-like unicycle in a World with a planar LiDAR and fcl contact.

    Args:
        world: the World (static cylinders and boxes, start, goal).
        robot: limits and footprint (RobotSpec).
        lidar: a LidarSpec, or the name of a preset ("paper", "ust10"); None: the profile's own LiDAR
            if it imposes one (gazebo: the UST-10), else the paper's. A LiDAR other than the one the
            profile imposes is a ValueError (:func:`barn_eval.sim.specs.resolve_lidar`).
        moving: moving obstacles: scripted (MovingObstacle) or keyframed (KeyframedObstacle, Gazebo's
            PoseAnimation), stepped together (barn_eval.sim.movers.MoverSet: their states as arrays);
            fcl tests one only when the exact clearance is within CONTACT_MARGIN and its bounding circle
            can reach the robot's (its fcl object is moved, in place, only then).
        seed: seed of every random stream (LiDAR noise, odometry, timing), restored by every reset.
        profile: a SimProfile or the name of one ("ideal", the default: an exact unicycle whose
            planner sees the true pose; "gazebo": the challenge's Gazebo Jackal). The simulator
            applies the profile's body, drive, odometry, timing and LiDAR.

    With a profile, planners must be fed :meth:`observe` (what the robot believes) while contact
    and the verdict use :attr:`pose` (the truth).
    """

    def __init__(self, world: World, robot: RobotSpec | None = None,
                 lidar: LidarSpec | str | None = None,
                 moving: Sequence[MovingObstacle | KeyframedObstacle] = (),
                 seed: int = 0, profile: SimProfile | str | None = None):
        if not isinstance(world, World):
            raise TypeError(f"world must be a barn_eval.worlds.world.World, got {type(world).__name__}")
        robot = RobotSpec() if robot is None else robot
        if not isinstance(robot, RobotSpec):
            raise TypeError(f"robot must be a RobotSpec, got {type(robot).__name__}")
        for m in moving:
            if not isinstance(m, (MovingObstacle, KeyframedObstacle)):
                raise TypeError(f"moving obstacles must be MovingObstacle or KeyframedObstacle, got "
                                f"{type(m).__name__}")
        if profile is None:
            profile = profile_preset("ideal")
        elif isinstance(profile, str):
            profile = profile_preset(profile)
        if not isinstance(profile, SimProfile):
            raise TypeError(f"profile must be a SimProfile or a profile name, got {type(profile).__name__}")
        lidar = resolve_lidar(profile, lidar)  # as given, else the profile's, else the paper's; a profile's own refuses another
        self.world = world
        self.robot = robot
        self.lidar_spec = lidar
        self.profile = profile
        self.dt = PHYSICS_DT
        self.seed = _check_seed(seed)
        self._skid = not profile.exact_drive
        if profile.wheel_mu is not None:
            # numba-compiled: imported only for a profile that drives it
            from barn_eval.sim.skid import RigidSkidBase

            self._base = RigidSkidBase(robot, self.dt, profile.wheel_mu)
        elif self._skid:
            self._base = SkidSteerBase(robot, self.dt, profile)
        else:
            self._base = UnicycleBase(robot, self.dt)
        self._lidar = Lidar(lidar)
        self._col = RobotCollider(world, robot.footprint, profile.body)
        self._hl = 0.5 * robot.footprint.length
        self._hw = 0.5 * robot.footprint.width
        self._parts = None if profile.body is None else np.array(
            [(cx, cy, 0.5 * ln, 0.5 * wd) for cx, cy, ln, wd in profile.body], dtype=np.float64)
        if self._parts is not None:
            p = self._parts
            x0, x1 = np.min(p[:, 0] - p[:, 2]), np.max(p[:, 0] + p[:, 2])
            y0, y1 = np.min(p[:, 1] - p[:, 3]), np.max(p[:, 1] + p[:, 3])
            self._bound = np.array([(x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2])
        self._odom: OdomEstimate | None = None
        # timing: scans every `_scan_steps` physics steps (at a phase drawn per episode); commands act
        # `_latency_steps` after they are given
        self._scan_steps = 1 if profile.scan_rate_hz is None else max(1, int(round(1.0 / (profile.scan_rate_hz
                                                                                          * self.dt))))
        self._latency_steps = int(round(profile.plan_latency_s / self.dt))
        self._jitter_steps = profile.period_jitter_s / self.dt
        self._delayed = self._scan_steps > 1 or self._latency_steps > 0 or self._jitter_steps > 0
        self._cyl = np.ascontiguousarray(world.cylinders, dtype=np.float64)
        self._box = np.ascontiguousarray(world.boxes, dtype=np.float64)
        self._movers = MoverSet(moving, self._cyl, self._box)
        self._moving = self._movers.states  # (their .ob; empty: a static world)
        self._mclear = math.inf  # the movers' clearance at _clear_at
        self._clear_at = None  # (physics step, x, y, yaw) of the cached static clearance _clear
        self._clear = math.inf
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
        # the LiDAR's noise: the only draws from _rng, so drawn ahead in blocks (the same values)
        self._noise = (NoiseBlocks(self._rng, self.lidar_spec.noise_std, self.lidar_spec.n_beams)
                       if self.lidar_spec.noise_std > 0 else None)
        self._ready = False
        self._base.reset(p[0], p[1], p[2])
        if self._skid and self.profile.drive_noise > 0.0:  # its own stream, as the odometry's
            self._base.seed_noise(np.random.default_rng(np.random.SeedSequence([self.seed, 0xD21E])))
        self._k = 0
        if self.profile.odometry:  # its own stream: switching odometry on leaves the LiDAR noise as it was
            odom_rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0x0D0A]))
            self._odom = OdomEstimate(self.profile, self.dt, odom_rng)
            self._odom.reset(p[0], p[1], p[2])
        if self._delayed:
            self._trng = np.random.default_rng(np.random.SeedSequence([self.seed, 0x7131]))
            self._scan_phase = int(self._trng.integers(self._scan_steps))
            self._scan_state = self._state()  # the state at the last LiDAR update (steps k = phase mod n)
            self._pending: list[tuple[int, float, float]] = []  # (step at which it acts, v, w)
        self._movers.reset()
        self.collided = False
        self.contact = None  # "moving" | "static" once in contact (see _in_contact)
        self._clear_at = None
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
        """The body's true (v, w)."""
        b = self._base
        return np.array([b.body_v, b.body_w]) if self._skid else np.array([b.v, b.w])

    def _state(self) -> tuple:
        """(true x, y, yaw, believed x, y, yaw, v, w) now."""
        b = self._base
        o = self._odom
        if o is not None:
            return b.x, b.y, b.yaw, o.x, o.y, o.yaw, o.v, o.w
        v, w = (b.wheel_v, b.wheel_w) if self._skid else (b.v, b.w)
        return b.x, b.y, b.yaw, b.x, b.y, b.yaw, v, w

    def observe(self) -> tuple[np.ndarray, tuple[float, float, float], tuple[float, float]]:
        """What the robot's planner is given now: (scan, believed pose (x, y, yaw), measured (v, w)).

        ``ideal``: the scan at the true pose, the true pose and velocity. With a profile: the latest
        scan (taken at the last LiDAR update, from the true pose then), with the odom-frame estimate
        and measured velocity of that instant (the costmap places a scan with the pose at its stamp).
        """
        if not self._ready:
            self.reset()
        if not self._delayed:
            st = self._state()
            return self.scan(), (st[3], st[4], st[5]), (st[6], st[7])
        st = self._scan_state
        cyl, box = self._obstacle_arrays()
        ranges = self._lidar.scan_noised(st[0], st[1], st[2], cyl, box, self._noise)
        return ranges, (st[3], st[4], st[5]), (st[6], st[7])

    def control_period(self, nominal: int) -> int:
        """Physics steps until the next control tick: ``nominal``, jittered by the profile (>= 1)."""
        if self._jitter_steps <= 0:
            return nominal
        j = int(round(self._trng.normal(0.0, self._jitter_steps)))
        return min(max(1, nominal + j), 2 * nominal)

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
        """Set the (v, w) command (m/s, rad/s); it acts after the profile's latency and expires
        robot.cmd_timeout s after it acts."""
        if self._delayed and self._latency_steps > 0:
            v, w = check_command(v, w)
            self._pending.append((self._k + self._latency_steps, v, w))
        else:
            self._base.command(v, w)

    def _in_contact(self) -> bool:
        """True on contact; ``contact`` then says with what: "moving" when any moving obstacle
        touches the body (also when a static one does at the same step: the moving obstacle is
        what the scenario is about), else "static"."""
        if self._moving:
            b = self._base
            col = self._col
            xyv = self._movers.xyv
            for i, m in enumerate(self._moving):
                if math.hypot(float(xyv[i, 0]) - b.x, float(xyv[i, 1]) - b.y) <= col.bound + m.ob.bounding_radius + 1e-9:
                    self._movers.sync(i)
                    if col.hits_object(m.obj):
                        self.contact = "moving"
                        return True
        if self._col.hits_static():
            self.contact = "static"
            return True
        return False

    def step(self) -> bool:
        """One physics step; True if the robot is in contact afterwards (``collided`` then stays True)."""
        if not self._ready:
            self.reset()  # raises the SimError explaining why
        b = self._base
        if self._delayed:
            while self._pending and self._pending[0][0] <= self._k:
                _, v, w = self._pending.pop(0)
                b.command(v, w)
        b.step()
        self._k += 1
        if self._odom is not None:
            if self._skid:
                self._odom.step(b.wheel_v, b.wheel_w, b.body_w, b.yaw)
            else:
                self._odom.step(b.v, b.w, b.w, b.yaw)
        if self._moving:
            self._movers.update(self._k * self.dt, b.x, b.y)
        if self._delayed and (self._k - self._scan_phase) % self._scan_steps == 0:
            self._scan_state = self._state()
        hit = self._contact_now()
        if hit:
            self.collided = True
        return hit

    def _contact_now(self) -> bool:
        """Whether the body touches anything at the current pose (``contact`` says what)."""
        # the exact planar clearances (numba) first: a body CONTACT_MARGIN clear of every obstacle touches
        # none, and fcl is asked only nearer (the same verdicts; both kept for clearance() and
        # moving_clearance() at this pose)
        self._measure()
        if self._clear > CONTACT_MARGIN and self._mclear > CONTACT_MARGIN:
            return False
        b = self._base
        self._col.set_pose(b.x, b.y, b.yaw)
        return self._in_contact()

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
        """(cylinders, boxes) now: the static ones, then the movers' (live arrays: read them at once)."""
        if self._moving:
            return self._movers.all_cyl, self._movers.all_box
        return self._cyl, self._box

    def scan(self) -> np.ndarray:
        """(n_beams,) ranges of the current state; misses read range_max."""
        if not self._ready:
            self.reset()
        b = self._base
        cyl, box = self._obstacle_arrays()
        return self._lidar.scan_noised(b.x, b.y, b.yaw, cyl, box, self._noise)

    def _body_clearance(self, cyl, box) -> float:
        """Min distance from the robot's body to these obstacles (0 touching; 1e300 without any)."""
        b = self._base
        if self._parts is not None:
            return float(body_clearance_kernel(b.x, b.y, b.yaw, self._parts, self._bound, cyl, box))
        return float(clearance_kernel(b.x, b.y, b.yaw, self._hl, self._hw, cyl, box))

    def _measure(self) -> None:
        """The body's clearance to the static obstacles and to the movers (inf without any) now, unless
        already measured at this step and pose (step() measures it at every pose it reaches)."""
        b = self._base
        at = (self._k, b.x, b.y, b.yaw)
        if self._clear_at != at:
            self._clear = self._body_clearance(self._cyl, self._box)
            self._mclear = self._body_clearance(self._movers.cyl, self._movers.box) if self._moving else math.inf
            self._clear_at = at

    def clearance(self) -> float:
        """Min distance from the footprint to any obstacle (static and moving); 0 when touching."""
        self._measure()
        return min(self._clear, self._mclear)

    def moving_clearance(self) -> float:
        """Min distance from the robot's body to any moving obstacle (0 when touching; inf without any)."""
        if not self._moving:
            return math.inf
        self._measure()
        return self._mclear

    def tracks(self, max_range: float) -> tuple[TrackedObstacle, ...]:
        """Ground truth of moving obstacles whose nearest point is within max_range of the robot centre."""
        b = self._base
        out = []
        for m, (x, y, _yaw, vx, vy) in zip(self._moving, self._movers.xyv.tolist()):
            if math.hypot(x - b.x, y - b.y) - m.ob.bounding_radius <= max_range:
                out.append(TrackedObstacle(position=np.array([x, y]), velocity=np.array([vx, vy]),
                                           radius=m.ob.bounding_radius))
        return tuple(out)

    def moving_states(self) -> np.ndarray:
        """(k, 5) x, y, yaw, vx, vy of every moving obstacle (for records and plots)."""
        return self._movers.xyv.copy()
