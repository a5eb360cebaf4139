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
