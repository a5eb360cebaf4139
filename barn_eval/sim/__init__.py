"""The simulator core: unicycle kinematics, fcl contact, exact LiDAR, moving obstacles.

Knows nothing of planners, rewards or Gymnasium (barn_eval.episode.loop and
barn_eval.envs.barn_nav wrap it).

One physics step (protocol.PHYSICS_DT = 0.01 s), in this order:
  1. the base moves (v, w) towards the last command by at most max_acc * dt and
     max_alpha * dt (command clipped to max_v / max_w; a command older than
     cmd_timeout = 0.25 s is replaced by (0, 0)), then integrates the pose
     exactly along the arc of the new (v, w) (robot.py); under a profile with
     ``wheel_mu`` (gazebo) the wheels take that (v, w) and a rigid body on four
     wheels follows them through ODE's box friction at 1 ms steps (skid.py);
  2. moving obstacles advance (their state is a pure function of time since
     they started; a trigger region is tested against the new robot centre)
     (moving.py);
  3. contact: the robot's footprint box against the static obstacles in an fcl
     dynamic-AABB broad-phase manager built once per World, then against each
     moving obstacle near enough to matter (collision.py). Touching counts as
     contact only when the shapes overlap (fcl), so a robot exactly tangent
     to an obstacle is not in contact; once in contact ``collided`` stays True.

``scan()`` casts every beam exactly against circles and oriented rectangles
(static and moving) in one numba kernel (lidar.py); ``clearance()`` is the
exact planar footprint-to-obstacle distance. Moving obstacles are ground truth
(``tracks``): planners that want them get them as DRL-VO-style ground-truth
tracking, not as a perception result.
"""

__all__ = ["MovingObstacle", "SimError", "Simulator"]


def __getattr__(name):  # lazy: importing barn_eval.sim.specs does not build the simulator
    if name == "MovingObstacle":
        from barn_eval.sim.moving import MovingObstacle

        return MovingObstacle
    if name in ("SimError", "Simulator"):
        from barn_eval.sim import simulator

        return getattr(simulator, name)
    raise AttributeError(f"module 'barn_eval.sim' has no attribute {name!r}")
