"""The E2EPlanner: the trained TD3 actor's deterministic action at 5 Hz.

Each control step the scan, the goal in the robot frame and the previous action
make one frame (planners.e2e.obs); the last 4 frames go to the actor; its tanh
action maps to v = vmax (0.75 a0 + 0.25) (vmax = the run's maximal speed) and
w = 3.14 a1. The goal is the episode goal itself: Table I lists E2E without a
global path, and navfn's plan always ends at that goal when it finds one (the
challenge's "last point of the global plan").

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

from .obs import E2EObsSpec, FrameStack, action_to_command, frame

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
WEIGHTS_FORMAT = "barn-eval-e2e-weights-v1"  # also written by train.py


@dataclass(frozen=True)
class E2EConfig(LearnedConfig):
    """control_rate: the challenge's 0.2 s per action."""


class E2EPlanner(LearnedPlanner):
    """The BARN challenge's end-to-end TD3 baseline (no global path)."""

    name: ClassVar[str] = "e2e"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method: ClassVar[str] = "E2E"
    plot_style: ClassVar[dict] = {"color": "#D55E00", "ls": (0, (9, 2)), "lw": 1.7, "marker": "v"}
    Config: ClassVar[type[PlannerConfig]] = E2EConfig
    uses_global_path: ClassVar[bool] = False
    agent: ClassVar[str] = "e2e"
    weights_dir: ClassVar[Path] = WEIGHTS_DIR
    weights_format: ClassVar[str] = WEIGHTS_FORMAT
    weights_keys: ClassVar[tuple[str, ...]] = ("actor", "net", "obs", "control_rate")
    network: ClassVar[str] = "the E2E actor"

    def _build(self, blob: dict):
        from .network import Actor, E2ENetSpec

        net = blob["net"]
        spec = E2ENetSpec(obs_dim=int(net["obs_dim"]), act_dim=int(net["act_dim"]),
                          hidden=tuple(int(h) for h in net["hidden"]))
        obs_spec = E2EObsSpec(**blob["obs"])
        actor = Actor(spec)
        actor.load_state_dict(blob["actor"])
        if spec.obs_dim != obs_spec.dim or spec.act_dim != 2:
            raise self.weights_error(f"network input {spec.obs_dim} but observation size {obs_spec.dim}")
        self._actor, self._spec = actor, obs_spec
        return actor

    def _lidar_sectors(self) -> tuple[int, int | None]:
        return self._spec.n_sectors, None

    def reset(self, ctx: EpisodeContext) -> None:
        super().reset(ctx)
        self._stack = FrameStack(self._spec)
        self._prev = np.zeros(2)
        self._started = False
        self._wlim = float(ctx.robot.max_w)

    def observe(self, obs: Observation) -> np.ndarray:
        """The stacked observation of this step (also advances the frame stack)."""
        f = self.observation(frame, self._spec, obs.ranges, obs.goal_robot, self._prev)
        if not self._started:
            self._started = True
            return self._stack.reset(f)
        return self._stack.push(f)

    def act(self, obs: Observation) -> tuple[float, float]:
        x = self.observe(obs)
        a = self.policy_action(self._actor, x).astype(np.float64)
        self._prev = a
        return action_to_command(a, self.ctx.max_speed, self._spec.w_scale, self._wlim)


class E2EGazeboPlanner(E2EPlanner, trained_in="gazebo"):
    """E2E trained under the ``gazebo`` simulator profile (weights/gazebo/e2e.pt): e2e_gz."""


__all__ = ["E2EConfig", "E2EGazeboPlanner", "E2EPlanner", "WeightsError"]
