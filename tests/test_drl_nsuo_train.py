"""The DRL-NSUO trainer: presets, determinism, a smoke run that learns, the train CLI."""

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from barn_eval.config import ConfigError
from planners.drl_nsuo.config import agent_config, config_from_dict
from planners.drl_nsuo.train_env import EnvConfig, make_env

torch = pytest.importorskip("torch")


def _tiny(agent="drl_nsuo", steps=400, seed=3, **env):
    cfg = agent_config(agent, seed=seed)
    env_cfg = replace(cfg.env, barn_fraction=0.0, n_maps=2, map_size=4.0, n_cylinders=(0, 1),
                      n_boxes=(0, 1), max_steps=40, min_goal_dist=1.5, **env)
    return replace(cfg, env=env_cfg, hidden=32, log_every=100,
                   sac=replace(cfg.sac, total_steps=steps, n_envs=4, learning_starts=100,
                               batch_size=32, buffer_size=5000))


def test_presets():
    d, i = agent_config("drl_nsuo"), agent_config("ipaprec")
    assert d.reward.use_env and d.reward.use_speed and d.curriculum.enabled
    assert not i.reward.use_env and not i.reward.use_speed and not i.curriculum.enabled
    assert d.env.speeds == (0.5, 1.0) and d.sac.total_steps == 200_000 and d.env.control_rate == 5.0
    assert config_from_dict(json.loads(json.dumps(d.to_dict()))) == d
    with pytest.raises(ValueError, match="agent"):
        agent_config("dwa")


def test_barn300_is_refused():
    with pytest.raises(ValueError, match="test set"):
        EnvConfig(barn_set="barn300")


def test_env_rollout_is_seeded():
    from planners.drl_nsuo.obs import ObsSpec
    from planners.drl_nsuo.rewards import RewardConfig

    cfg = _tiny().env

    def roll():
        env = make_env(cfg, ObsSpec(), RewardConfig(), 3, seed=5)
        obs = [env.reset()[0]]
        rng = np.random.default_rng(0)
        rews = []
        for _ in range(60):
            o, r, te, tr, info = env.step(rng.uniform(-1, 1, (3, 2)))
            obs.append(o)
            rews.append(r)
        return np.array(obs), np.array(rews)

    (o1, r1), (o2, r2) = roll(), roll()
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)


@pytest.mark.slow
def test_seeded_short_run_is_deterministic(tmp_path):
    from planners.drl_nsuo.train import train

    cfg = _tiny(steps=300)
    train(cfg, tmp_path / "a", quiet=True)
    train(cfg, tmp_path / "b", quiet=True)
    wa = torch.load(tmp_path / "a" / "drl_nsuo.pt", weights_only=True)["actor"]
    wb = torch.load(tmp_path / "b" / "drl_nsuo.pt", weights_only=True)["actor"]
    assert wa.keys() == wb.keys()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    train(replace(cfg, seed=4), tmp_path / "c", quiet=True)
    wc = torch.load(tmp_path / "c" / "drl_nsuo.pt", weights_only=True)["actor"]
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)


@pytest.mark.slow
def test_smoke_training_improves_return(tmp_path):
    """A few thousand steps in a small open room: the late episodes beat the random early ones."""
    from planners.drl_nsuo.train import train

    cfg = _tiny("ipaprec", steps=3000, seed=0)
    cfg = replace(cfg, env=replace(cfg.env, n_cylinders=(0, 0), n_boxes=(0, 0), speeds=(0.5,)),
                  stats_window=30, log_every=400,
                  sac=replace(cfg.sac, learning_starts=500, update_every=1, batch_size=64))
    train(cfg, tmp_path, quiet=True)
    with open(tmp_path / "ipaprec_log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    first, last = rows[0], rows[-1]
    # the first row is mostly uniform-random episodes (return ~ -30: collisions at -60);
    # after ~2,500 updates it drives towards the goal without crashing
    assert float(last["mean_return"]) > float(first["mean_return"]) + 15.0, (first, last)
    assert float(last["collision_rate"]) < float(first["collision_rate"]) - 0.3, (first, last)
    for name in ("ipaprec.pt", "ipaprec_final.pt", "ipaprec_events.json", "ipaprec_config.json",
                 "ipaprec_curve.png"):
        assert (tmp_path / name).is_file(), name


def test_train_cli_builds_configs():
    from barn_eval.cli.train import UserError, build_config
    from barn_eval.training.trainers import get

    c = build_config(get("ipaprec"), speeds=["0.5"], sets=["env.barn_fraction=0.25", "hidden=64", "sac.batch_size=128"])
    assert c.env.speeds == (0.5,) and c.env.barn_fraction == 0.25 and c.hidden == 64 and c.sac.batch_size == 128
    assert not c.reward.use_env
    assert build_config(get("drl_nsuo")) == agent_config("drl_nsuo")  # defaults = the shipped run
    with pytest.raises(ConfigError, match="barn_fracton"):
        build_config(get("drl_nsuo"), sets=["env.barn_fracton=1"])
    with pytest.raises(ValueError, match="unknown section"):
        build_config(get("drl_nsuo"), sets=["nope.x=1"])
    with pytest.raises(UserError, match="--speed"):
        build_config(get("drl_nsuo"), speeds=["fast"])


def test_train_cli_registered():
    from barn_eval.cli import build_parser

    args = build_parser().parse_args(["train", "ipaprec", "--steps", "10", "--seed", "1"])
    assert args.trainer == "ipaprec" and args.steps == 10 and args.seed == 1


@pytest.mark.slow
def test_progress_lines_say_warming_up_before_learning_not_q_nan(tmp_path, capsys):
    from planners.drl_nsuo.train import train

    cfg = _tiny(steps=300)
    cfg = replace(cfg, sac=replace(cfg.sac, learning_starts=200))
    train(cfg, tmp_path, quiet=False)  # a line every 100 steps (stderr, not a terminal), learning from step 200
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("[drl_nsuo] ")]
    assert [ln.split()[1] for ln in lines] == ["100/300", "200/300", "300/300"]
    assert "warming up" in lines[0] and " q " not in lines[0] and "alpha" not in lines[0]
    assert all("nan" not in ln.split("alpha", 1)[-1] for ln in lines)
    assert " q " in lines[-1] and "warming up" not in lines[-1] and "100.0% |" in lines[-1]
    train(cfg, tmp_path / "q", quiet=True)
    assert capsys.readouterr().err == ""


def test_no_updates_0_in_the_closing_report():
    from planners.drl_nsuo.train import train_report
    from planners.e2e.train import progress_status

    cfg = _tiny()
    base = {"weights": "w.pt", "steps": 50, "wall_s": 1.0, "curriculum": {"events": []}}
    early = train_report({**base, "updates": 0}, cfg)
    assert "updates" not in early and "warming up" in early["note"]
    assert train_report({**base, "updates": 7}, cfg)["updates"] == 7
    nan = float("nan")
    row = {"step": 10, "updates": 0, "success": 0.5, "collision": 0.25, "return_mean": 3.14159,
           "critic_loss": nan, "actor_loss": nan, "q_mean": nan}
    assert progress_status(row) == "SR 0.50 CR 0.25 ret 3.1 warming up"
    assert progress_status({**row, "updates": 3, "critic_loss": 0.25, "q_mean": 1.5}) == \
        "SR 0.50 CR 0.25 ret 3.1 q 1.5 critic 0.25"
