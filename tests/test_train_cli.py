"""`barn-eval train NAME`: trainers found by entry point, the same options for all, a plugin's trainer."""

import json
import sys

import pytest

from barn_eval.cli import main
from barn_eval.training import trainers

PLUGIN = '''
from dataclasses import dataclass, field, replace
from pathlib import Path

from barn_eval.training.harness import TrainLog, log_path, prepare_out, save_weights


@dataclass(frozen=True)
class Learner:
    lr: float = 0.1
    total_steps: int = 10


@dataclass(frozen=True)
class Config:
    learner: Learner = field(default_factory=Learner)
    speeds: tuple = (0.5,)
    profile: str = "ideal"
    seed: int = 0


class CountTrainer:
    name = "count"
    summary = "a trainer from outside"
    Config = Config
    default_out = None

    def config(self, *, profile="ideal", speeds=None):
        return Config(profile=profile, speeds=tuple(speeds) if speeds else (0.5,))

    def train(self, config, out, *, seed, steps, force, quiet):
        cfg = replace(config, seed=seed, learner=replace(config.learner, total_steps=steps or config.learner.total_steps))
        out = prepare_out(out, self.name, force)
        with TrainLog(log_path(out, self.name), ("step", "value")) as log:
            for k in range(cfg.learner.total_steps):
                log.write({"step": k, "value": cfg.learner.lr * k})
        import torch
        save_weights(out / "count.pt", "count-v1", cfg, {"steps": cfg.learner.total_steps}, w=torch.zeros(2))
        return {"weights": str(out / "count.pt"), "steps": cfg.learner.total_steps}
'''


def _install_dist(root, dist, group, eps):
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()))


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    (tmp_path / "count_trainer.py").write_text(PLUGIN)
    _install_dist(tmp_path, "count-trainer", "barn_eval.trainers", {"count": "count_trainer:CountTrainer"})
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("count_trainer", None)


def test_builtin_trainers_are_entry_points():
    assert {"drl_nsuo", "ipaprec", "e2e", "drl_vo"} <= set(trainers.names())
    assert trainers.entries()["e2e"].target == "planners.e2e.train:E2E"


def test_plugin_trainer_runs_through_the_cli_with_the_common_options(plugin, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "count", "--out", str(out), "--steps", "4", "--seed", "3", "--set", "learner.lr=0.5",
                 "--speed", "1.0,0.5", "--profile", "gazebo", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == {"weights": str(out / "count.pt"), "steps": 4}
    assert (out / "count_log.csv").read_text().splitlines() == ["step,value", "0,0.0", "1,0.5", "2,1.0", "3,1.5"]
    from barn_eval.agents.weights import load_weights_blob, trained_config

    blob = load_weights_blob(out / "count.pt", "count-v1", ("w",), "barn-eval train count")
    cfg = trained_config(blob)
    assert cfg["seed"] == 3 and cfg["learner"] == {"lr": 0.5, "total_steps": 4}
    assert cfg["speeds"] == [0.5, 1.0] and cfg["profile"] == "gazebo"
    assert "numpy" in json.loads(blob["versions"]) and json.loads(blob["meta"]) == {"steps": 4}
    # the same output rule as the built-in trainers
    assert main(["train", "count", "--out", str(out)]) == 2
    assert "count.pt exists; pass --force" in capsys.readouterr().err
    # a bad --set names the valid keys; no default folder: --out is required
    assert main(["train", "count", "--out", str(out), "--force", "--set", "learner.lrr=1"]) == 2
    assert "did you mean 'lr'" in capsys.readouterr().err
    assert main(["train", "count"]) == 2
    assert "has no default output folder; pass --out DIR" in capsys.readouterr().err


def test_unknown_trainer_names_the_closest(plugin, capsys):
    assert main(["train", "cuont"]) == 2
    err = capsys.readouterr().err
    assert "unknown trainer 'cuont'. Did you mean 'count'?" in err and "drl_nsuo" in err


@pytest.mark.parametrize("agent", ["drl_nsuo", "ipaprec", "e2e", "drl_vo"])
def test_train_without_force_refuses_to_replace_weights(agent, tmp_path, capsys):
    """One output-exists rule: the shipped weights (the default --out) and any --out holding AGENT.pt."""
    assert main(["train", agent]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{agent}.pt exists (the shipped weights); pass --force" in err
    (tmp_path / f"{agent}.pt").write_bytes(b"x")
    assert main(["train", agent, "--out", str(tmp_path), "--steps", "10"]) == 2
    assert "pass --force to replace it" in capsys.readouterr().err
    assert (tmp_path / f"{agent}.pt").read_bytes() == b"x"


@pytest.mark.parametrize("agent, key", [("e2e", "td3.n_envs"), ("drl_vo", "ppo.n_envs"), ("drl_nsuo", "sac.n_envs")])
def test_every_trainer_takes_set_speed_and_profile(agent, key):
    from barn_eval.cli.train import build_config

    cfg = build_config(trainers.get(agent), speeds=["0.5"], sets=[f"{key}=2"], profile="gazebo")
    sec, k = key.split(".")
    assert getattr(getattr(cfg, sec), k) == 2
    speeds = cfg.env.speeds if agent == "drl_nsuo" else cfg.worlds.speeds
    profile = cfg.env.profile if agent == "drl_nsuo" else cfg.worlds.profile
    assert speeds == (0.5,) and profile == "gazebo"
