"""The DRLNSUOPlanner and IPAPRecPlanner: a trained actor's deterministic mean action.

At every control step (5 Hz): the scan is min-pooled to 30 values (30 angular
sectors of 9 deg over the trained 270 deg field of view; a LiDAR with another beam
count over that field of view, e.g. the UST-10's 720, reads the same sectors, see
planners._sectors; another field of view is refused), the goal
(distance, bearing) and the measured (v, w) are appended with the run's
maximal speed (the one policy is conditioned on it), and the actor's mean
tanh(mu) in [-1, 1]^2 is mapped to v in [0, ctx.max_speed], w in [-wmax, wmax].

The weights, their checks and the gazebo-trained variants: barn_eval.agents.learned.LearnedPlanner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from barn_eval.agents.api import EpisodeContext, Observation, PlannerConfig
from barn_eval.agents.learned import LearnedConfig, LearnedPlanner
from barn_eval.agents.weights import WeightsError

from .obs import ObsSpec, action_to_command, build_observation

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
WEIGHTS_FORMAT = "barn-eval-drl-nsuo-weights-v1"  # also written by train.py
WEIGHTS_KEYS = ("actor", "net", "obs", "speeds", "wmax", "control_rate")
SPEED_TOL = 1e-6  # m/s


@dataclass(frozen=True)
class DRLNSUOConfig(LearnedConfig):
    wmax: float = field(default=0.0, metadata={
        "help": "rad/s, angular speed limit of the action; 0 = the trained value (pi/2)"})

    def validate(self) -> None:
        super().validate()
        if not (math.isfinite(self.wmax) and self.wmax >= 0):
            raise ValueError(f"wmax must be >= 0 rad/s (0 = trained value), got {self.wmax!r}")


class DRLNSUOPlanner(LearnedPlanner):
    """SAC local planner (no global path) with inverse perception, trained with r_env (DRL-NSUO)."""

    name: ClassVar[str] = "drl_nsuo"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method: ClassVar[str] = "DRL-NSUO"
    plot_style: ClassVar[dict] = {"color": "#009E73", "ls": "-", "lw": 1.4, "marker": "P"}
    Config: ClassVar[type[PlannerConfig]] = DRLNSUOConfig
    uses_global_path: ClassVar[bool] = False
    agent: ClassVar[str] = "drl_nsuo"  # the trained agent (barn-eval train AGENT)
    weights_dir: ClassVar[Path] = WEIGHTS_DIR
    weights_format: ClassVar[str] = WEIGHTS_FORMAT
    weights_keys: ClassVar[tuple[str, ...]] = WEIGHTS_KEYS
    network: ClassVar[str] = "the DRL-NSUO actor"

    def _build(self, blob: dict):
        from .network import Actor, NetSpec

        spec = NetSpec(**blob["net"])
        obs_spec = ObsSpec(**blob["obs"])
        actor = Actor(spec)
        actor.load_state_dict(blob["actor"])
        if spec.obs_dim != obs_spec.dim:
            raise self.weights_error(f"network input {spec.obs_dim} but observation size {obs_spec.dim}")
        self._actor, self._obs_spec = actor, obs_spec
        self.trained_speeds = tuple(float(s) for s in blob["speeds"])
        return actor

    def _lidar_sectors(self) -> tuple[int, int | None]:
        return self._obs_spec.n_sectors, self._obs_spec.n_beams

    def reset(self, ctx: EpisodeContext) -> None:
        super().reset(ctx)
        lo, hi = min(self.trained_speeds), max(self.trained_speeds)
        if not (lo - SPEED_TOL <= ctx.max_speed <= hi + SPEED_TOL):
            raise WeightsError(
                f"{self.weights_path}: trained for maximal speeds {list(self.trained_speeds)} m/s, asked for "
                f"{ctx.max_speed:g} m/s; retrain with 'barn-eval train {self.agent} --speed "
                f"{ctx.max_speed:g}'")
        wmax = self.config.wmax or float(self._blob["wmax"])
        self._wmax = min(wmax, ctx.robot.max_w)
        self._wmax_obs = float(self._blob["wmax"])

    def act(self, obs: Observation) -> tuple[float, float]:
        x = self.observation(build_observation, self._obs_spec, obs.ranges, obs.goal_robot, obs.velocity,
                             self.ctx.max_speed, self._wmax_obs)
        a = self.policy_action(self._actor.mean_action, x)
        return action_to_command(a, self.ctx.max_speed, self._wmax)

    def info(self) -> dict:
        """Provenance of the loaded weights (after the first reset), with the speeds they were trained for."""
        out = super().info()
        if self._blob is None:
            return out
        return {"weights": out["weights"], "speeds": list(self.trained_speeds), "meta": out["meta"]}


class IPAPRecPlanner(DRLNSUOPlanner):
    """The same SAC agent trained on the distance reward alone (the paper's IPAPRec baseline)."""

    name: ClassVar[str] = "ipaprec"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method: ClassVar[str] = "IPAPRec"
    plot_style: ClassVar[dict] = {"color": "#000000", "ls": (0, (3, 1.5)), "lw": 1.0, "marker": "X"}
    agent: ClassVar[str] = "ipaprec"


class DRLNSUOGazeboPlanner(DRLNSUOPlanner, trained_in="gazebo"):
    """DRL-NSUO trained under the ``gazebo`` simulator profile (weights/gazebo/drl_nsuo.pt): drl_nsuo_gz."""


class IPAPRecGazeboPlanner(IPAPRecPlanner, trained_in="gazebo"):
    """IPAPRec trained under the ``gazebo`` simulator profile (weights/gazebo/ipaprec.pt): ipaprec_gz."""
