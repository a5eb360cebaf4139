"""The one vector training env (barn_eval.training.vec_env): the same transitions as one robot stepped by
hand, auto-reset with the final observation, seeded generators per robot."""

from __future__ import annotations

import numpy as np
import pytest

from barn_eval import protocol as P
from barn_eval.agents.api import to_robot_frame
from barn_eval.protocol import Status
from barn_eval.sim.specs import RobotSpec, lidar_preset, profile_preset
from barn_eval.training.sim import TrainRobotBase, TrainSims, reset_on_path
from barn_eval.training.vec_env import VecTrainEnv, control_period
from barn_eval.training.worlds import barn_episodes
from barn_eval.worlds.world import World
from planners.e2e.obs import (
    E2ECommand,
    E2EObsSpec,
    FrameObserver,
    FrameStack,
    action_to_command,
    frame,
)
from planners.e2e.rewards import ProgressReward

SPEEDS = (0.5, 1.0)
MAX_STEPS = 6
STREAM = 0xE2E
SPEC = E2EObsSpec(n_sectors=8)


def _world() -> World:
    """An open world (one far pillar) with a reference path, the goal 8 m ahead: 6 steps end in a timeout."""
    return World(name="test/open", cylinders=np.array([[0.0, 6.0, 0.2]]), boxes=np.zeros((0, 5)),
                 start=(0.0, 0.0, 0.0), goal=(8.0, 0.0),
                 path=np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0], [6.0, 0.0], [8.0, 0.0]]))


def _env(n: int = 2, seed: int = 7) -> VecTrainEnv:
    return VecTrainEnv(n, seed=seed, stream=STREAM, control_rate=5.0, lidar="paper", speeds=SPEEDS,
                       draw=barn_episodes([_world()], start_prob=0.5, path_frac=0.7, yaw_noise=0.5,
                                          max_steps=MAX_STEPS),
                       command=E2ECommand(SPEC, RobotSpec().max_w), observer=lambda: FrameObserver(SPEC),
                       reward=lambda: ProgressReward(1.0, -1.0, 20.0))


class HandRobot:
    """Robot ``i`` of ``_env`` written out with the lower-level pieces (no vec_env)."""

    def __init__(self, i: int, seed: int = 7):
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, i, STREAM]))
        self.world = _world()
        self.sims = TrainSims(RobotSpec(), lidar_preset("paper"), profile_preset("ideal"))
        self.rb = TrainRobotBase()

    def reset(self) -> np.ndarray:
        w, rng = self.world, self.rng
        assert int(rng.integers(1)) == 0  # the world draw (one world)
        ts = self.sims[w]
        self.from_start = reset_on_path(ts.sim, w.path_centers(), w.start, rng, start_prob=0.5, path_frac=0.7,
                                        yaw_noise=0.5)
        self.vmax = float(SPEEDS[int(rng.integers(len(SPEEDS)))])
        self.rb.begin_episode(ts, rng, w.goal, P.SUCCESS_RADIUS)
        self.stack = FrameStack(SPEC)
        return self.stack.reset(frame(SPEC, self.rb.scan, to_robot_frame(self.rb.goal, self.rb.seen_pose),
                                      np.zeros(2)))

    def step(self, a: np.ndarray):
        v, w = action_to_command(a, self.vmax, SPEC.w_scale, RobotSpec().max_w)
        status, progress = self.rb.advance(float(np.clip(v, -self.vmax, self.vmax)), float(w), control_period(5.0))
        r = progress - (status == Status.COLLISION) + 20.0 * (status == Status.SUCCESS)
        done = status is not None or self.rb.steps >= MAX_STEPS
        o = self.stack.push(frame(SPEC, self.rb.scan, to_robot_frame(self.rb.goal, self.rb.seen_pose), a))
        return o, r, status is not None, done and status is None


def test_vec_env_steps_each_robot_as_by_hand_and_auto_resets_with_the_final_observation():
    env = _env()
    hands = [HandRobot(0), HandRobot(1)]
    obs, info = env.reset()
    assert obs.shape == (2, SPEC.dim) and obs.dtype == np.float32 and info == {}
    for k, h in enumerate(hands):
        np.testing.assert_array_equal(obs[k], h.reset())
    rng = np.random.default_rng(0)
    rets = np.zeros(2)
    for t in range(MAX_STEPS + 3):
        act = rng.uniform(-1.0, 1.0, (2, 2))
        obs, rew, term, trunc, info = env.step(act)
        assert rew.dtype == np.float64 and term.dtype == trunc.dtype == bool
        ended = []
        for k, h in enumerate(hands):
            o, r, te, tr = h.step(act[k])
            np.testing.assert_array_equal(info["next_obs"][k], o)
            assert rew[k] == r and (term[k], trunc[k]) == (te, tr)
            rets[k] += r
            if te or tr:
                ended.append(k)
                np.testing.assert_array_equal(info["final_obs"][k], o)  # the observation it ended on
                np.testing.assert_array_equal(obs[k], h.reset())  # ... and already the next episode's first
                rets[k] = 0.0
            else:
                assert info["final_obs"][k] is None
                np.testing.assert_array_equal(obs[k], o)
        assert info["_final_obs"].tolist() == [k in ended for k in range(2)]
        assert [(st.length, st.status) for st in info["episodes"]] == [(MAX_STEPS, "timeout")] * len(ended)
        if t == MAX_STEPS - 1:  # the open world: both robots time out at the step limit
            assert ended == [0, 1] and trunc.all() and not term.any()
    assert env.robots[0].stats.length == 3 and env.robots[0].stats.ret == pytest.approx(rets[0])


def test_vec_env_is_seeded_per_robot():
    def roll(env, seed=None):
        out = [env.reset(seed=seed)[0]]
        rng = np.random.default_rng(1)
        for _ in range(2 * MAX_STEPS):
            o, r, *_ = env.step(rng.uniform(-1.0, 1.0, (3, 2)))
            out += [o, r[:, None].astype(np.float32)]
        return np.concatenate([x.reshape(-1) for x in out])

    a, b, c = roll(_env(3, seed=7)), roll(_env(3, seed=7)), roll(_env(3, seed=8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    env = _env(3, seed=8)
    roll(env)
    np.testing.assert_array_equal(roll(env, seed=7), a)  # reset(seed=...) re-seeds every robot


def test_vec_env_refuses_misuse():
    env = _env()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((2, 2)))
    env.reset()
    with pytest.raises(ValueError, match="2 robots"):
        env.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="whole number"):
        VecTrainEnv(1, seed=0, stream=0, control_rate=7.0, lidar="paper", speeds=SPEEDS, draw=None,
                    command=None, observer=lambda: None, reward=lambda: None)
