"""Options that agree (issue 12): benchmark --set KEY=VALUE with one planner and --planner-config,
defaults in every --help, descriptions, --world for worlds show/export, the stats legend, run --json's
scores (the same code as episodes.csv's) and the applied overrides."""

import argparse
import json
import math

import pytest
import runner_fakes as fakes

from barn_eval.cli import build_parser, main
from barn_eval.cli.benchmark import _overrides
from barn_eval.config import ConfigError


@pytest.fixture(autouse=True)
def _fakes():
    fakes.register_fakes()
    yield
    fakes.unregister_fakes()


def test_benchmark_set_takes_key_value_with_one_planner_and_says_where_to_report(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["benchmark", "--worlds", "barn300:0", "--planners", "fake_seeker", "--speeds", "1.0", "--out",
                 str(out), "--workers", "1", "--quiet", "--set", "skill=0.9"]) == 0
    meta = json.loads((out / "run.json").read_text())
    assert meta["config"]["planner_overrides"] == {"fake_seeker": {"skill": "0.9"}}
    assert meta["planners"]["fake_seeker"]["config"] == {"skill": 0.9}
    hint = capsys.readouterr().out.splitlines()[-1]
    assert hint == f"next: barn-eval report {out} --out {out / 'report'}" and "--out results" not in hint


def test_benchmark_set_forms():
    one, two = ("dwa",), ("dwa", "eband")
    assert _overrides(["vx_samples=3"], one) == (("dwa", (("vx_samples", "3"),)),)
    assert _overrides(["dwa.vx_samples=3"], one) == _overrides(["vx_samples=3"], one)
    assert _overrides(["dwa.vx_samples=3", "eband.x=1"], two) == (("dwa", (("vx_samples", "3"),)),
                                                                  ("eband", (("x", "1"),)))
    with pytest.raises(ConfigError, match="KEY=VALUE alone only when one planner is benchmarked"):
        _overrides(["vx_samples=3"], two)
    with pytest.raises(Exception, match="not benchmarked"):
        _overrides(["e2e.x=1"], two)


def test_benchmark_planner_config_tables_then_set_on_top(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[dwa]\nvx_samples = 4\nsim_time = 1.5\n[eband]\nflag = true\nxs = [1, 2]\n")
    got = dict(_overrides(["dwa.vx_samples=5"], ("dwa", "eband"), str(f)))
    assert dict(got["dwa"]) == {"vx_samples": "5", "sim_time": "1.5"}
    assert dict(got["eband"]) == {"flag": "true", "xs": "1,2"}
    with pytest.raises(ConfigError, match=r"table \[eband\] names a planner that is not benchmarked"):
        _overrides([], ("dwa",), str(f))
    flat = tmp_path / "flat.toml"
    flat.write_text("vx_samples = 4\n")
    assert _overrides([], ("dwa",), str(flat)) == (("dwa", (("vx_samples", "4"),)),)
    with pytest.raises(ConfigError, match="need exactly one benchmarked planner"):
        _overrides([], ("dwa", "eband"), str(flat))


def test_benchmark_planner_config_reaches_the_planners(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[fake_seeker]\nskill = 0.25\n")
    out = tmp_path / "c"
    assert main(["benchmark", "--worlds", "barn300:0", "--planners", "fake_seeker", "--speeds", "1.0", "--out",
                 str(out), "--workers", "1", "--quiet", "--planner-config", str(f)]) == 0
    assert json.loads((out / "run.json").read_text())["planners"]["fake_seeker"]["config"] == {"skill": 0.25}


def _walk(parser, path):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                yield from _walk(sub, path + [name])
        else:
            yield path, parser, a


def test_every_option_with_a_default_shows_it_and_every_verb_has_a_description():
    missing = [(" ".join(p), a.option_strings) for p, _, a in _walk(build_parser(), ["barn-eval"])
               if a.option_strings and a.default not in (None, False, [], argparse.SUPPRESS)
               and not isinstance(a, argparse._HelpAction) and "default" not in (a.help or "")]
    assert missing == []
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for verb in ("planners", "run", "benchmark", "report", "train", "worlds"):
        assert sub.choices[verb].description, verb


def test_train_help_states_each_agents_default_steps():
    from planners.drl_nsuo.train import agent_config
    from planners.drl_vo.train import PPOConfig
    from planners.e2e.train import TD3Config

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    steps = next(a for a in sub.choices["train"]._actions if "--steps" in a.option_strings).help
    for n in (agent_config("drl_nsuo").sac.total_steps, agent_config("ipaprec").sac.total_steps,
              TD3Config().total_steps, PPOConfig().total_steps):
        assert f"{n:,}" in steps


def test_worlds_export_and_show_take_world_as_an_option(tmp_path, capsys):
    assert main(["worlds", "export", "--world", "barn300:3", "--out", str(tmp_path / "e")]) == 0
    assert (tmp_path / "e" / "world_3.world").is_file()
    assert main(["worlds", "export", "barn300:4", "--out", str(tmp_path / "e")]) == 0  # positional still works
    assert main(["worlds", "show", "--world", "barn300:3", "--out", str(tmp_path / "s.png")]) == 0
    capsys.readouterr()
    assert main(["worlds", "show", "--out", str(tmp_path / "t.png")]) == 2
    assert "--world REF" in capsys.readouterr().err
    assert main(["worlds", "show", "barn300:1", "--world", "barn300:2", "--out", str(tmp_path / "u.png")]) == 2


def test_worlds_stats_prints_a_legend_with_units(capsys):
    assert main(["worlds", "stats", "barn300:0-1"]) == 0
    out = capsys.readouterr().out
    legend = out.split("columns:", 1)[1]
    for col in ("dist", "vis", "disp", "chardim", "tort", "path_m", "fill"):
        assert f"\n  {col} " in legend
    assert "grid cells of 0.15 m" in legend and "ratio" in legend and ", m" in legend
    assert main(["worlds", "stats", "barn300:0-1", "--csv"]) == 0
    assert "columns:" not in capsys.readouterr().out  # CSV stays machine-readable


@pytest.mark.slow
def test_run_json_has_the_scores_of_episodes_csv_and_the_applied_overrides(capsys):
    from barn_eval.bench.config import EpisodeKey
    from barn_eval.bench.worker import make_row
    from barn_eval.worlds.world import resolve_world_set

    assert main(["run", "--planner", "dwa", "--world", "barn_real_sample:1", "--speed", "1.0", "--json",
                 "--set", "vx_samples=4", "--set", "dwa.sim_time=1.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["planner_overrides"] == {"sim_time": 1.5, "vx_samples": 4}
    ref = resolve_world_set("barn_real_sample").load(1).path_length
    row = make_row(EpisodeKey("dwa", 1.0, "barn_real_sample", 1, 0), 0, ref, status=out["status"],
                   time_s=out["time_s"], distance_m=0.0, min_clearance_m=0.0, mean_change_rate=0.0,
                   planner_ms_mean=0.0)
    for k in ("score", "score_challenge", "ot_s", "ref_path_m"):
        assert math.isclose(out[k], float(row[k]), abs_tol=1e-6), k
    assert out["ot_s"] == pytest.approx(out["ref_path_m"] / 1.0)
    capsys.readouterr()
    assert main(["run", "--planner", "dwa", "--world", "barn_real_sample:1", "--speed", "1.0",
                 "--set", "eband.x=1"]) == 2
    assert "names planner 'eband'" in capsys.readouterr().err
