"""`barn-eval train e2e|drl_vo` forwards to those planners' own trainers."""

import importlib

import pytest

from barn_eval.cli import main


@pytest.mark.parametrize("agent, module", [("e2e", "planners.e2e.train"), ("drl_vo", "planners.drl_vo.train")])
def test_forwarded_trainers_get_steps_seed_and_out(agent, module, monkeypatch, tmp_path):
    seen = []
    mod = importlib.import_module(module)
    monkeypatch.setattr(mod, "main", lambda argv: seen.append(argv) or 0)
    assert main(["train", agent, "--steps", "300", "--seed", "4", "--out", str(tmp_path)]) == 0
    assert seen == [["--seed", "4", "--steps", "300", "--out", str(tmp_path)]]
    assert main(["train", agent]) == 0  # defaults: the trainer's own (those of the shipped weights)
    assert seen[-1] == ["--seed", "0"]


def test_sac_only_options_are_refused_for_forwarded_agents(capsys):
    assert main(["train", "drl_vo", "--set", "sac.batch_size=64"]) == 2
    err = capsys.readouterr().err
    assert "--set is for drl_nsuo and ipaprec" in err and "python -m planners.drl_vo.train --help" in err
