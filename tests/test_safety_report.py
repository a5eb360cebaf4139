"""Issue 11 part 2: the "Unexpected obstacles" report over scenario-protocol folders."""

import math

import numpy as np
import pytest
import scenario_planners as sp

from barn_eval.bench.config import BenchmarkConfig, BenchmarkError
from barn_eval.bench.run import run_benchmark
from barn_eval.cli import main
from barn_eval.results.safety import bootstrap_stat_ci, safety_rows, table_md, write_safety_report
from barn_eval.results.scoring import load_results

FIXTURE_STATIC = __import__("pathlib").Path(__file__).resolve().parent / "fixtures" / "results_small"


@pytest.fixture(scope="module")
def corner_run(tmp_path_factory):
    sp.register()
    out = tmp_path_factory.mktemp("safety") / "corner"
    # env2 static, env2 centre lane at the nominal timing, one renv1, one renv3
    cfg = BenchmarkConfig(world_set="corner", worlds=(0, 6, 13, 21), planners=("test_route", "test_stopper"),
                          speeds=(1.0,), protocol="corner", timeout_s=25.0)
    run_benchmark(cfg, out, workers=2, progress=False, timing=False)
    yield out
    sp.unregister()


def test_rows_count_moving_collisions_and_distances(corner_run):
    res = load_results([corner_run])
    rows = {r.planner: r for r in safety_rows(res)}
    route, stop = rows["test_route"], rows["test_stopper"]
    assert route.suite == stop.suite == "corner" and route.n == stop.n == 4
    eps = [e for e in res.episodes if e.planner == "test_route"]
    assert route.moving == sum(e.status == "collision" and e.contact == "moving" for e in eps) >= 1
    assert route.success == sum(e.status == "success" for e in eps) >= 1  # at least the static control
    assert stop.moving == stop.static == stop.success == 0 and stop.timeout == 4
    # the static control has no moving obstacle: its distance is not counted
    assert route.n_dist == stop.n_dist == 3
    d = np.array([e.min_moving_dist_m for e in res.episodes if e.planner == "test_stopper"])
    d = d[np.isfinite(d)]
    assert stop.dist_median == pytest.approx(float(np.median(d)))
    assert stop.dist_p5 == pytest.approx(float(np.percentile(d, 5)))
    assert stop.dist_median_ci == bootstrap_stat_ci(d, np.median)
    assert math.isnan(stop.region_rate)  # the stopper never reaches the corner's marked region
    assert math.isfinite(route.region_rate) and route.n_region == 4


def test_bootstrap_stat_ci_by_hand():
    lo, hi = bootstrap_stat_ci([1.0, 1.0, 1.0], np.median)
    assert lo == hi == 1.0
    lo, hi = bootstrap_stat_ci([0.0, 10.0], np.mean, n_boot=4000)
    assert lo == 0.0 and hi == 10.0  # both extremes are drawn often enough
    assert all(math.isnan(x) for x in bootstrap_stat_ci([], np.median))


def test_report_files_and_section(corner_run, tmp_path):
    written = {p.name for p in write_safety_report([corner_run], tmp_path / "r")}
    assert {"table.md", "safety.csv", "corner_speed.png", "trajectories_renv1.png",
            "trajectories_renv3.png"} <= written
    text = (tmp_path / "r" / "table.md").read_text()
    assert "## Unexpected obstacles" in text and "| test_route | 1.0 m/s | 4 |" in text
    assert "Per variant (corner)" in text
    # a pure function of the folder: byte-identical twice
    write_safety_report([corner_run], tmp_path / "r2")
    for name in ("table.md", "safety.csv"):
        assert (tmp_path / "r" / name).read_bytes() == (tmp_path / "r2" / name).read_bytes()
    assert table_md(load_results([corner_run])) == text


def test_cli_report_picks_the_safety_report_and_refuses_a_mix(corner_run, tmp_path, capsys):
    assert main(["report", str(corner_run), "--out", str(tmp_path / "cli"), "--no-plots"]) == 0
    assert "Unexpected obstacles" in (tmp_path / "cli" / "table.md").read_text()
    capsys.readouterr()
    assert main(["report", str(corner_run), str(FIXTURE_STATIC), "--out", str(tmp_path / "mix"), "--no-plots"]) == 2
    assert "report them separately" in capsys.readouterr().err
    with pytest.raises(BenchmarkError, match="not a scenario protocol"):
        write_safety_report([FIXTURE_STATIC], tmp_path / "x")
