"""The E2EPlanner: the trained TD3 actor's deterministic action at 5 Hz.

Each control step the scan, the goal in the robot frame and the previous action
make one frame (planners.e2e.obs); the last 4 frames go to the actor; its tanh
action maps to v = vmax (0.75 a0 + 0.25) (vmax = the run's maximal speed) and
w = 3.14 a1. The goal is the episode goal itself: Table I lists E2E without a
global path, and navfn's plan always ends at that goal when it finds one (the
challenge's "last point of the global plan").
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

from .obs import E2EObsSpec, FrameStack, action_to_command, frame

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
WEIGHTS_FORMAT = "barn-eval-e2e-weights-v1"  # also written by train.py


@dataclass(frozen=True)
class E2EConfig(PlannerConfig):
    control_rate: float = field(default=5.0, metadata={"help": "Hz, the rate the policy was trained at "
                                                                "(the challenge's 0.2 s per action)"})
    weights: str = field(default="", metadata={"help": "path of the .pt weights file; '' = the shipped "
                                                       "planners/e2e/weights/e2e.pt (gazebo-trained: weights/gazebo/e2e.pt)"})

    def validate(self) -> None:
        if not (math.isfinite(self.control_rate) and self.control_rate > 0):
            raise ValueError(f"E2EConfig.control_rate must be a positive number of Hz, got {self.control_rate!r}")


def load_blob(path: Path, fmt: str, keys: tuple[str, ...], regen: str) -> dict:
    """The checked weights dict at ``path`` or WeightsError naming ``regen``, the command that remakes it."""
    return load_weights_blob(path, fmt, keys, regen)


class E2EPlanner(Planner):
    """The BARN challenge's end-to-end TD3 baseline (no global path)."""

    name: ClassVar[str] = "e2e"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method: ClassVar[str] = "E2E"
    plot_style: ClassVar[dict] = {"color": "#D55E00", "ls": (0, (9, 2)), "lw": 1.7, "marker": "v"}
    Config: ClassVar[type[PlannerConfig]] = E2EConfig
    uses_global_path: ClassVar[bool] = False
    learned: ClassVar[bool] = True
    default_control_rate: ClassVar[float] = 5.0
    trained_profile: ClassVar[str] = "ideal"  # the simulator profile its shipped weights were trained in

    def __init__(self, config: E2EConfig | None = None):
        super().__init__(config)
        self.weights_path = Path(self.config.weights) if self.config.weights else (
            shipped_weights(WEIGHTS_DIR, "e2e", self.trained_profile))
        if not self.weights_path.is_file():
            raise WeightsError(f"{self.weights_path}: no such weights file; regenerate it with "
                               f"{self._regen()}")
        self._actor = None
        self._blob = None

    def _regen(self) -> str:
        """The command that regenerates the weights file (its profile's: weights/gazebo/ gets --profile gazebo)."""
        return train_command("e2e", weights_profile(self.weights_path, self.trained_profile))

    def _load(self) -> None:
        import torch

        from .network import Actor, E2ENetSpec

        blob = load_blob(self.weights_path, WEIGHTS_FORMAT, ("actor", "net", "obs", "control_rate"), self._regen())
        try:
            net = blob["net"]
            spec = E2ENetSpec(obs_dim=int(net["obs_dim"]), act_dim=int(net["act_dim"]),
                              hidden=tuple(int(h) for h in net["hidden"]))
            obs_spec = E2EObsSpec(**blob["obs"])
            actor = Actor(spec)
            actor.load_state_dict(blob["actor"])
        except (TypeError, ValueError, RuntimeError, KeyError) as e:
            raise WeightsError(f"{self.weights_path}: weights do not fit the E2E actor "
                               f"({(str(e).splitlines() or [''])[0][:160]}); regenerate it with {self._regen()}") from None
        if spec.obs_dim != obs_spec.dim or spec.act_dim != 2:
            raise WeightsError(f"{self.weights_path}: network input {spec.obs_dim} but observation size "
                               f"{obs_spec.dim}; regenerate it with {self._regen()}")
        trained = float(blob["control_rate"])
        if abs(trained - self.control_rate) > 1e-9:
            raise WeightsError(f"{self.weights_path}: trained at {trained:g} Hz, configured control_rate "
                               f"{self.control_rate:g} Hz; set control_rate={trained:g}")
        actor.eval()
        torch.set_num_threads(1)
        self._torch, self._actor, self._spec, self._blob = torch, actor, obs_spec, blob
        self._trained_lidar = trained_lidar(trained_lidar_preset(blob))

    def reset(self, ctx: EpisodeContext) -> None:
        super().reset(ctx)
        if self._actor is None:
            self._load()
        # another beam count over the trained field of view pools into the same angular sectors
        check_lidar(f"{self.name} ({self.weights_path})", self._trained_lidar, ctx.lidar, self._spec.n_sectors)
        self._stack = FrameStack(self._spec)
        self._prev = np.zeros(2)
        self._started = False
        self._wlim = float(ctx.robot.max_w)

    def observe(self, obs: Observation) -> np.ndarray:
        """The stacked observation of this step (also advances the frame stack)."""
        try:
            f = frame(self._spec, obs.ranges, obs.goal_robot, self._prev)
        except ValueError as e:
            raise PlannerError(f"{self.name}: {e}") from None
        if not self._started:
            self._started = True
            return self._stack.reset(f)
        return self._stack.push(f)

    def act(self, obs: Observation) -> tuple[float, float]:
        x = self.observe(obs)
        with self._torch.no_grad():
            a = self._actor(self._torch.from_numpy(x)[None])[0].numpy().astype(np.float64)
        if not np.all(np.isfinite(a)):
            raise PlannerError(f"{self.name}: the network produced a non-finite action {a}")
        self._prev = a
        return action_to_command(a, self.ctx.max_speed, self._spec.w_scale, self._wlim)

    def info(self) -> dict:
        if self._blob is None:
            return {"weights": str(self.weights_path)}
        return {"weights": str(self.weights_path), "meta": json.loads(self._blob.get("meta", "{}"))}


class E2EGazeboPlanner(E2EPlanner):
    """E2E trained under the ``gazebo`` simulator profile (weights/gazebo/e2e.pt)."""

    name: ClassVar[str] = "e2e_gz"
    trained_profile: ClassVar[str] = "gazebo"
    variant_of: ClassVar[str] = "e2e"  # shown as e2e, "(gz-trained)" (barn_eval.results.planner_meta)
    variant: ClassVar[str] = "gz-trained"
