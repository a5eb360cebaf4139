"""THE step: one command held for one control period, judged after every physics step.

The one home of the physics-step loop. The episode (barn_eval.episode.loop.run_episode), the Gymnasium
env (barn_eval.envs.barn_nav.BarnNavEnv.step) and the trainers' robots (barn_eval.training.vec_env, the one
vector training env of the E2E, DRL-VO and DRL-NSUO trainers) all step the simulator through
:meth:`StepJudge.hold`; nothing else writes ``for _ in range(...): sim.step()``.

Rules:

- Period: a command (v, w) is held for ``sim.control_period(nominal)`` physics steps of
  protocol.PHYSICS_DT, ``nominal = round(1 / (control_rate * dt))``. Under ``ideal`` (the shipped
  weights and results) that is ``nominal``; under a profile with ``period_jitter_s > 0`` it is jittered
  per control step, in the episode, in the env and in training alike (the shipped ``gazebo`` preset
  leaves it 0, not fitted: its periods are nominal too, so its trainings are unchanged as well).
- Checks after every physics step, in this order, the first verdict ending the period at once (the
  remaining physics steps are not run):

  1. collision: any contact of the robot's body (:meth:`Simulator.step` True) -> Status.COLLISION;
  2. success: the robot centre within ``success_radius`` of the goal (distance <= radius; the episode's
     is the rule set's, barn_eval.rules; a trainer's room has its own) -> Status.SUCCESS;
  3. timeout, only for a judge with a clock (the episode): the episode clock reached ``timeout_s``
     -> Status.TIMEOUT.

  A contact and the goal in the same physics step is a collision. Every check uses the true pose,
  never what the robot believes (:meth:`Simulator.observe`).
- Clock rule (protocol.ClockStart): ZERO counts from t = 0; MOVED (the challenge's) starts the clock at
  the first physics step after which the robot centre is at least protocol.CLOCK_MOVE_THRESHOLD from its
  start pose; until then the sim time counts towards the timeout (a robot that never moves times out
  when the sim time reaches timeout_s; the challenge would wait forever).
- Tracking (``track=True``, the episode's record), per physics step: the distance travelled (the
  centre's displacement summed), the minimal clearance of the body to any obstacle (0 on contact), and,
  with moving obstacles, the nearest approach of the body to one (0 on a contact with one) and the
  robot's true |v| at that moment.

The env and the trainers build a judge with neither clock nor tracking: they then pay for the contact and
the goal check only. Their own step limits (``max_episode_steps``, a trainer's ``max_steps``) count
control steps and are theirs (truncation, not a verdict of this module).
"""

from __future__ import annotations

import math

from barn_eval import protocol as P
from barn_eval.protocol import ClockStart, Status


class StepJudge:
    """One episode's step and verdict on a reset :class:`barn_eval.sim.Simulator`.

    Args:
        sim: the simulator, reset at the episode's start pose (which the MOVED clock measures from).
        goal: (x, y) of the goal.
        success_radius: m, success = robot centre within this of the goal.
        timeout_s: s on the episode clock (None: no clock and no timeout, the env's and the trainers').
        clock_start: when the clock starts (protocol.ClockStart), with ``timeout_s``.
        track: keep distance, clearance and the nearest approach to moving obstacles.

    After :meth:`hold`: ``status`` (None while the episode runs), ``distance_m``, ``min_clearance_m``,
    ``min_moving_m`` (inf without moving obstacles), ``speed_at_nearest_mps``, ``clock_k0`` (physics step
    at which the clock started, None before) and :meth:`clock_s`.
    """

    __slots__ = ("sim", "_gx", "_gy", "_r2", "timeout_s", "_timeout_steps", "_sx0", "_sy0", "_moved2",
                 "clock_k0", "_track", "_moving", "status", "distance_m", "min_clearance_m", "min_moving_m",
                 "speed_at_nearest_mps")

    def __init__(self, sim, goal, success_radius: float, *, timeout_s: float | None = None,
                 clock_start: ClockStart = P.DEFAULT_CLOCK_START, track: bool = False):
        if not (isinstance(success_radius, (int, float)) and math.isfinite(success_radius) and success_radius > 0):
            raise ValueError(f"success_radius must be a positive number of metres, got {success_radius!r}")
        if timeout_s is not None and not (isinstance(timeout_s, (int, float)) and math.isfinite(timeout_s)
                                          and timeout_s > 0):
            raise ValueError(f"timeout_s must be a positive number of seconds or None, got {timeout_s!r}")
        self.sim = sim
        self._gx, self._gy = float(goal[0]), float(goal[1])
        self._r2 = success_radius ** 2
        self.timeout_s = timeout_s
        self._timeout_steps = None if timeout_s is None else int(round(timeout_s / sim.dt))
        b = sim._base  # the hot loop reads the state without building arrays
        self._sx0, self._sy0 = b.x, b.y
        self._moved2 = P.CLOCK_MOVE_THRESHOLD ** 2
        self.clock_k0 = 0 if (timeout_s is not None and ClockStart(clock_start) == ClockStart.ZERO) else None
        self._track = bool(track)
        self._moving = self._track and bool(sim._moving)
        self.status: Status | None = None
        self.distance_m = 0.0
        self.min_clearance_m = sim.clearance() if self._track else math.nan
        self.min_moving_m = sim.moving_clearance() if self._moving else math.inf
        self.speed_at_nearest_mps = 0.0

    def start_collision(self) -> Status:
        """The verdict of an episode whose start pose is already in contact (a mover over it at t = 0)."""
        self.status, self.min_clearance_m = Status.COLLISION, 0.0
        if self._moving:
            self.min_moving_m = 0.0
        return self.status

    def clock_s(self) -> float:
        """s on the episode clock now (timeout_s exactly after a timeout; 0 before the clock started)."""
        if self.status == Status.TIMEOUT:
            return float(self.timeout_s)
        if self.clock_k0 is None:
            return 0.0
        return (self.sim.steps - self.clock_k0) * self.sim.dt

    def hold(self, v: float, w: float, nominal: int) -> Status | None:
        """Command (v, w) and hold it for one control period (``sim.control_period(nominal)`` physics
        steps), judging after each; -> the verdict (also ``self.status``), None if the episode goes on."""
        sim = self.sim
        sim.command(v, w)
        b = sim._base
        gx, gy, r2 = self._gx, self._gy, self._r2
        track, moving = self._track, self._moving
        timeout_steps = self._timeout_steps
        clocked = timeout_steps is not None
        k0 = self.clock_k0
        dist, min_clear, min_mov, v_near = self.distance_m, self.min_clearance_m, self.min_moving_m, \
            self.speed_at_nearest_mps
        status = None
        for _ in range(sim.control_period(nominal)):
            px, py = b.x, b.y
            hit = sim.step()
            x, y = b.x, b.y
            if track:
                dist += math.hypot(x - px, y - py)
                if moving:
                    mc = 0.0 if (hit and sim.contact == "moving") else sim.moving_clearance()
                    if mc < min_mov:
                        min_mov = mc
                        v_near = abs(float(sim.velocity[0]))
            if hit:
                min_clear = 0.0
                status = Status.COLLISION
                break
            if track:
                cl = sim.clearance()
                if cl < min_clear:
                    min_clear = cl
            if clocked:
                k = sim.steps
                if k0 is None and (x - self._sx0) ** 2 + (y - self._sy0) ** 2 >= self._moved2:
                    k0 = k
            if (x - gx) ** 2 + (y - gy) ** 2 <= r2:
                status = Status.SUCCESS
                break
            if clocked and (k - k0 if k0 is not None else k) >= timeout_steps:
                status = Status.TIMEOUT
                break
        if track:
            self.distance_m, self.min_clearance_m = dist, min_clear
            self.min_moving_m, self.speed_at_nearest_mps = min_mov, v_near
        self.clock_k0 = k0
        self.status = status
        return status
