"""barn_eval.agents.learned.LearnedPlanner from the outside: a toy learned planner gets the weights path, the
missing-file error, the checked lazy load, the trained-LiDAR check, info() and a gazebo-trained variant
from the base alone; the built-in learned planners are its subclasses."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from barn_eval import registry
from barn_eval.agents.api import EpisodeContext, Observation, PlannerError
from barn_eval.agents.learned import LearnedConfig, LearnedPlanner
from barn_eval.agents.weights import WeightsError, tracking_loads
from barn_eval.results.planner_meta import planner_meta
from barn_eval.sim.specs import LidarSpec, RobotSpec, lidar_preset

LEARNED = ["drl_nsuo", "ipaprec", "e2e", "drl_vo"]


class ToyPlanner(LearnedPlanner):
    """v = the mean of a linear layer over 10 range sectors."""

    name: ClassVar[str] = "toy"
    agent: ClassVar[str] = "toy"
    weights_format: ClassVar[str] = "toy-weights-v1"
    weights_keys: ClassVar[tuple[str, ...]] = ("net", "control_rate")
    network: ClassVar[str] = "the toy layer"

    def _build(self, blob):
        import torch

        self._layer = torch.nn.Linear(10, 2)
        self._layer.load_state_dict(blob["net"])
        return self._layer

    def _lidar_sectors(self):
        return 10, None

    def act(self, obs: Observation) -> tuple[float, float]:
        x = np.minimum.reduceat(obs.ranges, np.linspace(0, len(obs.ranges), 11).astype(int)[:-1])
        with self._torch.no_grad():
            a = self._layer(self._torch.from_numpy(x.astype(np.float32))[None])[0].numpy()
        return float(a[0]), float(a[1])


class ToyGazeboPlanner(ToyPlanner, trained_in="gazebo"):
    """The toy trained under gazebo."""


def _ctx(lidar: LidarSpec | None = None) -> EpisodeContext:
    return EpisodeContext(seed=0, max_speed=0.5, robot=RobotSpec(), lidar=lidar or lidar_preset("paper"),
                          goal=np.array([3.0, 0.0]))


def _save(path: Path, *, rate=5.0, lidar=None, fmt="toy-weights-v1", drop=()) -> Path:
    torch = pytest.importorskip("torch")
    from barn_eval.agents.weights import save_weights_blob

    torch.manual_seed(0)
    blob = {"format": fmt, "net": torch.nn.Linear(10, 2).state_dict(), "control_rate": rate,
            "meta": json.dumps({"selected": "toy"})}
    if lidar:
        blob["train_config"] = json.dumps({"lidar": lidar})
    for k in drop:
        del blob[k]
    save_weights_blob(path, blob)
    return path


def test_the_variant_is_the_same_planner_trained_elsewhere(tmp_path):
    own = vars(ToyGazeboPlanner)
    assert (own["name"], own["trained_profile"], own["variant_of"], own["variant"]) == \
        ("toy_gz", "gazebo", "toy", "gz-trained")
    assert ToyPlanner.trained_profile == "ideal" and "variant_of" not in vars(ToyPlanner)
    p = ToyGazeboPlanner(LearnedConfig(weights=str(_save(tmp_path / "toy.pt"))))
    assert p.agent == "toy" and p.learned and p.control_rate == 5.0
    with pytest.raises(WeightsError, match=r"gazebo/toy\.pt: no such weights file for toy_gz; regenerate it with "
                                           r"'barn-eval train toy --profile gazebo"):
        type("Shipped", (ToyGazeboPlanner,), {"weights_dir": tmp_path})()
    assert ToyGazeboPlanner.__doc__ == "The toy trained under gazebo."


def test_load_is_lazy_checked_and_recorded(tmp_path):
    path = _save(tmp_path / "toy.pt")
    p = ToyPlanner(LearnedConfig(weights=str(path)))
    assert p.info() == {"weights": str(path)}  # nothing loaded yet
    with tracking_loads() as files:
        p.reset(_ctx())
    assert list(files) == [str(path.resolve())]  # the benchmark hashes it into run.json
    assert p.info() == {"weights": str(path), "meta": {"selected": "toy"}}
    v, w = p.act(Observation(ranges=np.full(1080, 2.0), angles=lidar_preset("paper").angles, pose=np.zeros(3),
                             velocity=np.zeros(2), goal=np.array([3.0, 0.0]), goal_robot=np.array([3.0, 0.0]),
                             time=0.0))
    assert np.isfinite(v) and np.isfinite(w)


@pytest.mark.parametrize("kind,match", [
    ("format", r"weights format 'other-v1', expected 'toy-weights-v1' \(another planner's weights\?\); "
               r"regenerate it with 'barn-eval train toy'"),
    ("key", r"weights file lacks 'net'; regenerate it with 'barn-eval train toy'"),
    ("rate", r"trained at 10 Hz, configured control_rate 5 Hz; set control_rate=10"),
    ("shape", r"weights do not fit the toy layer \(.*\); regenerate it with 'barn-eval train toy'"),
])
def test_unusable_weights_name_the_fix(tmp_path, kind, match):
    torch = pytest.importorskip("torch")
    path = {"format": lambda: _save(tmp_path / "w.pt", fmt="other-v1"),
            "key": lambda: _save(tmp_path / "w.pt", drop=("net",)),
            "rate": lambda: _save(tmp_path / "w.pt", rate=10.0),
            "shape": lambda: tmp_path / "w.pt"}[kind]()
    if kind == "shape":
        from barn_eval.agents.weights import save_weights_blob

        save_weights_blob(path, {"format": "toy-weights-v1", "net": torch.nn.Linear(3, 2).state_dict(),
                                 "control_rate": 5.0})
    p = ToyPlanner(LearnedConfig(weights=str(path)))
    with pytest.raises(WeightsError, match=match):
        p.reset(_ctx())


def test_the_trained_lidar_is_checked_at_every_reset(tmp_path):
    p = ToyPlanner(LearnedConfig(weights=str(_save(tmp_path / "w.pt", lidar="ust10"))))
    p.reset(_ctx(lidar_preset("ust10")))
    p.reset(_ctx(lidar_preset("paper")))  # 1080 beams over the trained 270 deg: the same sectors
    with pytest.raises(PlannerError, match=r"toy \(.*w\.pt\): trained with a LiDAR of 720 beams over 270 deg read "
                                           r"as 10 sectors of 27 deg; this episode's LiDAR has 9 beams"):
        p.reset(_ctx(LidarSpec(n_beams=9)))


@pytest.mark.parametrize("name", LEARNED)
def test_builtin_learned_planners_and_their_variants_share_the_base(name):
    cls, gz = registry.get(name), registry.get(f"{name}_gz")
    assert issubclass(cls, LearnedPlanner) and issubclass(gz, cls)
    assert (gz.name, gz.agent, gz.trained_profile) == (f"{name}_gz", cls.agent, "gazebo")
    meta = planner_meta(f"{name}_gz")
    assert meta.variant_of == name and meta.label == f"{planner_meta(name).label} (gz-trained)"
    assert gz().weights_path == cls.weights_dir / "gazebo" / f"{cls.agent}.pt"


def test_importing_the_base_and_the_planners_does_not_import_torch():
    code = ("import sys, barn_eval.agents.learned, planners.drl_nsuo, planners.e2e, planners.drl_vo; "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
