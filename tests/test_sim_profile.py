"""Simulator profiles: each effect of `gazebo` on a hand-computed case, and `ideal` unchanged."""

import math

import numpy as np
import pytest

from barn_eval import protocol as P
from barn_eval.agents.api import Planner, PlannerConfig
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.sim import SimError, Simulator
from barn_eval.sim.robot import SkidSteerBase
from barn_eval.sim.specs import PROFILES, RobotSpec, SimProfile, lidar_preset, profile_preset
from barn_eval.sim.testworlds import corridor_world, cylinder_field
from barn_eval.worlds.world import World

IDEAL = profile_preset("ideal")
GAZEBO = profile_preset("gazebo")
# every effect of `gazebo` turned off
ALL_OFF = dict(body=None, lidar=None, lag_v_s=None, lag_w_s=None, turn_slip=0.0, odometry=False, wheel_slip=0.0,
               gyro_noise=0.0, gyro_drift=0.0, scan_rate_hz=None, plan_latency_s=0.0, period_jitter_s=0.0,
               icr_offset_m=0.0, drive_noise=0.0, heading_noise=0.0, heading_drift=0.0, wheel_mu=None)
FAST = RobotSpec(max_acc=1e6, max_alpha=1e6)  # the limiter passes any command at once


class GoalSeeker(Planner):
    name = "test_goal_seeker"

    def act(self, obs):
        b = obs.goal_bearing
        return self.ctx.max_speed * max(0.0, math.cos(b)), 2.0 * b


def _empty_world() -> World:
    return World(name="empty", cylinders=np.zeros((0, 3)), boxes=np.zeros((0, 5)), start=(0.0, 0.0, 0.0),
                 goal=(50.0, 0.0), path=np.array([[0.0, 0.0], [50.0, 0.0]]))


def test_profiles_listed_and_unknown_name_lists_them():
    assert set(PROFILES) == {"ideal", "gazebo"}
    with pytest.raises(KeyError, match="ideal, gazebo"):
        profile_preset("gazbo")


@pytest.mark.parametrize("field,value,match", [
    ("lag_v_s", 0.0, r"lag_v_s must be in \(0, 5\]"),
    ("lag_w_s", -0.1, r"lag_w_s must be in \(0, 5\]"),
    ("turn_slip", 1.0, r"turn_slip must be in \[0, 1\)"),
    ("wheel_slip", -0.01, r"wheel_slip must be in \[0, 1\)"),
    ("gyro_noise", -1e-3, r"gyro_noise must be in \[0, 1\]"),
    ("plan_latency_s", float("nan"), r"plan_latency_s must be in \[0, 1\]"),
    ("period_jitter_s", -0.01, r"period_jitter_s must be in \[0, 1\]"),
    ("icr_offset_m", 0.3, r"icr_offset_m must be in \[-0.2, 0.2\]"),
    ("drive_noise", -0.1, r"drive_noise must be in \[0, 0.5\]"),
    ("drive_noise_tau_s", 0.0, r"drive_noise_tau_s must be in \(0, 100\]"),
])
def test_out_of_range_fields_are_refused_naming_field_and_range(field, value, match):
    with pytest.raises(ValueError, match=match):
        GAZEBO.replace(**{field: value})


def test_unknown_field_is_refused():
    with pytest.raises(ValueError, match="no field 'lagg'"):
        GAZEBO.replace(lagg=0.1)


def test_gazebo_sources():
    # the Jackal's collision body: chassis 0.42 x 0.31 and four 0.196 x 0.04 wheels at (+-0.131, +-0.1878)
    body = np.array(GAZEBO.body)
    assert body[0].tolist() == [0.0, 0.0, 0.42, 0.31]
    assert sorted(map(tuple, np.round(body[1:, :2], 6))) == sorted(
        (sx * 0.131, sy * 0.187795) for sx in (1, -1) for sy in (1, -1))
    assert np.allclose(body[1:, 2:], [0.196, 0.04])
    ust = lidar_preset("ust10")
    assert (ust.n_beams, ust.range_min, ust.range_max, ust.offset_x) == (720, 0.1, 30.0, 0.055)
    assert math.isclose(ust.fov, math.radians(270))
    assert GAZEBO.lidar == "ust10" and GAZEBO.odometry and GAZEBO.scan_rate_hz == 50.0


def test_lag_step_response_is_first_order():
    tau = 0.1
    base = SkidSteerBase(FAST, P.PHYSICS_DT, SimProfile("t", lag_v_s=tau, lag_w_s=2 * tau))
    base.reset(0.0, 0.0, 0.0)
    for k in range(1, 31):
        base.command(1.0, 1.0)
        base.step()
        t = k * P.PHYSICS_DT
        assert base.wheel_v == pytest.approx(1.0 - math.exp(-t / tau), abs=1e-12)
        assert base.wheel_w == pytest.approx(1.0 - math.exp(-t / (2 * tau)), abs=1e-12)


def test_turn_slip_circle_and_wheel_odometry_drift():
    """v = 0.5, w = 1 commanded with a 20 % turning slip: the body drives a circle of radius
    0.5 / 0.8; wheel-only odometry (gyro weight 0) believes the circle of radius 0.5."""
    prof = SimProfile("t", turn_slip=0.2, odometry=True, gyro_weight=0.0)
    sim = Simulator(_empty_world(), FAST, lidar_preset("paper"), profile=prof)
    sim.reset()
    n = 300
    for _ in range(n):
        sim.command(0.5, 1.0)
        sim.step()
    t = n * P.PHYSICS_DT
    for (x, y, yaw), w in ((tuple(sim.pose), 0.8), ((sim._odom.x, sim._odom.y, sim._odom.yaw), 1.0)):
        r = 0.5 / w
        assert x == pytest.approx(r * math.sin(w * t), abs=1e-9)
        assert y == pytest.approx(r * (1 - math.cos(w * t)), abs=1e-9)
        assert yaw == pytest.approx(w * t, abs=1e-9)
    # the drift: believed minus true position after 3 s
    drift = math.hypot(sim._odom.x - sim.pose[0], sim._odom.y - sim.pose[1])
    assert drift > 0.3
    # a perfect gyro (weight 1, no noise) tracks the true yaw, so the same run does not drift
    sim2 = Simulator(_empty_world(), FAST, lidar_preset("paper"), profile=prof.replace(gyro_weight=1.0))
    sim2.reset()
    for _ in range(n):
        sim2.command(0.5, 1.0)
        sim2.step()
    assert np.allclose([sim2._odom.x, sim2._odom.y, sim2._odom.yaw], sim2.pose, atol=1e-12)


def test_gyro_noise_scales_to_the_sample_rate():
    """Integrated gyro noise is an angle random walk of variance sigma^2 / f per second."""
    prof = SimProfile("t", odometry=True, gyro_noise=0.05, imu_rate_hz=50.0)
    finals = []
    for seed in range(200):
        sim = Simulator(_empty_world(), FAST, lidar_preset("paper"), profile=prof, seed=seed)
        sim.reset()
        for _ in range(100):  # 1 s standing still
            sim.step()
        finals.append(sim._odom.yaw)
    std = float(np.std(finals))
    assert std == pytest.approx(0.05 / math.sqrt(50.0), rel=0.15)


def test_command_latency():
    prof = SimProfile("t", plan_latency_s=0.03)
    sim = Simulator(_empty_world(), FAST, lidar_preset("paper"), profile=prof)
    sim.reset()
    sim.command(0.5, 0.0)
    vs = []
    for _ in range(5):
        sim.step()
        vs.append(sim.velocity[0])
    assert vs == [0.0, 0.0, 0.0, 0.5, 0.5]


def test_scan_age_uses_the_pose_of_the_last_lidar_update():
    prof = SimProfile("t", scan_rate_hz=50.0)  # a scan every 2 physics steps
    sim = Simulator(corridor_world(), FAST, lidar_preset("paper"), profile=prof, seed=3)
    sim.reset()
    poses, scans = [], []
    for _ in range(6):
        sim.command(1.0, 0.5)
        sim.step()
        poses.append(sim.pose.copy())
        scans.append(sim.observe()[0])
    cyl, box = sim._obstacle_arrays()
    phase = sim._scan_phase
    for k in range(1, 6):  # step index k + 1 after k + 1 steps
        age = (k + 1 - phase) % 2
        src = poses[k - age]
        assert np.array_equal(scans[k], sim.lidar.scan(*src, cyl, box))


def test_icr_offset_swings_the_centre_round_the_centre_of_rotation():
    """In-place rotation (v = 0, w = 1) with the centre of rotation d = 0.1 m ahead: after a quarter turn
    the base centre, which starts at the origin heading +x, has swung round P = (d, 0) to (d, -d); wheel
    odometry (no gyro) believes it never moved."""
    d = 0.1
    prof = SimProfile("t", icr_offset_m=d, odometry=True, gyro_weight=0.0)
    sim = Simulator(_empty_world(), FAST, lidar_preset("paper"), profile=prof)
    sim.reset()
    n = int(round((math.pi / 2) / P.PHYSICS_DT))  # w = 1 rad/s for pi/2 s
    for _ in range(n):
        sim.command(0.0, 1.0)
        sim.step()
    yaw = n * P.PHYSICS_DT
    x, y, th = sim.pose
    assert th == pytest.approx(yaw, abs=1e-9)
    assert x == pytest.approx(d - d * math.cos(yaw), abs=2e-3)  # first-order slide per 0.01 s step
    assert y == pytest.approx(-d * math.sin(yaw), abs=2e-3)
    assert math.hypot(x - d, y) == pytest.approx(d, abs=1e-3)  # on the circle round P
    assert (sim._odom.x, sim._odom.y) == (0.0, 0.0)


def test_drive_noise_is_seeded_zero_mean_and_off_by_default():
    prof = SimProfile("t", drive_noise=0.2, drive_noise_tau_s=0.2)

    def speeds(seed):
        sim = Simulator(_empty_world(), FAST, lidar_preset("paper"), profile=prof, seed=seed)
        sim.reset()
        out = []
        for _ in range(3000):
            sim.command(0.5, 0.0)
            sim.step()
            out.append(sim.velocity[0])
        return np.array(out)

    a, b, c = speeds(1), speeds(1), speeds(2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)  # reproducible from the seed, new per seed
    rel = a / 0.5 - 1.0
    assert abs(rel.mean()) < 0.06 and 0.1 < rel.std() < 0.3  # a zero-mean disturbance of about 0.2
    lag1 = np.corrcoef(rel[:-1], rel[1:])[0, 1]
    assert lag1 == pytest.approx(math.exp(-P.PHYSICS_DT / 0.2), abs=0.03)  # Gauss-Markov, tau = 0.2 s
    assert GAZEBO.replace(drive_noise=0.0).exact_drive is False and SimProfile("t").exact_drive


class _Recorder(GoalSeeker):
    def reset(self, ctx):
        super().reset(ctx)
        self.seen = []

    def act(self, obs):
        self.seen.append((obs.pose.copy(), obs.velocity.copy(), obs.ranges.copy()))
        return super().act(obs)


def _run(profile, seed=7, world=None):
    planner = _Recorder(PlannerConfig())
    world = cylinder_field(60, seed=1) if world is None else world
    res = run_episode(world, planner, max_speed=1.0, seed=seed,
                      options=EpisodeOptions(profile=profile, timeout_s=15.0))
    return res, planner.seen


def _same(a, b):
    ra, sa = a
    rb, sb = b
    assert ra.status == rb.status and ra.time_s == rb.time_s
    assert np.array_equal(ra.trajectory.pose, rb.trajectory.pose)
    assert np.array_equal(ra.trajectory.vel, rb.trajectory.vel)
    assert len(sa) == len(sb)
    for (p1, v1, r1), (p2, v2, r2) in zip(sa, sb):
        assert np.array_equal(p1, p2) and np.array_equal(v1, v2) and np.array_equal(r1, r2)


def test_gazebo_with_every_effect_off_is_ideal_step_by_step():
    _same(_run(IDEAL), _run(GAZEBO.replace(**ALL_OFF)))


@pytest.mark.parametrize("imu_yaw", [False, True])
def test_odometry_path_with_a_perfect_gyro_is_ideal_step_by_step(imu_yaw):
    # the estimator runs, but with no noise and full gyro weight (or an exact IMU heading) it integrates
    # the true motion
    prof = GAZEBO.replace(**{**ALL_OFF, "odometry": True, "gyro_weight": 1.0, "yaw_from_imu": imu_yaw})
    _same(_run(IDEAL), _run(prof))


def test_gazebo_runs_differ_by_seed_and_repeat_by_identity():
    a, b, c = _run(GAZEBO, seed=1), _run(GAZEBO, seed=1), _run(GAZEBO, seed=2)
    _same(a, b)
    assert not np.array_equal(a[0].trajectory.pose[:50], c[0].trajectory.pose[:50])
    # what the planner was told is the estimate, not the truth
    res, seen = a
    told = np.array([p for p, _, _ in seen])
    true = res.trajectory.pose[: len(told)]
    assert 0 < np.max(np.abs(told[:, :2] - true[:, :2]))


def test_period_jitter_is_seeded():
    prof = SimProfile("t", period_jitter_s=0.01)
    periods = []
    for seed in (0, 0, 1):
        sim = Simulator(_empty_world(), FAST, lidar_preset("paper"), profile=prof, seed=seed)
        sim.reset()
        periods.append([sim.control_period(5) for _ in range(200)])
    assert periods[0] == periods[1] != periods[2]
    assert min(periods[0]) >= 1 and max(periods[0]) <= 10 and len(set(periods[0])) > 1
    assert np.mean(periods[0]) == pytest.approx(5.0, abs=0.2)


def _one_cylinder(x, y):
    return World(name="one", cylinders=np.array([[x, y, 0.05]]), boxes=np.zeros((0, 5)), start=(0.0, 0.0, 0.0),
                 goal=(50.0, 0.0), path=np.array([[0.0, 0.0], [50.0, 0.0]]))


@pytest.mark.parametrize("x,y,ideal_hit,gazebo_hit", [
    (0.131, 0.25, False, True),  # beside a wheel (outer edge y = 0.2078): outside the design card's 0.105
    (0.0, 0.36, False, False),   # clear of both
    (0.0, 0.25, False, False),   # between front and rear wheel (|x| < 0.033): 0.0536 from the wheel corners
    (0.27, 0.0, False, False),   # 0.06 m in front of the chassis (front edge 0.21)
    (0.26, 0.188, False, True),  # touching the front-left wheel (x up to 0.229, y 0.168-0.208)
    (0.24, 0.0, True, True),     # 0.03 m in front of both front edges
])
def test_gazebo_body_contact(x, y, ideal_hit, gazebo_hit):
    w = _one_cylinder(x, y)
    for prof, expect in ((IDEAL, ideal_hit), (GAZEBO, gazebo_hit)):
        sim = Simulator(w, RobotSpec(), profile=prof)  # each profile's own LiDAR
        try:
            sim.reset()
            hit = False
        except SimError:
            hit = True
        assert hit == expect, (prof.name, x, y)


def test_gazebo_body_clearance_is_exact():
    # cylinder r = 0.05 at (0.131, 0.4): nearest is the wheel's outer edge at y = 0.187795 + 0.02
    sim = Simulator(_one_cylinder(0.131, 0.4), RobotSpec(), profile=GAZEBO)
    sim.reset()
    assert sim.clearance() == pytest.approx(0.4 - 0.05 - (0.187795 + 0.02), abs=1e-12)
    # at (0, 0.4), between the wheels: the nearest point is a wheel's corner (0.033, 0.207795)
    sim = Simulator(_one_cylinder(0.0, 0.4), RobotSpec(), profile=GAZEBO)
    sim.reset()
    assert sim.clearance() == pytest.approx(math.hypot(0.131 - 0.098, 0.4 - 0.207795) - 0.05, abs=1e-12)
    # in front: chassis front edge x = 0.21 is nearer than the wheels' 0.229 only off their y band
    sim = Simulator(_one_cylinder(0.6, 0.0), RobotSpec(), profile=GAZEBO)
    sim.reset()
    assert sim.clearance() == pytest.approx(0.6 - 0.05 - 0.21, abs=1e-12)


def test_profile_imposes_its_lidar():
    assert EpisodeOptions(profile=GAZEBO).lidar == lidar_preset("ust10")
    assert EpisodeOptions().lidar == lidar_preset("paper")
    with pytest.raises(ValueError, match="simulates the 'ust10' LiDAR"):
        EpisodeOptions(profile=GAZEBO, lidar=lidar_preset("paper"))


def test_simulator_resolves_its_profiles_lidar():
    # no LiDAR given: the profile's own (gazebo: the 720-beam UST-10), else the paper's 1080 beams
    assert Simulator(_empty_world(), profile="gazebo").lidar_spec == lidar_preset("ust10")
    assert len(Simulator(_empty_world(), profile="gazebo").scan()) == 720
    assert Simulator(_empty_world(), profile="ideal").lidar_spec == lidar_preset("paper")
    assert Simulator(_empty_world()).lidar_spec.n_beams == 1080
    # the profile's own LiDAR given explicitly is accepted; another one is refused as EpisodeOptions refuses it
    assert Simulator(_empty_world(), lidar="ust10", profile=GAZEBO).lidar_spec == lidar_preset("ust10")
    with pytest.raises(ValueError, match="simulates the 'ust10' LiDAR; drop the LiDAR option"):
        Simulator(_empty_world(), lidar=lidar_preset("paper"), profile=GAZEBO)
    # a profile that imposes none takes any LiDAR
    assert Simulator(_empty_world(), lidar="ust10", profile=IDEAL).lidar_spec == lidar_preset("ust10")


def test_env_under_gazebo_observes_the_estimate():
    import gymnasium as gym

    import barn_eval  # noqa: F401 - registers the env

    env = gym.make("barn_eval/BarnNav-v0", worlds=(cylinder_field(60, seed=1),), profile="gazebo",
                   max_speed=1.0).unwrapped
    obs, _ = env.reset(seed=0)
    assert obs["scan"].shape == (720,)
    for _ in range(20):
        obs, *_ = env.step(np.array([1.0, 0.2]))
    sim = env._sim
    d_true, _ = env._goal_polar()
    d_told = float(obs["goal"][0])
    assert d_told != pytest.approx(d_true, abs=1e-9)  # the estimate differs from the truth
    assert d_told == pytest.approx(d_true, abs=0.1)  # but only by odometry drift
    assert sim.profile is GAZEBO
