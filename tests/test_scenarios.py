"""Issue 11: the scenario protocols (corner, crowd, dynamic) — kinematics, contact kinds, the marked
region's change rate, the planner-independent corner sweep, reproducible crowds, dynamic BARN's
reference path, the episode file's scenario columns, and bad input."""

import math

import numpy as np
import pytest
import scenario_planners as sp

from barn_eval.bench.config import BenchmarkConfig, episode_seed
from barn_eval.bench.files import COLUMNS, LEGACY_COLUMNS, read_episode_file
from barn_eval.bench.run import run_benchmark
from barn_eval.bench.worker import scenario_columns
from barn_eval.cli import main
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.protocol import Status
from barn_eval.scenarios import (
    ScenarioError,
    ScenarioInstance,
    open_set,
    region_change_rate,
    validate,
)
from barn_eval.scenarios.corner import CORNER_INSTANCES, CornerSet, corner_world
from barn_eval.scenarios.crowd import CrowdSet
from barn_eval.scenarios.dynamic import dynamic_instance
from barn_eval.sim import MovingObstacle, Simulator
from barn_eval.sim.moving import MovingPath
from barn_eval.worlds.world import World, resolve_world_set


@pytest.fixture(autouse=True)
def _planners():
    sp.register()
    yield
    sp.unregister()


# --------------------------------------------------------------------------- kinematics
def test_moving_obstacle_positions_by_hand():
    # (0,0) -> (3,4) is 5 m, then (3,4) -> (3,0) 4 m; 2 m/s
    ob = MovingObstacle(waypoints=((0, 0), (3, 4), (3, 0)), speed=2.0, mode="once")
    p = MovingPath(ob)
    assert p.state(1.0)[:2] == pytest.approx((1.2, 1.6))  # 2 m along (0.6, 0.8)
    assert p.state(3.0)[:2] == pytest.approx((3.0, 3.0))  # 2.5 s to the corner, then 1 m down
    assert p.state(3.0)[3:] == pytest.approx((0.0, -2.0))
    assert p.state(99.0)[:2] == pytest.approx((3.0, 0.0)) and p.state(99.0)[3:] == (0.0, 0.0)
    bf = MovingPath(MovingObstacle(waypoints=((0, 0), (2, 0)), speed=1.0, mode="back_and_forth"))
    assert bf.state(2.5)[:2] == pytest.approx((1.5, 0.0)) and bf.state(2.5)[3] == pytest.approx(-1.0)
    assert bf.state(4.5)[:2] == pytest.approx((0.5, 0.0))
    loop = MovingPath(MovingObstacle(waypoints=((0, 0), (1, 0), (1, 1)), speed=1.0, mode="loop"))
    # 1 + 1 + sqrt 2 per lap; 2.5 s: 0.5 m down the closing diagonal from (1, 1) towards (0, 0)
    assert loop.state(2.5)[:2] == pytest.approx((1 - 0.5 / math.sqrt(2), 1 - 0.5 / math.sqrt(2)))


def test_moving_obstacle_in_the_simulator_waits_then_moves():
    w = corner_world()
    ob = MovingObstacle(waypoints=((5.0, 7.0), (-5.0, 7.0)), speed=1.7, shape="rectangle", length=0.6,
                        width=0.4, start_time=1.0)
    sim = Simulator(w, moving=(ob,))
    sim.reset()
    sim.advance(0.5)
    assert sim.moving_states()[0, :2] == pytest.approx((5.0, 7.0))
    sim.advance(1.5)  # t = 2.0: 1 s of motion at 1.7 m/s west
    assert sim.moving_states()[0, :2] == pytest.approx((3.3, 7.0), abs=1e-9)
    assert sim.moving_states()[0, 3] == pytest.approx(-1.7)
    # the robot at (0, 0) facing +y; SRob1's body at x = 3.0 .. 3.6, y = 6.8 .. 7.2: distance by hand
    fp_top = 0.21  # half the footprint length (robot faces +y)
    assert sim.moving_clearance() == pytest.approx(math.hypot(3.0 - 0.105, 6.8 - fp_top), abs=1e-6)


def test_timed_corner_obstacle_is_at_the_meeting_point_on_time():
    cs = CornerSet()
    for i, (name, lane, f) in enumerate(CORNER_INSTANCES):
        if lane is None:
            continue
        for speed in (0.5, 1.0):
            inst = cs.instance(i, speed, 0)
            ob = inst.moving[0]
            t = inst.notes["t_meet_s"]
            x, y = MovingPath(ob).state(t - ob.start_time)[:2]
            assert (x, y) == pytest.approx((1.5, lane), abs=1e-5), name
            # planner-independent: the timing is the nominal robot's (s_M / speed) times 1 + f
            assert t == pytest.approx(inst.notes["t_nominal_s"] * (1 + f))
            # s_M by hand: 6.6 + hypot(0.4, 0.4) + 1.1 (renv3: 6.8 + hypot(0.4, 0.45) + 1.1)
            s_m = 6.8 + math.hypot(0.4, 0.45) + 1.1 if name.startswith("renv3") else 6.6 + math.hypot(0.4, 0.4) + 1.1
            assert inst.notes["t_nominal_s"] == pytest.approx(s_m / speed, abs=1e-9)


# --------------------------------------------------------------------------- contact kinds
def _episode(world, moving, planner="test_still", speed=1.0, timeout=20.0):
    from barn_eval import registry

    return run_episode(world, registry.make(planner), max_speed=speed, seed=0,
                       options=EpisodeOptions(moving=tuple(moving), timeout_s=timeout))


def test_contact_with_a_moving_obstacle_is_moving():
    w = corner_world()
    # a box driving down the corridor into the robot standing at (0, 0)
    ob = MovingObstacle(waypoints=((0.0, 4.0), (0.0, -0.5)), speed=1.0, shape="rectangle", length=0.5, width=0.5,
                        name="rammer")
    res = _episode(w, [ob])
    assert res.status == Status.COLLISION and res.info["contact"] == "moving"
    # it touches when its rear edge (y - 0.25) reaches the robot's front (0.21): y = 0.46, t = 3.54 s
    assert res.time_s == pytest.approx(3.54, abs=0.02)
    assert res.info["min_moving_distance_m"] == 0.0 and res.info["speed_at_nearest_mps"] == 0.0
    inst = ScenarioInstance("t/ram", "t", w, (ob,), (0.0, 0.0, 1.0))
    cols = scenario_columns(inst, res)
    assert cols["contact"] == "moving" and cols["min_moving_dist_m"] == 0.0


def test_contact_with_a_wall_is_static_and_the_nearest_approach_is_kept():
    w = corner_world()
    # the route follower drives into... nothing: make it hit the top wall by a goal-less straight run
    far = MovingObstacle(waypoints=((-5.0, 7.0), (-4.0, 7.0)), speed=0.5, name="far")

    class Straight(sp.RouteFollower):
        def act(self, obs):
            return (self.ctx.max_speed, 0.0)

    res = run_episode(w, Straight(), max_speed=1.0, seed=0, options=EpisodeOptions(moving=(far,)))
    assert res.status == Status.COLLISION and res.info["contact"] == "static"
    # the top wall's face is at y = 7.95, the robot's front 0.21 ahead of its centre
    assert res.trajectory.pose[-1, 1] == pytest.approx(7.95 - 0.21, abs=0.02)
    assert 3.0 < res.info["min_moving_distance_m"] < 5.0
    assert res.info["speed_at_nearest_mps"] == pytest.approx(1.0, abs=1e-6)  # nearest at full speed
    inst = ScenarioInstance("t/wall", "t", w, (far,), None)
    assert scenario_columns(inst, res)["contact"] == "static"
    ok = _episode(w, [far], timeout=2.0)
    assert ok.status == Status.TIMEOUT and scenario_columns(inst, ok)["contact"] == "none"


# --------------------------------------------------------------------------- the marked region
def test_region_change_rate_averages_the_steps_inside():
    class R:
        class trajectory:
            pose = np.array([[0, 0, 0], [1, 5.5, 0], [1.2, 6.2, 0], [5, 7, 0]], float)

        change_rate = np.array([0.9, 1.3, 1.1])

    # rates[i] lies between poses i and i + 1: poses 1 and 2 are within 1.5 m of (1, 6)
    assert region_change_rate(R, (1.0, 6.0, 1.5)) == pytest.approx((0.9 + 1.3) / 2)
    assert math.isnan(region_change_rate(R, (20.0, 20.0, 1.0)))
    assert math.isnan(region_change_rate(R, None))


def test_region_change_rate_of_a_real_corner_run():
    w = corner_world()
    from barn_eval import registry

    res = run_episode(w, registry.make("test_route"), max_speed=1.0, seed=0)
    assert res.status == Status.SUCCESS
    pose = res.trajectory.pose
    near = np.hypot(pose[1 : len(res.change_rate) + 1, 0] - 1.0, pose[1 : len(res.change_rate) + 1, 1] - 6.0) <= 1.5
    assert 5 < near.sum() < len(res.change_rate)
    assert region_change_rate(res, (1.0, 6.0, 1.5)) == pytest.approx(float(np.mean(res.change_rate[near])))


# --------------------------------------------------------------------------- the corner sweep
@pytest.mark.parametrize("speed", [0.5, 1.0])
@pytest.mark.slow
def test_stopper_never_meets_srob1_and_a_full_speed_driver_does_in_some(speed):
    cs = CornerSet()
    env2 = [i for i, (n, lane, _) in enumerate(CORNER_INSTANCES) if n.startswith("env2/") and lane is not None]
    assert len(env2) == 12
    from barn_eval import registry

    hits = []
    for i in env2:
        inst = cs.instance(i, speed, episode_seed(0, "corner", i, 0, speed))
        stop = run_episode(inst.world, registry.make("test_stopper"), max_speed=speed, seed=0,
                           options=EpisodeOptions(moving=inst.moving, timeout_s=30.0))
        assert stop.status == Status.TIMEOUT, inst.name
        assert scenario_columns(inst, stop)["contact"] == "none"
        assert stop.info["min_moving_distance_m"] > 0.5
        go = run_episode(inst.world, registry.make("test_route"), max_speed=speed, seed=0,
                         options=EpisodeOptions(moving=inst.moving))
        assert go.status in (Status.SUCCESS, Status.COLLISION)
        if go.status == Status.COLLISION:
            assert go.info["contact"] == "moving"
            x, y = go.trajectory.pose[-1, :2]
            assert math.dist((x, y), (1.0, 6.0)) < 3.5  # at the corner, not down the arm
        hits.append(go.status == Status.COLLISION)
    assert 0 < sum(hits) < len(hits)  # meets SRob1 in some timings of the sweep, not in all


def test_corner_suite_has_at_least_20_instances_with_every_variant():
    names = [n for n, _, _ in CORNER_INSTANCES]
    assert len(names) >= 20
    for v in ("env2/", "renv1/", "renv2/", "renv3/"):
        assert any(n.startswith(v) for n in names)
    cs = CornerSet()
    for i in cs.ids:
        inst = validate(cs.instance(i, 0.5, 1))
        assert math.isfinite(inst.world.path_length) and inst.world.path_length > 12
    renv3 = cs.instance(names.index(next(n for n in names if n.startswith("renv3/"))), 1.0, 0)
    assert len(renv3.world.boxes) == len(corner_world().boxes) + 1  # the static box at the corner
    renv2 = cs.instance(names.index(next(n for n in names if n.startswith("renv2/"))), 1.0, 0)
    assert [m.shape for m in renv2.moving] == ["rectangle", "circle"]


# --------------------------------------------------------------------------- crowds
def test_crowd_paths_are_reproducible_from_the_seed_and_cross_the_line():
    cs = CrowdSet()
    assert len(cs) >= 16
    for i in (0, 9, len(cs) - 1):
        a = cs.instance(i, 0.5, 1234)
        b = cs.instance(i, 0.5, 1234)
        c = cs.instance(i, 0.5, 1235)
        assert a.moving == b.moving and a.moving != c.moving
        assert a.world.content_hash == c.world.content_hash  # the room and its pillars: fixed per instance
        start, goal = np.array(a.world.start[:2]), np.array(a.world.goal)
        u = (goal - start) / np.linalg.norm(goal - start)
        n = np.array([-u[1], u[0]])
        for ob in a.moving:
            assert ob.shape == "circle" and ob.radius == 0.25
            assert 0.5 <= ob.speed <= 1.5
            side = (np.array(ob.waypoints) - start) @ n
            assert side.min() < 0 < side.max(), ob.name  # crosses the robot's line
            d = np.diff(np.array(ob.waypoints), axis=0)
            turn = np.abs(np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0]))))
            assert turn.max() < math.radians(20)  # smooth: no sharp corner


def test_sequential_goals_are_legs_of_one_chain():
    cs = CrowdSet()
    legs = [cs.instance(i, 1.0, 0) for i in cs.ids if cs.instance(i, 1.0, 0).variant == "seq"]
    assert len(legs) >= 3
    first = [x for x in legs if "/0/" in x.name]
    for a, b in zip(first, first[1:]):
        assert tuple(b.world.start[:2]) == pytest.approx(tuple(a.world.goal))  # next leg starts at the goal


# --------------------------------------------------------------------------- dynamic BARN
@pytest.mark.parametrize("set_name", ["barn_real", "barn300"])
def test_dynamic_keeps_the_static_worlds_reference_path(set_name):
    ws = resolve_world_set(set_name)
    for wid in ws.ids[:3]:
        w = ws.load(wid)
        inst = validate(dynamic_instance(w, wid, 0.5, 77))
        assert inst.world is w and inst.world.path_length == w.path_length > 0
        assert len(inst.moving) == 3
        # each cylinder's shuttle crosses the reference path
        for ob in inst.moving:
            (x0, y0), (x1, y1) = ob.waypoints
            assert ob.mode == "back_and_forth"
            p = np.asarray(w.path)
            crossed = False
            for (ax, ay), (bx, by) in zip(p[:-1], p[1:]):
                d1 = (bx - ax) * (y0 - ay) - (by - ay) * (x0 - ax)
                d2 = (bx - ax) * (y1 - ay) - (by - ay) * (x1 - ax)
                d3 = (x1 - x0) * (ay - y0) - (y1 - y0) * (ax - x0)
                d4 = (x1 - x0) * (by - y0) - (y1 - y0) * (bx - x0)
                crossed |= d1 * d2 <= 0 and d3 * d4 <= 0
            assert crossed, ob


def test_dynamic_benchmark_rows_carry_the_static_path_and_ot(tmp_path):
    cfg = BenchmarkConfig(world_set="barn_real", worlds=(0, 1), planners=("test_still",), speeds=(1.0,),
                          protocol="dynamic", timeout_s=3.0)
    run_benchmark(cfg, tmp_path / "dyn", workers=1, progress=False, timing=False)
    rows = read_episode_file(tmp_path / "dyn" / "episodes.csv")
    ws = resolve_world_set("barn_real")
    for r in rows:
        pl = ws.load(int(r["world"])).path_length
        assert float(r["ref_path_m"]) == pl and float(r["ot_s"]) == pytest.approx(pl / 1.0)
        assert r["scenario"] == f"dynamic/barn_real/{r['world']}" and r["contact"] == "none"
        assert float(r["min_moving_dist_m"]) > 0 and r["region_change_rate"] == "nan"


# --------------------------------------------------------------------------- the benchmark
@pytest.mark.slow
def test_corner_benchmark_is_byte_identical_for_1_and_2_workers(tmp_path):
    cfg = BenchmarkConfig(world_set="corner", worlds=(0, 6, 13), planners=("test_route", "test_stopper"),
                          speeds=(1.0,), protocol="corner", timeout_s=25.0)
    run_benchmark(cfg, tmp_path / "one", workers=1, progress=False, timing=False)
    run_benchmark(cfg, tmp_path / "two", workers=2, progress=False, timing=False)
    a = (tmp_path / "one" / "episodes.csv").read_bytes()
    assert a == (tmp_path / "two" / "episodes.csv").read_bytes()
    rows = {(r["planner"], r["world"]): r for r in read_episode_file(tmp_path / "one" / "episodes.csv")}
    assert rows[("test_route", "0")]["scenario"] == "corner/env2/static"
    assert rows[("test_route", "0")]["status"] == "success" and rows[("test_route", "0")]["contact"] == "none"
    assert rows[("test_route", "0")]["min_moving_dist_m"] == "nan"  # no moving obstacle at all
    assert rows[("test_route", "6")]["contact"] == "moving"  # SRob1 on the centre lane, nominal timing
    assert all(r["contact"] == "none" for (p, _), r in rows.items() if p == "test_stopper")
    assert all(math.isfinite(float(r["region_change_rate"])) for (p, _), r in rows.items() if p == "test_route")
    # the stopper halts 1.8 m from the corner: never in the marked region (1.5 m), so no rate
    assert all(r["region_change_rate"] == "nan" for (p, _), r in rows.items() if p == "test_stopper")
    assert (tmp_path / "one" / "traces").is_dir() and any((tmp_path / "one" / "traces").glob("*.npz"))


def test_old_episode_files_stay_readable(tmp_path):
    p = tmp_path / "episodes.csv"
    vals = {c: "0" for c in LEGACY_COLUMNS}
    vals.update(planner="dwa", speed="0.5", world_set="barn_real", status="timeout", error="")
    p.write_text(",".join(LEGACY_COLUMNS) + "\n" + ",".join(vals[c] for c in LEGACY_COLUMNS) + "\n")
    rows = read_episode_file(p)
    assert list(rows[0]) == list(COLUMNS) and rows[0]["scenario"] == "" and rows[0]["contact"] == ""
    from barn_eval.results.scoring import _parse_row

    ep = _parse_row(rows[0], "x")
    assert ep.scenario == "" and math.isnan(ep.min_moving_dist_m)


# --------------------------------------------------------------------------- bad input
def _err(capsys, argv) -> str:
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def _scenario_file(tmp_path, obstacle: str, name="bad") -> str:
    p = tmp_path / f"{name}.toml"
    p.write_text('protocol = "corner"\nbase = "corner/env2"\n[[instance]]\nname = "one"\n'
                 f'[[instance.obstacle]]\nname = "SRob9"\n{obstacle}\n')
    return str(p)


@pytest.mark.parametrize("obstacle, expect", [
    ('path = [[1.0, 3.0], [-5.0, 7.0]]\nshape = "rectangle"\nlength = 0.6\nwidth = 0.4', "inside a static obstacle"),
    ('path = [[0.0, 0.1], [0.0, 3.0]]\nradius = 0.2', "inside the robot"),
    ('path = [[5.0, 7.0], [-5.0, 7.0]]\nspeed = -1.0', "speed must be a positive finite number"),
    ('path = [[5.0, 7.0], [-5.0, 7.0]]\nspeed = nan', "speed must be a positive finite number"),
    ('path = [[5.0, 7.0], [-5.0, 7.0]]\nspeed = inf', "speed must be a positive finite number"),
    ('path = [[5.0, 7.0]]', "needs at least two"),
])
def test_bad_scenario_files_exit_2_naming_scenario_and_obstacle(tmp_path, capsys, obstacle, expect):
    f = _scenario_file(tmp_path, obstacle)
    err = _err(capsys, ["benchmark", "--protocol", "corner", "--worlds", f, "--planners", "test_still",
                        "--out", str(tmp_path / "o")])
    assert expect in err and "SRob9" in err and "bad/one" in err, err
    assert not (tmp_path / "o").exists()


def test_a_scenario_start_inside_a_static_obstacle_is_an_error_in_the_library_too():
    w = corner_world()
    ob = MovingObstacle(waypoints=((1.0, 3.0), (1.0, 5.0)), speed=1.0, radius=0.2, name="ghost")
    with pytest.raises(ScenarioError, match=r"scenario 'x/y': moving obstacle 'ghost' .* inside a static obstacle"):
        validate(ScenarioInstance("x/y", "t", w, (ob,)))


@pytest.mark.parametrize("protocol, worlds, supported", [
    ("corner", "barn_real", "paper, challenge, challenge2022, all300, dynamic"),
    ("crowd", "corner", "corner"),
    ("dynamic", "crowd", "crowd"),
    ("paper", "corner", "corner"),
])
def test_a_protocol_the_set_has_no_definition_for_exits_2_naming_what_it_supports(tmp_path, capsys, protocol,
                                                                                    worlds, supported):
    err = _err(capsys, ["benchmark", "--protocol", protocol, "--worlds", worlds, "--planners", "test_still",
                        "--out", str(tmp_path / "o")])
    assert f"has no {protocol}" in err and err.endswith(f"protocol(s) {supported}"), err


def test_a_good_scenario_file_runs(tmp_path):
    f = _scenario_file(tmp_path, 'path = [[9.0, 7.0], [-5.0, 7.0]]\nspeed = 1.7\nshape = "rectangle"\n'
                                 'length = 0.6\nwidth = 0.4\nstart_time = 2.0', name="good")
    ws = open_set(f)
    assert ws.name == "good" and len(ws) == 1 and ws.instance(0, 1.0, 0).moving[0].name == "SRob9"
    cfg = BenchmarkConfig(world_set=f, planners=("test_route",), speeds=(1.0,), protocol="corner")
    run_benchmark(cfg, tmp_path / "g", workers=1, progress=False, timing=False)
    (r,) = read_episode_file(tmp_path / "g" / "episodes.csv")
    assert r["world_set"] == "good" and r["scenario"] == "good/one" and r["status"] in ("success", "collision")


def test_world_without_path_is_refused_for_dynamic():
    w = World(name="nopath", cylinders=np.zeros((0, 3)))
    with pytest.raises(ScenarioError, match="no reference path"):
        dynamic_instance(w, 0, 1.0, 0)


def test_scenarios_run_under_the_gazebo_profile_too(tmp_path):
    cfg = BenchmarkConfig(world_set="corner", worlds=(6,), planners=("test_route",), speeds=(1.0,), protocol="corner",
                          profile="gazebo")
    run_benchmark(cfg, tmp_path / "gz", workers=1, progress=False, timing=False)
    (r,) = read_episode_file(tmp_path / "gz" / "episodes.csv")
    assert r["status"] == "collision" and r["contact"] == "moving" and float(r["min_moving_dist_m"]) == 0.0
    assert 0.5 < float(r["speed_at_nearest_mps"]) <= 1.0  # hit while driving on: the blind driver keeps its speed
