"""The one episode loop: a planner drives the simulated robot through a world; BARN verdict.

Used by ``barn-eval run``, the benchmark, the plots and the tests. An episode
is a pure function of (world, planner and its config, max_speed, seed,
options) -> EpisodeResult (apart from the measured planner wall time).

Timing: the planner is asked for a command every ``round(1 / (control_rate * dt))`` physics steps
(20 Hz -> every 5 steps; jittered by the profile, ``Simulator.control_period``), sees a fresh scan
(``Simulator.observe``) then, and its command is held in between. Holding the command, the checks after
every physics step (collision, success within ``success_radius``: the rule set's, barn_eval.rules,
timeout on the episode clock), the clock rule (protocol.ClockStart) and the distance, clearance and
moving-obstacle measures are barn_eval.episode.step's (StepJudge), the one step loop shared with the
Gymnasium env and the trainers; its docstring states the rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from barn_eval import protocol as P
from barn_eval.agents.api import EpisodeContext, Observation, Planner, to_robot_frame
from barn_eval.agents.budget import BudgetExceeded, CallGuard, first_call
from barn_eval.episode.change_rate import change_rate_from_sums, scan_sum
from barn_eval.episode.records import EpisodeResult, Trajectory
from barn_eval.episode.step import StepJudge
from barn_eval.protocol import ClockStart, Status
from barn_eval.sim import MovingObstacle, SimError, Simulator
from barn_eval.sim.specs import LidarSpec, RobotSpec, SimProfile, profile_preset, resolve_lidar
from barn_eval.worlds.world import World


@dataclass(frozen=True)
class EpisodeOptions:
    """How an episode runs (everything but world, planner, speed and seed)."""

    robot: RobotSpec = RobotSpec()  # body and limits of the simulated robot
    lidar: LidarSpec | None = None  # its LiDAR (None: the profile's, else the paper's)
    profile: SimProfile = profile_preset("ideal")  # how the simulated robot departs from an exact one
    clock_start: ClockStart = P.DEFAULT_CLOCK_START  # when the episode clock starts
    timeout_s: float = P.TIMEOUT_S  # s, episode time limit on the clock
    success_radius: float = P.SUCCESS_RADIUS  # m, success = robot centre within this of the goal (the rule set's)
    act_budget_s: float = 2.0  # s, CPU-time budget of one reset() / act() call (barn_eval.agents.budget); exceeded -> error
    moving: tuple[MovingObstacle, ...] = ()  # scripted moving obstacles
    record_trajectory: bool = True  # keep per-control-step poses/commands (else empty arrays)

    def __post_init__(self):
        if not isinstance(self.robot, RobotSpec):
            raise TypeError(f"EpisodeOptions.robot must be a RobotSpec, got {type(self.robot).__name__}")
        if not isinstance(self.profile, SimProfile):
            raise TypeError(f"EpisodeOptions.profile must be a SimProfile, got {type(self.profile).__name__}")
        object.__setattr__(self, "lidar", resolve_lidar(self.profile, self.lidar))
        object.__setattr__(self, "clock_start", ClockStart(self.clock_start))
        for name in ("timeout_s", "act_budget_s", "success_radius"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"EpisodeOptions.{name} must be a positive number, got {v!r}")
        object.__setattr__(self, "moving", tuple(self.moving))


def _not_real(x) -> bool:
    return isinstance(x, (str, bytes, bool, np.bool_, complex, np.complexfloating)) or (
        isinstance(x, np.ndarray) and x.dtype.kind not in "iuf")


def _parse_command(out) -> tuple[float, float] | str:
    """(v, w) floats, or a string saying what is wrong with ``out`` (only real numbers: no strings)."""
    if isinstance(out, (tuple, list)) and len(out) == 2:
        try:
            if _not_real(out[0]) or _not_real(out[1]):
                raise TypeError
            v, w = float(out[0]), float(out[1])
        except (TypeError, ValueError):
            return f"act() must return two real numbers (v, w), got {out!r}"
    else:
        try:
            if isinstance(out, (str, bytes)) or _not_real(np.asarray(out)):
                raise TypeError
            a = np.asarray(out, dtype=np.float64)
        except (TypeError, ValueError):
            return f"act() must return (v, w) as real numbers, got {type(out).__name__} {out!r}"
        if a.shape != (2,):
            return f"act() must return (v, w) of shape (2,), got shape {a.shape}"
        v, w = float(a[0]), float(a[1])
    if not (math.isfinite(v) and math.isfinite(w)):
        return f"act() returned a non-finite command (v={v!r}, w={w!r})"
    return v, w


def _empty_traj() -> Trajectory:
    return Trajectory(t=np.zeros(0), pose=np.zeros((0, 3)), cmd=np.zeros((0, 2)), vel=np.zeros((0, 2)))


def run_episode(world: World, planner: Planner, *, max_speed: float, seed: int,
                options: EpisodeOptions | None = None) -> EpisodeResult:
    """Run one episode and return its record (see the module docstring for the rules)."""
    opt = EpisodeOptions() if options is None else options
    if not isinstance(opt, EpisodeOptions):
        raise TypeError(f"options must be EpisodeOptions, got {type(opt).__name__}")
    if isinstance(max_speed, bool) or not (isinstance(max_speed, (int, float)) and math.isfinite(max_speed)
                                           and max_speed > 0):
        raise ValueError(f"max_speed must be a positive finite number of m/s, got {max_speed!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    max_speed = float(max_speed)

    sim = Simulator(world, opt.robot, opt.lidar, opt.moving, seed=seed, profile=opt.profile)
    try:
        sim.reset()  # raises SimError if the start is inside an obstacle
        start_hit = False
    except SimError:
        if sim.contact != "moving":
            raise
        start_hit = True  # a mover over the start pose (a keyframed one can be): a collision at t = 0
    dt = sim.dt
    lidar = opt.lidar
    angles = sim.lidar.angles
    goal = np.array(world.goal, dtype=np.float64)
    goal.setflags(write=False)
    gx, gy = float(goal[0]), float(goal[1])
    # the step and verdict (barn_eval.episode.step): collision, success, timeout; distance, clearance and
    # the nearest approach to moving obstacles tracked per physics step
    judge = StepJudge(sim, goal, opt.success_radius, timeout_s=opt.timeout_s, clock_start=opt.clock_start,
                      track=True)

    rec_t, rec_pose, rec_cmd, rec_vel = [], [], [], []
    rec_moving: list[np.ndarray] = []  # (n_moving, 5) x, y, yaw, vx, vy per trajectory row
    has_moving = bool(opt.moving)
    rates: list[float] = []
    act_ms: list[float] = []
    n_calls = 0
    status: Status | None = None
    error = ""
    info: dict = {"world": world.name, "seed": seed, "max_speed": max_speed,
                  "clock_start": opt.clock_start.value, "planner": getattr(planner, "name", ""),
                  "profile": opt.profile.name}

    def finish() -> EpisodeResult:
        k = sim.steps
        t_clock = judge.clock_s()
        if opt.record_trajectory and rec_t:
            traj = Trajectory(t=np.array(rec_t), pose=np.array(rec_pose), cmd=np.array(rec_cmd),
                              vel=np.array(rec_vel))
        else:
            traj = _empty_traj()
        if rec_moving:
            info["moving_trajectory"] = np.stack(rec_moving)  # (rows, n_moving, 5), rows as trajectory.t
        if status == Status.COLLISION:
            info["contact"] = sim.contact or "static"
            # the body's true (v, w) at the physics step of contact: v < 0 is a collision while reversing
            info["contact_velocity"] = tuple(float(x) for x in sim.velocity)
        if has_moving:
            info["min_moving_distance_m"] = float(judge.min_moving_m)
            info["speed_at_nearest_mps"] = float(judge.speed_at_nearest_mps)
        try:  # what the planner reports of its episode (move_base: recoveries, wiped cells, ...)
            pinfo = planner.episode_info() if hasattr(planner, "episode_info") else None
        except Exception:  # noqa: BLE001 - a broken hook loses its columns, never the record
            pinfo = None
        if isinstance(pinfo, dict) and pinfo:
            info["planner_info"] = dict(pinfo)
        info["sim_time_s"] = k * dt
        info["physics_steps"] = k
        info["control_steps"] = n_calls  # act() calls made (a failing one included)
        return EpisodeResult(
            status=status, time_s=float(t_clock), distance_m=float(judge.distance_m),
            min_clearance_m=float(judge.min_clearance_m), trajectory=traj, change_rate=np.array(rates, dtype=np.float64),
            planner_ms_mean=float(np.mean(act_ms)) if act_ms else float("nan"), error=error, info=info,
        )

    if start_hit:
        status = judge.start_collision()
        return finish()

    # --- control period
    try:
        rate = float(planner.control_rate)
    except Exception as e:  # noqa: BLE001 - a broken planner must give a record, not a crash
        status, error = Status.ERROR, f"planner control_rate failed: {type(e).__name__}: {e}"
        return finish()
    if not (math.isfinite(rate) and rate > 0):
        status, error = Status.ERROR, f"planner control_rate must be a positive number of Hz, got {rate!r}"
        return finish()
    period = max(1, int(round(1.0 / (rate * dt))))
    info["control_rate_hz"] = 1.0 / (period * dt)
    info["control_period_steps"] = period

    # --- planner reset
    ctx = EpisodeContext(seed=seed, max_speed=max_speed, robot=opt.robot, lidar=lidar, goal=goal)
    try:
        first = first_call(planner)  # a planner's first reset() is not CPU-timed (a warm-up)
        with CallGuard(opt.act_budget_s, warm_up=first) as g:
            g.call("reset()", planner.reset, ctx, timed=not first)
    except BudgetExceeded as e:
        status, error = Status.ERROR, str(e)
        return finish()
    except Exception as e:  # noqa: BLE001
        status, error = Status.ERROR, f"planner reset() failed: {type(e).__name__}: {e}"
        return finish()

    # Every act() under the per-call CPU budget; SIGALRM interrupts a hang (see barn_eval.agents.budget).
    guard = CallGuard(opt.act_budget_s).__enter__()  # left in the finally below
    wants_tracks = bool(getattr(planner, "wants_tracks", False))
    base = sim._base  # the hot loop reads the state without building arrays
    s_prev = None  # scan sum S of the previous control step
    try:
        while status is None:
            # ---------------------------------------------------- control step
            # what the planner is told: the scan and the pose it believes (the truth under `ideal`)
            scan, (ox, oy, oyaw), (ov, ow) = sim.observe()
            s_now = scan_sum(scan, range_max=lidar.range_max)  # before act(): planners may modify obs.ranges
            if s_prev is not None:
                rates.append(change_rate_from_sums(s_prev, s_now))
            s_prev = s_now
            obs = Observation(
                ranges=scan, angles=angles, pose=np.array([ox, oy, oyaw]),
                velocity=np.array([ov, ow]), goal=goal,
                goal_robot=to_robot_frame((gx, gy), (ox, oy, oyaw)), time=sim.time,
                tracks=sim.tracks(lidar.range_max) if wants_tracks else None,
            )
            n_calls += 1
            try:
                out, elapsed = guard.call("act()", planner.act, obs)
            except BudgetExceeded as e:
                status, error = Status.ERROR, str(e)
                break
            except Exception as e:  # noqa: BLE001
                status, error = Status.ERROR, f"planner act() raised {type(e).__name__}: {e}"
                break
            act_ms.append(1e3 * elapsed)
            cmd = _parse_command(out)
            if isinstance(cmd, str):
                status, error = Status.ERROR, cmd
                break
            v = min(max(cmd[0], -max_speed), max_speed)
            w = cmd[1]
            if opt.record_trajectory:  # the truth, as the command is given
                rec_t.append(sim.time)
                rec_pose.append((base.x, base.y, base.yaw))
                rec_cmd.append((v, w))
                rec_vel.append(tuple(sim.velocity))
                if has_moving:
                    rec_moving.append(sim.moving_states())
            status = judge.hold(v, w, period)  # one control period of physics steps, judged after each
    finally:
        guard.__exit__(None, None, None)
    if opt.record_trajectory:  # final state row (command: the last one held)
        rec_t.append(sim.time)
        rec_pose.append((base.x, base.y, base.yaw))
        rec_cmd.append(rec_cmd[-1] if rec_cmd else (0.0, 0.0))
        rec_vel.append(tuple(sim.velocity))
        if has_moving:
            rec_moving.append(sim.moving_states())
    return finish()

