"""Training under a simulator profile (issue 9: retrain the learned planners with the gazebo profile on)."""

from dataclasses import replace

import numpy as np
import pytest

from barn_eval.agents.api import to_robot_frame
from barn_eval.sim.specs import RobotSpec, lidar_preset, profile_preset
from barn_eval.training.sim import TrainSim, profile_lidar
from barn_eval.worlds.world import World
from planners.drl_nsuo.obs import ObsSpec
from planners.drl_nsuo.rewards import RewardConfig
from planners.drl_nsuo.train import agent_config
from planners.drl_nsuo.train_env import make_env


def _open_world():
    return World(name="open", cylinders=np.array([[3.0, 0.0, 0.2]]), boxes=np.zeros((0, 5)),
                 start=(0.0, 0.0, 0.0), goal=(5.0, 0.0))


def _tiny_env(profile="ideal"):
    cfg = agent_config("drl_nsuo").env
    lidar = profile_lidar(profile)
    return replace(cfg, barn_fraction=0.0, n_maps=2, map_size=4.0, n_cylinders=(0, 1), n_boxes=(0, 1),
                   max_steps=40, min_goal_dist=1.5, profile=profile, lidar=lidar)


def test_to_robot_frame_by_hand():
    # robot at (1, 1) facing +y: a goal at (1, 3) is 2 m straight ahead, (0, 1) is 1 m to the right
    assert np.allclose(to_robot_frame((1.0, 3.0), (1.0, 1.0, np.pi / 2)), (2.0, 0.0))
    assert np.allclose(to_robot_frame((0.0, 1.0), (1.0, 1.0, np.pi / 2)), (0.0, 1.0))


def test_ideal_train_sim_shows_the_true_state():
    ts = TrainSim(_open_world(), RobotSpec(), lidar_preset("paper"), profile_preset("ideal"))
    ts.sim.reset()
    ts.begin(np.random.default_rng(0))  # draws nothing under ideal
    ts.sim.command(0.5, 0.3)
    for _ in range(40):
        ts.sim.step()
    scan, pose, vel = ts.observe()
    assert np.array_equal(pose, ts.sim.pose) and np.array_equal(vel, ts.sim.velocity)
    assert np.array_equal(scan, ts.sim.scan())


def test_gazebo_train_sim_shows_the_belief_and_reseeds_each_episode():
    world = _open_world()
    lidar = lidar_preset(profile_lidar("gazebo"))
    assert lidar.n_beams == 720

    def drive(rng):
        ts = TrainSim(world, RobotSpec(), lidar, profile_preset("gazebo"))
        ts.sim.reset()
        ts.begin(rng)
        for _ in range(5):
            ts.sim.command(0.5, 0.6)
            for _ in range(40):
                ts.sim.step()
        return ts.observe(), ts.sim.pose

    (scan1, pose1, _), true1 = drive(np.random.default_rng(1))
    (scan1b, pose1b, _), true1b = drive(np.random.default_rng(1))
    (scan2, _, _), _ = drive(np.random.default_rng(2))
    assert np.array_equal(scan1, scan1b) and np.array_equal(pose1, pose1b)  # reproducible from the rng
    assert not np.array_equal(scan1, scan2)  # another episode seed: other noise
    assert not np.allclose(pose1, true1, atol=1e-9)  # the policy sees the odom estimate, not the truth
    assert np.linalg.norm(pose1[:2] - true1[:2]) < 0.5  # ... which is close to it


def test_gazebo_vec_env_is_seeded_and_uses_the_ust10():
    cfg = _tiny_env("gazebo")
    spec = ObsSpec(n_beams=720)

    def roll(seed):
        env = make_env(cfg, spec, RewardConfig(), 2, seed=seed)
        obs = [env.reset()[0]]
        rng = np.random.default_rng(0)
        for _ in range(30):
            obs.append(env.step(rng.uniform(-1, 1, (2, 2)))[0])
        return np.array(obs), env

    (o1, env), (o2, _), (o3, _) = roll(5), roll(5), roll(6)
    assert np.array_equal(o1, o2) and not np.array_equal(o1, o3)
    assert all(r.profile.name == "gazebo" for r in env.robots)
    assert env.robots[0].lidar.n_beams == 720


def test_a_profile_with_its_own_lidar_refuses_another():
    with pytest.raises(ValueError, match="ust10"):
        replace(agent_config("drl_nsuo").env, profile="gazebo")  # still the paper's LiDAR
    with pytest.raises(KeyError, match="valid profiles"):
        replace(agent_config("drl_nsuo").env, profile="mujoco")


def test_train_cli_profile_sets_the_profile_and_its_lidar():
    from barn_eval.cli.train import UserError, build_config
    from barn_eval.training.trainers import get

    cfg = build_config(get("ipaprec"), profile="gazebo")
    assert cfg.env.profile == "gazebo" and cfg.env.lidar == "ust10" and cfg.obs.n_beams == 720
    assert build_config(get("ipaprec")).env.profile == "ideal"
    with pytest.raises(UserError, match="valid profiles"):
        build_config(get("ipaprec"), profile="mujoco")
    e2e = build_config(get("e2e"), profile="gazebo")
    assert e2e.worlds.profile == "gazebo" and e2e.lidar == "ust10"


def test_e2e_training_robot_under_gazebo():
    from barn_eval.training.vec_env import VecTrainEnv
    from barn_eval.training.worlds import barn_episodes
    from planners.e2e.obs import E2ECommand, E2EObsSpec, FrameObserver
    from planners.e2e.rewards import ProgressReward

    w = _open_world()
    w = World(name=w.name, cylinders=w.cylinders, boxes=w.boxes, start=w.start, goal=w.goal,
              path=np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0], [5.0, 0.0]]))
    spec = E2EObsSpec()

    def env(lidar):
        return VecTrainEnv(1, seed=0, stream=0xE2E, control_rate=5.0, lidar=lidar, profile="gazebo", speeds=(1.0,),
                           draw=barn_episodes([w], start_prob=1.0, path_frac=0.7, yaw_noise=0.5, max_steps=50),
                           command=E2ECommand(spec, RobotSpec().max_w), observer=lambda: FrameObserver(spec),
                           reward=lambda: ProgressReward(1.0, -1.0, 20.0))

    e = env("ust10")
    e.reset()
    for _ in range(5):
        e.step(np.array([[0.5, 0.2]]))
    nav = e.robots[0]
    assert not np.allclose(nav.seen_pose, nav.sim.pose, atol=1e-9)
    assert np.allclose(nav.goal_robot(), to_robot_frame(nav.goal, nav.seen_pose))
    with pytest.raises(ValueError, match="ust10"):
        env("paper")


def test_gazebo_trained_planners_load_their_own_weights_folder():
    from barn_eval.agents.weights import WeightsError
    from planners.drl_nsuo.planner import WEIGHTS_DIR, DRLNSUOGazeboPlanner, IPAPRecGazeboPlanner

    for cls, agent in ((DRLNSUOGazeboPlanner, "drl_nsuo"), (IPAPRecGazeboPlanner, "ipaprec")):
        assert cls.agent == agent and cls.trained_profile == "gazebo"
        path = WEIGHTS_DIR / "gazebo" / f"{agent}.pt"
        if path.is_file():
            assert cls().weights_path == path
        else:
            with pytest.raises(WeightsError, match="--profile gazebo"):
                cls()
