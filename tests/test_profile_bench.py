"""The simulator profile through the benchmark and the CLI: seeded, worker-independent, recorded, refused."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import runner_fakes as fakes

from barn_eval.bench.config import BenchmarkConfig, BenchmarkError
from barn_eval.bench.files import read_episode_file
from barn_eval.bench.run import run_benchmark
from barn_eval.sim.specs import make_profile, profile_preset


@pytest.fixture(autouse=True)
def _fakes():
    fakes.register_fakes()
    yield
    fakes.unregister_fakes()


def _cfg(**kw):
    base = dict(world_set="barn_real", worlds=(0, 207), planners=("fake_seeker",), speeds=(1.0,), runs=2,
                profile="gazebo", timeout_s=20.0)
    base.update(kw)
    return BenchmarkConfig(**base)


@pytest.mark.slow
def test_gazebo_runs_are_identical_with_1_and_2_workers_and_differ_between_runs(tmp_path):
    run_benchmark(_cfg(), tmp_path / "one", workers=1, progress=False, timing=False)
    run_benchmark(_cfg(), tmp_path / "two", workers=2, progress=False, timing=False)
    a = (tmp_path / "one" / "episodes.csv").read_bytes()
    assert a == (tmp_path / "two" / "episodes.csv").read_bytes()
    rows = read_episode_file(tmp_path / "one" / "episodes.csv")
    assert len(rows) == 4
    for w in ("0", "207"):  # the two runs of a world are different episodes
        r0, r1 = (r for r in rows if r["world"] == w)
        assert (r0["distance_m"], r0["time_s"]) != (r1["distance_m"], r1["time_s"])
    meta = json.loads((tmp_path / "one" / "run.json").read_text())
    assert meta["config"]["profile"] == "gazebo" and meta["config"]["lidar"] == "ust10"
    assert meta["profile"]["turn_slip"] == profile_preset("gazebo").turn_slip
    table = (tmp_path / "rep")
    from barn_eval.results.report import write_report

    write_report([tmp_path / "one"], table)
    assert "simulator profile `gazebo`" in (table / "table.md").read_text()


def test_resume_with_another_profile_is_refused(tmp_path):
    cfg = _cfg(worlds=(0,), runs=1)
    run_benchmark(cfg, tmp_path / "a", workers=1, progress=False, timing=False)
    with pytest.raises(BenchmarkError, match="profile"):
        run_benchmark(_cfg(worlds=(0,), runs=1, profile="ideal"), tmp_path / "a", resume=True, workers=1,
                      progress=False)
    with pytest.raises(BenchmarkError, match="profile"):
        run_benchmark(_cfg(worlds=(0,), runs=1, profile_overrides=(("turn_slip", "0"),)), tmp_path / "a",
                      resume=True, workers=1, progress=False)


def test_bad_profile_input_is_refused():
    with pytest.raises(BenchmarkError, match="valid profiles: ideal, gazebo"):
        _cfg(profile="gazbo")
    with pytest.raises(BenchmarkError, match=r"lag_v_s must be in \(0, 5\]"):
        _cfg(profile_overrides=(("lag_v_s", "0"),))
    with pytest.raises(BenchmarkError, match="simulates the 'ust10' LiDAR"):
        from barn_eval.bench.config import resolve_config

        resolve_config(_cfg(lidar="paper"))
    assert make_profile("gazebo", {"lag_v_s": "none", "odometry": "false"}).lag_v_s is None
    with pytest.raises(ValueError, match="body takes only 'none'"):
        make_profile("gazebo", {"body": "0"})
    with pytest.raises(ValueError, match="cannot be set"):
        make_profile("gazebo", {"name": "x"})
    assert make_profile("gazebo", {"body": "none"}).body is None


@pytest.mark.parametrize("args,needle", [
    (["--profile", "gazeb"], "invalid choice: 'gazeb' (choose from 'ideal', 'gazebo')"),
    (["--profile", "gazebo", "--profile-set", "turn_slip=1"], "turn_slip must be in [0, 1)"),
    (["--profile", "gazebo", "--profile-set", "gyro_noise=-0.1"], "gyro_noise must be in [0, 1]"),
    (["--profile", "gazebo", "--profile-set", "turn_slip"], "write FIELD=VALUE"),
])
def test_cli_profile_errors_exit_2(args, needle, tmp_path):
    cmd = [sys.executable, "-m", "barn_eval", "run", "--planner", "dwa", "--world", "barn_real:0", "--speed", "0.5",
           *args]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=Path(__file__).resolve().parent.parent)
    assert p.returncode == 2, p.stderr
    assert needle in p.stderr and "Traceback" not in p.stderr


@pytest.mark.slow
def test_profiles_table_side_by_side(tmp_path):
    from barn_eval.results.profile_table import write_profiles

    for prof in ("ideal", "gazebo"):
        run_benchmark(_cfg(worlds=(0,), runs=2, profile=prof, planners=("fake_seeker", "fake_cautious")),
                      tmp_path / prof, workers=1, progress=False, timing=False)
    md = write_profiles([tmp_path / "ideal", tmp_path / "gazebo"], tmp_path / "out")[0].read_text()
    assert "| ideal SR/CR/TO [SR CI] | gazebo SR/CR/TO [SR CI] | dSR gazebo |" in md
    assert md.count("| fake_") == 2
    with pytest.raises(BenchmarkError, match="at least two profiles"):
        write_profiles([tmp_path / "ideal"], tmp_path / "out2")


@pytest.mark.slow
def test_move_base_dwa_under_challenge2022_is_identical_with_1_and_2_workers(tmp_path):
    # the move_base state machine, footprint clearing and the 2022 rules in real episodes: worker count
    # changes nothing; run.json and the rows name the rule set and carry the move_base columns
    cfg = _cfg(planners=("dwa",), speeds=(0.5,), runs=1, rules="challenge2022", timeout_s=0.0, worlds=(0, 12))
    run_benchmark(cfg, tmp_path / "one", workers=1, progress=False, timing=False)
    run_benchmark(cfg, tmp_path / "two", workers=2, progress=False, timing=False)
    assert (tmp_path / "one" / "episodes.csv").read_bytes() == (tmp_path / "two" / "episodes.csv").read_bytes()
    meta = json.loads((tmp_path / "one" / "run.json").read_text())
    assert meta["config"]["rules"] == "challenge2022" and meta["config"]["clock_start"] == "moved"
    assert meta["rules"]["success_radius"] == 0.5 and meta["rules"]["start"] == [-2.0, 3.0, 1.57]
    rows = read_episode_file(tmp_path / "one" / "episodes.csv")
    assert all(r["recoveries"] != "" and r["aborted"] in ("0", "1") for r in rows)
    assert float(rows[0]["ref_path_m"]) != float(rows[1]["ref_path_m"])
