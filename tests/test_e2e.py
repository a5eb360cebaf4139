"""E2E (the challenge's TD3 baseline): observation, determinism, learning, shipped weights."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from barn_eval.agents.api import EpisodeContext, Observation
from barn_eval.sim.specs import RobotSpec, lidar_preset
from barn_eval.training.worlds import WorldsConfig
from barn_eval.worlds.world import World
from planners.e2e import E2EConfig, E2EPlanner, WeightsError
from planners.e2e.obs import E2EObsSpec, FrameStack, action_to_command, frame, pool_min
from planners.e2e.train import TD3Config, TrainConfig, train

SHIPPED = Path(__file__).resolve().parents[1] / "planners" / "e2e" / "weights" / "e2e.pt"


def open_world(goal=(3.0, 0.0)) -> World:
    """No obstacles: the goal 3 m ahead of the start."""
    return World(name="test/open", cylinders=np.zeros((0, 3)), start=np.array([0.0, 0.0, 0.0]),
                 goal=np.array(goal))


def test_pool_min_and_frame_hand_values():
    r = np.array([4.0, 1.0, 2.0, 9.0, 3.0, 6.0])
    assert pool_min(r, 3).tolist() == [1.0, 2.0, 3.0]
    spec = E2EObsSpec(n_sectors=3, n_frames=2)
    # ranges: sector mins 1, 2, 3 -> 2 r / 5 - 1 = -0.6, -0.2, 0.2; goal (3, 4) m has norm 5 -> (0.6, 0.8)
    f = frame(spec, r, np.array([3.0, 4.0]), np.array([0.5, -2.0]))
    assert f.dtype == np.float32 and f.shape == (spec.frame_dim,) == (7,)
    np.testing.assert_allclose(f, [-0.6, -0.2, 0.2, 0.6, 0.8, 0.5, -1.0], atol=1e-6)
    # a far goal is clipped to norm 5 m -> unit vector; ranges beyond 5 m read +1
    f = frame(spec, np.full(6, 30.0), np.array([0.0, -40.0]), np.zeros(2))
    np.testing.assert_allclose(f, [1, 1, 1, 0, -1, 0, 0], atol=1e-6)
    with pytest.raises(ValueError, match="at least 3 beams"):
        frame(spec, np.ones(2), np.zeros(2), np.zeros(2))


def test_frame_stack_and_action_mapping():
    spec = E2EObsSpec(n_sectors=1, n_frames=3)
    st = FrameStack(spec)
    a, b = np.arange(5, dtype=np.float32), np.arange(5, 10, dtype=np.float32)
    np.testing.assert_array_equal(st.reset(a), np.concatenate([a, a, a]))
    np.testing.assert_array_equal(st.push(b), np.concatenate([a, a, b]))
    assert spec.dim == 15
    assert action_to_command(np.array([1.0, 1.0]), 0.5, 3.14, 4.0) == (0.5, 3.14)
    assert action_to_command(np.array([-1.0, -2.0]), 1.0, 3.14, 3.0) == (-0.5, -3.0)
    assert action_to_command(np.array([0.0, 0.0]), 1.0, 3.14, 4.0) == (0.25, 0.0)


def _tiny(steps: int, seed: int = 0, **kw) -> TrainConfig:
    td3 = dict(total_steps=steps, n_envs=4, max_steps=30, learning_starts=200, batch_size=64,
               hidden=(64, 64), buffer_size=20_000)
    td3.update(kw)
    return TrainConfig(td3=TD3Config(**td3), worlds=WorldsConfig(speeds=(1.0,)),
                       obs=E2EObsSpec(n_sectors=8), seed=seed, log_every=400, save_every=0)


def test_seeded_short_training_is_deterministic():
    w = [open_world()]
    a = train(_tiny(300), None, worlds=w, log=lambda s: None)
    b = train(_tiny(300), None, worlds=w, log=lambda s: None)
    c = train(_tiny(300, seed=1), None, worlds=w, log=lambda s: None)
    assert a["updates"] > 0
    for k in a["actor"]:
        assert np.array_equal(a["actor"][k].numpy(), b["actor"][k].numpy()), k
    assert any(not np.array_equal(a["actor"][k].numpy(), c["actor"][k].numpy()) for k in a["actor"])
    assert [e.ret for e in a["episodes"]] == [e.ret for e in b["episodes"]]


@pytest.mark.slow
def test_smoke_training_improves_return():
    s = train(_tiny(3200, learning_starts=400), None, worlds=[open_world()], log=lambda s: None)
    eps = s["episodes"]
    first = np.mean([e.ret for e in eps[:20]])
    last = np.mean([e.ret for e in eps[-20:]])
    assert last > first + 5.0, (first, last)
    assert sum(e.status == "success" for e in eps[-20:]) >= 15


def test_missing_and_corrupt_weights_are_clear_errors(tmp_path):
    with pytest.raises(WeightsError, match=r"nope\.pt.*barn-eval train e2e"):
        E2EPlanner(E2EConfig(weights=str(tmp_path / "nope.pt")))
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    p = E2EPlanner(E2EConfig(weights=str(bad)))
    ctx = EpisodeContext(seed=0, max_speed=0.5, robot=RobotSpec(), lidar=lidar_preset("paper"),
                         goal=np.array([0.0, 3.0]))
    with pytest.raises(WeightsError, match=r"not a barn-eval weights file: .*bad\.pt \(not a PyTorch file.*barn-eval train e2e"):
        p.reset(ctx)


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped weights yet")
def test_shipped_weights_drive_an_easy_world_to_the_goal():
    from barn_eval.episode.loop import run_episode
    from barn_eval.worlds.world import resolve_world_set

    planner = E2EPlanner()
    assert planner.uses_global_path is False and planner.learned and planner.control_rate == 5.0
    res = run_episode(resolve_world_set("barn300").load(0), planner, max_speed=0.5, seed=0)
    assert res.status.value == "success", res
    assert res.time_s < 40.0


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped weights yet")
def test_planner_observation_matches_the_trainer_frame():
    planner = E2EPlanner()
    lid = lidar_preset("paper")
    ctx = EpisodeContext(seed=0, max_speed=0.5, robot=RobotSpec(), lidar=lid, goal=np.array([0.0, 3.0]))
    planner.reset(ctx)
    ranges = np.linspace(0.2, 8.0, lid.n_beams)
    obs = Observation(ranges=ranges, angles=lid.angles, pose=np.array([0.0, 0.0, math.pi / 2]),
                      velocity=np.zeros(2), goal=ctx.goal, goal_robot=np.array([3.0, 0.0]), time=0.0)
    x = planner.observe(obs)
    f = frame(planner._spec, ranges, np.array([3.0, 0.0]), np.zeros(2))
    np.testing.assert_array_equal(x, np.tile(f, planner._spec.n_frames))
    v, w = planner.act(obs)
    assert -0.25 - 1e-9 <= v <= 0.5 + 1e-9 and abs(w) <= 3.14 + 1e-9
