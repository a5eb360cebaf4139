"""`barn-eval replay`: a benchmark's collisions run again exactly, checked against their rows, and how they began."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import runner_fakes as fakes
from runner_fakes import registered_fakes  # noqa: F401 - autouse: the fakes registered per test

from barn_eval import cli
from barn_eval.bench.config import BenchmarkConfig
from barn_eval.bench.errors import BenchmarkError
from barn_eval.bench.files import read_episode_file, write_episode_file
from barn_eval.bench.replay import motion_of, replay
from barn_eval.bench.run import run_benchmark
from barn_eval.worlds.world import World, write_world_set


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """fake_good (straight ahead at the run's speed) in two worlds: a cylinder on its line 3 m ahead
    (a collision while driving forward), and a clear one (a success)."""
    root = tmp_path_factory.mktemp("worlds") / "two"
    path = np.array([[-2.25, 3.0], [-2.25, 13.0]])
    worlds = {0: World(name="two/0", cylinders=np.array([[-2.25, 6.0, 0.075]]), path=path),
              1: World(name="two/1", cylinders=np.array([[1.0, 6.0, 0.075]]), path=path)}
    ws = write_world_set(root, worlds, {"name": "two"}, overwrite=True)
    fakes.register_fakes()
    out = tmp_path_factory.mktemp("run") / "r"
    run_benchmark(BenchmarkConfig(world_set=str(ws.root), worlds=(0, 1), planners=("fake_good",), runs=1), out,
                  workers=1, progress=False, timing=False)
    return out


def test_motion_of_the_three_cases():
    assert motion_of((-0.2, 0.1)) == "reversing"
    assert motion_of((0.0, 1.0)) == "turning in place"
    assert motion_of((0.3, 0.0)) == "driving forward"


def test_replay_reproduces_the_collisions_and_tells_their_motion(run_dir):
    rows = read_episode_file(run_dir / "episodes.csv")
    assert sorted((r["world"], r["status"]) for r in rows) == [("0", "collision")] * 2 + [("1", "success")] * 2
    recs = replay(run_dir)
    assert [(r["world"], r["speed"]) for r in recs] == [(0, 0.5), (0, 1.0)]
    for r in recs:
        assert r["motion"] == "driving forward"
        assert r["contact_velocity"] == pytest.approx([r["speed"], 0.0], abs=1e-9)
    ok = replay(run_dir, status="success")
    assert [r["world"] for r in ok] == [1, 1] and all("motion" not in r for r in ok)


def test_replay_refuses_a_row_it_does_not_reproduce(tmp_path, run_dir):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "run.json").write_bytes((run_dir / "run.json").read_bytes())
    rows = read_episode_file(run_dir / "episodes.csv")
    for r in rows:
        if r["status"] == "collision" and r["speed"] == "1.0":
            r["time_s"] = "9.99"
    write_episode_file(bad / "episodes.csv", rows)
    with pytest.raises(BenchmarkError, match=r"world 0, run 0: the replay gives collision at .* the row collision "
                                             r"at 9.99 s: the code or the planner's files changed"):
        replay(bad)


def test_replay_cli_text_json_and_bad_input(tmp_path, run_dir, capsys):
    assert cli.main(["replay", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "fake_good @ 1 m/s, world 0 run 0" in out and "driving forward (body v +1.000 m/s" in out
    assert "fake_good @ 0.5 m/s: 1 collisions: 0 reversing, 0 turning in place, 1 driving forward" in out
    assert cli.main(["replay", str(run_dir), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["motions"] == [{"planner": "fake_good", "speed": s, "reversing": 0, "turning in place": 0,
                               "driving forward": 1} for s in (0.5, 1.0)]
    assert cli.main(["replay", str(tmp_path / "nothing")]) == 2
    assert "not a benchmark folder (run.json is missing)" in capsys.readouterr().err
    assert cli.main(["replay", str(run_dir), "--planners", "dwa"]) == 2
    assert "--planners dwa: no episode of theirs" in capsys.readouterr().err
    assert Path(run_dir / "episodes.csv").exists()
