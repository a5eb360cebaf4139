"""``bench episode``: exclusive CPU time per component, nested calls charged to the inner one."""

from __future__ import annotations

import time

import pytest

from barn_eval.perf import episode as EB


def _burn(s):
    t = time.process_time()
    while time.process_time() - t < s:
        pass


def test_nested_components_are_charged_exclusively():
    clock = EB._Clock()
    inner = clock.wrap("inner", lambda: _burn(0.03))

    def outer_fn():
        _burn(0.02)
        inner()

    clock.wrap("outer", outer_fn)()
    assert 0.03 <= clock.total["inner"] < 0.1
    assert 0.02 <= clock.total["outer"] < 0.05  # its own 20 ms, not also the inner 30 ms


def test_a_dwa_episode_split_adds_up_and_names_the_move_base_parts():
    from barn_eval.worlds.world import resolve_world_set

    ws = resolve_world_set("barn_real_sample")
    row = EB.profile_planner("dwa", [ws.load(151)], 1.0, "ideal", 10.0)
    parts = row["components"]
    for name in ("dwa rollouts", "dwa distance grids", "navfn", "costmap scan update", "sim physics+collision",
                 "sim lidar", "planner other", "episode loop"):
        assert parts[name]["s"] > 0, name
    assert sum(p["s"] for p in parts.values()) == pytest.approx(row["cpu_s"], rel=0.05)
    assert row["control_steps"] > 50 and row["episodes"] in (["success"], ["timeout"], ["collision"])


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """DWA and E2E at both speeds in two sample worlds (timeout 8 s): a finished benchmark folder."""
    from barn_eval.bench.config import BenchmarkConfig
    from barn_eval.bench.run import run_benchmark

    out = tmp_path_factory.mktemp("split") / "run"
    run_benchmark(BenchmarkConfig(world_set="barn_real_sample", worlds=(151, 251), planners=("dwa", "e2e"),
                                  runs=1, timeout_s=8.0), out, workers=1, progress=False, timing=False)
    return out


def test_a_benchmark_split_replays_its_rows_and_weighs_planners_by_their_cost(small_run):
    """``bench episode --from``: the rows of every N-th world replayed (each checked against its row), the
    components adding up to the CPU per planner and over the run, the planners' shares summing to one."""
    from barn_eval.bench.files import read_episode_file

    out = EB.benchmark_split(small_run, 2)
    assert out["worlds"] == [151]
    rows = [r for r in read_episode_file(small_run / "episodes.csv") if r["world"] == "151"]
    assert out["episodes"] == len(rows) == 4
    assert set(out["planners"]) == {"dwa", "e2e"}
    assert sum(p["share_of_run"] for p in out["planners"].values()) == pytest.approx(1.0, abs=1e-3)
    for name, p in out["planners"].items():
        assert p["episodes"] == 2 and p["control_steps"] > 0
        assert sum(c["s"] for c in p["components"].values()) == pytest.approx(p["cpu_s"], rel=0.05)
        assert p["simulated_s"] == pytest.approx(sum(float(r["time_s"]) for r in rows if r["planner"] == name), abs=0.2)
    dwa = out["planners"]["dwa"]["components"]
    assert dwa["navfn"]["s"] > 0 and dwa["dwa rollouts"]["s"] > 0 and dwa["costmap inflation"]["s"] > 0
    e2e = out["planners"]["e2e"]["components"]
    assert "dwa rollouts" not in e2e and e2e["network"]["s"] > 0
    assert sum(c["s"] for c in out["components"].values()) == pytest.approx(out["cpu_s"], rel=0.05)
    only = EB.benchmark_split(small_run, 1, ("e2e",))
    assert set(only["planners"]) == {"e2e"} and only["episodes"] == 4


def test_a_benchmark_split_refuses_a_row_it_does_not_reproduce(tmp_path, small_run):
    from barn_eval import cli
    from barn_eval.bench.errors import BenchmarkError
    from barn_eval.bench.files import read_episode_file, write_episode_file

    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "run.json").write_bytes((small_run / "run.json").read_bytes())
    rows = read_episode_file(small_run / "episodes.csv")
    rows[0]["time_s"] = "1.23"
    rows[0]["status"] = "success" if rows[0]["status"] != "success" else "timeout"
    write_episode_file(bad / "episodes.csv", rows)
    with pytest.raises(BenchmarkError, match="the replay gives"):
        EB.benchmark_split(bad, 1)
    assert cli.main(["bench", "episode", "--from", str(tmp_path / "nowhere")]) == 2
    assert cli.main(["bench", "episode", "--from", str(small_run), "--every", "0"]) == 2
