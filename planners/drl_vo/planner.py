"""The DRLVOPlanner: the trained PPO policy's mean action at 5 Hz on the DRL-VO-style inputs.

Each control step the Perception (planners.drl_vo.features) folds the scan into
the costmaps, refreshes the navfn plan when due, picks the pure-pursuit
sub-goal 2 m ahead and builds the observation (scan history sectors, velocity
maps of the tracked moving obstacles, sub-goal, velocity); the policy's mean
action maps to v in [0, vmax] (vmax = the run's maximal speed) and
w in [-2, 2] rad/s.

The weights, their checks and the gazebo-trained variant: barn_eval.agents.learned.LearnedPlanner.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from barn_eval.agents.api import EpisodeContext, Observation, PlannerConfig
from barn_eval.agents.learned import LearnedConfig, LearnedPlanner
from barn_eval.agents.weights import WeightsError

from .features import Perception
from .obs import DRLVOObsSpec, action_to_command

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
WEIGHTS_FORMAT = "barn-eval-drl-vo-weights-v1"  # also written by train.py


@dataclass(frozen=True)
class DRLVOConfig(LearnedConfig):
    """control_rate: DRL-VO itself runs at 20 Hz; the shipped weights at 5 Hz."""


class DRLVOPlanner(LearnedPlanner):
    """DRL-VO-style PPO local planner following a navfn global path."""

    name: ClassVar[str] = "drl_vo"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method: ClassVar[str] = "DRL-VO"  # its Table I row is the real DRL-VO: another planner
    label: ClassVar[str] = "DRL-VO-style"
    paper_is_other: ClassVar[bool] = True
    plot_style: ClassVar[dict] = {"color": "#56B4E9", "ls": (0, (4, 1.5, 1.5, 1.5, 1.5, 1.5)), "lw": 1.6, "marker": "D"}
    Config: ClassVar[type[PlannerConfig]] = DRLVOConfig
    uses_global_path: ClassVar[bool] = True
    wants_tracks: ClassVar[bool] = True
    agent: ClassVar[str] = "drl_vo"
    weights_dir: ClassVar[Path] = WEIGHTS_DIR
    weights_format: ClassVar[str] = WEIGHTS_FORMAT
    weights_keys: ClassVar[tuple[str, ...]] = ("model", "net", "obs", "control_rate")
    network: ClassVar[str] = "the DRL-VO network"

    def _build(self, blob: dict):
        from .network import ActorCritic, DRLVONetSpec

        spec = DRLVOObsSpec(**blob["obs"])
        model = ActorCritic(spec, DRLVONetSpec(**blob["net"]))
        model.load_state_dict(blob["model"])
        self._model, self._spec = model, spec
        return model

    def _lidar_sectors(self) -> tuple[int, int | None]:
        return self._spec.n_sectors, None

    def reset(self, ctx: EpisodeContext) -> None:
        super().reset(ctx)
        self.perception = Perception(self._spec, ctx, self.control_rate)
        self.last = None

    def act(self, obs: Observation) -> tuple[float, float]:
        st = self.observation(self.perception.step, obs)
        self.last = st
        a = self.policy_action(self._model.mean, st.obs).astype(np.float64)
        v, w = action_to_command(a, self.ctx.max_speed, self._spec.w_max)
        return v, float(np.clip(w, -self.ctx.robot.max_w, self.ctx.robot.max_w))


class DRLVOGazeboPlanner(DRLVOPlanner, trained_in="gazebo"):
    """DRL-VO-style trained under the ``gazebo`` simulator profile (weights/gazebo/drl_vo.pt): drl_vo_gz."""


__all__ = ["DRLVOConfig", "DRLVOGazeboPlanner", "DRLVOPlanner", "WeightsError"]
