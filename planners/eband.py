"""E-Band: eband_local_planner 0.4.0 (ros-melodic-eband-local-planner) as the challenge's move_base runs it.

The challenge loads no EBandPlannerROS parameters, so the cfg/EBandPlanner.cfg defaults apply; the
costmaps are the shared ones (barn_eval.nav.movebase). Source: utexas-bwi/eband_local_planner tag 0.4.0
(eefda44); file:line references are in planners/CLASSICAL.md.

Bubbles are poses (x, y, yaw) with an expansion read from the local costmap cost c at the centre:
-ln(c / 252) / costmap_weight, c = 0 and unknown counted as 1, off the map counted as 1 (free),
inscribed and lethal 0 (invalid). Two bubbles overlap when their distance is below
min_relative_overlap x (r1 + r2).

Each cycle, as EBandPlannerROS does:

- a fresh global plan (setPlan; move_base hands one over at planner_frequency): the plan points within
  half the local costmap's side (4.99 m) of the robot, first point beyond included, become bubbles (the
  plan's poses carry navfn's identity orientation, the goal the goal's yaw); a point in collision or an
  unfillable gap fails, and then the local costmap is reset (all layers cleared, as
  Costmap2DROS::resetLayers) and the conversion retried; a second failure aborts the goal. The band is
  then optimised once (result ignored);
- computeVelocityCommands: the robot pose is added at the front (connected to the farthest bubble
  it overlaps, else through a filled gap; a robot pose in collision fails the cycle), plan points that
  entered the window are appended at the back, the band is optimised (every bubble's expansion re-read;
  any zero fails the cycle; refine; num_iterations x (force sweep, refine)), and the differential-drive
  controller makes the command (getTwistDifferentialDrive).

Refinement is removeAndFill: recursive halving, a middle bubble goes when its neighbours overlap, a
pair that does not overlap gets midpoints (yaw interpolated) until it does; a midpoint with expansion
<= tiny_bubble_expansion breaks the band. The force sweep goes forward then back over the inner
bubbles: internal force internal_force_gain x (diff/|diff|) to both neighbours (yaw difference x the
circumscribed radius as a third component), external force the central difference of the expansion
over +-r (the yaw one is always zero), the component along (prev - next) removed; the bubble jumps by
r x force and, on a force reversal above equilibrium_relative_overshoot (the source's old-force norm
counts x twice and y not at all, kept), walks back and forth in halved steps; a move is kept if the new
place is valid and both neighbours are still reachable by gap filling.

Substitutes (where the source depends on something 2D simulation lacks): poses and plans are in the
world frame (the challenge's odom frame, whose axes are assumed to be the world's); the challenge's
run.py goal orientation (identity) is ``goal_yaw``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from barn_eval.agents.api import EpisodeContext, Observation
from barn_eval.nav.movebase import F, MoveBaseConfig
from planners._eband_kernels import _fill, _norm, bubble_radii, bubble_radius, force_sweep
from planners._movebase_planner import MoveBasePlanner

CTRL_SCALE = 0.7  # getTwistDifferentialDrive's fixed bubble scaling (eband_trajectory_controller.cpp:284, 312)


@dataclass(frozen=True)
class EBandConfig(MoveBaseConfig):
    # band (cfg/EBandPlanner.cfg defaults)
    min_relative_overlap: float = F(0.7, "bubbles overlap below this x (r1 + r2)")
    tiny_bubble_distance: float = F(0.01, "m, closer bubbles exert no internal force on each other")
    tiny_bubble_expansion: float = F(0.01, "m, a bubble this small (or smaller) is invalid")
    internal_force_gain: float = F(1.0, "gain of the contracting force")
    external_force_gain: float = F(2.0, "gain of the repulsive force")
    num_iterations: int = F(3, "optimisation iterations per control step")
    equilibrium_max_recursion_depth: int = F(4, "step halvings on overshoot")
    equilibrium_relative_overshoot: float = F(0.75, "relative force reversal counted as overshoot")
    significant_force: float = F(0.15, "a reversed force smaller than this is accepted")
    costmap_weight: float = F(10.0, "1/m, bubble radius = -ln(c/252) / costmap_weight")
    # controller
    max_vel_lin: float = F(0.75, "m/s, linear speed limit (replaced by the run's maximal speed)")
    use_run_speed: bool = F(True, "use the run's maximal speed as max_vel_lin")
    max_vel_th: float = F(1.0, "rad/s, angular speed limit")
    min_vel_lin: float = F(0.1, "m/s, slowest forward speed")
    min_vel_th: float = F(0.0, "rad/s, slowest turn rate while driving")
    min_in_place_vel_th: float = F(0.0, "rad/s, slowest in-place turn rate")
    k_prop: float = F(4.0, "proportional gain of the heading controller")
    bubble_velocity_multiplier: float = F(2.0, "speed per bubble radius")
    rotation_threshold_multiplier: float = F(1.0, "scales the in-place rotation threshold")
    slow_down_distance: float = F(0.75, "m, vmax is halved this close to the band's end (source constant)")
    xy_goal_tolerance: float = F(0.1, "m, the band's end this close (x 0.6) starts the final turn")
    yaw_goal_tolerance: float = F(0.05, "rad, final turn tolerance")
    disallow_hysteresis: bool = F(False, "keep the final turn even after drifting off the goal")
    goal_yaw: float = F(0.0, "rad, goal orientation (run.py sends the identity quaternion)")
    reset_on_failed_plan: bool = F(True, "setPlan's retry after clearing the local costmap (resetLayers)")
    max_bubbles: int = F(1024, "capacity of the band")

    def validate(self) -> None:
        super().validate()
        for f in ("min_relative_overlap", "costmap_weight", "max_vel_lin", "max_vel_th", "k_prop",
                  "bubble_velocity_multiplier", "rotation_threshold_multiplier", "tiny_bubble_expansion"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{f} must be positive, got {v!r}")
        for f in ("tiny_bubble_distance", "internal_force_gain", "external_force_gain", "min_vel_th",
                  "equilibrium_relative_overshoot", "significant_force", "min_vel_lin", "slow_down_distance",
                  "min_in_place_vel_th", "xy_goal_tolerance", "yaw_goal_tolerance"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{f} must be >= 0, got {v!r}")
        if self.num_iterations < 0 or self.equilibrium_max_recursion_depth < 0:
            raise ValueError("num_iterations and equilibrium_max_recursion_depth must be >= 0")
        if self.max_bubbles < 8:
            raise ValueError(f"max_bubbles must be >= 8, got {self.max_bubbles}")


# ----------------------------------------------------------------------------
class EBandPlanner(MoveBasePlanner):
    """The BARN challenge's E-Band baseline (eband_local_planner 0.4.0 with its default parameters)."""

    name = "eband"
    # how tables and figures show it (barn_eval.results.planner_meta)
    paper_method = "E-Band"
    plot_style = {"color": "#CC79A7", "ls": (0, (7, 2, 1.5, 2)), "lw": 1.8, "marker": "^"}
    Config = EBandConfig

    def reset(self, ctx: EpisodeContext) -> None:
        super().reset(ctx)
        self.vmax = self.speed_limit(self.config.max_vel_lin)
        self.rc = float(np.max(np.hypot(self.mb.corners[:, 0], self.mb.corners[:, 1])))  # getCircumscribedRadius
        self.band = np.zeros((0, 4))  # x, y, yaw, expansion
        self.counts = (0, 0)  # plan_start_end_counter_: window start / end counted from the plan's end
        self.in_final_turn = False
        self.n_band_failures = self.n_resets = 0

    # -- bubbles -------------------------------------------------------------
    def _r(self, x, y):
        lc = self.mb.local
        ox, oy = lc.origin
        return bubble_radius(lc.cost, ox, oy, lc.resolution, float(x), float(y), self.config.costmap_weight)

    def _radii(self, xs, ys) -> np.ndarray:
        """_r of every point (one kernel call)."""
        lc = self.mb.local
        ox, oy = lc.origin
        return bubble_radii(lc.cost, ox, oy, lc.resolution, np.ascontiguousarray(xs, dtype=np.float64),
                            np.ascontiguousarray(ys, dtype=np.float64), self.config.costmap_weight)

    def _ov(self, a, b):
        return math.hypot(b[0] - a[0], b[1] - a[1]) < self.config.min_relative_overlap * (a[3] + b[3])

    def _fill(self, a, b):
        cfg, lc = self.config, self.mb.local
        ox, oy = lc.origin
        out, m, ok = _fill(*a, *b, lc.cost, ox, oy, lc.resolution, cfg.costmap_weight, cfg.min_relative_overlap,
                           cfg.tiny_bubble_expansion, cfg.max_bubbles)
        return [tuple(p) for p in out[:m]] if ok else None

    def _remove_and_fill(self, seg):
        """removeAndFill over seg (a list of bubbles, both ends kept): the refined list, or None (broken)."""
        a, b = seg[0], seg[-1]
        if self._ov(a, b):
            return [a, b]
        if len(seg) > 2:
            mid = (len(seg) - 1) // 2
            left = self._remove_and_fill(seg[:mid + 1])
            right = None if left is None else self._remove_and_fill(seg[mid:])
            if right is None:
                return None
            out = left + right[1:]
            j = len(left) - 1
            if self._ov(out[j - 1], out[j + 1]):
                del out[j]
            return out
        inner = self._fill(a, b)
        return None if inner is None else [a, *inner, b]

    def refine(self, band: np.ndarray):
        """refineBand: (band, ok); a broken band comes back unchanged."""
        if len(band) < 2:
            return band, False
        out = self._remove_and_fill(band.tolist())  # bubbles as lists of Python floats (the same values)
        return (band, False) if out is None else (np.array(out, dtype=np.float64), True)

    def _to_band(self, pts):
        """convertPlanToBand of (k, 3) poses: None when a pose is in collision."""
        r = self._radii(pts[:, 0], pts[:, 1])
        return None if len(r) == 0 or np.any(r <= 0.0) else np.column_stack([pts, r])

    def optimize(self, band: np.ndarray):
        """EBandPlanner::optimizeBand: (band, ok)."""
        cfg, lc = self.config, self.mb.local
        if len(band) == 0:
            return band, False
        band = band.copy()
        band[:, 3] = self._radii(band[:, 0], band[:, 1])
        if np.any(band[:, 3] == 0.0):
            return band, False
        band, ok = self.refine(band)
        if not ok:
            return band, False
        ox, oy = lc.origin
        tmp = band
        for _ in range(cfg.num_iterations):
            xs, ys, ts, rs = (np.ascontiguousarray(tmp[:, c]) for c in range(4))
            force_sweep(xs, ys, ts, rs, len(tmp), lc.cost, ox, oy, lc.resolution, cfg.costmap_weight,
                        cfg.internal_force_gain, cfg.external_force_gain, cfg.tiny_bubble_distance,
                        cfg.tiny_bubble_expansion, self.rc, cfg.min_relative_overlap, cfg.significant_force,
                        cfg.equilibrium_relative_overshoot, cfg.equilibrium_max_recursion_depth)
            tmp, ok = self.refine(np.column_stack([xs, ys, ts, rs]))
            if not ok:
                return band, False
        return tmp, True

    # -- the plan window (transformGlobalPlan) ---------------------------------
    def _window(self, pose, start_count):
        """(first, last) plan indices of the window and its counts from the end; None if empty."""
        plan = self.mb.plan
        n = len(plan)
        d2 = (plan[:, 0] - pose[0]) ** 2 + (plan[:, 1] - pose[1]) ** 2
        res = self.mb.local.resolution  # Costmap2D::getSizeInMetersX = (cells - 1 + 0.5) x resolution
        thr2 = ((self.mb.local.nx - 0.5) * res / 2.0) ** 2
        i0 = min(max(n - start_count, 0), n)
        near = np.nonzero(d2[i0:] <= thr2)[0]
        if len(near) == 0:
            return None
        s = i0 + int(near[0])
        far = np.nonzero(d2[s:] >= thr2)[0]
        e = s + int(far[0]) if len(far) else n - 1
        return s, e, (n - s, n - e)

    def _poses(self, lo, hi):
        """Plan points lo..hi as poses: navfn's identity orientation, the goal's yaw on the goal."""
        plan = self.mb.plan
        th = np.zeros(hi - lo + 1)
        if hi == len(plan) - 1:
            th[-1] = self.config.goal_yaw
        return np.column_stack([plan[lo:hi + 1], th])

    def set_plan(self, pose) -> bool:
        """EBandPlannerROS::setPlan; False = move_base aborts the goal."""
        w = self._window(pose, len(self.mb.plan))
        if w is None:  # an empty transformed plan: no retry
            return False
        pts = self._poses(w[0], w[1])
        for attempt in range(2):
            band = self._to_band(pts) if len(pts) >= 2 else None  # the band needs two frames
            if band is not None:
                band, ok = self.refine(band)
                if ok:
                    self.counts = w[2]
                    self.band, _ = self.optimize(band)
                    return True
            if attempt == 0 and self.config.reset_on_failed_plan:
                self.mb.local.reset()  # Costmap2DROS::resetLayers
                self.n_resets += 1
            else:
                break
        return False

    def _add_robot(self, pose) -> bool:
        """addFrames(robot pose, add_front)."""
        r = self._r(pose[0], pose[1])
        if r <= 0.0 or len(self.band) == 0:
            return False
        rb = (float(pose[0]), float(pose[1]), _norm(float(pose[2])), r)
        band = self.band.tolist()
        for i in range(len(band) - 1, -1, -1):
            if self._ov(rb, band[i]):
                self.band = np.array([rb, *band[i:]])
                return True
        inner = self._fill(rb, band[0])
        if inner is None:
            return False
        self.band = np.array([rb, *inner, *band])
        return True

    def _add_new_frames(self, pose) -> bool:
        """The plan points that entered the window go to the back of the band (addFrames add_back)."""
        w = self._window(pose, self.counts[0])
        if w is None:
            return False
        s, e, counts = w
        old_end = self.counts[1]
        if not old_end > counts[1]:
            return True
        lo = s if old_end > counts[0] else len(self.mb.plan) - old_end + 1
        new = self._to_band(self._poses(lo, e))
        if new is None:
            return False
        band = self.band.tolist()
        first = tuple(new[0])
        for i in range(len(band) - 1):
            if self._ov(first, band[i]):
                self.band = np.vstack([self.band[:i + 1], new])
                self.counts = counts
                return True
        inner = self._fill(band[-1], first)
        if inner is None:
            return False
        self.band = np.vstack([self.band, np.array(inner).reshape(-1, 4), new])
        self.counts = counts
        return True

    # -- control -------------------------------------------------------------
    def _twist(self):
        """getTwistDifferentialDrive: (v, w) towards bubble 1 in the robot's frame."""
        cfg, band = self.config, self.band
        x, y, th = band[0, :3]
        c, s = math.cos(th), math.sin(th)

        def rel(b):
            dx, dy = b[0] - x, b[1] - y
            return c * dx + s * dy, -s * dx + c * dy, _norm(math.atan2(dy, dx) - th)

        gx, gy, _ = rel(band[-1])
        if not cfg.disallow_hysteresis and (abs(gx) > cfg.xy_goal_tolerance or abs(gy) > cfg.xy_goal_tolerance):
            self.in_final_turn = False
        dist_goal = math.hypot(gx, gy)
        if (abs(gx) <= 0.6 * cfg.xy_goal_tolerance and abs(gy) <= 0.6 * cfg.xy_goal_tolerance) or self.in_final_turn:
            od = _norm(band[-1, 2] - th)
            if abs(od) > cfg.yaw_goal_tolerance:
                self.in_final_turn = True
                sign = 1.0 if od >= 0 else -1.0
                wz = sign * cfg.min_in_place_vel_th + cfg.k_prop * od
                self.last_choice = "final turn"
                return 0.0, (sign * cfg.max_vel_th if abs(wz) > cfg.max_vel_th else wz)
            self.in_final_turn = False
            self.last_choice = "goal"
            return 0.0, 0.0
        dx, dy, phi = rel(band[1])
        thr = cfg.rotation_threshold_multiplier * abs(math.atan2(CTRL_SCALE * band[1, 3], math.hypot(dx, dy)))
        sign = -1.0 if phi < 0 else 1.0
        if abs(phi) > thr:
            wz = cfg.k_prop * phi
            if abs(wz) < cfg.min_in_place_vel_th:
                wz = sign * cfg.min_in_place_vel_th
            if abs(wz) > cfg.max_vel_th:
                wz = sign * cfg.max_vel_th
            self.last_choice = "rotate"
            return 0.0, wz
        fwd = -1.0 if dx < 0 else 1.0
        vmax = self.vmax
        if dist_goal < cfg.slow_down_distance:
            vmax = 0.15 if vmax < 0.3 else vmax / 2
        v = cfg.bubble_velocity_multiplier * CTRL_SCALE * band[0, 3] * vmax * math.cos(phi)
        if abs(v) > self.vmax:  # capped at the un-halved limit (eband_trajectory_controller.cpp:322)
            v = fwd * self.vmax
        elif abs(v) < cfg.min_vel_lin:
            v = fwd * cfg.min_vel_lin
        wz = cfg.k_prop * phi
        if abs(wz) > cfg.max_vel_th:
            wz = sign * cfg.max_vel_th
        elif abs(wz) < cfg.min_vel_th:
            wz = sign * cfg.min_vel_th
        self.last_choice = "forward"
        return v, wz

    def _control(self, obs: Observation, new_plan: bool) -> tuple[float, float] | None:
        """move_base's setPlan (when a plan is fresh) and computeVelocityCommands: (v, w), or None when
        the band cannot be built or connected (move_base then stops and replans)."""
        pose = np.asarray(obs.pose, dtype=np.float64)
        if new_plan and not self.set_plan(pose):
            self.fsm.abort(float(obs.time), "setPlan failed")
            self.last_choice = "abort"
            return 0.0, 0.0
        if not (self._add_robot(pose) and self._add_new_frames(pose)):
            return self._fail()
        band, ok = self.optimize(self.band)
        self.band = band
        if not ok or len(band) < 2:
            return self._fail()
        return self._twist()

    def _fail(self):
        self.n_band_failures += 1
        self.last_choice = "fail"
        return None
