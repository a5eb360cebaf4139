"""Protocols, simulator profiles and rule sets are registered values: a plugin adds one of each at run time
(as tests/test_plugin.py adds a planner) and a benchmark runs with them through the CLI, its spawned workers
included; unknown names name the closest valid one; built-ins cannot be replaced."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import runner_fakes as fakes

from barn_eval import cli
from barn_eval.bench import protocols
from barn_eval.bench.config import (
    BenchmarkConfig,
    BenchmarkError,
    default_world_set,
    protocol_defaults,
)
from barn_eval.bench.files import read_episode_file
from barn_eval.rules import RulesError, rule_set, unregister_rules
from barn_eval.sim.specs import PROFILES, profile_preset, unregister_profile

PLUGIN = '''
from barn_eval.bench.protocols import Protocol, register_protocol
from barn_eval.protocol import ClockStart
from barn_eval.rules import RuleSet, register_rules
from barn_eval.sim.specs import SimProfile, register_profile


def first_two(available):
    """The set's two lowest world ids."""
    return tuple(sorted(int(i) for i in available))[:2]


register_rules(RuleSet("quick", None, None, 1.0, 30.0, ClockStart.ZERO))
register_profile(SimProfile("laggy", lag_v_s=1.0, lag_w_s=1.0))
register_protocol(Protocol("first_two", first_two, runs=3, rules="quick", summary="the first two worlds x 3 runs"))
'''


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    (tmp_path / "h2_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    fakes.register_fakes()
    import h2_plugin  # noqa: F401 - registers on import, as a plugin package does

    yield tmp_path
    fakes.unregister_fakes()
    protocols.unregister_protocol("first_two")
    unregister_profile("laggy")
    unregister_rules("quick")
    sys.modules.pop("h2_plugin", None)


def _bench(out: Path, worlds: Path, profile: str, protocol: str = "first_two") -> int:
    return cli.main(["benchmark", "--protocol", protocol, "--profile", profile, "--worlds", str(worlds),
                     "--planners", "fake_good", "--speeds", "1.0", "--out", str(out), "--workers", "1",
                     "--no-timing", "--quiet"])


def test_a_plugin_protocol_and_profile_run_a_benchmark(plugin, tmp_path):
    tiny = fakes.tiny_world_set(tmp_path / "tiny", n=4)
    assert "first_two" in protocols.protocol_names() and "laggy" in PROFILES
    assert protocol_defaults("first_two", tiny.ids) == ((0, 1), 3) and default_world_set("first_two") == "barn_real"
    assert _bench(tmp_path / "lag", tiny.root, "laggy") == 0
    assert _bench(tmp_path / "ideal", tiny.root, "ideal") == 0
    meta = json.loads((tmp_path / "lag" / "run.json").read_text())
    c = meta["config"]
    assert (c["protocol"], c["profile"], c["rules"], c["runs"], c["worlds"]) == ("first_two", "laggy", "quick", 3, [0, 1])
    assert c["timeout_s"] == 30.0 and c["clock_start"] == "zero" and c["lidar"] == "paper"
    assert meta["profile"]["lag_v_s"] == 1.0 and meta["rules"]["timeout_s"] == 30.0
    lag, ideal = (read_episode_file(tmp_path / d / "episodes.csv") for d in ("lag", "ideal"))
    assert len(lag) == len(ideal) == 2 * 3  # 2 worlds x 3 runs, the worker ran every episode
    assert {r["status"] for r in ideal} == {"success"}
    # the workers simulated the plugin's profile: its lag makes every drive to the goal slower
    assert all(float(a["time_s"]) > float(b["time_s"]) for a, b in zip(lag, ideal))
    # the report of a plugin protocol's folder is the Table I one (Protocol.report's default)
    assert cli.main(["report", str(tmp_path / "lag"), "--out", str(tmp_path / "rep"), "--no-plots"]) == 0
    assert "DWA" in (tmp_path / "rep" / "table.md").read_text()


def test_unknown_names_name_the_closest(plugin, tmp_path, capsys):
    with pytest.raises(BenchmarkError, match=r"unknown protocol 'first_tw'; valid: paper, .*first_two "
                                             r"\(did you mean 'first_two'\?\)"):
        BenchmarkConfig(planners=("fake_good",), protocol="first_tw")
    with pytest.raises(KeyError, match=r"valid profiles: ideal, gazebo, laggy \(did you mean 'laggy'\?\)"):
        profile_preset("lagy")
    with pytest.raises(RulesError, match=r"did you mean 'quick'"):
        rule_set("quik")
    tiny = fakes.tiny_world_set(tmp_path / "tiny", n=2)
    with pytest.raises(SystemExit) as e:  # the CLI: argparse's choices, exit 2
        _bench(tmp_path / "x", tiny.root, "laggy", protocol="first_tw")
    assert e.value.code == 2
    assert "invalid choice: 'first_tw'" in capsys.readouterr().err


def test_registrations_are_checked_and_built_ins_stay(plugin):
    from barn_eval.bench.protocols import Protocol, register_protocol
    from barn_eval.rules import RuleSet, register_rules
    from barn_eval.sim.specs import SimProfile, register_profile

    with pytest.raises(BenchmarkError, match="'paper' is already registered"):
        register_protocol(Protocol("paper", protocols.every_world), overwrite=True)
    with pytest.raises(BenchmarkError, match="'first_two' is already registered"):
        register_protocol(Protocol("first_two", protocols.every_world))
    with pytest.raises(BenchmarkError, match="unknown rule set 'nope'"):
        register_protocol(Protocol("needs_rules", protocols.every_world, rules="nope"))
    with pytest.raises(BenchmarkError, match="needs a scenario builder"):
        Protocol("moving", protocols.every_world, sets="scenario")
    with pytest.raises(ValueError, match="'gazebo' is already registered"):
        register_profile(SimProfile("gazebo"), overwrite=True)
    with pytest.raises(RulesError, match="'paper' is already registered"):
        register_rules(RuleSet("paper", None, None, 1.0, 10.0, "zero"), overwrite=True)
    assert profile_preset("gazebo").lidar == "ust10" and rule_set("paper").timeout_s == 100.0
