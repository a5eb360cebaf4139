"""The untimed warm-up of a planner before its timed calls (barn_eval.agents.budget).

First calls pay for imports, weights and JIT compilation; a loaded machine makes them slower
still. The benchmark and ``barn-eval run`` therefore give every planner one untimed ``reset()`` and
``act()`` on a blank observation before its first episode; a hang there is still interrupted.
"""

from __future__ import annotations

import numpy as np

from barn_eval.agents.api import EpisodeContext, Observation, Planner, to_robot_frame
from barn_eval.agents.budget import CallGuard, first_call
from barn_eval.episode.loop import EpisodeOptions
from barn_eval.worlds.world import World


def warm_up(planner: Planner, world: World, *, max_speed: float, seed: int = 0,
            options: EpisodeOptions | None = None, act: bool = True) -> None:
    """One untimed reset() and (with ``act``) act() on a blank observation (nothing in sight, at the
    start), so that first-call costs (imports, weights, JIT) stay out of the act() budget. Raises what
    the planner raises (a WeightsError for unusable weights); a hang is still interrupted, after
    barn_eval.agents.budget.WARMUP_WALL_S at least."""
    opt = EpisodeOptions() if options is None else options
    goal = np.array(world.goal, dtype=np.float64)
    goal.setflags(write=False)
    ctx = EpisodeContext(seed=int(seed), max_speed=float(max_speed), robot=opt.robot, lidar=opt.lidar, goal=goal)
    x, y, yaw = (float(v) for v in world.start)
    angles = opt.lidar.angles
    obs = Observation(ranges=np.full(len(angles), opt.lidar.range_max), angles=angles, pose=np.array([x, y, yaw]),
                      velocity=np.zeros(2), goal=goal, goal_robot=to_robot_frame(goal, (x, y, yaw)),
                      time=0.0, tracks=() if getattr(planner, "wants_tracks", False) else None)
    first_call(planner)
    with CallGuard(opt.act_budget_s, warm_up=True) as g:
        g.call("reset() (warm-up)", planner.reset, ctx, timed=False)
        if act:
            g.call("act() (warm-up)", planner.act, obs, timed=False)
