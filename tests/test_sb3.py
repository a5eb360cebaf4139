"""Stable-Baselines3's SAC trains on BarnNav-v0 as registered (no wrapper of ours), in both observation forms.

stable-baselines3 is a dev-only dependency (the ``dev`` extra); without it these tests are skipped.
"""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import barn_eval  # noqa: F401  (registers barn_eval/BarnNav-v0)
from barn_eval.envs.barn_nav import EnvConfig
from barn_eval.sim.testworlds import corridor_world, cylinder_field

sb3 = pytest.importorskip("stable_baselines3", reason="stable-baselines3 (dev extra) not installed")
torch = pytest.importorskip("torch")

WORLDS = (corridor_world(), cylinder_field(100, seed=1))
POLICY = {"flat": "MlpPolicy", "dict": "MultiInputPolicy"}


def _make(observation):
    return gym.make("barn_eval/BarnNav-v0", config=EnvConfig(worlds=WORLDS, observation=observation,
                                                             max_episode_steps=60))


@pytest.mark.parametrize("observation", sorted(POLICY))
def test_sb3_env_checker_passes(observation):
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(_make(observation), warn=True)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("observation", sorted(POLICY))
@pytest.mark.slow
def test_sac_trains_a_few_hundred_steps(observation):
    threads = torch.get_num_threads()  # ~2-3 s each: not marked slow
    torch.set_num_threads(1)  # small nets: threads only contend on a shared machine
    try:
        env = _make(observation)
        model = sb3.SAC(POLICY[observation], env, learning_starts=100, batch_size=64, buffer_size=2_000,
                        policy_kwargs={"net_arch": [64, 64]}, seed=0, device="cpu", verbose=0)
        before = [p.detach().clone() for p in model.policy.actor.parameters()]
        model.learn(total_timesteps=300)
        assert model.num_timesteps == 300
        assert model._n_updates == 200  # one gradient step per env step after learning_starts
        after = list(model.policy.actor.parameters())
        assert any(not torch.equal(a, b) for a, b in zip(before, after))  # the actor learned something
        obs, _ = env.reset(seed=0)
        action, _ = model.predict(obs, deterministic=True)
        assert env.action_space.contains(action.astype(np.float32))
        _, reward, *_ = env.step(action)
        assert np.isfinite(reward)
    finally:
        torch.set_num_threads(threads)
