"""The DRLVOPlanner: the trained PPO policy's mean action at 5 Hz on the DRL-VO-style inputs.

Each control step the Perception (planners.drl_vo.features) folds the scan into
the costmaps, refreshes the navfn plan when due, picks the pure-pursuit
sub-goal 2 m ahead and builds the observation (scan history sectors, velocity
maps of the tracked moving obstacles, sub-goal, velocity); the policy's mean
action maps to v in [0, vmax] (vmax = the run's maximal speed) and
w in [-2, 2] rad/s.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from barn_eval.agents.api import EpisodeContext, Observation, Planner, PlannerConfig, PlannerError
from barn_eval.agents.weights import (
    shipped_weights,
    train_command,
    trained_lidar_preset,
    weights_profile,
)
from planners._sectors import check_lidar, trained_lidar
from planners.e2e.planner import WeightsError, load_blob

from .features import Perception
from .obs import DRLVOObsSpec, action_to_command

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
WEIGHTS_FORMAT = "barn-eval-drl-vo-weights-v1"  # also written by train.py


@dataclass(frozen=True)
class DRLVOConfig(PlannerConfig):
    control_rate: float = field(default=5.0, metadata={"help": "Hz, the rate the policy was trained at "
                                                                "(DRL-VO: 20 Hz)"})
    weights: str = field(default="", metadata={"help": "path of the .pt weights file; '' = the shipped "
                                                       "planners/drl_vo/weights/drl_vo.pt (gazebo-trained: weights/gazebo/drl_vo.pt)"})

    def validate(self) -> None:
        if not (math.isfinite(self.control_rate) and self.control_rate > 0):
            raise ValueError(f"DRLVOConfig.control_rate must be a positive number of Hz, got {self.control_rate!r}")


class DRLVOPlanner(Planner):
    """DRL-VO-style PPO local planner following a navfn global path."""

    name: ClassVar[str] = "drl_vo"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method: ClassVar[str] = "DRL-VO"  # its Table I row is the real DRL-VO: another planner
    label: ClassVar[str] = "DRL-VO-style"
    paper_is_other: ClassVar[bool] = True
    plot_style: ClassVar[dict] = {"color": "#56B4E9", "ls": (0, (4, 1.5, 1.5, 1.5, 1.5, 1.5)), "lw": 1.6, "marker": "D"}
    Config: ClassVar[type[PlannerConfig]] = DRLVOConfig
    uses_global_path: ClassVar[bool] = True
    learned: ClassVar[bool] = True
    wants_tracks: ClassVar[bool] = True
    default_control_rate: ClassVar[float] = 5.0
    trained_profile: ClassVar[str] = "ideal"  # the simulator profile its shipped weights were trained in

    def __init__(self, config: DRLVOConfig | None = None):
        super().__init__(config)
        self.weights_path = Path(self.config.weights) if self.config.weights else (
            shipped_weights(WEIGHTS_DIR, "drl_vo", self.trained_profile))
        if not self.weights_path.is_file():
            raise WeightsError(f"{self.weights_path}: no such weights file; regenerate it with "
                               f"{self._regen()}")
        self._model = None
        self._blob = None

    def _regen(self) -> str:
        """The command that regenerates the weights file (its profile's: weights/gazebo/ gets --profile gazebo)."""
        return train_command("drl_vo", weights_profile(self.weights_path, self.trained_profile))

    def _load(self) -> None:
        import torch

        from .network import ActorCritic, DRLVONetSpec

        blob = load_blob(self.weights_path, WEIGHTS_FORMAT, ("model", "net", "obs", "control_rate"), self._regen())
        try:
            spec = DRLVOObsSpec(**blob["obs"])
            model = ActorCritic(spec, DRLVONetSpec(**blob["net"]))
            model.load_state_dict(blob["model"])
        except (TypeError, ValueError, RuntimeError, KeyError) as e:
            raise WeightsError(f"{self.weights_path}: weights do not fit the DRL-VO network "
                               f"({(str(e).splitlines() or [''])[0][:160]}); regenerate it with {self._regen()}") from None
        trained = float(blob["control_rate"])
        if abs(trained - self.control_rate) > 1e-9:
            raise WeightsError(f"{self.weights_path}: trained at {trained:g} Hz, configured control_rate "
                               f"{self.control_rate:g} Hz; set control_rate={trained:g}")
        model.eval()
        torch.set_num_threads(1)
        self._torch, self._model, self._spec, self._blob = torch, model, spec, blob
        self._trained_lidar = trained_lidar(trained_lidar_preset(blob))

    def reset(self, ctx: EpisodeContext) -> None:
        super().reset(ctx)
        if self._model is None:
            self._load()
        # another beam count over the trained field of view reads the same angular sectors
        check_lidar(f"{self.name} ({self.weights_path})", self._trained_lidar, ctx.lidar, self._spec.n_sectors)
        self.perception = Perception(self._spec, ctx, self.control_rate)
        self.last = None

    def act(self, obs: Observation) -> tuple[float, float]:
        try:
            st = self.perception.step(obs)
        except ValueError as e:
            raise PlannerError(f"{self.name}: {e}") from None
        self.last = st
        with self._torch.no_grad():
            a = self._model.mean(self._torch.from_numpy(st.obs)[None])[0].numpy().astype(np.float64)
        if not np.all(np.isfinite(a)):
            raise PlannerError(f"{self.name}: the network produced a non-finite action {a}")
        v, w = action_to_command(a, self.ctx.max_speed, self._spec.w_max)
        return v, float(np.clip(w, -self.ctx.robot.max_w, self.ctx.robot.max_w))

    def info(self) -> dict:
        if self._blob is None:
            return {"weights": str(self.weights_path)}
        return {"weights": str(self.weights_path), "meta": json.loads(self._blob.get("meta", "{}"))}


class DRLVOGazeboPlanner(DRLVOPlanner):
    """DRL-VO-style trained under the ``gazebo`` simulator profile (weights/gazebo/drl_vo.pt)."""

    name: ClassVar[str] = "drl_vo_gz"
    trained_profile: ClassVar[str] = "gazebo"
    variant_of: ClassVar[str] = "drl_vo"  # shown as drl_vo, "(gz-trained)" (barn_eval.results.planner_meta)
    variant: ClassVar[str] = "gz-trained"
