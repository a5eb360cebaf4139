"""`barn-eval planners` and `barn-eval run`: listing, one episode with its verdict and picture, bad input."""

from __future__ import annotations

import json

import pytest

from barn_eval import cli


def test_planners_lists_builtins_with_fields(capsys):
    assert cli.main(["planners"]) == 0
    out = capsys.readouterr().out
    assert "dwa  control 20 Hz, global path: yes, learned: no" in out
    assert "fast_dwa  control 20 Hz, global path: yes, learned: no" in out
    assert "eband  control 20 Hz, global path: yes, learned: no" in out
    assert "vx_samples (int) = 6" in out and "vx_samples (int) = 12" in out
    assert "footprint_padding (float) = 0.1" in out


def test_planners_json(capsys):
    assert cli.main(["planners", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    dwa = rows["dwa"]
    assert dwa["ok"] and dwa["control_rate_hz"] == 20.0 and dwa["uses_global_path"] is True
    fields = {f["name"]: f["default"] for f in dwa["fields"]}
    assert fields["sim_time"] == 2.0 and fields["occdist_scale"] == 0.1 and fields["pdist_scale"] == 0.75


@pytest.mark.slow
def test_run_prints_the_verdict_and_draws_the_png(tmp_path, capsys):
    png = tmp_path / "run.png"
    code = cli.main(["run", "--planner", "dwa", "--world", "barn_real_sample:1", "--speed", "0.5",
                     "--seed", "0", "--png", str(png)])
    assert code == 0
    out = capsys.readouterr().out
    assert out.startswith("barn_real_sample/1  dwa @ 0.5 m/s (seed 0, profile ideal, lidar paper): SUCCESS after ")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_run_json_with_config_file_and_overrides(tmp_path, capsys):
    toml = tmp_path / "dwa.toml"
    toml.write_text("[dwa]\nvx_samples = 4\nplanner_rate = 2.0\n")
    code = cli.main(["run", "--planner", "dwa", "--world", "barn_real_sample:1", "--speed", "1.0", "--json",
                     "--planner-config", str(toml), "--set", "vtheta_samples=10", "--lidar", "ust10"])
    assert code == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["status"] in ("success", "timeout", "collision") and rec["speed"] == 1.0 and rec["lidar"] == "ust10"
    assert rec["world"] == "barn_real_sample/1"


@pytest.mark.slow
def test_run_reports_how_the_robot_touched(capsys):
    """A committed gazebo collision (results/gazebo/paper: DWA at 0.5 m/s in world 207, its episode seed)
    replayed by `run`: the escape rollout's blind backup, v < 0 at contact, in the JSON and the text."""
    argv = ["run", "--planner", "dwa", "--world", "barn_real:207", "--speed", "0.5", "--profile", "gazebo",
            "--seed", "812178507"]
    assert cli.main(argv + ["--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["status"] == "collision" and rec["time_s"] == 17.46
    assert rec["contact_velocity"][0] < -0.4
    assert cli.main(argv) == 0
    assert "  contact reversing: body v -0.500 m/s" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--planner", "dwq"], "unknown planner 'dwq'. Did you mean 'dwa'?"),
    (["--set", "vx_samplez=3"], "unknown key 'vx_samplez' (did you mean 'vx_samples'?)"),
    (["--set", "vx_samples=0"], "vx_samples must be >= 1"),
    (["--set", "vx_samples=many"], "DWAConfig.vx_samples: expected int, got 'many'"),
    (["--set", "max_vel_x=-1"], "max_vel_x must be positive"),
    (["--set", "novalue"], "write KEY=VALUE"),
    (["--speed", "fast"], "--speed 'fast' is not a number"),
    (["--speed", "0"], "--speed must be a positive number"),
    (["--world", "barn_real_sample"], "must name one world, as SET:ID"),
    (["--world", "no_such_set:1"], "unknown world set 'no_such_set'"),
    (["--world", "barn_real_sample:7"], "unknown world id 7"),
    (["--seed", "-3"], "--seed must be >= 0"),
])
def test_run_bad_input_is_one_line_exit_2(argv, message, capsys):
    base = {"--planner": "dwa", "--world": "barn_real_sample:1", "--speed": "0.5"}
    args = ["run"]
    given = dict(zip(argv[::2], argv[1::2]))
    for k, v in base.items():
        args += [k, given.pop(k, v)]
    for k, v in given.items():
        args += [k, v]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("barn-eval: error: ") and message in err and "\n" not in err


def test_run_bad_toml(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("vx_samples = = 3\n")
    assert cli.main(["run", "--planner", "dwa", "--world", "barn_real_sample:1", "--speed", "0.5",
                     "--planner-config", str(bad)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert cli.main(["run", "--planner", "dwa", "--world", "barn_real_sample:1", "--speed", "0.5",
                     "--planner-config", str(tmp_path / "missing.toml")]) == 2
    assert "no such config file" in capsys.readouterr().err
