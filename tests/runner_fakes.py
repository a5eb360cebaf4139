"""Test doubles for the runner tests: tiny planners and a fast, seeded fake episode function.

Importable by the runner's spawned workers (the runner passes its sys.path on).
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass

import numpy as np
import pytest

from barn_eval.agents.api import EpisodeContext, Observation, Planner, PlannerConfig
from barn_eval.episode.records import EpisodeResult, Trajectory
from barn_eval.sim.specs import RobotSpec, lidar_preset
from barn_eval.worlds.world import World, write_world_set


@dataclass(frozen=True)
class FakeConfig(PlannerConfig):
    skill: float = 0.5  # probability-ish of success in the fake episode


class GoodPlanner(Planner):
    name = "fake_good"
    Config = FakeConfig
    learned = False
    uses_global_path = True

    def act(self, obs):
        return (1.0, 0.0)


@dataclass(frozen=True)
class BadConfig(PlannerConfig):
    skill: float = 0.2  # worse than fake_good


class BadPlanner(GoodPlanner):
    name = "fake_bad"
    Config = BadConfig
    learned = True
    uses_global_path = False


class RaisingPlanner(GoodPlanner):
    name = "fake_raising"

    def act(self, obs):
        raise RuntimeError("boom in act")


class NaNPlanner(GoodPlanner):
    name = "fake_nan"

    def act(self, obs):
        return (float("nan"), 0.0)


class SleepyPlanner(GoodPlanner):
    """Hangs in act() after its warm-up call (interruptible: the episode loop's budget must catch it)."""

    name = "fake_sleepy"

    def act(self, obs):
        self.calls = getattr(self, "calls", 0) + 1
        if self.calls > 1:
            time.sleep(60)
        return (0.0, 0.0)


class StuckPlanner(GoodPlanner):
    """Hangs with SIGALRM blocked: only the runner's wall-clock guard can end it."""

    name = "fake_stuck"

    def act(self, obs):
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
        while True:
            time.sleep(1)


class DyingPlanner(GoodPlanner):
    """Kills its own worker process."""

    name = "fake_dying"

    def act(self, obs):
        os._exit(3)


class BrokenImportPlanner(GoodPlanner):
    name = "fake_broken"

    def __init__(self, config=None):
        raise ImportError("fake_broken needs a module that is not installed")


class WeightsPlanner(GoodPlanner):
    """Loads only when its 'weights' exist (here: FAKE_WEIGHTS=1), like a learned planner before training."""

    name = "fake_weights"

    def __init__(self, config=None):
        if os.environ.get("FAKE_WEIGHTS") != "1":
            raise FileNotFoundError("no weights for fake_weights; train it first")
        super().__init__(config)


FAKES = {
    "fake_good": GoodPlanner, "fake_bad": BadPlanner, "fake_raising": RaisingPlanner,
    "fake_nan": NaNPlanner, "fake_sleepy": SleepyPlanner, "fake_stuck": StuckPlanner,
    "fake_dying": DyingPlanner, "fake_broken": BrokenImportPlanner, "fake_weights": WeightsPlanner,
}


def register_fakes() -> None:
    from barn_eval import registry

    for name, cls in FAKES.items():
        registry.register(name, f"runner_fakes:{cls.__name__}", overwrite=True)


def unregister_fakes() -> None:
    from barn_eval import registry

    for name in FAKES:
        registry.unregister(name)


@pytest.fixture(autouse=True)
def registered_fakes():
    """The fake planners registered around each test of a module that imports this fixture."""
    register_fakes()
    yield
    unregister_fakes()


def tiny_world_set(root, n: int = 4):
    """n worlds with a reference path of 10 + world-id-dependent detour metres."""
    worlds = {}
    for i in range(n):
        start = np.array([-2.25, 3.0, np.pi / 2])
        mid = np.array([-2.25 + 0.5 * i, 8.0])
        path = np.array([start[:2], mid, [-2.25, 13.0]])
        worlds[i] = World(
            name=f"tiny/{i}", cylinders=np.array([[0.0 + i, 8.0, 0.075]]), path=path,
            metrics={"tortuosity": 1.0 + 0.1 * i, "dispersion": float(i)},
        )
    return write_world_set(root, worlds, {"name": "tiny"}, overwrite=True)


def fake_episode(world, planner, *, max_speed, seed, options=None):
    """A seeded stand-in for run_episode: calls reset/act once, draws a verdict from the seed."""
    time.sleep(float(os.environ.get("FAKE_EPISODE_SLEEP", "0")))
    if os.environ.get("FAKE_AUTH_PROBE"):
        write_auth_probe(os.environ["FAKE_AUTH_PROBE"])
    planner.reset(EpisodeContext(seed, max_speed, RobotSpec(), lidar_preset("paper"), world.goal))
    lid = lidar_preset("paper")
    obs = Observation(ranges=np.full(lid.n_beams, 5.0), angles=lid.angles, pose=np.array(world.start),
                      velocity=np.zeros(2), goal=np.array(world.goal), goal_robot=np.array([10.0, 0.0]), time=0.0)
    v, w = planner.act(obs)
    if not (np.isfinite(v) and np.isfinite(w)):
        return _result("error", 0.0, f"act() returned a non-finite command (v={v}, w={w})")
    rng = np.random.default_rng(seed)
    u = rng.random()
    skill = planner.config.skill
    ot = world.path_length / max_speed
    if u < skill:
        return _result("success", ot * (1.0 + 9.0 * rng.random()))
    if u < skill + (1 - skill) / 2:
        return _result("collision", ot * rng.random())
    return _result("timeout", 100.0)


def write_auth_probe(folder: str) -> None:
    """What this worker process knows of Ray's token authentication, as FOLDER/probe-PID.json."""
    import hashlib
    import json

    info = {var: os.environ.get(var) for var in ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")}
    path = info["RAY_AUTH_TOKEN_PATH"]
    if path and os.path.isfile(path):
        info["token_file_mode"] = os.stat(path).st_mode & 0o777
        info["token_folder_mode"] = os.stat(os.path.dirname(path)).st_mode & 0o777
        with open(path, "rb") as f:
            info["token_sha256"] = hashlib.sha256(f.read()).hexdigest()
    try:
        from ray._raylet import AuthenticationMode, get_authentication_mode

        info["mode_in_worker"] = "token" if get_authentication_mode() == AuthenticationMode.TOKEN else "other"
    except ImportError:
        info["mode_in_worker"] = None
    with open(os.path.join(folder, f"probe-{os.getpid()}.json"), "w") as f:
        json.dump(info, f)


def _result(status, t, error=""):
    k = 5
    tt = np.linspace(0.0, t, k)
    pose = np.column_stack([np.full(k, -2.25), np.linspace(3.0, 3.0 + t / 10, k), np.full(k, np.pi / 2)])
    return EpisodeResult(
        status=status, time_s=float(t), distance_m=float(t) * 0.4, min_clearance_m=0.1 + t / 1000,
        trajectory=Trajectory(t=tt, pose=pose, cmd=np.ones((k, 2)), vel=np.ones((k, 2))),
        change_rate=np.linspace(1.0, 1.0 + t / 100, k - 1), planner_ms_mean=0.5, error=error,
    )


class GoalSeeker(Planner):
    """Turns toward the goal and drives at full speed: a real (if naive) planner for real episodes."""

    name = "fake_seeker"
    Config = FakeConfig
    default_control_rate = 10.0

    def act(self, obs):
        b = obs.goal_bearing
        return (self.ctx.max_speed if abs(b) < 0.5 else 0.0, float(np.clip(2.0 * b, -1.5, 1.5)))


class CautiousSeeker(GoalSeeker):
    """The seeker at half speed, turning in place more readily."""

    name = "fake_cautious"

    def act(self, obs):
        b = obs.goal_bearing
        return (0.5 * self.ctx.max_speed if abs(b) < 0.3 else 0.0, float(np.clip(1.5 * b, -1.0, 1.0)))


FAKES["fake_seeker"] = GoalSeeker
FAKES["fake_cautious"] = CautiousSeeker


class HangingResetPlanner(GoodPlanner):
    """Its warm-up reset() works; the next one (the episode's) hangs."""

    name = "fake_hanging_reset"

    def __init__(self, config=None):
        super().__init__(config)
        self.resets = 0

    def reset(self, ctx):
        super().reset(ctx)
        self.resets += 1
        if self.resets >= 2:
            time.sleep(60)


class HangingConstructorPlanner(GoodPlanner):
    name = "fake_hanging_init"

    def __init__(self, config=None):
        time.sleep(60)
        super().__init__(config)


class StringPlanner(GoodPlanner):
    """Returns numbers as strings: not a command."""

    name = "fake_strings"

    def act(self, obs):
        return ("1e3", "0")


@dataclass(frozen=True)
class FileConfig(FakeConfig):
    file: str = ""  # a 'weights' file read (and recorded) by reset()


class FilePlanner(GoodPlanner):
    """Reads a file the way a learned planner reads its weights, and records it (barn_eval.agents.weights)."""

    name = "fake_file"
    Config = FileConfig

    def reset(self, ctx):
        from barn_eval.agents.weights import record_loaded_file

        super().reset(ctx)
        with open(self.config.file, "rb") as f:
            record_loaded_file(self.config.file, f.read())


FAKES.update({"fake_hanging_reset": HangingResetPlanner, "fake_hanging_init": HangingConstructorPlanner,
              "fake_strings": StringPlanner, "fake_file": FilePlanner})
