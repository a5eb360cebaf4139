"""DRL-NSUO (the seed paper's SAC navigator with the environment-change-rate reward) and
IPAPRec (the same agent trained on the distance reward alone), as barn-eval planners.

Importing this package does not import torch; a planner loads it (and its
weights) at ``reset``.
"""

from planners.drl_nsuo.planner import (
    DRLNSUOConfig,
    DRLNSUOGazeboPlanner,
    DRLNSUOPlanner,
    IPAPRecGazeboPlanner,
    IPAPRecPlanner,
    WeightsError,
)

__all__ = ["DRLNSUOConfig", "DRLNSUOGazeboPlanner", "DRLNSUOPlanner", "IPAPRecGazeboPlanner", "IPAPRecPlanner",
           "WeightsError"]
