"""The E2E reward (the challenge's terms): ``progress`` x progress (previous - current goal distance, m)
per step, ``collision`` on contact, ``goal`` at the goal. The weights are TD3Config's ``reward_*`` fields."""

from __future__ import annotations


class ProgressReward:
    """The training env's reward hook (barn_eval.training.vec_env.VecTrainEnv)."""

    def __init__(self, progress: float, collision: float, goal: float):
        self.progress, self.collision, self.goal = progress, collision, goal

    def reset(self, rb) -> None:
        pass

    def __call__(self, rb, tr) -> float:
        r = self.progress * tr.progress
        if tr.crashed:
            r += self.collision
        if tr.reached:
            r += self.goal
        return r
