"""The move_base planners' shared glue: :class:`MoveBasePlanner`, the base of DWA, Fast-DWA and E-Band.

Each episode it builds the costmaps and navfn (:class:`barn_eval.nav.movebase.MoveBase`) and the
state machine around them (:class:`barn_eval.nav.movebase_fsm.MoveBaseFSM`); ``act`` is one step of that
machine with the subclass's local planner, ``_control(obs, new_plan) -> (v, w) or None``, as its
controller, and ``episode_info`` its recovery counts. A subclass keeps only its algorithm.
"""

from __future__ import annotations

from typing import ClassVar

from barn_eval.agents.api import EpisodeContext, Observation, Planner
from barn_eval.nav.movebase import MoveBase
from barn_eval.nav.movebase_fsm import MoveBaseFSM


class MoveBasePlanner(Planner):
    """A local planner run by move_base (config: a MoveBaseConfig with ``use_run_speed``)."""

    uses_global_path: ClassVar[bool] = True
    learned: ClassVar[bool] = False

    def reset(self, ctx: EpisodeContext) -> None:
        """A fresh MoveBase and MoveBaseFSM; subclasses call ``super().reset(ctx)`` first."""
        super().reset(ctx)
        self.mb = MoveBase(self.config, ctx)
        self.fsm = MoveBaseFSM(self.config, self.mb)
        self.last_choice = ""  # what the controller did in the last cycle (tests and traces read it)

    def speed_limit(self, max_vel: float) -> float:
        """m/s, the linear limit: the run's maximal speed (``use_run_speed``), else min(max_vel, it)."""
        run = float(self.ctx.max_speed)
        return run if self.config.use_run_speed else min(max_vel, run)

    def act(self, obs: Observation) -> tuple[float, float]:
        return self.fsm.step(obs, self._control)

    def episode_info(self) -> dict:
        return self.fsm.info()

    def _control(self, obs: Observation, new_plan: bool) -> tuple[float, float] | None:
        """The local planner's command, or None when it finds none (move_base then stops and replans)."""
        raise NotImplementedError
