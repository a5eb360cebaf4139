"""Third-party planners through a real ``barn_eval.planners`` entry point (the TEMPLATE.md example), and a
broken plugin listed as broken."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from barn_eval import cli, registry
from barn_eval.episode.loop import run_episode
from barn_eval.protocol import Status
from barn_eval.sim.testworlds import corridor_world

TEMPLATE = Path(__file__).resolve().parent.parent / "planners" / "TEMPLATE.md"


def _template_code() -> str:
    blocks = re.findall(r"```python\n(.*?)```", TEMPLATE.read_text(), flags=re.S)
    assert blocks, "TEMPLATE.md has no python example"
    return blocks[0]


def _install_dist(root: Path, dist: str, entry_points: dict[str, str]) -> None:
    """A minimal installed distribution: NAME-VER.dist-info with METADATA and entry_points.txt."""
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    lines = ["[barn_eval.planners]"] + [f"{k} = {v}" for k, v in entry_points.items()]
    (info / "entry_points.txt").write_text("\n".join(lines) + "\n")


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    (tmp_path / "tpl_go_straight.py").write_text(_template_code())
    _install_dist(tmp_path, "tpl-go-straight", {"go_straight": "tpl_go_straight:GoStraightPlanner"})
    _install_dist(tmp_path, "tpl-broken", {"broken_planner": "tpl_no_such_module:Nope"})
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("tpl_go_straight", None)


def test_entry_point_planner_is_listed_built_and_runs(plugin_dir, capsys):
    assert "go_straight" in registry.names() and "dwa" in registry.names()
    rows = {r["name"]: r for r in registry.describe()}
    row = rows["go_straight"]
    assert row["ok"] and row["source"] == "entry-point (tpl-go-straight)"
    assert row["control_rate_hz"] == 10.0 and row["uses_global_path"] is False and row["learned"] is False
    fields = {f[0]: f[2] for f in row["fields"]}
    assert fields == {"control_rate": 10.0, "stop_distance": 0.5, "k_heading": 1.5}
    # the broken plugin is listed with its error; the listing itself does not fail
    assert rows["broken_planner"]["ok"] is False
    assert "tpl_no_such_module" in rows["broken_planner"]["error"]
    # built strictly from overrides, validated, and it drives: the template solves the empty corridor
    p = registry.make("go_straight", {"stop_distance": "0.4"})
    assert p.config.stop_distance == 0.4 and p.control_rate == 10.0
    r = run_episode(corridor_world(), p, max_speed=0.5, seed=0)
    assert r.status == Status.SUCCESS
    assert 18.0 <= r.time_s < 18.5  # 9 m (10 m less the 1 m success radius) at 0.5 m/s
    with pytest.raises(Exception, match="stop_distance"):
        registry.make("go_straight", {"stop_distance": -1})
    # `barn-eval planners` shows both
    assert cli.main(["planners"]) == 0
    out = capsys.readouterr().out
    assert "go_straight  control 10 Hz, global path: no, learned: no" in out
    assert re.search(r"broken_planner  BROKEN .*tpl_no_such_module", out)


def test_unknown_planner_names_the_closest(plugin_dir):
    with pytest.raises(KeyError, match="Did you mean 'go_straight'"):
        registry.get("go_straigt")


def test_runtime_registered_planner_that_misbehaves_ends_in_error():
    from dataclasses import dataclass

    from barn_eval.agents.api import Planner, PlannerConfig

    @dataclass(frozen=True)
    class _Cfg(PlannerConfig):
        control_rate: float = 20.0
        fail: str = "nan"

    class _Bad(Planner):
        name = "tpl_bad"
        Config = _Cfg

        def act(self, obs):
            if self.config.fail == "raise":
                raise RuntimeError(f"boom at t={obs.time:.2f}")
            return float("nan"), 0.0

    registry.register("tpl_bad", _Bad)
    try:
        r = run_episode(corridor_world(), registry.make("tpl_bad"), max_speed=0.5, seed=0)
        assert r.status == Status.ERROR and "nan" in r.error.lower()
        r = run_episode(corridor_world(), registry.make("tpl_bad", {"fail": "raise"}), max_speed=0.5, seed=0)
        assert r.status == Status.ERROR and "boom at t=0.00" in r.error
        with pytest.raises(KeyError, match="already registered"):
            registry.register("tpl_bad", _Bad)
    finally:
        registry.unregister("tpl_bad")
    assert "tpl_bad" not in registry.names()


def test_benchmark_default_is_the_builtin_planners():
    """A plugin (here a runtime registration) joins `--planners all`, never the default `builtin` set."""
    from barn_eval import registry

    builtin = registry.builtin_names()
    assert {"dwa", "fast_dwa", "eband", "e2e", "drl_vo", "drl_nsuo", "ipaprec"} <= set(builtin)
    registry.register("zz_plugin_probe", "planners.dwa:DWAPlanner")
    try:
        assert "zz_plugin_probe" in registry.names() and "zz_plugin_probe" not in registry.builtin_names()
    finally:
        registry.unregister("zz_plugin_probe")
