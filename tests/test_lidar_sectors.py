"""The learned planners on a LiDAR with another beam count over the trained field of view.

- the angle rule of planners._sectors against a slow per-sector oracle (exact fractions and the
  LidarSpec beam angles), for 720 beams and for counts that are not multiples of the sectors;
- with the trained 1080-beam LiDAR every observation equals the one of the code before the change
  (verbatim copies below), bit for bit, and so do the DRL-NSUO / E2E actions;
- each learned planner acts (finite commands, no error) in an episode under the gazebo profile
  (UST-10, 720 beams);
- a LiDAR with another field of view, or fewer beams than sectors, is refused with a PlannerError
  naming both sensors.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from barn_eval import registry
from barn_eval.agents.api import EpisodeContext, Observation, PlannerError
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.sim.specs import LidarSpec, RobotSpec, lidar_preset, profile_preset
from barn_eval.sim.testworlds import corridor_world
from planners._sectors import check_lidar, sector_edges, sector_min
from planners.drl_nsuo.obs import ObsSpec, build_observation
from planners.drl_vo.obs import DRLVOObsSpec, sector_features
from planners.e2e.obs import E2EObsSpec, frame, pool_min

ROOT = Path(__file__).resolve().parents[1]
LEARNED = ("drl_nsuo", "ipaprec", "e2e", "drl_vo")
WEIGHTS = {"drl_nsuo": ROOT / "planners/drl_nsuo/weights/drl_nsuo.pt",
           "ipaprec": ROOT / "planners/drl_nsuo/weights/ipaprec.pt",
           "e2e": ROOT / "planners/e2e/weights/e2e.pt",
           "drl_vo": ROOT / "planners/drl_vo/weights/drl_vo.pt"}
SECTORS = {"drl_nsuo": 30, "ipaprec": 30, "e2e": 36, "drl_vo": 40}


# --------------------------------------------------------------------------- the code before the change
def old_min_pool(ranges, n_sectors):
    ranges = np.asarray(ranges, dtype=np.float64)
    n = ranges.shape[-1]
    if n % n_sectors:
        raise ValueError(f"{n} beams cannot be min-pooled into {n_sectors} equal windows")
    return ranges.reshape(*ranges.shape[:-1], n_sectors, n // n_sectors).min(axis=-1)


def old_build_observation(spec, ranges, goal_robot, velocity, vmax, wmax):
    ranges = np.asarray(ranges, dtype=np.float64)
    if ranges.shape != (spec.n_beams,):
        raise ValueError(f"scan has shape {ranges.shape}, the policy was trained with {spec.n_beams} beams")
    goal_robot = np.asarray(goal_robot, dtype=np.float64)
    velocity = np.asarray(velocity, dtype=np.float64)
    out = np.empty(spec.dim, dtype=np.float32)
    out[: spec.n_sectors] = old_min_pool(np.minimum(ranges, spec.range_clip), spec.n_sectors)
    n = spec.n_sectors
    dist = math.hypot(goal_robot[0], goal_robot[1])
    out[n] = min(dist / spec.goal_scale, spec.goal_clip)
    out[n + 1] = math.atan2(goal_robot[1], goal_robot[0]) / math.pi
    out[n + 2] = velocity[0] / vmax
    out[n + 3] = velocity[1] / wmax
    out[n + 4] = vmax / spec.speed_scale
    return out


def old_pool_min(ranges, n):
    r = np.asarray(ranges, dtype=np.float64)
    edges = np.linspace(0, len(r), n + 1).astype(np.int64)
    return np.minimum.reduceat(r, edges[:-1])


def old_frame(spec, ranges, goal_robot, prev_action):
    r = np.nan_to_num(old_pool_min(ranges, spec.n_sectors), nan=0.0, posinf=spec.range_clip)
    r = 2.0 * np.clip(r, 0.0, spec.range_clip) / spec.range_clip - 1.0
    g = np.asarray(goal_robot, dtype=np.float64)[:2]
    norm = float(np.hypot(g[0], g[1]))
    if norm > spec.goal_clip:
        g = g * (spec.goal_clip / norm)
    g = g / spec.goal_clip
    a = np.clip(np.asarray(prev_action, dtype=np.float64)[:2], -1.0, 1.0)
    return np.concatenate([r, g, a]).astype(np.float32)


def old_sector_features(spec, ranges):
    r = np.asarray(ranges, dtype=np.float64)
    n = spec.n_sectors
    r = np.clip(np.nan_to_num(r, nan=0.0, posinf=spec.range_clip), 0.0, spec.range_clip)
    edges = np.linspace(0, len(r), n + 1).astype(np.int64)
    mins = np.minimum.reduceat(r, edges[:-1])
    means = np.add.reduceat(r, edges[:-1]) / np.diff(edges)
    return np.stack([mins, means]) / spec.range_clip


# --------------------------------------------------------------------------- slow oracles
def oracle_members(n_beams: int, n_sectors: int) -> list[list[int]]:
    """Per sector, the beams whose angle (exact: fraction i / (n - 1) of the field of view) lies in
    [k / N, (k + 1) / N) of it; the last sector also holds the beam at the upper edge."""
    out = []
    for k in range(n_sectors):
        lo, hi = Fraction(k, n_sectors), Fraction(k + 1, n_sectors)
        out.append([i for i in range(n_beams)
                    if lo <= Fraction(i, n_beams - 1) < hi or (k == n_sectors - 1 and i == n_beams - 1)])
    return out


def oracle_min(ranges: np.ndarray, n_sectors: int) -> np.ndarray:
    members = oracle_members(len(ranges), n_sectors)
    return np.array([min(ranges[i] for i in m) for m in members])


def scan(n: int, seed: int = 0) -> np.ndarray:
    """Random ranges with repeats (ties), values beyond every clip and exact zeros."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.05, 35.0, n)
    r[rng.integers(0, n, n // 10)] = 1.25
    r[rng.integers(0, n, 3)] = 0.0
    r[rng.integers(0, n, n // 20)] = 30.0
    return r


# --------------------------------------------------------------------------- the angle rule
@pytest.mark.parametrize("n_beams,n_sectors", [(720, 30), (720, 36), (720, 40), (1080, 30), (1080, 36),
                                               (1080, 40), (1000, 30), (1000, 36), (719, 40), (31, 30),
                                               (30, 30), (45, 40)])
def test_sector_min_equals_the_per_sector_oracle(n_beams, n_sectors):
    members = oracle_members(n_beams, n_sectors)
    assert all(members) and sum(map(len, members)) == n_beams  # every beam in one non-empty sector
    edges = sector_edges(n_beams, n_sectors)
    assert [list(range(edges[k], edges[k + 1])) for k in range(n_sectors)] == members
    r = scan(n_beams, seed=n_beams + n_sectors)
    np.testing.assert_array_equal(sector_min(r, n_sectors), oracle_min(r, n_sectors))
    np.testing.assert_array_equal(pool_min(r, n_sectors), oracle_min(r, n_sectors))


def test_720_beams_by_the_lidar_beam_angles():
    """The UST-10's own beam angles: each 9 deg sector holds 24 beams and reads their minimum."""
    lid = lidar_preset("ust10")
    width = lid.fov / 30
    pos = (lid.angles + lid.fov / 2) / width
    assert np.min(np.abs(pos[1:-1] - np.round(pos[1:-1]))) > 1e-6  # no beam on a sector boundary
    sector = np.minimum(np.floor(pos).astype(int), 29)
    r = scan(720, seed=7)
    slow = np.array([np.min(r[sector == k]) for k in range(30)])
    assert [int(np.sum(sector == k)) for k in range(30)] == [24] * 30
    np.testing.assert_array_equal(sector_min(r, 30), slow)
    np.testing.assert_array_equal(sector_min(r, 30), r.reshape(30, 24).min(axis=1))


def test_720_beam_observations_read_the_oracle_sectors():
    r = scan(720, seed=3)
    spec = ObsSpec()
    o = build_observation(spec, r, np.array([3.0, 4.0]), np.array([0.25, -0.5]), 0.5, math.pi / 2)
    np.testing.assert_array_equal(o[:30], oracle_min(np.minimum(r, 30.0), 30).astype(np.float32))
    assert o.shape == (35,) and o[30] == np.float32(0.5)
    e = E2EObsSpec()
    f = frame(e, r, np.array([3.0, 4.0]), np.zeros(2))
    want = (2.0 * np.clip(oracle_min(r, 36), 0.0, 5.0) / 5.0 - 1.0).astype(np.float32)
    np.testing.assert_array_equal(f[:36], want)
    d = DRLVOObsSpec()
    feats = sector_features(d, r)
    c = np.clip(r, 0.0, 10.0)
    members = oracle_members(720, 40)
    np.testing.assert_array_equal(feats[0], np.array([c[m].min() for m in members]) / 10.0)
    np.testing.assert_allclose(feats[1], np.array([c[m].mean() for m in members]) / 10.0, rtol=1e-12)
    with pytest.raises(ValueError, match="at least 30 beams"):
        build_observation(spec, np.ones(29), np.ones(2), np.zeros(2), 0.5, 1.0)


# --------------------------------------------------------------------------- 1080 beams: unchanged
@pytest.mark.parametrize("seed", range(5))
def test_1080_beam_observations_equal_the_old_code_bit_for_bit(seed):
    r = scan(1080, seed=seed)
    goal = np.array([2.5, -1.5]) * (seed + 1)
    vel = np.array([0.3, -0.2 * seed])
    for vmax in (0.5, 1.0):
        new = build_observation(ObsSpec(), r, goal, vel, vmax, math.pi / 2)
        old = old_build_observation(ObsSpec(), r, goal, vel, vmax, math.pi / 2)
        assert new.dtype == old.dtype and new.tobytes() == old.tobytes()
    e = E2EObsSpec()
    assert frame(e, r, goal, vel).tobytes() == old_frame(e, r, goal, vel).tobytes()
    d = DRLVOObsSpec()
    assert sector_features(d, r).tobytes() == old_sector_features(d, r).tobytes()


def _obs(ranges: np.ndarray, lidar: LidarSpec, goal_robot=(4.0, 1.0)) -> Observation:
    return Observation(ranges=ranges, angles=lidar.angles, pose=np.zeros(3), velocity=np.array([0.2, 0.1]),
                       goal=np.array([4.0, 1.0]), goal_robot=np.array(goal_robot), time=0.0)


def _ctx(lidar: LidarSpec) -> EpisodeContext:
    return EpisodeContext(seed=0, max_speed=0.5, robot=RobotSpec(), lidar=lidar, goal=np.array([4.0, 1.0]))


def _need(name: str) -> None:
    if not WEIGHTS[name].is_file():
        pytest.skip(f"no shipped weights {WEIGHTS[name]}")


@pytest.mark.parametrize("name", ["drl_nsuo", "ipaprec"])
def test_1080_beam_drl_nsuo_actions_equal_the_old_observation(name):
    """The planner's command equals the actor on the old code's observation (same bits)."""
    from planners.drl_nsuo.obs import action_to_command

    _need(name)
    torch = pytest.importorskip("torch")
    lid = lidar_preset("paper")
    p = registry.make(name)
    p.reset(_ctx(lid))
    for seed in range(3):
        o = _obs(scan(1080, seed), lid)
        x = old_build_observation(p._obs_spec, o.ranges, o.goal_robot, o.velocity, 0.5, p._wmax_obs)
        with torch.no_grad():
            a = p._actor.mean_action(torch.from_numpy(x)[None])[0].numpy()
        assert p.act(o) == action_to_command(a, 0.5, p._wmax)


def test_1080_beam_e2e_actions_equal_the_old_frames():
    from planners.e2e.obs import action_to_command

    _need("e2e")
    torch = pytest.importorskip("torch")
    lid = lidar_preset("paper")
    p = registry.make("e2e")
    p.reset(_ctx(lid))
    stack, prev = None, np.zeros(2)
    for seed in range(3):
        o = _obs(scan(1080, seed), lid)
        f = old_frame(p._spec, o.ranges, o.goal_robot, prev)
        stack = np.tile(f, (p._spec.n_frames, 1)) if stack is None else np.vstack([stack[1:], f])
        with torch.no_grad():
            a = p._actor(torch.from_numpy(stack.reshape(-1).copy())[None])[0].numpy().astype(np.float64)
        prev = a
        assert p.act(o) == action_to_command(a, 0.5, p._spec.w_scale, p._wlim)


# --------------------------------------------------------------------------- gazebo: 720 beams
@pytest.mark.parametrize("name", LEARNED)
def test_learned_planner_acts_under_the_gazebo_profile(name):
    _need(name)
    pytest.importorskip("torch")
    p = registry.make(name)
    # act_budget_s: the wall-clock budget is not what is measured here (the 2 shared cores are busy)
    opt = EpisodeOptions(profile=profile_preset("gazebo"), timeout_s=5.0, act_budget_s=30.0)
    assert opt.lidar.n_beams == 720
    res = run_episode(corridor_world(), p, max_speed=0.5, seed=0, options=opt)
    assert res.status.value != "error", res.error
    assert p.ctx.lidar.n_beams == 720
    cmd = res.trajectory.cmd
    assert len(cmd) >= 20 and np.all(np.isfinite(cmd)), cmd
    assert np.max(cmd[:, 0]) > 0.05  # it drives, not just stands


# --------------------------------------------------------------------------- refusals
@pytest.mark.parametrize("name", LEARNED)
def test_other_field_of_view_and_too_few_beams_are_refused(name):
    _need(name)
    pytest.importorskip("torch")
    p = registry.make(name)
    with pytest.raises(PlannerError, match=r"trained with a LiDAR of 1080 beams over 270 deg.*"
                                           r"this episode's LiDAR has 720 beams over 180 deg.*field of view"):
        p.reset(_ctx(LidarSpec(fov=math.radians(180.0), n_beams=720)))
    n = SECTORS[name]
    with pytest.raises(PlannerError, match=rf"has {n - 1} beams over 270 deg: fewer beams than the {n} sectors"):
        p.reset(_ctx(LidarSpec(n_beams=n - 1)))
    p.reset(_ctx(LidarSpec(n_beams=n + 7)))  # a count that is no multiple of the sectors is fine
    v, w = p.act(_obs(scan(n + 7), LidarSpec(n_beams=n + 7)))
    assert math.isfinite(v) and math.isfinite(w)


def test_wrong_field_of_view_ends_the_episode_in_error_with_the_message():
    _need("drl_nsuo")
    pytest.importorskip("torch")
    opt = EpisodeOptions(lidar=LidarSpec(fov=math.radians(240.0), n_beams=1080), timeout_s=5.0)
    res = run_episode(corridor_world(), registry.make("drl_nsuo"), max_speed=0.5, seed=0, options=opt)
    assert res.status.value == "error"
    assert "1080 beams over 270 deg" in res.error and "1080 beams over 240 deg" in res.error, res.error


def test_check_lidar_tolerates_rounding_of_the_field_of_view():
    trained = lidar_preset("paper")
    check_lidar("x", trained, LidarSpec(fov=trained.fov + 1e-9, n_beams=720), 30)
    with pytest.raises(PlannerError, match="x: trained with a LiDAR of 1080 beams over 270 deg"):
        check_lidar("x", trained, LidarSpec(fov=trained.fov - 1e-3, n_beams=720), 30)


@pytest.mark.parametrize("name", LEARNED)
def test_1080_beam_episode_equals_the_one_with_the_old_observation_code(name, monkeypatch):
    """A whole paper-LiDAR episode (poses and commands) is bit-identical with the old functions patched in."""
    _need(name)
    pytest.importorskip("torch")
    import planners.drl_nsuo.planner as nsuo
    import planners.drl_vo.features as vo
    import planners.e2e.planner as e2e

    opt = EpisodeOptions(timeout_s=5.0, act_budget_s=30.0)

    def episode():
        return run_episode(corridor_world(), registry.make(name), max_speed=1.0, seed=0, options=opt)

    new = episode()
    with monkeypatch.context() as m:
        m.setattr(nsuo, "build_observation", old_build_observation)
        m.setattr(e2e, "frame", old_frame)
        m.setattr(vo, "sector_features", old_sector_features)
        old = episode()
    assert new.status == old.status and new.status.value != "error", (new.error, old.error)
    assert len(new.trajectory.cmd) >= 20
    assert new.trajectory.cmd.tobytes() == old.trajectory.cmd.tobytes()
    assert new.trajectory.pose.tobytes() == old.trajectory.pose.tobytes()
