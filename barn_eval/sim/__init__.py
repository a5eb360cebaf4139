"""The simulator core: unicycle kinematics, fcl contact, exact LiDAR, moving obstacles.

Knows nothing of planners, rewards or Gymnasium.
"""

from barn_eval.sim.moving import MovingObstacle
from barn_eval.sim.simulator import SimError, Simulator

__all__ = ["MovingObstacle", "SimError", "Simulator"]
