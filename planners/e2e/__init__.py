"""E2E: the BARN challenge's end-to-end TD3 baseline, as a barn-eval planner.

Importing this package does not import torch; the planner loads it (and its
weights) at the first ``reset``. Train with ``barn-eval train e2e``.
"""

from planners.e2e.planner import E2EConfig, E2EGazeboPlanner, E2EPlanner, WeightsError

__all__ = ["E2EConfig", "E2EGazeboPlanner", "E2EPlanner", "WeightsError"]
