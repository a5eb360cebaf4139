"""Gymnasium environment ``barn_eval/BarnNav-v0``: the Simulator behind the Gymnasium API.

One episode = one world (drawn from the configured set with ``self.np_random``,
or ``options={"world_id": k}``), the robot at the world's start, the goal of the
world. Each ``step(action)`` holds one command for one control period and returns
the observation at the end of it: the episode's step (barn_eval.episode.step.StepJudge,
shared with run_episode and the trainers): ``Simulator.control_period`` physics steps
of protocol.PHYSICS_DT (jittered under a profile with period_jitter_s > 0), contact then the goal checked after
every physics step. The same command sequence gives the same trajectory as run_episode.

- ``terminated``: goal reached (within SUCCESS_RADIUS) or any contact.
- ``truncated``: only at ``max_episode_steps`` control steps.
- ``reset(seed=...)`` fully determines the episode (world draw, LiDAR noise).
- Rewards are pluggable (``EnvConfig.reward``: a callable of :class:`RewardInput`);
  they belong to the trainers. The default is a plain progress reward.

Actions are normalised to [-1, 1]^2: v = max_speed * (a0 + 1) / 2 (or
max_speed * a0 with ``allow_reverse``), w = max_w * a1.

Observations (``observation="dict"``): ``scan`` (n_beams,) metres, ``goal``
(distance m, bearing rad) in the robot frame, ``velocity`` (v, w). With
``observation="flat"``: the same concatenated into one float32 vector.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from barn_eval import protocol as P
from barn_eval.episode.change_rate import change_rate
from barn_eval.episode.step import StepJudge
from barn_eval.protocol import Status
from barn_eval.sim import MovingObstacle, Simulator
from barn_eval.sim.specs import LidarSpec, RobotSpec, SimProfile, profile_preset, resolve_lidar
from barn_eval.worlds.world import World, resolve_world_set

GOAL_DIST_MAX = 100.0  # m, upper bound of the goal-distance observation (clipped)


@dataclass(frozen=True)
class RewardInput:
    """What a reward function is given after each env step."""

    status: Status | None  # SUCCESS / COLLISION when the step terminated the episode, else None
    goal_dist_prev: float  # m, robot-goal distance before the step
    goal_dist: float  # m, after the step
    change_rate: float  # v_c between the previous and the current scan
    velocity: np.ndarray  # (2,) (v, w) after the step
    command: tuple[float, float]  # the (v, w) command applied during the step
    scan: np.ndarray  # (n,) current ranges
    time: float  # s since the episode started


def progress_reward(r: RewardInput) -> float:
    """Default reward: +10 at the goal, -10 on contact, else the progress towards the goal (m)."""
    if r.status == Status.SUCCESS:
        return 10.0
    if r.status == Status.COLLISION:
        return -10.0
    return r.goal_dist_prev - r.goal_dist


@dataclass(frozen=True)
class EnvConfig:
    """Options of BarnNav-v0 (pass as ``gym.make("barn_eval/BarnNav-v0", config=EnvConfig(...))``
    or as keyword arguments of the same names)."""

    world_set: str = "train"  # world set name under worlds/ or a folder
    world_ids: tuple[int, ...] | None = None  # subset of the set (None = all)
    worlds: tuple[World, ...] | None = None  # explicit worlds (override world_set)
    max_speed: float = 1.0  # m/s, the linear velocity cap
    max_w: float = P.JACKAL_MAX_W  # rad/s, |w| for action a1 = +-1
    allow_reverse: bool = False  # a0 in [-1, 1] maps to [-max_speed, max_speed] instead of [0, max_speed]
    control_rate: float = 5.0  # Hz, one env step = one control period (DRL-NSUO: 5 Hz)
    max_episode_steps: int = 500  # control steps, then truncated
    observation: str = "dict"  # "dict" or "flat"
    robot: RobotSpec = RobotSpec()  # simulated robot
    lidar: LidarSpec | str | None = None  # LiDAR spec or preset name (None: the profile's, else "paper")
    profile: SimProfile | str = "ideal"  # simulator profile (barn_eval.sim.specs.PROFILES): "ideal" or "gazebo"
    moving: tuple[MovingObstacle, ...] = ()  # scripted moving obstacles, in every world
    moving_fn: Callable | None = None  # (world, np.random.Generator) -> moving obstacles, per episode
    reward: Callable[[RewardInput], float] = progress_reward  # reward function (trainers plug theirs)

    def __post_init__(self):
        for name in ("max_speed", "max_w", "control_rate"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"EnvConfig.{name} must be a positive finite number, got {v!r}")
        if not (isinstance(self.max_episode_steps, int) and self.max_episode_steps >= 1):
            raise ValueError(f"EnvConfig.max_episode_steps must be an integer >= 1, got {self.max_episode_steps!r}")
        if self.observation not in ("dict", "flat"):
            raise ValueError(f"EnvConfig.observation must be 'dict' or 'flat', got {self.observation!r}")
        if isinstance(self.profile, str):
            object.__setattr__(self, "profile", profile_preset(self.profile))
        if not isinstance(self.profile, SimProfile):
            raise ValueError(f"EnvConfig.profile must be a SimProfile or a profile name, got {self.profile!r}")
        object.__setattr__(self, "lidar", resolve_lidar(self.profile, self.lidar))
        if self.worlds is not None:
            ws = tuple(self.worlds)
            if not ws or not all(isinstance(w, World) for w in ws):
                raise ValueError("EnvConfig.worlds must be a non-empty sequence of World")
            object.__setattr__(self, "worlds", ws)
        if self.world_ids is not None:
            object.__setattr__(self, "world_ids", tuple(int(i) for i in self.world_ids))
        object.__setattr__(self, "moving", tuple(self.moving))
        if not callable(self.reward):
            raise ValueError(f"EnvConfig.reward must be callable, got {self.reward!r}")


class BarnNavEnv(gym.Env):
    """Navigation to the goal of a BARN-style world with a planar LiDAR."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None, **kwargs):
        if config is None:
            config = EnvConfig(**kwargs)
        elif kwargs:
            raise TypeError(f"pass either config or keyword options, not both (got {sorted(kwargs)})")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=config.control_rate)
        if config.worlds is not None:
            self._worlds = dict(enumerate(config.worlds))
            self._set = None
        else:
            self._set = resolve_world_set(config.world_set)
            ids = config.world_ids if config.world_ids is not None else tuple(self._set.ids)
            missing = sorted(set(ids) - set(self._set.ids))
            if missing:
                raise KeyError(f"world ids {missing} are not in world set {self._set.name!r}")
            self._worlds = dict.fromkeys(ids)
        self._ids = sorted(self._worlds)
        self._period = max(1, int(round(1.0 / (config.control_rate * P.PHYSICS_DT))))
        lid = config.lidar
        self._lidar_spec = lid
        n = lid.n_beams
        rm = np.float32(lid.range_max)
        vmax, wmax = float(config.robot.max_v), float(config.robot.max_w)
        self._obs_lo = np.concatenate([np.zeros(n), [0.0, -math.pi], [-vmax, -wmax]]).astype(np.float32)
        self._obs_hi = np.concatenate([np.full(n, rm), [GOAL_DIST_MAX, math.pi], [vmax, wmax]]).astype(np.float32)
        if config.observation == "dict":
            self.observation_space = spaces.Dict({
                "scan": spaces.Box(0.0, rm, (n,), np.float32),
                "goal": spaces.Box(np.array([0.0, -math.pi], np.float32),
                                   np.array([GOAL_DIST_MAX, math.pi], np.float32), dtype=np.float32),
                "velocity": spaces.Box(np.array([-vmax, -wmax], np.float32),
                                       np.array([vmax, wmax], np.float32), dtype=np.float32),
            })
        else:
            self.observation_space = spaces.Box(self._obs_lo, self._obs_hi, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._sims: dict[int, Simulator] = {}
        self._sim: Simulator | None = None

    # ------------------------------------------------------------------
    def _world(self, wid: int) -> World:
        w = self._worlds[wid]
        if w is None:
            w = self._set.load(wid)
            self._worlds[wid] = w
        return w

    def _goal_polar(self, pose=None):
        """Distance and bearing of the goal from ``pose`` (x, y, yaw; default: the true pose)."""
        b = self._sim._base
        x, y, yaw = (b.x, b.y, b.yaw) if pose is None else pose
        g = self._world_obj.goal
        dx, dy = g[0] - x, g[1] - y
        bearing = math.atan2(dy, dx) - yaw
        bearing = (bearing + math.pi) % (2 * math.pi) - math.pi
        return math.hypot(dx, dy), bearing

    def _observe(self, seen):
        """The observation from what the robot believes (Simulator.observe: the truth under `ideal`)."""
        scan, pose, velocity = seen
        d, brg = self._goal_polar(pose)
        scan32 = scan.astype(np.float32)
        goal = np.array([min(d, GOAL_DIST_MAX), brg], dtype=np.float32)
        vel = np.clip(np.array(velocity, dtype=np.float32), self._obs_lo[-2:], self._obs_hi[-2:])
        if self.config.observation == "dict":
            return {"scan": scan32, "goal": goal, "velocity": vel}
        return np.concatenate([scan32, goal, vel])

    def _info(self, status=None, vc=float("nan")):
        b = self._sim._base
        return {"world_id": self._world_id, "world": self._world_obj.name, "pose": np.array([b.x, b.y, b.yaw]),
                "time": self._sim.time, "status": status.value if status else "", "change_rate": vc}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        if "world_id" in options:
            wid = int(options["world_id"])
            if wid not in self._worlds:
                raise KeyError(f"world_id {wid} is not among this env's worlds ({self._ids[0]}..{self._ids[-1]})")
        else:
            wid = self._ids[int(self.np_random.integers(len(self._ids)))]
        sim_seed = int(self.np_random.integers(2**31))
        world = self._world(wid)
        cfg = self.config
        moving = cfg.moving
        if cfg.moving_fn is not None:
            moving = moving + tuple(cfg.moving_fn(world, self.np_random))
        if moving:
            sim = Simulator(world, cfg.robot, self._lidar_spec, moving, seed=sim_seed, profile=cfg.profile)
        else:
            sim = self._sims.get(wid)
            if sim is None:
                sim = Simulator(world, cfg.robot, self._lidar_spec, seed=sim_seed, profile=cfg.profile)
                if len(self._sims) < 64:
                    self._sims[wid] = sim
        sim.reset(seed=sim_seed)
        self._sim, self._world_id, self._world_obj = sim, wid, world
        self._steps = 0
        self._judge = StepJudge(sim, world.goal, P.SUCCESS_RADIUS)  # contact and goal; no clock, no tracking
        seen = sim.observe()
        self._scan = seen[0]
        self._done = False
        return self._observe(seen), self._info()

    def step(self, action):
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        a = np.clip(a, -1.0, 1.0)
        cfg = self.config
        v = cfg.max_speed * (a[0] if cfg.allow_reverse else 0.5 * (a[0] + 1.0))
        w = cfg.max_w * a[1]
        sim = self._sim
        d_prev, _ = self._goal_polar()
        status = self._judge.hold(v, w, self._period)  # COLLISION, SUCCESS or None
        self._steps += 1
        seen = sim.observe()
        scan = seen[0]
        vc = change_rate(self._scan, scan, range_max=self._lidar_spec.range_max)
        self._scan = scan
        d, _ = self._goal_polar()
        reward = float(cfg.reward(RewardInput(status=status, goal_dist_prev=d_prev, goal_dist=d, change_rate=vc,
                                              velocity=sim.velocity, command=(float(v), float(w)),
                                              scan=scan, time=sim.time)))
        terminated = status is not None
        truncated = (not terminated) and self._steps >= cfg.max_episode_steps
        info = self._info(status, vc)
        if truncated:
            info["status"] = Status.TIMEOUT.value
        return self._observe(seen), reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array" or self._sim is None:
            return None
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle, Polygon

        w, b = self._world_obj, self._sim._base
        fig = Figure(figsize=(4, 4), dpi=80)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_subplot(111)
        for x, y, r in w.cylinders:
            ax.add_patch(Circle((x, y), r, color="k"))
        for cx, cy, ln, wd, yaw in w.boxes:
            c, s = math.cos(yaw), math.sin(yaw)
            pts = [(cx + c * px - s * py, cy + s * px + c * py)
                   for px, py in ((ln / 2, wd / 2), (-ln / 2, wd / 2), (-ln / 2, -wd / 2), (ln / 2, -wd / 2))]
            ax.add_patch(Polygon(pts, color="k"))
        for m, (mx, my, myaw, _vx, _vy) in zip(self._sim._moving, self._sim.moving_states()):
            if m.ob.shape == "circle":
                ax.add_patch(Circle((mx, my), m.ob.radius, color="tab:red"))
            else:
                c, s = math.cos(myaw), math.sin(myaw)
                hl, hw = m.ob.length / 2, m.ob.width / 2
                ax.add_patch(Polygon([(mx + c * px - s * py, my + s * px + c * py)
                                      for px, py in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))],
                                     color="tab:red"))
        fp = self.config.robot.footprint
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        pts = [(b.x + c * px - s * py, b.y + s * px + c * py)
               for px, py in ((fp.length / 2, fp.width / 2), (-fp.length / 2, fp.width / 2),
                              (-fp.length / 2, -fp.width / 2), (fp.length / 2, -fp.width / 2))]
        ax.add_patch(Polygon(pts, color="tab:blue"))
        ax.add_patch(Circle(tuple(w.goal), P.SUCCESS_RADIUS, fill=False, color="tab:green"))
        x0, y0, x1, y1 = w.bounds(margin=0.5)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        canvas.draw()
        img = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        return img


def make_vector_env(num_envs: int, config: EnvConfig | None = None, *, asynchronous: bool = False,
                    **kwargs) -> gym.vector.VectorEnv:
    """``num_envs`` BarnNav envs stepped together (gymnasium's vector API).

    Sync by default (one process; cheapest for this fast simulator); ``asynchronous=True``
    runs each env in its own process. ``reset(seed=s)`` seeds sub-env i with s + i.
    """
    if not (isinstance(num_envs, int) and num_envs >= 1):
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    cfg = config if config is not None else EnvConfig(**kwargs)
    fns = [lambda: BarnNavEnv(cfg) for _ in range(num_envs)]
    if asynchronous:
        return gym.vector.AsyncVectorEnv(fns)
    return gym.vector.SyncVectorEnv(fns)


def make_env_from_worlds(worlds: Sequence[World], **kwargs) -> BarnNavEnv:
    """Convenience: an env over explicit worlds."""
    return BarnNavEnv(EnvConfig(worlds=tuple(worlds), **kwargs))
