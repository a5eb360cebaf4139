"""The committed Table I runs reproduce row for row: 3 worlds x every planner of the run x both speeds, under
both profiles, rerun by today's code and compared with results/paper and results/gazebo/paper (timing
columns aside). A speed-up must not change a single episode; a deliberate behaviour change has to
rerun the committed tables (make benchmark), which this test then checks again."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from barn_eval.bench.config import BenchmarkConfig
from barn_eval.bench.run import run_benchmark

ROOT = Path(__file__).resolve().parents[1]
WORLDS = (3, 13, 14)  # the first three worlds of the paper's set
TIMING = {"planner_ms_mean"}


def _rows(path: Path) -> dict:
    with open(path, newline="") as f:
        return {(r["planner"], r["speed"], r["world"], r["run"]): r for r in csv.DictReader(f)}


@pytest.mark.slow
@pytest.mark.parametrize("committed", ["results/paper", "results/gazebo/paper"])
def test_committed_paper_rows_are_reproduced(tmp_path, committed):
    run = json.loads((ROOT / committed / "run.json").read_text())["config"]
    cfg = BenchmarkConfig(protocol="paper", world_set="barn_real", worlds=WORLDS, planners=tuple(run["planners"]),
                          speeds=tuple(run["speeds"]), runs=1, profile=run["profile"])
    run_benchmark(cfg, tmp_path / "out", workers=2, progress=False, timing=False)
    new = _rows(tmp_path / "out" / "episodes.csv")
    old = _rows(ROOT / committed / "episodes.csv")
    assert len(new) == len(WORLDS) * len(run["planners"]) * len(run["speeds"])
    differ = {}
    for key, row in new.items():
        ref = old[key]
        d = {c: (row[c], ref[c]) for c in row if c not in TIMING and row[c] != ref[c]}
        if d:
            differ[key] = d
    assert not differ, f"{len(differ)} of {len(new)} rows differ from {committed}: {differ}"
