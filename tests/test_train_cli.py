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
    assert main(["train", agent, "--force"]) == 0  # defaults: the trainer's own (those of the shipped weights)
    assert seen[-1] == ["--seed", "0", "--force"]
    assert main(["train", agent, "--out", str(tmp_path), "--quiet"]) == 0
    assert seen[-1] == ["--seed", "0", "--out", str(tmp_path), "--quiet"]


@pytest.mark.parametrize("agent", ["drl_nsuo", "ipaprec", "e2e", "drl_vo"])
def test_train_without_force_refuses_to_replace_weights(agent, monkeypatch, tmp_path, capsys):
    """One output-exists rule: the shipped weights (the default --out) and any --out holding AGENT.pt."""
    import planners.drl_nsuo.train as sac_train

    for module in ("planners.e2e.train", "planners.drl_vo.train"):
        monkeypatch.setattr(importlib.import_module(module), "main", lambda argv: pytest.fail("trained"))
    monkeypatch.setattr(sac_train, "train", lambda *a, **k: pytest.fail("trained"))
    assert main(["train", agent]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{agent}.pt exists (the shipped weights); pass --force" in err
    (tmp_path / f"{agent}.pt").write_bytes(b"x")
    assert main(["train", agent, "--out", str(tmp_path), "--steps", "10"]) == 2
    assert "pass --force to replace it" in capsys.readouterr().err
    assert (tmp_path / f"{agent}.pt").read_bytes() == b"x"


@pytest.mark.parametrize("module, name", [("planners.e2e.train", "e2e"), ("planners.drl_vo.train", "drl_vo"),
                                          ("planners.drl_nsuo.train", "drl_nsuo")])
def test_the_trainers_own_commands_refuse_existing_weights(module, name, tmp_path, capsys):
    (tmp_path / f"{name}.pt").write_bytes(b"x")
    argv = ([name] if name == "drl_nsuo" else []) + ["--out", str(tmp_path), "--steps", "10"]
    with pytest.raises(SystemExit) as e:
        importlib.import_module(module).main(argv)
    assert e.value.code == 2 and "exists; pass --force" in capsys.readouterr().err


def test_sac_only_options_are_refused_for_forwarded_agents(capsys):
    assert main(["train", "drl_vo", "--set", "sac.batch_size=64"]) == 2
    err = capsys.readouterr().err
    assert "--set is for drl_nsuo and ipaprec" in err and "python -m planners.drl_vo.train --help" in err
