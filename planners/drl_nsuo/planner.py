"""The DRLNSUOPlanner and IPAPRecPlanner: a trained actor's deterministic mean action.

At every control step (5 Hz): the scan is min-pooled to 30 values (30 angular
sectors of 9 deg over the trained 270 deg field of view; a LiDAR with another beam
count over that field of view, e.g. the UST-10's 720, reads the same sectors, see
planners._sectors; another field of view is refused), the goal
(distance, bearing) and the measured (v, w) are appended with the run's
maximal speed (the one policy is conditioned on it), and the actor's mean
tanh(mu) in [-1, 1]^2 is mapped to v in [0, ctx.max_speed], w in [-wmax, wmax].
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
    WeightsError,
    load_weights_blob,
    shipped_weights,
    train_command,
    trained_lidar_preset,
    weights_profile,
)
from planners._sectors import check_lidar, trained_lidar

from .obs import ObsSpec, action_to_command, build_observation

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
WEIGHTS_FORMAT = "barn-eval-drl-nsuo-weights-v1"  # also written by train.py
SPEED_TOL = 1e-6  # m/s


@dataclass(frozen=True)
class DRLNSUOConfig(PlannerConfig):
    control_rate: float = field(default=5.0, metadata={
        "help": "Hz, the rate the policy was trained at (the weights file must agree)"})
    weights: str = field(default="", metadata={
        "help": "path of the .pt weights file; '' = the shipped planners/drl_nsuo/weights/AGENT.pt (gazebo-trained: weights/gazebo/AGENT.pt)"})
    wmax: float = field(default=0.0, metadata={
        "help": "rad/s, angular speed limit of the action; 0 = the trained value (pi/2)"})

    def validate(self) -> None:
        if not (math.isfinite(self.control_rate) and self.control_rate > 0):
            raise ValueError(f"control_rate must be a positive number of Hz, got {self.control_rate!r}")
        if not (math.isfinite(self.wmax) and self.wmax >= 0):
            raise ValueError(f"wmax must be >= 0 rad/s (0 = trained value), got {self.wmax!r}")


def load_weights(path: Path, agent: str, profile: str = "ideal") -> dict:
    """The checked weights blob of ``agent`` trained under ``profile`` (raises WeightsError with the fix:
    the regen command of the file's profile, e.g. --profile gazebo for weights/gazebo/AGENT.pt)."""
    return load_weights_blob(path, WEIGHTS_FORMAT, ("actor", "net", "obs", "speeds", "wmax", "control_rate"),
                             train_command(agent, weights_profile(path, profile)))


class DRLNSUOPlanner(Planner):
    """SAC local planner (no global path) with inverse perception, trained with r_env (DRL-NSUO)."""

    name: ClassVar[str] = "drl_nsuo"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method: ClassVar[str] = "DRL-NSUO"
    plot_style: ClassVar[dict] = {"color": "#009E73", "ls": "-", "lw": 1.4, "marker": "P"}
    Config: ClassVar[type[PlannerConfig]] = DRLNSUOConfig
    uses_global_path: ClassVar[bool] = False
    learned: ClassVar[bool] = True
    default_control_rate: ClassVar[float] = 5.0
    agent: ClassVar[str] = "drl_nsuo"  # the trained agent (barn-eval train AGENT)
    trained_profile: ClassVar[str] = "ideal"  # the simulator profile its shipped weights were trained in

    def __init__(self, config: DRLNSUOConfig | None = None):
        super().__init__(config)
        self.weights_path = Path(self.config.weights) if self.config.weights else (
            shipped_weights(WEIGHTS_DIR, self.agent, self.trained_profile))
        if not self.weights_path.is_file():
            raise WeightsError(
                f"{self.weights_path}: no such weights file for {self.name}; {self._regen_hint()}")
        self._actor = None
        self._blob = None

    def _regen_hint(self) -> str:
        return f"regenerate it with {train_command(self.agent, weights_profile(self.weights_path, self.trained_profile))}"

    # -----------------------------------------------------------------------
    def _load(self):
        import torch

        from .network import Actor, NetSpec

        blob = load_weights(self.weights_path, self.agent, self.trained_profile)
        try:
            spec = NetSpec(**blob["net"])
            obs_spec = ObsSpec(**blob["obs"])
            actor = Actor(spec)
            actor.load_state_dict(blob["actor"])
        except (TypeError, ValueError, RuntimeError, KeyError) as e:
            raise WeightsError(f"{self.weights_path}: weights do not fit the DRL-NSUO actor "
                               f"({str(e).splitlines()[0][:160]}); {self._regen_hint()}") from None
        if spec.obs_dim != obs_spec.dim:
            raise WeightsError(f"{self.weights_path}: network input {spec.obs_dim} but observation "
                               f"size {obs_spec.dim}; {self._regen_hint()}")
        actor.eval()
        torch.set_num_threads(1)  # a batch-1 forward pass of a small MLP: threads only cost
        self._torch = torch
        self._actor, self._obs_spec, self._blob = actor, obs_spec, blob
        self.trained_speeds = tuple(float(s) for s in blob["speeds"])
        self._trained_lidar = trained_lidar(trained_lidar_preset(blob))

    def reset(self, ctx: EpisodeContext) -> None:
        super().reset(ctx)
        if self._actor is None:
            self._load()
        spec, path = self._obs_spec, self.weights_path
        # another beam count over the trained field of view reads the same 30 angular sectors
        check_lidar(f"{self.name} ({path})", self._trained_lidar, ctx.lidar, spec.n_sectors, spec.n_beams)
        lo, hi = min(self.trained_speeds), max(self.trained_speeds)
        if not (lo - SPEED_TOL <= ctx.max_speed <= hi + SPEED_TOL):
            raise WeightsError(
                f"{path}: trained for maximal speeds {list(self.trained_speeds)} m/s, asked for "
                f"{ctx.max_speed:g} m/s; retrain with 'barn-eval train {self.agent} --speed "
                f"{ctx.max_speed:g}'")
        trained_rate = float(self._blob["control_rate"])
        if abs(trained_rate - self.control_rate) > 1e-9:
            raise WeightsError(f"{path}: trained at {trained_rate:g} Hz, configured control_rate "
                               f"{self.control_rate:g} Hz; set control_rate={trained_rate:g}")
        wmax = self.config.wmax or float(self._blob["wmax"])
        self._wmax = min(wmax, ctx.robot.max_w)
        self._wmax_obs = float(self._blob["wmax"])

    def act(self, obs: Observation) -> tuple[float, float]:
        try:
            x = build_observation(self._obs_spec, obs.ranges, obs.goal_robot, obs.velocity,
                                  self.ctx.max_speed, self._wmax_obs)
        except ValueError as e:
            raise PlannerError(f"{self.name}: {e}") from None
        with self._torch.no_grad():
            a = self._actor.mean_action(self._torch.from_numpy(x)[None])[0].numpy()
        if not np.all(np.isfinite(a)):
            raise PlannerError(f"{self.name}: the network produced a non-finite action {a}")
        v, w = action_to_command(a, self.ctx.max_speed, self._wmax)
        return v, w

    def info(self) -> dict:
        """Provenance of the loaded weights (after the first reset)."""
        if self._blob is None:
            return {"weights": str(self.weights_path)}
        return {"weights": str(self.weights_path), "speeds": list(self.trained_speeds),
                "meta": json.loads(self._blob.get("meta", "{}"))}


class IPAPRecPlanner(DRLNSUOPlanner):
    """The same SAC agent trained on the distance reward alone (the paper's IPAPRec baseline)."""

    name: ClassVar[str] = "ipaprec"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method: ClassVar[str] = "IPAPRec"
    plot_style: ClassVar[dict] = {"color": "#000000", "ls": (0, (3, 1.5)), "lw": 1.0, "marker": "X"}
    agent: ClassVar[str] = "ipaprec"


class DRLNSUOGazeboPlanner(DRLNSUOPlanner):
    """DRL-NSUO trained under the ``gazebo`` simulator profile (weights/gazebo/drl_nsuo.pt)."""

    name: ClassVar[str] = "drl_nsuo_gz"
    trained_profile: ClassVar[str] = "gazebo"
    variant_of: ClassVar[str] = "drl_nsuo"  # shown as drl_nsuo, "(gz-trained)" (barn_eval.results.planner_meta)
    variant: ClassVar[str] = "gz-trained"


class IPAPRecGazeboPlanner(IPAPRecPlanner):
    """IPAPRec trained under the ``gazebo`` simulator profile (weights/gazebo/ipaprec.pt)."""

    name: ClassVar[str] = "ipaprec_gz"
    trained_profile: ClassVar[str] = "gazebo"
    variant_of: ClassVar[str] = "ipaprec"  # shown as ipaprec, "(gz-trained)" (barn_eval.results.planner_meta)
    variant: ClassVar[str] = "gz-trained"
