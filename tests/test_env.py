"""BarnNav-v0: check_env, Gymnasium semantics, seeded determinism, pluggable reward, vector form."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import barn_eval  # noqa: F401  (registers the env)
from barn_eval.envs.barn_nav import BarnNavEnv, EnvConfig, make_vector_env
from barn_eval.protocol import Status
from barn_eval.sim.testworlds import corridor_world, cylinder_field, sealed_world, wall_world

WORLDS = (corridor_world(), cylinder_field(100, seed=1), cylinder_field(100, seed=2))


OBSERVATION_FORMS = ("dict", "flat")  # every EnvConfig.observation the env accepts
ENV_IDS = sorted(k for k in gym.registry if k.startswith("barn_eval/"))


def test_observation_forms_are_all_checked():
    """OBSERVATION_FORMS is the env's full list: any other form is refused."""
    assert ENV_IDS == ["barn_eval/BarnNav-v0"]
    for form in OBSERVATION_FORMS:
        EnvConfig(worlds=WORLDS, observation=form)
    with pytest.raises(ValueError, match="'dict' or 'flat'"):
        EnvConfig(worlds=WORLDS, observation="image")


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
@pytest.mark.parametrize("observation", OBSERVATION_FORMS)
def test_check_env_without_warnings(env_id, observation, render_mode):
    env = gym.make(env_id, config=EnvConfig(worlds=WORLDS, observation=observation), render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    if render_mode == "rgb_array":
        img = env.unwrapped.render()
        assert img.shape[2] == 3 and img.dtype == np.uint8


@pytest.mark.parametrize("observation", OBSERVATION_FORMS)
def test_check_env_on_a_world_set(observation):
    """The env as a user makes it from a world set by name (here two worlds of the training set)."""
    env = gym.make("barn_eval/BarnNav-v0", world_set="train", world_ids=(0, 1), observation=observation)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_terminated_at_goal_and_on_contact_truncated_at_limit():
    full_ahead = np.array([1.0, 0.0], np.float32)  # v = max_speed, w = 0
    env = BarnNavEnv(EnvConfig(worlds=(corridor_world(),), max_speed=2.0))
    env.reset(seed=0)
    rewards, n = [], 0
    while True:
        obs, r, term, trunc, info = env.step(full_ahead)
        rewards.append(r)
        n += 1
        if term or trunc:
            break
    assert term and not trunc and info["status"] == Status.SUCCESS.value and rewards[-1] == 10.0
    assert 20 <= n <= 26  # 9 m at 2 m/s = 4.5 s of 0.2 s control steps
    # progress rewards sum to 10 m minus the distance before the last step (which covers <= 0.4 m)
    assert 8.6 - 1e-9 <= sum(rewards[:-1]) < 9.0

    env = BarnNavEnv(EnvConfig(worlds=(wall_world(2.0),), max_speed=2.0))
    env.reset(seed=0)
    for _ in range(50):
        _, r, term, trunc, info = env.step(full_ahead)
        if term or trunc:
            break
    assert term and info["status"] == Status.COLLISION.value and r == -10.0

    env = BarnNavEnv(EnvConfig(worlds=(sealed_world(),), max_episode_steps=7))
    env.reset(seed=0)
    stop = np.array([-1.0, 0.0], np.float32)  # v = 0
    for k in range(7):
        _, _, term, trunc, info = env.step(stop)
        assert not term
        assert trunc == (k == 6)
    assert info["status"] == Status.TIMEOUT.value


def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs["scan"].copy(), info["world_id"])]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs["scan"].copy(), r, term, trunc, info["pose"].copy()))
        if term or trunc:
            break
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            assert np.array_equal(u, v)


def test_reset_seed_fully_determines_the_episode():
    cfg = EnvConfig(worlds=WORLDS, lidar="ust10")  # noisy LiDAR: the noise stream must be seeded too
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, (40, 2)).astype(np.float32)
    e1, e2 = BarnNavEnv(cfg), BarnNavEnv(cfg)
    a = _rollout(e1, 11, actions)
    _rollout(e1, 5, actions)  # a different episode in between must not matter
    b = _rollout(e1, 11, actions)
    c = _rollout(e2, 11, actions)
    _same(a, b)
    _same(a, c)
    worlds = {_rollout(e1, s, actions[:1])[0][1] for s in range(12)}
    assert len(worlds) == 3  # the seed draws the world


def test_world_id_option_and_bad_input():
    env = BarnNavEnv(EnvConfig(worlds=WORLDS))
    _, info = env.reset(seed=0, options={"world_id": 2})
    assert info["world_id"] == 2 and info["world"] == WORLDS[2].name
    with pytest.raises(KeyError, match="world_id 9"):
        env.reset(options={"world_id": 9})
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="observation"):
        EnvConfig(worlds=WORLDS, observation="image")
    with pytest.raises(KeyError, match="unknown LiDAR preset"):
        EnvConfig(worlds=WORLDS, lidar="nope")
    with pytest.raises(ValueError, match="max_speed"):
        EnvConfig(worlds=WORLDS, max_speed=0.0)


def test_pluggable_reward_sees_change_rate():
    seen = []

    def reward(r):
        seen.append(r)
        return r.change_rate

    env = BarnNavEnv(EnvConfig(worlds=(wall_world(3.0),), reward=reward))
    env.reset(seed=0)
    _, rew, _, _, info = env.step(np.array([1.0, 0.0], np.float32))
    assert rew == info["change_rate"] == seen[-1].change_rate
    assert rew < 1.0  # driving at a wall shrinks the free space: v_c < c1
    assert seen[-1].goal_dist < seen[-1].goal_dist_prev


def test_vector_env_matches_single_envs():
    cfg = EnvConfig(worlds=WORLDS, observation="flat")
    venv = make_vector_env(3, cfg)
    obs, _ = venv.reset(seed=100)
    acts = np.tile(np.array([[0.5, 0.1]], np.float32), (3, 1))
    for _ in range(5):
        obs, rew, term, trunc, _ = venv.step(acts)
    for i in range(3):
        e = BarnNavEnv(cfg)
        o, _ = e.reset(seed=100 + i)
        for _ in range(5):
            o, r, *_ = e.step(acts[i])
        assert np.array_equal(o, obs[i]) and r == rew[i]
    venv.close()


def test_default_world_set_loads_lazily():
    env = gym.make("barn_eval/BarnNav-v0", world_set="barn300", world_ids=(0, 6))
    obs, info = env.reset(seed=0)
    assert info["world_id"] in (0, 6) and obs["scan"].shape == (1080,)
    env.close()
