"""The one vector training env: ``n`` training robots stepped together, auto-reset (Gymnasium's vector
conventions), shared by every trainer (planners/e2e, planners/drl_vo, planners/drl_nsuo).

:class:`VecTrainEnv` owns ``n`` :class:`TrainRobot` s, each with its own seeded generator
(``SeedSequence([seed, i, stream])``: the trainer's ``stream`` keeps its shipped draws) and its own
simulators (barn_eval.training.sim.TrainSims). ``reset() -> (obs, info)``; ``step(actions) -> (obs, rewards,
terminated, truncated, info)``: ``obs`` (n, dim) float32, ``rewards`` (n,) float64, the two flags (n,) bool.
A robot whose episode ended is reset in the same step (Gymnasium's same-step autoreset): ``obs`` is then its
new episode's first observation and ``info["final_obs"]`` (object array) / ``info["_final_obs"]`` (mask)
hold the observation it ended on; ``info["next_obs"]`` (n, dim) is every robot's observation after its
step, before any reset (the replay buffer's next state); ``info["episodes"]`` the :class:`EpisodeStats`
of the episodes that ended, in robot order.

What differs per trainer is passed in, never subclassed (the hooks live with the trainer's package):

- ``draw(robot) -> EpisodeStart``: the reset distribution; it picks a world with ``robot.rng``, resets that
  world's simulator (``robot.sims[world].sim``) at the start pose and names the goal, success radius and step
  limit (:func:`barn_eval.training.worlds.barn_episodes`: BARN start-or-path; planners/drl_nsuo/train_env.py:
  the paper's rooms mixed with it);
- ``speed(rng) -> vmax``: the maximal speed of the episode, drawn after the world (:func:`speed_draw`);
- ``command(robot, action) -> (v, w)``: the action as a velocity command (planners/*/obs.py);
- ``observer()``: a per-robot object with ``reset(robot) -> obs`` and ``step(robot, action) -> obs``
  (planners/*/obs.py);
- ``reward()``: a per-robot object with ``reset(robot)`` and ``__call__(robot, transition) -> float``,
  called after the observer's step (planners/*/rewards.py).

An episode ends on contact or at the goal (terminated), or after the draw's ``max_steps`` (truncated).
A step: the command, the episode's step (:meth:`TrainRobotBase.advance`), the observation, the reward.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from barn_eval import protocol as P
from barn_eval.agents.api import to_robot_frame
from barn_eval.protocol import Status
from barn_eval.sim.specs import LidarSpec, RobotSpec, lidar_preset
from barn_eval.training.sim import TrainRobotBase, TrainSims, check_training_lidar, training_profile
from barn_eval.worlds.world import World


@dataclass(frozen=True)
class EpisodeStart:
    """What a reset distribution draws: the world (its simulator already reset at the start pose), the
    goal, the success radius (m), the step limit, whether it is the world's own start, a kind label."""

    world: World
    goal: np.ndarray
    radius: float
    max_steps: int
    from_start: bool = False
    kind: str = "barn"


@dataclass
class EpisodeStats:
    """One episode: filled as it runs; ``status`` ("success", "collision", "timeout") once it ended.
    ``extra``: a trainer's own sums (a reward hook's)."""

    kind: str
    world: str
    vmax: float
    from_start: bool = False
    ret: float = 0.0
    length: int = 0
    status: str = ""
    v_sum: float = 0.0  # sum of the measured forward speed over the steps (m/s)
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Transition:
    """One robot's step, as its reward hook sees it (the robot then holds the new state)."""

    action: np.ndarray
    status: Status | None  # COLLISION, SUCCESS or None
    progress: float  # m towards the goal (true pose)
    d_prev: float  # m to the goal before the step
    prev_scan: np.ndarray  # the scan before the step
    truncated: bool  # the step limit, not at the goal nor in contact

    @property
    def crashed(self) -> bool:
        return self.status == Status.COLLISION

    @property
    def reached(self) -> bool:
        return self.status == Status.SUCCESS

    @property
    def terminated(self) -> bool:
        return self.crashed or self.reached


def speed_draw(speeds) -> Callable[[np.random.Generator], float]:
    """The episode's maximal speed: one of ``speeds`` (m/s), uniformly."""
    speeds = tuple(float(s) for s in speeds)
    if not speeds or any(not (s > 0) for s in speeds):
        raise ValueError(f"speeds must be positive m/s values, got {speeds!r}")
    return lambda rng: float(speeds[int(rng.integers(len(speeds)))])


def control_period(control_rate: float) -> int:
    """Physics steps of one control period at ``control_rate`` Hz (ValueError unless a whole number)."""
    period = 1.0 / (control_rate * P.PHYSICS_DT)
    if abs(period - round(period)) > 1e-6:
        raise ValueError(f"control_rate {control_rate} Hz is not a whole number of {P.PHYSICS_DT} s physics "
                         f"steps; pick a rate dividing {1 / P.PHYSICS_DT:g} Hz")
    return int(round(period))


class TrainRobot(TrainRobotBase):
    """One robot of the vector env: its generator, simulators, hooks and episode state (``world``,
    ``vmax``, ``max_steps``, ``from_start``, ``stats``, and :class:`TrainRobotBase`'s)."""

    def __init__(self, index: int, rng: np.random.Generator, robot: RobotSpec, lidar: LidarSpec,
                 profile_name: str, observer, reward):
        self.index, self.rng = index, rng
        self.robot, self.lidar, self.profile = robot, lidar, training_profile(profile_name)
        self.sims = TrainSims(robot, lidar, self.profile)
        self.observer, self.reward = observer, reward
        self.world: World | None = None
        self.vmax = math.nan
        self.max_steps = 0
        self.from_start = False
        self.stats: EpisodeStats | None = None

    def goal_robot(self) -> np.ndarray:
        """The goal in the frame of the believed pose."""
        return to_robot_frame(self.goal, self.seen_pose)


class VecTrainEnv:
    """``n_envs`` training robots stepped together, auto-resetting (see the module docstring)."""

    def __init__(self, n_envs: int, *, seed: int, stream: int, draw, command, observer, reward, speeds,
                 control_rate: float, lidar: LidarSpec | str, robot: RobotSpec | None = None,
                 profile: str = "ideal", speed=None):
        if n_envs < 1:
            raise ValueError(f"VecTrainEnv needs n_envs >= 1, got {n_envs}")
        lidar = lidar_preset(lidar) if isinstance(lidar, str) else lidar
        check_training_lidar(profile, lidar)
        self.num_envs, self.stream = int(n_envs), int(stream)
        self.period = control_period(control_rate)
        self.draw, self.command = draw, command
        self.speed = speed if speed is not None else speed_draw(speeds)
        robot = robot or RobotSpec()
        self.robots = [TrainRobot(i, self._rng(seed, i), robot, lidar, profile, observer(), reward())
                       for i in range(self.num_envs)]
        self._obs: np.ndarray | None = None

    def _rng(self, seed: int, i: int) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([seed, i, self.stream]))

    def reset(self, *, seed: int | None = None) -> tuple[np.ndarray, dict]:
        """Begin an episode on every robot -> (obs, {}); ``seed`` re-seeds the robots' generators first."""
        if seed is not None:
            for rb in self.robots:
                rb.rng = self._rng(seed, rb.index)
        self._obs = np.stack([self._begin(rb) for rb in self.robots]).astype(np.float32, copy=False)
        return self._obs, {}

    def _begin(self, rb: TrainRobot) -> np.ndarray:
        start = self.draw(rb)
        rb.world, rb.max_steps, rb.from_start = start.world, int(start.max_steps), bool(start.from_start)
        rb.vmax = self.speed(rb.rng)
        rb.begin_episode(rb.sims[start.world], rb.rng, start.goal, start.radius)
        rb.stats = EpisodeStats(start.kind, start.world.name, rb.vmax, from_start=rb.from_start)
        rb.reward.reset(rb)
        return rb.observer.reset(rb)

    def _step_one(self, rb: TrainRobot, action) -> tuple[np.ndarray, float, bool, bool]:
        v, w = self.command(rb, action)
        prev_scan, d_prev = rb.scan, rb.dist
        status, progress = rb.advance(v, w, self.period)
        terminated = status in (Status.COLLISION, Status.SUCCESS)
        truncated = not terminated and rb.steps >= rb.max_steps
        tr = Transition(action, status, progress, d_prev, prev_scan, truncated)
        o = rb.observer.step(rb, action)
        r = rb.reward(rb, tr)
        st = rb.stats
        st.ret += r
        st.length += 1
        st.v_sum += float(rb.sim.velocity[0])
        if terminated or truncated:
            st.status = "collision" if tr.crashed else ("success" if tr.reached else "timeout")
        return o, r, terminated, truncated

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """One control step of every robot (``actions``: (n, act_dim)) -> (obs, rewards, terminated,
        truncated, info); see the module docstring for ``info``."""
        if self._obs is None:
            raise RuntimeError("VecTrainEnv.step before reset(): call reset() first")
        n = self.num_envs
        if len(actions) != n:
            raise ValueError(f"VecTrainEnv.step got {len(actions)} actions for {n} robots")
        next_obs = np.empty_like(self._obs)
        obs = np.empty_like(self._obs)
        rew = np.empty(n, dtype=np.float64)
        term = np.zeros(n, dtype=bool)
        trunc = np.zeros(n, dtype=bool)
        done = np.zeros(n, dtype=bool)
        final_obs = np.full(n, None, dtype=object)
        episodes: list[EpisodeStats] = []
        for i, rb in enumerate(self.robots):
            o, rew[i], term[i], trunc[i] = self._step_one(rb, actions[i])
            next_obs[i] = o
            if term[i] or trunc[i]:
                done[i] = True
                final_obs[i] = next_obs[i].copy()
                episodes.append(rb.stats)
                obs[i] = self._begin(rb)
            else:
                obs[i] = o
        self._obs = obs
        info = {"next_obs": next_obs, "final_obs": final_obs, "_final_obs": done, "episodes": episodes}
        return obs, rew, term, trunc, info
