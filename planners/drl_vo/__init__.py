"""DRL-VO-style: a PPO local planner on scan sectors, moving-obstacle velocity maps and a
pure-pursuit sub-goal of a navfn global path, as a barn-eval planner.

Importing this package does not import torch; the planner loads it (and its
weights) at the first ``reset``. Train with ``barn-eval train drl_vo``.
"""

from planners.drl_vo.planner import DRLVOConfig, DRLVOGazeboPlanner, DRLVOPlanner, WeightsError

__all__ = ["DRLVOConfig", "DRLVOGazeboPlanner", "DRLVOPlanner", "WeightsError"]
