"""Issue 21: DynaBARN — the keyframed motion (Gazebo's PoseAnimation, check values of
../shared/dynabarn/README.md), the phase, the importer and its bad input, the rule set, both score
columns, the crossing case, and the benchmark's rows."""

import json
import math
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import scenario_planners as sp

from barn_eval import protocol as P
from barn_eval.bench.config import BenchmarkConfig, BenchmarkError, EpisodeKey, episode_seed
from barn_eval.bench.files import read_episode_file
from barn_eval.bench.protocols import scenario_instance, supported_protocols
from barn_eval.bench.run import run_benchmark
from barn_eval.bench.worker import make_row
from barn_eval.cli import main
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.protocol import Status
from barn_eval.results.scoring import _parse_row
from barn_eval.rules import rule_set
from barn_eval.scenarios.dynabarn import draw_phase, dynabarn_instance
from barn_eval.sim import Simulator
from barn_eval.sim.keyframes import KeyframedObstacle, KeyframeError, KeyframePath
from barn_eval.worlds.world import World, WorldSet, resolve_world_set

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT.parent / "shared" / "dynabarn"
SET_HASH = "11fed7af15ad9b76792f46973f3e4dba751c5361b96a45ec7b8239a34d0ddf6c"  # the shipped worlds/dynabarn


@pytest.fixture(autouse=True)
def _planners():
    sp.register()
    yield
    sp.unregister()


def _traj():
    if not (SRC / "trajectories.json").is_file():
        pytest.skip("no ../shared/dynabarn")
    return json.loads((SRC / "trajectories.json").read_text())


def _path(entry, name="", offset=0.0):
    return KeyframePath(KeyframedObstacle(entry["keyframes"], entry["loop_s"], clock_offset_s=offset, name=name))


# --------------------------------------------------------------------------- the motion
@pytest.mark.parametrize("name,t,xy", [
    ("easylibobs_51", 0.0, (-8.670, -10.000)), ("easylibobs_51", 2.5, (-7.362, -9.017)),
    ("easylibobs_51", 5.0, (-5.885, -7.913)), ("easylibobs_51", 10.0, (-3.061, -5.798)),
    ("easylibobs_51", 30.0, (8.036, 2.522)),
    ("easylibobs_110", 0.0, (10.0, 8.0)), ("easylibobs_110", 5.0, (8.101, 5.715)),
    ("easylibobs_110", 30.0, (-1.529, -5.833)),
])  # fmt: skip
def test_readme_check_values(name, t, xy):
    d = _traj()
    p = _path(d[name], name)
    assert p.state(t)[:2] == pytest.approx(xy, abs=1e-3)
    # the same position one loop later, and through the shipped world 0 (its stored movers)
    assert p.state(t + d[name]["loop_s"])[:2] == pytest.approx(xy, abs=1e-3)
    w = resolve_world_set("dynabarn").load(0)
    ob = next(o for o in dynabarn_instance(w, 0, 0, phase_s=0.0).moving if o.name == name)
    assert KeyframePath(ob).state(t)[:2] == pytest.approx(xy, abs=1e-3)


def test_spikes_are_kept_not_smoothed():
    d = _traj()
    # mediumlibobs_51: a 0.03 s segment from t = 31.97 s; its start tangent (p_13 - p_11) / 2 over 0.03 s
    p = _path(d["mediumlibobs_51"])
    before, after = np.hypot(*p.at(31.97 - 1e-4)[2:]), np.hypot(*p.at(31.97)[2:])
    kf = np.array(d["mediumlibobs_51"]["keyframes"])
    expected = np.hypot(*(0.5 * (kf[13, 1:] - kf[11, 1:]))) / (kf[13, 0] - kf[12, 0])
    assert before < 1.0 and after == pytest.approx(expected, rel=1e-9) and after > 70.0
    # the README: 44 of the 60 worlds exceed 10 m/s somewhere (speeds at 4 points of every segment)
    ws = resolve_world_set("dynabarn")
    fast = 0
    for i in ws.ids:
        top = 0.0
        for ob in dynabarn_instance(ws.load(i), i, 0, phase_s=0.0).moving:
            q = KeyframePath(ob)
            for k in range(len(q.times) - 1):
                for u in (0.0, 0.25, 0.5, 0.75):
                    top = max(top, math.hypot(*q.at(q.times[k] + u * (q.times[k + 1] - q.times[k]))[2:]))
        fast += top > 10.0
    assert fast == 44


def test_open_path_jumps_back_closed_path_is_smooth():
    d = _traj()
    closed = [n for n, v in d.items() if v["keyframes"][0][1:] == v["keyframes"][-1][1:]]
    assert len(closed) == 36
    c = _path(d[closed[0]])
    L = d[closed[0]]["loop_s"]
    a, b = c.at(L - 1e-9), c.at(0.0)
    kf = np.array(d[closed[0]]["keyframes"])
    m0 = 0.5 * (kf[1, 1:] - kf[-2, 1:])  # the closed rule: m_0 = m_last = (p_1 - p_{n-2}) / 2
    assert math.dist(a[:2], b[:2]) < 1e-6  # no jump at the wrap
    assert b[2:] == pytest.approx(m0 / (kf[1, 0] - kf[0, 0]))  # velocity = tangent / segment duration
    assert a[2:] == pytest.approx(m0 / (kf[-1, 0] - kf[-2, 0]), rel=1e-6)
    o = _path(d["easylibobs_51"])  # open: (-8.67, -10) ... back to its first point when the time wraps
    L = d["easylibobs_51"]["loop_s"]
    kf = np.array(d["easylibobs_51"]["keyframes"])
    assert o.state(L - 1e-9)[:2] == pytest.approx(kf[-1, 1:], abs=1e-6)
    assert o.state(L)[:2] == pytest.approx(kf[0, 1:], abs=1e-12)
    assert math.dist(kf[0, 1:], kf[-1, 1:]) > 5.0  # the jump
    assert o.at(0.0)[2:] == pytest.approx(0.5 * (kf[1, 1:] - kf[0, 1:]) / kf[1, 0])  # open rule m_0


def test_zero_length_segment_follows_the_hermite_curve():
    d = _traj()  # none in the data ...
    assert not any(a[1:] == b[1:] for v in d.values() for a, b in zip(v["keyframes"], v["keyframes"][1:]))
    # ... so a hand-built one: p_1 = p_2 still moves (the tangents are not zero), h10 = -h11 = 1/8 at u = 1/2
    p = KeyframePath(KeyframedObstacle(((0, 0, 0), (1, 2, 0), (2, 2, 0), (3, 4, 0)), 3.0))
    m1, m2 = np.array([1.0, 0.0]), np.array([1.0, 0.0])  # (p2 - p0) / 2, (p3 - p1) / 2
    assert p.state(1.5)[:2] == pytest.approx(np.array([2.0, 0.0]) + (m1 - m2) / 8)
    assert p.state(1.25)[0] != 2.0 or p.state(1.25)[2:] != (0.0, 0.0)


def test_bad_keyframes_are_refused():
    for kf, loop, what in [(((0, 0, 0),), 1.0, "at least 2"), (((0, 0, 0), (2, 1, 0), (1, 2, 0)), 2.0, "decrease"),
                           (((0, 0, 0), (1, math.nan, 0)), 1.0, "non-finite"), (((0, 0, 0), (1, 1, 0)), 0.0, "loop_s")]:
        with pytest.raises(KeyframeError, match=what):
            KeyframedObstacle(kf, loop, name="bad")


# --------------------------------------------------------------------------- the phase
def test_phase_is_reproducible_from_the_episode_identity_and_differs_between_runs():
    ws = resolve_world_set("dynabarn")
    w = ws.load(23)
    phases = [draw_phase(w, episode_seed(0, "dynabarn", 23, r, 0.5)) for r in range(P.DYNABARN_RUNS)]
    again = [dynabarn_instance(w, 23, episode_seed(0, "dynabarn", 23, r, 0.5)).notes["phase_s"]
             for r in range(P.DYNABARN_RUNS)]
    assert phases == again and len(set(phases)) == P.DYNABARN_RUNS
    top = max(m["loop_s"] for m in w.params["movers"])
    assert all(0 <= p < top for p in phases)
    inst = dynabarn_instance(w, 23, 7, phase_s=3.5)  # fixed: every mover of the world on the same clock
    assert {o.clock_offset_s for o in inst.moving} == {3.5} and inst.name == "dynabarn/medium/23/phase3.500"


# --------------------------------------------------------------------------- rules and scores
def test_rule_set_and_the_imported_world_agree():
    r = rule_set("dynabarn")
    assert (r.start, r.goal, r.success_radius, r.timeout_s, r.clock) == (
        (11.0, 0.0, 3.14), (-9.0, 0.0), 1.0, 100.0, P.ClockStart.MOVED)
    w = resolve_world_set("dynabarn").load(45)
    assert r.apply(w) is w and w.path_length == 20.0
    assert len(w.boxes) == 3 and len(w.cylinders) == 0  # the walls; the movers are not static obstacles
    assert supported_protocols(resolve_world_set("dynabarn")) == ("dynabarn",)


def test_both_score_columns_on_a_hand_computed_episode():
    # success at 25 s: at 0.5 m/s OT = 20 / 0.5 = 40 s, AT clipped to 2 OT = 80 s -> 0.5; at 1 m/s OT = 20 s,
    # AT = 25 s clipped to 40 s -> 0.5; a slow one at 1 m/s: AT = 100 s -> 20 / 100 = 0.2. run.py: 0.125 always.
    for speed, t, score in ((0.5, 25.0, 0.5), (1.0, 25.0, 0.5), (1.0, 100.0, 0.2), (0.5, 90.0, 40 / 90)):
        row = make_row(EpisodeKey("p", speed, "dynabarn", 41, 0), 1, 20.0, status="success", time_s=t,
                       distance_m=20.0, min_clearance_m=0.1, mean_change_rate=1.0, planner_ms_mean=1.0,
                       protocol="dynabarn")
        assert float(row["score"]) == pytest.approx(score) and float(row["score_challenge"]) == 0.125
        ep = _parse_row(row, "x", "dynabarn")
        assert ep.score == pytest.approx(score)
        if t < 80.0:
            with pytest.raises(BenchmarkError, match="differs from the formula"):
                _parse_row(row, "x")  # not a dynabarn row: its challenge score would be OT = 20 m / 2 m/s = 10 s
        # over AT clipped to [20, 80] s: 0.4 at 25 s, but 0.125 at 90 s and 100 s (the 8 OT clip gives run.py's number)
    row = make_row(EpisodeKey("p", 1.0, "dynabarn", 41, 0), 1, 20.0, status="collision", time_s=3.0,
                   distance_m=3.0, min_clearance_m=0.0, mean_change_rate=1.0, planner_ms_mean=1.0, protocol="dynabarn")
    assert float(row["score"]) == 0.0 == float(row["score_challenge"])


# --------------------------------------------------------------------------- the crossing case
CROSS_KF = ((0.0, 5.0, 6.0), (10.0, 5.0, -6.0), (15.0, 20.0, -6.0), (20.0, 20.0, 6.0), (25.0, 5.0, 6.0))


def _cross(phase):
    w = World(name="cross", cylinders=np.zeros((0, 3)), start=(0.0, 0.0, 0.0), goal=(10.0, 0.0),
              path=[(0.0, 0.0), (10.0, 0.0)])
    ob = KeyframedObstacle(CROSS_KF, 25.0, radius=0.5, clock_offset_s=phase, name="crosser")
    return run_episode(w, sp.GoalSeeker(), max_speed=1.0, seed=0, options=EpisodeOptions(moving=(ob,)))


def test_a_mover_crossing_the_path_collides_and_half_a_loop_later_does_not():
    hit, miss = _cross(1.5), _cross(1.5 + 12.5)
    assert hit.status == Status.COLLISION and hit.info["contact"] == "moving" and hit.info["min_moving_distance_m"] == 0
    assert miss.status == Status.SUCCESS and miss.info["min_moving_distance_m"] > 5.0


def test_movers_pass_through_walls_and_the_lidar_sees_them():
    w = World(name="wall", cylinders=np.zeros((0, 3)), boxes=[(3.0, 0.0, 0.2, 4.0, 0.0)], start=(0.0, 0.0, 0.0),
              goal=(9.0, 0.0), path=[(0.0, 0.0), (9.0, 0.0)])
    ob = KeyframedObstacle(((0.0, 1.5, 0.0), (2.0, 5.0, 0.0)), 2.0, radius=0.5)  # straight through the wall
    sim = Simulator(w, moving=(ob,))
    xs = []
    for _ in range(200):
        sim.step()
        xs.append(sim.moving_states()[0, 0])
    assert min(xs) < 2.5 < 3.5 < max(xs) and not sim.collided
    sim.reset()
    ranges = sim.scan()
    front = ranges[np.argmin(np.abs(sim.lidar.angles))]
    assert front == pytest.approx(1.0, abs=0.02)  # the mover's near side at x = 1.0


def test_a_mover_over_the_start_is_a_collision_at_t0():
    w = World(name="s", cylinders=np.zeros((0, 3)), start=(0.0, 0.0, 0.0), goal=(9.0, 0.0), path=[(0, 0), (9, 0)])
    ob = KeyframedObstacle(((0.0, 0.2, 0.0), (4.0, 0.2, 4.0)), 4.0, radius=0.5)
    r = run_episode(w, sp.GoalSeeker(), max_speed=1.0, seed=0, options=EpisodeOptions(moving=(ob,)))
    assert r.status == Status.COLLISION and r.time_s == 0.0 and r.info["contact"] == "moving"


# --------------------------------------------------------------------------- the importer
def _src(tmp_path):
    if not (SRC / "trajectories.json").is_file():
        pytest.skip("no ../shared/dynabarn")
    dst = tmp_path / "src"
    shutil.copytree(SRC, dst)
    for f in [dst, *dst.rglob("*")]:
        f.chmod(0o755 if f.is_dir() else 0o644)
    return dst


def test_import_is_fast_and_reproduces_the_shipped_set(tmp_path, capsys):
    src = _src(tmp_path)
    t0 = time.monotonic()
    assert main(["worlds", "import", str(src), "--out", str(tmp_path / "dyn")]) == 0
    assert time.monotonic() - t0 < 10.0
    ws, shipped = WorldSet.open(tmp_path / "dyn"), resolve_world_set("dynabarn")
    assert ws.set_hash == shipped.set_hash
    assert shipped.set_hash == SET_HASH
    assert len(ws) == 60 and sum(len(w.params["movers"]) for w in ws) == 963
    assert (tmp_path / "dyn" / "LICENSE").read_bytes() == (SRC / "LICENSE").read_bytes()
    assert "repaired before parsing" in (tmp_path / "dyn" / "PROVENANCE.md").read_text()
    counts = [len(shipped.load(i).params["movers"]) for i in shipped.ids]
    assert [min(counts[a:a + 20]) for a in (0, 20, 40)] == [5, 15, 20]
    assert [max(counts[a:a + 20]) for a in (0, 20, 40)] == [14, 19, 24]


def _bad_import(tmp_path, capsys, src, what):
    out = tmp_path / "out"
    assert main(["worlds", "import", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert what in err, err
    assert not out.exists() and not list(tmp_path.glob(".out*"))  # nothing written, no temporary left
    return err


def test_import_refuses_a_truncated_world(tmp_path, capsys):
    src = _src(tmp_path)
    f = src / "worlds" / "world_17.world"
    f.write_bytes(f.read_bytes()[: len(f.read_bytes()) // 2])
    _bad_import(tmp_path, capsys, src, "world_17.world: not a valid .world file")


@pytest.mark.parametrize("edit,what", [
    (lambda d: d["easylibobs_51"]["keyframes"].__setitem__(2, [1.0, 0.0, 0.0]), "times must not decrease"),
    (lambda d: d["easylibobs_51"].__setitem__("keyframes", [[0.0, 1.0, 1.0]]), "at least 2"),
    (lambda d: d["easylibobs_51"]["keyframes"].__setitem__(1, [1.0, "NaN", 0.0]), "non-finite"),
    (lambda d: d.pop("easylibobs_51"), "plugin 'easylibobs_51' has no trajectory"),
])  # fmt: skip
def test_import_refuses_a_bad_trajectory_entry(tmp_path, capsys, edit, what):
    src = _src(tmp_path)
    d = json.loads((src / "trajectories.json").read_text())
    edit(d)
    text = json.dumps(d).replace('"NaN"', "NaN")
    (src / "trajectories.json").write_text(text)
    err = _bad_import(tmp_path, capsys, src, what)
    assert "easylibobs_51" in err


# --------------------------------------------------------------------------- the benchmark
def test_benchmark_rows_and_phase_option(tmp_path):
    cfg = BenchmarkConfig(world_set="dynabarn", worlds=(23,), planners=("test_goal",), speeds=(1.0,),
                          protocol="dynabarn", runs=2, timeout_s=4.0)
    run_benchmark(cfg, tmp_path / "d", workers=1, progress=False, timing=False)
    rows = read_episode_file(tmp_path / "d" / "episodes.csv")
    meta = json.loads((tmp_path / "d" / "run.json").read_text())
    assert meta["rules"]["name"] == "dynabarn" and "phase_s" not in meta["config"]
    assert "broken" in meta["score"]["challenge"]
    names = {r["scenario"] for r in rows}
    assert len(names) == 2 and all(n.startswith("dynabarn/medium/23/phase") for n in names)
    assert all(float(r["ref_path_m"]) == 20.0 and r["contact"] in ("none", "moving", "static") for r in rows)
    assert all(math.isfinite(float(r["min_moving_dist_m"])) for r in rows)
    with pytest.raises(BenchmarkError, match="--phase"):
        BenchmarkConfig(world_set="barn_real", planners=("dwa",), protocol="paper", phase_s=1.0)
    fixed = BenchmarkConfig(world_set="dynabarn", worlds=(23,), planners=("test_goal",), speeds=(1.0,),
                            protocol="dynabarn", runs=2, timeout_s=4.0, phase_s=3.5)
    run_benchmark(fixed, tmp_path / "f", workers=1, progress=False, timing=False)
    assert {r["scenario"] for r in read_episode_file(tmp_path / "f" / "episodes.csv")} == {
        "dynabarn/medium/23/phase3.500"}
    # the report: its own table (both score columns named), and never mixed with another protocol's folder
    assert main(["report", str(tmp_path / "d"), "--out", str(tmp_path / "rep"), "--no-plots"]) == 0
    table = (tmp_path / "rep" / "table.md").read_text()
    assert "run.py score (broken)" in table and "| medium |" in table and "OT = 20 m" in table
    corner = ROOT / "results" / "safety" / "runs" / "corner"
    if corner.is_dir():
        assert main(["report", str(tmp_path / "d"), str(corner), "--out", str(tmp_path / "mix")]) == 2


@pytest.mark.slow
def test_dynabarn_benchmark_is_identical_for_1_and_2_workers(tmp_path):
    cfg = BenchmarkConfig(world_set="dynabarn", worlds=(0, 23, 45), planners=("test_goal", "test_still"),
                          speeds=(1.0,), protocol="dynabarn", runs=2, timeout_s=30.0)
    run_benchmark(cfg, tmp_path / "one", workers=1, progress=False, timing=False)
    run_benchmark(cfg, tmp_path / "two", workers=2, progress=False, timing=False)
    a = (tmp_path / "one" / "episodes.csv").read_bytes()
    assert a == (tmp_path / "two" / "episodes.csv").read_bytes()
    rows = read_episode_file(tmp_path / "one" / "episodes.csv")
    assert {r["status"] for r in rows} >= {"collision"} and any(r["contact"] == "moving" for r in rows)


def test_scenario_instance_routes_dynabarn():
    ws = resolve_world_set("dynabarn")
    inst = scenario_instance("dynabarn", ws, 50, ws.load(50), 1.0, 5)
    assert inst.variant == "hard" and len(inst.moving) == len(ws.load(50).params["movers"])


def test_run_cli_moves_the_movers_of_a_dynabarn_world(capsys):
    assert main(["run", "--planner", "test_goal", "--world", "dynabarn:23", "--speed", "1.0", "--seed", "4",
                 "--phase", "10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rules"] == "dynabarn" and out["phase_s"] == 10.0 and out["ref_path_m"] == 20.0
    still = main(["run", "--planner", "test_goal", "--world", "barn_real_sample:1", "--speed", "1.0", "--phase", "1"])
    assert still == 2 and "has no movers" in capsys.readouterr().err


@pytest.mark.parametrize("profile", ["ideal", "gazebo"])
def test_the_cull_never_skips_a_contact(profile):
    # movers placed at random around the robot: the culled contact test agrees with fcl on every mover
    w = World(name="c", cylinders=np.zeros((0, 3)), start=(0.0, 0.0, 0.0), goal=(9.0, 0.0), path=[(0, 0), (9, 0)])
    rng = np.random.default_rng(5)
    movers = tuple(KeyframedObstacle(((0.0, 5.0 + i, 5.0), (1.0, 6.0 + i, 5.0)), 1.0, radius=0.5, name=f"m{i}")
                   for i in range(6))
    sim = Simulator(w, moving=movers, profile=profile)
    agree = hits = 0
    ms = sim._movers
    for _ in range(400):
        for i in range(len(ms)):  # teleport every mover near the robot (0.4 .. 1.2 m from its centre)
            r, a = rng.uniform(0.4, 1.2), rng.uniform(-math.pi, math.pi)
            ms.xyv[i, :2] = r * math.cos(a), r * math.sin(a)
        ms.moved()
        culled = sim._in_contact()
        sim._clear_at = None
        quick = sim._contact_now()  # the step's check: the exact clearances first, fcl only when near
        for i in range(len(ms)):
            ms.sync(i)
        brute = any(sim._col.hits_object(m.obj) for m in sim._moving) or sim._col.hits_static()
        agree += culled == brute == quick
        hits += brute
    assert agree == 400 and 0 < hits < 400


def test_the_movers_kernel_equals_keyframepath_bit_for_bit():
    """MoverSet's one-call keyframe_states against KeyframePath.state, mover by mover, for all 600 DynaBARN
    trajectories at random phases, over times before, across and long after the loop's wrap."""
    from barn_eval.sim.movers import MoverSet

    traj = _traj()
    rng = np.random.default_rng(8)
    entries = list(traj.values()) if isinstance(traj, dict) else traj
    obs = [KeyframedObstacle(e["keyframes"], e["loop_s"], clock_offset_s=float(rng.uniform(0, e["loop_s"])),
                             name=str(i)) for i, e in enumerate(entries)]
    ms = MoverSet(obs, np.zeros((0, 3)), np.zeros((0, 5)))
    paths = [KeyframePath(o) for o in obs]
    times = np.concatenate([[0.0, 1e-9], rng.uniform(0, 100, 40), np.arange(0, 300, 7.3)])
    for t in times.tolist():
        ms.update(t, 0.0, 0.0)
        want = np.array([p.state(t) for p in paths])
        assert np.array_equal(ms.xyv, want), t
        assert np.array_equal(ms.cyl[:, :2], want[:, :2])


@pytest.mark.slow
@pytest.mark.parametrize("planner,worlds", [("drl_nsuo", (0, 23)), ("fast_dwa", (56,))])
def test_committed_dynabarn_episodes_rerun_identically(tmp_path, planner, worlds):
    d = ROOT / "results" / "dynabarn" / "runs" / "ideal"
    if not (d / "episodes.csv").is_file():
        pytest.skip("no committed results/dynabarn/runs/ideal")
    c = json.loads((d / "run.json").read_text())["config"]
    cfg = BenchmarkConfig(world_set=c["world_set"], worlds=worlds, planners=(planner,), speeds=tuple(c["speeds"]),
                          runs=c["runs"], seed=c["seed"], protocol="dynabarn", profile=c["profile"],
                          trace_worlds=(worlds[0],))
    run_benchmark(cfg, tmp_path / "re", workers=1, progress=False, timing=False)
    old = {(r["planner"], r["speed"], r["world"], r["run"]): r for r in read_episode_file(d / "episodes.csv")}
    new = read_episode_file(tmp_path / "re" / "episodes.csv")
    assert len(new) == len(worlds) * len(c["speeds"])
    for r in new:
        assert r == old[(r["planner"], r["speed"], r["world"], r["run"])]
