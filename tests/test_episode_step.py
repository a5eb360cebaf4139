"""The one step (barn_eval.episode.step): the episode, BarnNav-v0 and the trainers move the robot alike."""

import math

import numpy as np
import pytest

from barn_eval import protocol as P
from barn_eval.agents.api import Planner, PlannerConfig
from barn_eval.envs.barn_nav import BarnNavEnv, EnvConfig
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.episode.step import StepJudge
from barn_eval.protocol import ClockStart, Status
from barn_eval.sim import Simulator
from barn_eval.sim.specs import RobotSpec, lidar_preset, profile_preset
from barn_eval.sim.testworlds import corridor_world, cylinder_field, wall_world
from barn_eval.training.sim import TrainSim

RATE = 5.0  # Hz, the env's default control rate
JITTERY = profile_preset("gazebo").replace(name="gazebo_jitter", period_jitter_s=0.03)  # ~3 physics steps


class Replay(Planner):
    """Gives the commands in turn; raises when they run out (an ERROR ends the episode there)."""

    name = "test_replay"

    def __init__(self, commands, rate=RATE):
        super().__init__(PlannerConfig())
        self.commands, self.rate, self.k = list(commands), rate, 0

    @property
    def control_rate(self):
        return self.rate

    def act(self, obs):
        if self.k >= len(self.commands):
            raise IndexError("no more commands")
        self.k += 1
        return self.commands[self.k - 1]


def _actions(n, seed):
    rng = np.random.default_rng(seed)
    return [np.array([rng.uniform(0.2, 1.0), rng.uniform(-0.6, 0.6)]) for _ in range(n)]


@pytest.mark.parametrize("profile", ["ideal", "gazebo", JITTERY])
def test_env_and_episode_give_the_same_trajectory(profile):
    """The same command sequence: BarnNav-v0 poses, times and verdict are run_episode's row for row."""
    world = cylinder_field(100, seed=3)
    prof = profile_preset(profile) if isinstance(profile, str) else profile
    env = BarnNavEnv(EnvConfig(worlds=(world,), max_speed=1.0, control_rate=RATE, profile=prof,
                               max_episode_steps=10_000))
    env.reset(seed=7)
    seed = env._sim.seed  # the sim seed the env drew: run_episode gets the same
    poses, times, status = [], [], None
    for a in _actions(120, seed=1):
        _, _, terminated, truncated, info = env.step(a.astype(np.float32).astype(np.float64))
        poses.append(info["pose"])
        times.append(info["time"])
        if terminated:
            status = info["status"]
            break
    # the env's action -> command map written out (v = max_speed (a0 + 1) / 2, w = max_w a1), on the
    # float32 actions the env was given
    commands = [(1.0 * (0.5 * (float(np.float32(a[0])) + 1.0)), P.JACKAL_MAX_W * float(np.float32(a[1])))
                for a in _actions(len(poses), seed=1)]
    res = run_episode(world, Replay(commands), max_speed=1.0, seed=seed,
                      options=EpisodeOptions(profile=prof))
    traj = res.trajectory
    n = len(poses)
    assert n >= 5
    np.testing.assert_array_equal(traj.pose[1:n + 1], np.array(poses))  # exactly, not approximately
    np.testing.assert_array_equal(traj.t[1:n + 1], np.array(times))
    if status is None:
        assert res.status == Status.ERROR and "no more commands" in res.error  # the env went on as well
    else:
        assert res.status.value == status
    if prof.period_jitter_s > 0:
        assert len(set(np.round(np.diff(traj.t[: n + 1]) / P.PHYSICS_DT).astype(int))) > 1  # periods vary


def test_a_training_step_is_the_episodes_step_and_gets_the_jitter():
    """TrainSim.hold (the trainers' step) under a jittered profile: the episode's periods and poses."""
    world = corridor_world()
    lidar = lidar_preset(JITTERY.lidar)
    ts = TrainSim(world, RobotSpec(), lidar, JITTERY)
    ts.sim.reset(world.start)
    ts.begin(np.random.default_rng(4), world.goal, P.SUCCESS_RADIUS)
    nominal = int(round(1.0 / (RATE * P.PHYSICS_DT)))
    cmds = [(0.6, 0.1 * (-1) ** k) for k in range(25)]
    steps, poses, status = [], [], None
    for v, w in cmds:
        ts.observe()  # the trainers observe once per control step, as the episode does
        k0 = ts.sim.steps
        status = ts.hold(v, w, nominal)
        steps.append(ts.sim.steps - k0)
        poses.append(ts.sim.pose)
        if status is not None:
            break
    assert len(set(steps)) > 1  # the jitter reached training (a fixed range(nominal) would give one value)
    res = run_episode(world, Replay(cmds[:len(poses)]), max_speed=1.0, seed=ts.sim.seed,
                      options=EpisodeOptions(profile=JITTERY, lidar=lidar))
    np.testing.assert_array_equal(res.trajectory.pose[1:len(poses) + 1], np.array(poses))


def test_ideal_training_step_holds_exactly_the_nominal_period():
    world = corridor_world()
    ts = TrainSim(world, RobotSpec(), lidar_preset("paper"), profile_preset("ideal"))
    ts.sim.reset()
    ts.begin(np.random.default_rng(0))
    for _ in range(10):
        k0 = ts.sim.steps
        assert ts.hold(0.5, 0.0, 20) is None
        assert ts.sim.steps - k0 == 20
    assert ts.goal_dist() == pytest.approx(math.dist(world.goal, ts.sim.pose[:2]))


def test_collision_wins_over_success_in_the_same_physics_step():
    """A robot in contact and within the success radius at once: the verdict is the collision."""
    world = wall_world(distance=3.0)
    sim = Simulator(world)
    sim.reset()
    far = StepJudge(sim, (100.0, 100.0), 0.5, track=True)
    status = None
    while status is None:
        status = far.hold(1.0, 0.0, 5)
    assert status == Status.COLLISION and far.min_clearance_m == 0.0
    here = StepJudge(sim, sim.pose[:2], 1.0)  # the goal under the robot, still pushed into the wall
    assert here.hold(0.2, 0.0, 5) == Status.COLLISION
    sim.reset()
    assert StepJudge(sim, sim.pose[:2], 1.0).hold(0.2, 0.0, 5) == Status.SUCCESS  # free: the goal


def test_clock_rules_and_tracking():
    world = corridor_world()
    sim = Simulator(world)
    sim.reset()
    judge = StepJudge(sim, world.goal, P.SUCCESS_RADIUS, timeout_s=1.0, clock_start=ClockStart.MOVED, track=True)
    assert judge.hold(0.0, 0.0, 20) is None and judge.clock_k0 is None and judge.clock_s() == 0.0
    judge.hold(1.0, 0.0, 20)  # 0.2 s at up to 1 m/s: past the threshold
    assert judge.clock_k0 is not None  # started once the centre moved CLOCK_MOVE_THRESHOLD
    moved = math.dist(world.start[:2], sim.pose[:2])
    assert judge.distance_m == pytest.approx(moved)
    status = None
    while status is None:
        status = judge.hold(0.5, 0.0, 20)
    assert status == Status.TIMEOUT and judge.clock_s() == 1.0
    assert sim.steps - judge.clock_k0 == 100  # 1 s on the clock, stopped at the physics step it ran out
    with pytest.raises(ValueError, match="success_radius"):
        StepJudge(sim, world.goal, 0.0)
    with pytest.raises(ValueError, match="timeout_s"):
        StepJudge(sim, world.goal, 1.0, timeout_s=-1.0)


def test_one_home_for_the_judged_physics_step_loop():
    """No second copy of the step: a loop over physics steps that judges ``sim.step()`` (``if sim.step()``,
    ``hit = sim.step()``) lives only in barn_eval/episode/step.py (Simulator.advance, the simulator's own
    collision-only helper for its tests, aside)."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    judged = re.compile(r"(if\s+\w*\.step\(\)|=\s*\w*\.step\(\))")
    found = []
    for py in sorted([*root.joinpath("barn_eval").rglob("*.py"), *root.joinpath("planners").rglob("*.py")]):
        lines = py.read_text().splitlines()
        for i, line in enumerate(lines):
            if re.search(r"for _ in range\(", line) and any(judged.search(x) for x in lines[i + 1:i + 4]):
                found.append(f"{py.relative_to(root)}:{i + 1}")
    assert [f.split(":")[0] for f in found] == ["barn_eval/episode/step.py", "barn_eval/sim/simulator.py"], found
