"""DWA as the BARN challenge runs it: base_local_planner's TrajectoryPlanner with ``dwa: true``.

Each control step (20 Hz):

1. The scan is folded into the rolling local and the global costmaps
   (:class:`barn_eval.nav.movebase.MoveBase`); navfn replans at ``planner_rate``.
2. The plan within ``plan_horizon`` (5 m) becomes the target cells of the
   path-distance grid and its last point inside the local map the target of the
   goal-distance grid; both are 4-connected breadth-first distances in cells
   over the local map, inscribed / lethal cells unreachable (MapGrid).
3. The velocity window is one control period of acceleration around the
   measured (v, w) (``dwa: true``); v is capped by the run's maximal speed and
   by (distance to goal) / sim_time. ``vx_samples`` x ``vtheta_samples``
   samples (for each v: w = 0 first, then ``vtheta_samples - 1`` values across
   the window), then ``vtheta_samples`` in-place rotations (|w| at least
   ``min_in_place_vel_theta``).
4. Each sample is rolled out for ``sim_time`` from the current velocity under
   the acceleration limits, in ``max(v sim_time / sim_granularity, |w| /
   angular_sim_granularity)`` steps (base_local_planner's own step count). A
   rollout is invalid (-1) when the footprint perimeter touches a lethal cell or
   leaves the map, and impossible (-2) when its end cell is unreachable in the
   distance grids. Cost = pdist_scale * path_dist + gdist_scale * goal_dist
   (cells) + occdist_scale x the highest footprint / centre cost along the
   rollout; with ``meter_scoring`` all three scales are multiplied by the
   resolution, as TrajectoryPlannerROS does (0.0375, 0.05, 0.005). (Leaving
   occdist_scale unscaled, 0.1 per cost unit, makes one cell of cost 177 on the
   footprint worth 350 cells of goal distance: the robot then spins in place in
   front of every gap; ``scale_occdist`` = false reproduces that reading.) The lowest cost wins; an in-place
   rotation wins when it costs no more and brings the point ``heading_lookahead``
   ahead of its end closer to the goal, unless that direction is flagged stuck.
5. Nothing valid: back up at ``escape_vel`` (escape mode: no forward samples
   until the robot has moved ``escape_reset_dist`` or turned
   ``escape_reset_theta``); a backup whose own rollout is impossible (-2) stops
   the robot instead. base_local_planner backs up even when the backup's
   footprint hits a lethal cell (-1); here, unless ``blind_backup``, it then
   backs up only if the unpadded footprint stays off lethal cells over the
   first 2 x ``escape_reset_dist`` of the backup, and stops otherwise (so a
   boxed-in robot waits instead of reversing into what is behind it, which its
   270 deg LiDAR may never have seen; a robot whose padded footprint merely
   grazes an obstacle still backs out, as in base_local_planner). Alternating in-place rotations flag the direction stuck
   until the robot has moved ``oscillation_reset_dist``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from barn_eval.agents.api import EpisodeContext, Observation
from barn_eval.nav.footprint import footprint_cost
from barn_eval.nav.movebase import F, MoveBaseConfig, padded_corners
from planners._dwa_kernels import (
    grid_distance,
    grid_distance_box,
    mark_footprint_cells,
    sample_grid,
    score_rollouts,
    score_rollouts_pruned,
)
from planners._movebase_planner import MoveBasePlanner


@dataclass(frozen=True)
class DWAConfig(MoveBaseConfig):
    # The challenge's jackal_helper/configs/params (../shared/gazebo_dwa_calibration/README.md) unless
    # the help says otherwise: move_base's planner_frequency is 20 Hz there.
    planner_rate: float = F(20.0, "Hz, navfn replanning frequency (move_base planner_frequency of the challenge; "
                                  "0 = plan once; a blocked plan always replans)")
    max_vel_x: float = F(0.5, "m/s, forward speed limit (capped at the run's maximal speed)")
    use_run_speed: bool = F(True, "use the run's maximal speed as max_vel_x (the benchmark's speed setting)")
    min_vel_x: float = F(0.1, "m/s, slowest forward sample")
    max_vel_theta: float = F(1.57, "rad/s, |w| limit of the samples")
    min_in_place_vel_theta: float = F(0.314, "rad/s, slowest in-place rotation")
    acc_lim_x: float = F(10.0, "m/s^2, linear acceleration limit")
    acc_lim_theta: float = F(20.0, "rad/s^2, angular acceleration limit")
    vx_samples: int = F(6, "number of linear velocity samples")
    vtheta_samples: int = F(20, "number of angular velocity samples")
    sim_time: float = F(2.0, "s, rollout horizon")
    sim_granularity: float = F(0.02, "m, rollout step length")
    angular_sim_granularity: float = F(0.02, "rad, rollout step angle")
    pdist_scale: float = F(0.75, "weight of the distance to the path")
    gdist_scale: float = F(1.0, "weight of the distance to the local goal")
    occdist_scale: float = F(0.1, "weight of the highest footprint cost")
    meter_scoring: bool = F(True, "multiply pdist/gdist(/occdist) scales by the resolution")
    scale_occdist: bool = F(False, "meter_scoring also scales occdist_scale (navigation 1.16.7 does not: 0.1 per "
                                   "cost unit; true is an older release's reading)")
    heading_lookahead: float = F(0.325, "m, look-ahead of in-place rotations")
    escape_vel: float = F(-0.5, "m/s, backup speed when nothing is valid")
    escape_reset_dist: float = F(0.10, "m, escape mode ends after moving this far")
    escape_reset_theta: float = F(0.1, "rad, or after turning this much (the challenge's yaml; "
                                       "base_local_planner's own default is pi/4)")
    oscillation_reset_dist: float = F(0.05, "m, stuck-rotation flags reset after moving this far")
    blind_backup: bool = F(True, "take the escape rollout even across lethal cells, as base_local_planner does "
                                 "(false: back up only if the unpadded footprint stays clear for 2 x "
                                 "escape_reset_dist, else wait; a deviation)")

    def validate(self) -> None:
        super().validate()
        for f in ("max_vel_x", "max_vel_theta", "acc_lim_x", "acc_lim_theta", "sim_time", "sim_granularity",
                  "angular_sim_granularity"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{f} must be positive, got {v!r}")
        for f in ("min_vel_x", "min_in_place_vel_theta", "pdist_scale", "gdist_scale", "occdist_scale",
                  "heading_lookahead", "escape_reset_dist", "escape_reset_theta", "oscillation_reset_dist"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{f} must be >= 0, got {v!r}")
        if self.min_vel_x > self.max_vel_x:
            raise ValueError(f"min_vel_x {self.min_vel_x} exceeds max_vel_x {self.max_vel_x}")
        if self.vx_samples < 1:
            raise ValueError(f"vx_samples must be >= 1, got {self.vx_samples}")
        if self.vtheta_samples < 2:
            raise ValueError(f"vtheta_samples must be >= 2, got {self.vtheta_samples}")
        if not (math.isfinite(self.escape_vel) and self.escape_vel <= 0):
            raise ValueError(f"escape_vel must be <= 0 (a backup speed), got {self.escape_vel!r}")


# ----------------------------------------------------------------------------
class DWAPlanner(MoveBasePlanner):
    """The BARN challenge's DWA baseline (base_local_planner with ``dwa: true``)."""

    name = "dwa"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method = "DWA"
    plot_style = {"color": "#0072B2", "ls": "-", "lw": 2.8, "marker": "o"}
    Config = DWAConfig

    def reset(self, ctx: EpisodeContext) -> None:
        super().reset(ctx)
        cfg: DWAConfig = self.config
        self._bare = padded_corners(cfg, padding=0.0)  # the footprint without padding (backup check)
        self.vmax = self.speed_limit(cfg.max_vel_x)
        self.vmin = min(cfg.min_vel_x, self.vmax)
        self.sim_period = 1.0 / cfg.control_rate
        self._pdist = self._gdist = None
        self._queue = None
        self.rotating_left = self.rotating_right = False
        self.stuck_left = self.stuck_right = False
        self.escaping = False
        self.prev_xy = np.zeros(2)
        self.escape_pose = np.zeros(3)
        self.last_costs = np.zeros(0)
        self._last_vw = (np.zeros(0), np.zeros(0))

    # -- grids ---------------------------------------------------------------
    def _grids(self, pose, v: float):
        lc = self.mb.local
        if self._pdist is None or self._pdist.shape != lc.cost.shape:
            self._pdist = np.empty(lc.cost.shape, dtype=np.float64)
            self._gdist = np.empty(lc.cost.shape, dtype=np.float64)
            self._queue = np.empty(lc.nx * lc.ny, dtype=np.int64)
            self._within = np.zeros(lc.cost.shape, dtype=np.uint8)
            self._nowhere = np.zeros(lc.cost.shape, dtype=np.uint8)
        self._within[:] = 0
        ox, oy = lc.origin
        mark_footprint_cells(self._within, ox, oy, lc.resolution, self.mb.corners, float(pose[0]), float(pose[1]),
                             float(pose[2]))
        plan = self.mb.local_plan(pose)  # already densified to one cell
        ix, iy = lc.world_to_map(plan[:, 0], plan[:, 1])
        inside = lc.in_map(ix, iy)
        # setTargetCells: plan cells in the map, until the plan leaves the map
        if np.any(inside):
            first = int(np.argmax(inside))
            out = np.nonzero(~inside[first:])[0]
            last = first + (int(out[0]) if len(out) else len(inside) - first)
            ix, iy = ix[first:last], iy[first:last]
        else:
            ix, iy = ix[:0], iy[:0]
        # path map (robot cells exempt), exact on the cells a rollout can reach: sim_time at the fastest speed
        # a sample or the current velocity gives (grid_distance_box; only the rollouts read it)
        cfg: DWAConfig = self.config
        reach = cfg.sim_time * max(abs(v), self.vmax, abs(cfg.escape_vel)) + 2 * lc.resolution
        i0, j0 = lc.cell_of(float(pose[0]) - reach, float(pose[1]) - reach)
        i1, j1 = lc.cell_of(float(pose[0]) + reach, float(pose[1]) + reach)
        grid_distance_box(lc.cost, ix, iy, self._pdist, self._queue, self._within, i0, i1, j0, j1)
        grid_distance(lc.cost, ix[-1:], iy[-1:], self._gdist, self._queue, self._nowhere)
        return plan[-1]

    def _samples(self, v, w, goal_dist):
        cfg: DWAConfig = self.config
        max_vx = min(self.vmax, goal_dist / cfg.sim_time)
        max_vx = max(min(max_vx, v + cfg.acc_lim_x * self.sim_period), self.vmin)
        min_vx = max(self.vmin, v - cfg.acc_lim_x * self.sim_period)
        max_vth = min(cfg.max_vel_theta, w + cfg.acc_lim_theta * self.sim_period)
        min_vth = max(-cfg.max_vel_theta, w - cfg.acc_lim_theta * self.sim_period)
        nvx, nth = cfg.vx_samples, cfg.vtheta_samples
        dvx = (max_vx - min_vx) / (nvx - 1) if nvx > 1 else 0.0
        dth = (max_vth - min_vth) / (nth - 1)
        self._dth = dth
        return sample_grid(min_vx, dvx, nvx, min_vth, dth, nth, cfg.min_in_place_vel_theta, cfg.escape_vel,
                           not self.escaping)

    @property
    def last_samples(self) -> np.ndarray:
        """(v, w) of the last cycle's rollouts, beside ``last_costs``."""
        return np.column_stack(self._last_vw)

    def _control(self, obs: Observation, new_plan: bool) -> tuple[float, float] | None:
        """TrajectoryPlannerROS::computeVelocityCommands: (v, w), or None when no rollout is valid and
        the escape rollout is impossible (move_base then stops and replans)."""
        cfg: DWAConfig = self.config
        mb = self.mb
        pose = np.asarray(obs.pose, dtype=np.float64)
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        v, w = float(obs.velocity[0]), float(obs.velocity[1])
        end = self._grids(pose, v)
        goal_dist = float(np.hypot(*(end - pose[:2])))  # to the end of the transformed plan (updatePlan)
        sv, sw, n_fwd, rot_raw = self._samples(v, w, goal_dist)
        costs = np.empty(len(sv))
        ends = np.zeros((len(sv), 3))
        lc = mb.local
        ox, oy = lc.origin
        scale = cfg.resolution if cfg.meter_scoring else 1.0
        # the rollouts that cannot be chosen stop early and cost +inf (score_rollouts_pruned: the same choice)
        score_rollouts_pruned(lc.cost, ox, oy, lc.resolution, self._pdist, self._gdist, mb.corners, x, y, th, v, w,
                              sv, sw, cfg.acc_lim_x, cfg.acc_lim_theta, cfg.sim_time, cfg.sim_granularity,
                              cfg.angular_sim_granularity, cfg.pdist_scale * scale, cfg.gdist_scale * scale,
                              cfg.occdist_scale * (scale if cfg.scale_occdist else 1.0), costs, ends, n_fwd)
        self.last_costs, self._last_vw = costs, (sv, sw)
        cl = costs.tolist()  # Python floats: the same comparisons, without numpy scalars
        rot = rot_raw.tolist()
        best = -1
        for k in range(n_fwd):
            if cl[k] >= 0 and (best < 0 or cl[k] < cl[best]):
                best = k
        heading_dist = math.inf
        nrot = len(rot)
        for i in range(nrot):
            k = n_fwd + i
            if cl[k] < 0 or not (best < 0 or cl[k] <= cl[best]):
                continue
            if not (rot[i] > self._dth or rot[i] < -self._dth):
                continue  # base_local_planner skips the rotation samples next to w = 0
            ex, ey, et = ends[k].tolist()
            ax = ex + cfg.heading_lookahead * math.cos(et)
            ay = ey + cfg.heading_lookahead * math.sin(et)
            ci, cj = lc.cell_of(ax, ay)
            if not (0 <= ci < lc.nx and 0 <= cj < lc.ny):
                continue
            ahead = float(self._gdist[ci, cj])
            if ahead < heading_dist:
                if rot[i] < 0 and not self.stuck_left:
                    best, heading_dist = k, ahead
                elif rot[i] > 0 and not self.stuck_right:
                    best, heading_dist = k, ahead
        xy = pose[:2]
        if best >= 0:
            bv, bw = float(sv[best]), float(sw[best])
            if not bv > 0:
                # (the flag names are base_local_planner's: two cycles of rotation one way without moving
                # mark it "stuck", which then vetoes the rotations the other way)
                if bw < 0:
                    if self.rotating_right:
                        self.stuck_right = True
                    self.rotating_right = True
                elif bw > 0:
                    if self.rotating_left:
                        self.stuck_left = True
                    self.rotating_left = True
                self.prev_xy = xy.copy()
            self._oscillation_reset(xy)
            self._escape_reset(pose)
            self.last_choice = "rotate" if bv == 0 else "forward"
            return bv, bw
        # nothing valid: back up (base_local_planner backs up even when the backup rollout hits something)
        kb = len(sv) - 1
        self._oscillation_reset(xy)
        if not self.escaping and costs[kb] > -2.0:
            self.escape_pose = pose.copy()
            self.escaping = True
        self._escape_reset(pose)
        if costs[kb] == -2.0:
            self.last_choice = "fail"
            return None
        if costs[kb] == -1.0 and not cfg.blind_backup:
            # is the first escape_reset_dist of the backup free? (a short rollout of the same sample)
            short = np.empty(1)
            horizon = 2.0 * cfg.escape_reset_dist / abs(cfg.escape_vel) if cfg.escape_vel else 0.0
            if horizon > 0:
                free = np.zeros_like(self._pdist)  # the footprint alone decides (no distance check)
                score_rollouts(lc.cost, ox, oy, lc.resolution, free, free, self._bare, x, y, th,
                               v, w, sv[kb:], sw[kb:], cfg.acc_lim_x, cfg.acc_lim_theta, horizon,
                               cfg.sim_granularity, cfg.angular_sim_granularity, 0.0, 0.0, 0.0, short,
                               np.zeros((1, 3)))
            if horizon <= 0 or short[0] == -1.0:
                self.last_choice = "stop"
                return 0.0, 0.0
        self.last_choice = "backup"
        return float(cfg.escape_vel), 0.0

    def _oscillation_reset(self, xy):
        if math.hypot(*(xy - self.prev_xy)) > self.config.oscillation_reset_dist:
            self.rotating_left = self.rotating_right = False
            self.stuck_left = self.stuck_right = False

    def _escape_reset(self, pose):
        cfg = self.config
        dth = abs(math.remainder(pose[2] - self.escape_pose[2], 2 * math.pi))
        if math.hypot(*(pose[:2] - self.escape_pose[:2])) > cfg.escape_reset_dist or dth > cfg.escape_reset_theta:
            self.escaping = False


__all__ = ["DWAConfig", "DWAPlanner", "footprint_cost", "grid_distance", "grid_distance_box", "mark_footprint_cells",
           "sample_grid", "score_rollouts", "score_rollouts_pruned"]  # the kernels: planners._dwa_kernels; footprint_cost: nav.footprint
