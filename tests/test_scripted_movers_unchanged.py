"""Issue 21 left the scripted movers alone: episodes of the committed scenario suites (results/safety/runs:
corner, crowd, dynamic on barn_real and barn300) rerun now give the committed rows byte for byte."""

import json
from pathlib import Path

import pytest

from barn_eval.bench.config import BenchmarkConfig
from barn_eval.bench.files import read_episode_file
from barn_eval.bench.run import run_benchmark

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "results" / "safety" / "runs"


@pytest.mark.slow
@pytest.mark.parametrize("suite,planner,worlds", [
    ("corner", "drl_nsuo", (6, 13)), ("crowd", "e2e", (0, 14)), ("dynamic_real", "ipaprec", (0, 6)),
    ("dynamic_gen", "drl_vo", (0,)),
])  # fmt: skip
def test_committed_scenario_episodes_rerun_identically(tmp_path, suite, planner, worlds):
    d = RUNS / suite
    if not (d / "episodes.csv").is_file():
        pytest.skip(f"no committed {d}")
    c = json.loads((d / "run.json").read_text())["config"]
    cfg = BenchmarkConfig(world_set=c["world_set"], worlds=worlds, planners=(planner,), speeds=tuple(c["speeds"]),
                          runs=c["runs"], seed=c["seed"], protocol=c["protocol"], rules=c["rules"], lidar=c["lidar"],
                          profile=c["profile"], clock_start=c["clock_start"], timeout_s=c["timeout_s"],
                          trace_worlds=(worlds[0],))
    run_benchmark(cfg, tmp_path / "re", workers=1, progress=False, timing=False)
    new = read_episode_file(tmp_path / "re" / "episodes.csv")
    old = {(r["planner"], r["speed"], r["world"], r["run"]): r for r in read_episode_file(d / "episodes.csv")}
    assert len(new) == len(worlds) * len(c["speeds"])
    for r in new:
        assert r == old[(r["planner"], r["speed"], r["world"], r["run"])]
