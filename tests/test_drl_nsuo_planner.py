"""The drl_nsuo / ipaprec planners: weights loading and its errors, NaN input, shipped weights drive."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from barn_eval import registry
from barn_eval.agents.api import EpisodeContext, Observation, PlannerError
from barn_eval.episode.loop import run_episode
from barn_eval.sim.specs import RobotSpec, lidar_preset
from barn_eval.sim.testworlds import corridor_world

WEIGHTS = Path(__file__).resolve().parent.parent / "planners" / "drl_nsuo" / "weights"
torch = pytest.importorskip("torch")


def _ctx(speed=0.5, lidar="paper"):
    return EpisodeContext(seed=0, max_speed=speed, robot=RobotSpec(), lidar=lidar_preset(lidar),
                          goal=np.array([0.0, 5.0]))


def _obs(n=1080):
    return Observation(ranges=np.full(n, 3.0), angles=lidar_preset("paper").angles, pose=np.zeros(3),
                       velocity=np.zeros(2), goal=np.array([0.0, 5.0]),
                       goal_robot=np.array([5.0, 0.0]), time=0.0)


def _fake_weights(path: Path, *, n_beams=1080, speeds=(0.5, 1.0)):
    from planners.drl_nsuo.network import Actor, NetSpec
    from planners.drl_nsuo.obs import ObsSpec
    from planners.drl_nsuo.train import TrainConfig, save_weights

    torch.manual_seed(0)
    obs = ObsSpec(n_beams=n_beams)
    spec = NetSpec(obs_dim=obs.dim, hidden=16)
    cfg = TrainConfig()
    cfg = type(cfg)(obs=obs, env=type(cfg.env)(speeds=tuple(speeds)))
    save_weights(path, Actor(spec), cfg, spec, {"selected": "test"})
    return path


def test_listing_does_not_import_torch():
    code = ("import sys, planners.drl_nsuo as m; from barn_eval import registry; "
            "registry.get('drl_nsuo'); registry.get('ipaprec'); print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_registry_classes():
    d, i = registry.get("drl_nsuo"), registry.get("ipaprec")
    assert d.name == "drl_nsuo" and i.name == "ipaprec"
    assert d.learned and not d.uses_global_path and d.Config().control_rate == 5.0


def test_missing_weights_is_a_clear_error(tmp_path):
    from planners.drl_nsuo import WeightsError

    missing = tmp_path / "nope.pt"
    with pytest.raises(WeightsError) as e:
        registry.make("drl_nsuo", {"weights": str(missing)})
    assert str(missing) in str(e.value) and "barn-eval train drl_nsuo" in str(e.value)


def test_corrupt_weights_is_a_clear_error(tmp_path):
    from planners.drl_nsuo import WeightsError

    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"this is not a torch file")
    p = registry.make("ipaprec", {"weights": str(bad)})
    with pytest.raises(WeightsError) as e:
        p.reset(_ctx())
    assert str(bad) in str(e.value) and "barn-eval train ipaprec" in str(e.value)


def test_other_beam_count_read_as_sectors_other_speed_rejected(tmp_path):
    from planners.drl_nsuo import WeightsError

    w720 = _fake_weights(tmp_path / "w720.pt", n_beams=720)
    p = registry.make("drl_nsuo", {"weights": str(w720)})
    p.reset(_ctx())  # 1080 beams over the trained 270 deg: the same 30 sectors (tests/test_lidar_sectors.py)
    v, w_ = p.act(_obs(1080))
    assert math.isfinite(v) and math.isfinite(w_)
    p.reset(_ctx(lidar="ust10"))  # the trained sensor
    v, w_ = p.act(_obs(720))
    assert math.isfinite(v) and math.isfinite(w_)
    w05 = _fake_weights(tmp_path / "w05.pt", speeds=(0.5,))
    p = registry.make("drl_nsuo", {"weights": str(w05)})
    with pytest.raises(WeightsError, match=r"trained for maximal speeds \[0.5\] m/s, asked for 1 m/s"):
        p.reset(_ctx(speed=1.0))


def test_nan_observation_raises_planner_error(tmp_path):
    w = _fake_weights(tmp_path / "w.pt")
    p = registry.make("drl_nsuo", {"weights": str(w)})
    p.reset(_ctx())
    v, w_ = p.act(_obs())
    assert 0.0 <= v <= 0.5 and abs(w_) <= math.pi / 2
    o = _obs()
    o.ranges[17] = np.nan
    with pytest.raises(PlannerError, match="NaN"):
        p.act(o)


def test_nan_scan_gives_an_error_record(tmp_path, monkeypatch):
    """Through the episode loop: a broken scan ends the episode with status error."""
    from barn_eval.sim import Simulator

    w = _fake_weights(tmp_path / "w.pt")
    p = registry.make("drl_nsuo", {"weights": str(w)})
    real = Simulator.scan

    def broken(self):
        r = real(self)
        r[3] = np.nan
        return r

    monkeypatch.setattr(Simulator, "scan", broken)
    res = run_episode(corridor_world(), p, max_speed=0.5, seed=0)
    assert res.status.value == "error" and "NaN" in res.error, res.error


@pytest.mark.parametrize("name", ["drl_nsuo", "ipaprec"])
@pytest.mark.parametrize("speed", [0.5, 1.0])
def test_shipped_weights_drive_the_corridor(name, speed):
    path = WEIGHTS / f"{name}.pt"
    if not path.is_file():
        pytest.fail(f"shipped weights {path} missing; run 'barn-eval train {name}'")
    p = registry.make(name)
    res = run_episode(corridor_world(), p, max_speed=speed, seed=0)
    assert res.status.value == "success", res
    assert res.time_s < 60.0
    assert p.info()["speeds"] == [0.5, 1.0]
