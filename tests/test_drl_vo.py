"""DRL-VO-style planner: observation pieces, reward, determinism, learning, shipped weights."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from barn_eval.agents.api import EpisodeContext, TrackedObstacle
from barn_eval.sim.specs import RobotSpec, lidar_preset
from barn_eval.training.worlds import WorldsConfig
from barn_eval.worlds.world import World
from planners.drl_vo import DRLVOConfig, DRLVOPlanner, WeightsError
from planners.drl_vo.obs import (
    DRLVOObsSpec,
    ScanHistory,
    action_to_command,
    best_free_heading,
    pure_pursuit,
    sector_features,
    velocity_maps,
)
from planners.drl_vo.rewards import RewardConfig, step_reward
from planners.drl_vo.train import PPOConfig, TrainConfig, train

SHIPPED = Path(__file__).resolve().parents[1] / "planners" / "drl_vo" / "weights" / "drl_vo.pt"


def test_sector_features_hand_values():
    spec = DRLVOObsSpec(n_sectors=3, range_clip=10.0)
    f = sector_features(spec, np.array([1.0, 3.0, 2.0, 2.0, 20.0, 4.0]))
    # sector mins 1, 2, 4 and means 2, 2, (10 + 4) / 2 = 7 (20 m clipped at 10), divided by 10
    np.testing.assert_allclose(f, [[0.1, 0.2, 0.4], [0.2, 0.2, 0.7]])
    h = ScanHistory(DRLVOObsSpec(n_scans=2, n_sectors=3))
    np.testing.assert_allclose(h.push(f), np.concatenate([f.ravel(), f.ravel()]))
    g = f + 1
    np.testing.assert_allclose(h.push(g), np.concatenate([f.ravel(), g.ravel()]))


def test_velocity_maps_hand_case():
    spec = DRLVOObsSpec()  # 20 x 20 cells of 0.5 m, 10 m ahead
    pose = np.array([0.0, 0.0, math.pi / 2])  # facing world +y
    assert not velocity_maps(spec, (), pose).any()
    t = TrackedObstacle(position=np.array([0.0, 2.0]), velocity=np.array([1.0, 0.0]), radius=0.3)
    m = velocity_maps(spec, (t,), pose)
    # 2 m ahead, on the heading line -> row 4, column 10; world +x is the robot's right: (0, -1) m/s / 2
    assert m.shape == (2, 20, 20)
    assert np.count_nonzero(np.abs(m[1]) > 1e-12) == 1 and m[1, 4, 10] == pytest.approx(-0.5)
    np.testing.assert_allclose(m[0], 0.0, atol=1e-12)
    behind = TrackedObstacle(position=np.array([0.0, -2.0]), velocity=np.array([1.0, 0.0]), radius=0.3)
    assert not velocity_maps(spec, (behind,), pose).any()


def test_pure_pursuit_subgoal():
    path = np.column_stack([np.arange(0, 10.5, 0.5), np.zeros(21)])
    np.testing.assert_allclose(pure_pursuit(path, np.array([1.0, 0.2, 0.0]), 2.0), [2.0, -0.2])
    np.testing.assert_allclose(pure_pursuit(path, np.array([9.5, 0.0, 0.0]), 2.0), [0.5, 0.0])
    # robot frame: facing +y, the path (along +x) lies to the right
    np.testing.assert_allclose(pure_pursuit(path, np.array([1.0, 0.0, math.pi / 2]), 2.0), [0.0, -2.0],
                               atol=1e-12)


def test_velocity_obstacle_heading():
    assert best_free_heading(0.3, [], 1.0) == 0.3
    # a static obstacle 2 m ahead: cone half-angle asin(0.9 + 0.1) / 2) = 30 deg blocks heading 0;
    # the closest free sample of 60 (6 deg apart) is +-30 or +-36 deg
    h = best_free_heading(0.0, [(np.array([2.0, 0.0]), np.zeros(2), 0.1)], 1.0)
    assert math.radians(30) - 1e-9 <= abs(h) <= math.radians(36) + 1e-9
    # the same obstacle moving away faster than the robot blocks nothing
    assert best_free_heading(0.0, [(np.array([2.0, 0.0]), np.array([2.0, 0.0]), 0.1)], 1.0) == 0.0


def test_reward_hand_values():
    cfg = RewardConfig(scale=1.0, heading_penalty_only=False)  # DRL-VO's own form
    r = step_reward(cfg, 20.0, reached=False, crashed=False, truncated=False, dist_then=5.0, dist_now=4.5,
                    min_range=0.5, w=1.5, d_theta=0.0)
    assert r == pytest.approx(3.2 * 0.5 - 0.2 * 0.4 - 0.1 * 1.5 + 0.6 * math.pi / 6)
    # at 5 Hz every per-step term is 4x (the same value per second)
    r5 = step_reward(cfg, 5.0, reached=False, crashed=False, truncated=False, dist_then=5.0, dist_now=4.5,
                     min_range=0.5, w=1.5, d_theta=0.0)
    assert r5 == pytest.approx(4 * r)
    # the default clips the heading term at 0: facing the free heading earns nothing, facing away costs
    clipped = RewardConfig(scale=1.0)
    assert step_reward(clipped, 20.0, reached=False, crashed=False, truncated=False, dist_then=5.0,
                       dist_now=5.0, min_range=2.0, w=0.0, d_theta=0.0) == 0.0
    assert step_reward(clipped, 20.0, reached=False, crashed=False, truncated=False, dist_then=5.0,
                       dist_now=5.0, min_range=2.0, w=0.0, d_theta=math.pi / 2) == pytest.approx(
        0.6 * (math.pi / 6 - math.pi / 2))
    g = step_reward(cfg, 20.0, reached=True, crashed=False, truncated=False, dist_then=1.0, dist_now=1.0,
                    min_range=2.0, w=0.0, d_theta=math.pi / 6)
    assert g == pytest.approx(20.0)
    c = step_reward(RewardConfig(), 20.0, reached=False, crashed=True, truncated=False, dist_then=1.0,
                    dist_now=1.0, min_range=2.0, w=0.0, d_theta=math.pi / 6)
    assert c == pytest.approx(-2.0)  # scale 0.1
    assert RewardConfig().window(5.0) == 2 and RewardConfig().window(20.0) == 10
    assert action_to_command(np.array([-1.0, 1.0]), 0.5, 2.0) == (0.0, 2.0)
    assert action_to_command(np.array([1.0, -3.0]), 0.5, 2.0) == (0.5, -2.0)


def open_world(yaw: float) -> World:
    return World(name="test/open", cylinders=np.zeros((0, 3)), start=np.array([0.0, 0.0, yaw]),
                 goal=np.array([4.0, 0.0]))


def _tiny(steps: int, seed: int = 0, epochs: int = 4) -> TrainConfig:
    return TrainConfig(ppo=PPOConfig(total_steps=steps, n_envs=4, n_steps=64, max_steps=40, epochs=epochs,
                                     batch_size=64, lr=1e-3),
                       worlds=WorldsConfig(speeds=(1.0,)), hidden=64, seed=seed, save_every=0)


@pytest.mark.slow
def test_seeded_short_training_is_deterministic():
    w = [open_world(0.0)]
    a = train(_tiny(256, epochs=2), None, worlds=w, log=lambda s: None)
    b = train(_tiny(256, epochs=2), None, worlds=w, log=lambda s: None)
    for k in a["model"]:
        assert np.array_equal(a["model"][k].numpy(), b["model"][k].numpy()), k
    assert [e.ret for e in a["episodes"]] == [e.ret for e in b["episodes"]]
    assert a["rows"][-1]["return_mean"] == b["rows"][-1]["return_mean"]


@pytest.mark.slow
def test_smoke_training_improves_return():
    s = train(_tiny(2560), None, worlds=[open_world(math.pi / 2)], log=lambda s: None)
    rows = s["rows"]
    assert rows[-1]["return_mean"] > rows[0]["return_mean"] + 1.0, [r["return_mean"] for r in rows]


def test_missing_and_corrupt_weights_are_clear_errors(tmp_path):
    with pytest.raises(WeightsError, match=r"nope\.pt.*barn-eval train drl_vo"):
        DRLVOPlanner(DRLVOConfig(weights=str(tmp_path / "nope.pt")))
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00garbage")
    p = DRLVOPlanner(DRLVOConfig(weights=str(bad)))
    ctx = EpisodeContext(seed=0, max_speed=0.5, robot=RobotSpec(), lidar=lidar_preset("paper"),
                         goal=np.array([0.0, 3.0]))
    with pytest.raises(WeightsError, match=r"not a barn-eval weights file: .*bad\.pt \(not a PyTorch file.*barn-eval train drl_vo"):
        p.reset(ctx)


@pytest.mark.skipif(not SHIPPED.is_file(), reason="no shipped weights yet")
def test_shipped_weights_drive_an_easy_world_to_the_goal():
    from barn_eval.episode.loop import run_episode
    from barn_eval.worlds.world import resolve_world_set

    planner = DRLVOPlanner()
    assert planner.uses_global_path and planner.wants_tracks and planner.learned
    res = run_episode(resolve_world_set("barn300").load(0), planner, max_speed=0.5, seed=0)
    assert res.status.value == "success", res
