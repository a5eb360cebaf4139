"""E-Band: the elastic band local planner (eband_local_planner 0.4.0 defaults) on the shared costmaps.

The band is a chain of bubbles (centre, radius) along the global plan. A
bubble's radius comes from the local costmap cost ``c`` at its centre::

    r = -ln(c / 252) / costmap_weight      (c = 0 counts as 1; c >= 253 -> 0, invalid)

Two bubbles overlap when their distance is below ``min_relative_overlap`` x
(r1 + r2). Each new global plan rebuilds the band from the plan points within
``plan_horizon`` (5 m); every control step the robot's own bubble is put at the
front of the band, then the band is refined (bubbles between overlapping pairs
are deleted; gaps are filled with midpoints, recursively; the band breaks when a
midpoint's radius is <= ``tiny_bubble_distance``) and optimised:
``num_iterations`` times a forward-and-back sweep over the inner bubbles, each
moved by radius x force, where

- internal force = ``internal_force_gain`` x (u- + u+), the unit vectors to
  its two neighbours,
- external force = ``external_force_gain`` x (rho(x + r) - rho(x - r)) / 2r per
  axis (rho the bubble radius function, r the bubble's own radius),
- the component along the band (neighbour to neighbour) is removed; forces
  below ``significant_force`` leave the bubble where it is,
- on overshoot (the force at the new place opposes the old one by more than
  ``equilibrium_relative_overshoot`` of it) the step is halved, up to
  ``equilibrium_max_recursion_depth`` times; a move is kept only if the bubble
  stays valid and overlapping both neighbours;

then refined again. The differential-drive controller heads for the next
bubble: phi = its bearing, d1 its distance, r0 / r1 the radii of the robot's
and the next bubble. If |phi| > rotation_threshold_multiplier x atan2(0.7 r1,
d1) it rotates in place (w = k_prop phi, |w| <= max_vel_th); else v =
bubble_velocity_multiplier x 0.7 x r0 x vmax x cos phi clipped to
[min_vel_lin, vmax] (vmax halved within 0.75 m of the goal), w = k_prop phi.
vmax is the run's maximal speed.

2D substitutes (where eband_local_planner leaves the robot stuck or relies on
ROS plumbing): the robot's own bubble is given at least ``tiny_bubble_expansion``
radius (the robot standing in an inscribed cell would otherwise invalidate
every band), the plan points right after it that share its inscribed zone are
skipped, and when no bubble connects to it the robot heads for the rest of the
band; a bubble right after the robot that it has already passed (the robot is
inside it and beyond it along the band) is dropped; a band that cannot be connected (a
plan point in collision, or a gap no midpoint can fill, typically where the
plan crosses space cleared but not yet marked) keeps its connected part up to
the break, so the robot drives on, sees more and gets a new plan, instead of
standing still as eband does until move_base's recovery behaviours; with no
connected part at all the band is rebuilt from the current plan, and the robot
stops for the step if that fails too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from barn_eval.api import EpisodeContext, Observation, Planner
from planners._movebase import F, MoveBase, MoveBaseConfig
from planners._movebase_fsm import MoveBaseFSM


@dataclass(frozen=True)
class EBandConfig(MoveBaseConfig):
    # band
    min_relative_overlap: float = F(0.7, "bubbles overlap below this x (r1 + r2)")
    tiny_bubble_distance: float = F(0.01, "m, a gap-filling bubble this small breaks the band")
    tiny_bubble_expansion: float = F(0.01, "m, smallest radius of a valid bubble")
    internal_force_gain: float = F(1.0, "gain of the contracting force")
    external_force_gain: float = F(2.0, "gain of the repulsive force")
    num_iterations: int = F(3, "optimisation iterations per control step")
    equilibrium_max_recursion_depth: int = F(4, "step halvings on overshoot")
    equilibrium_relative_overshoot: float = F(0.75, "relative force reversal counted as overshoot")
    significant_force: float = F(0.15, "smaller forces do not move a bubble")
    costmap_weight: float = F(10.0, "1/m, bubble radius = -ln(c/252) / costmap_weight")
    # controller
    max_vel_lin: float = F(0.75, "m/s, linear speed limit (replaced by the run's maximal speed)")
    use_run_speed: bool = F(True, "use the run's maximal speed as max_vel_lin")
    max_vel_th: float = F(1.0, "rad/s, angular speed limit")
    min_vel_lin: float = F(0.1, "m/s, slowest forward speed")
    k_prop: float = F(4.0, "proportional gain of the heading controller")
    bubble_velocity_multiplier: float = F(2.0, "speed per bubble radius")
    rotation_threshold_multiplier: float = F(1.0, "scales the in-place rotation threshold")
    slow_down_distance: float = F(0.75, "m, vmax is halved this close to the goal")
    max_bubbles: int = F(1024, "capacity of the band")

    def validate(self) -> None:
        super().validate()
        for f in ("min_relative_overlap", "costmap_weight", "max_vel_lin", "max_vel_th", "k_prop",
                  "bubble_velocity_multiplier", "rotation_threshold_multiplier", "tiny_bubble_expansion"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{f} must be positive, got {v!r}")
        for f in ("tiny_bubble_distance", "internal_force_gain", "external_force_gain",
                  "equilibrium_relative_overshoot", "significant_force", "min_vel_lin", "slow_down_distance"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{f} must be >= 0, got {v!r}")
        if self.num_iterations < 0 or self.equilibrium_max_recursion_depth < 0:
            raise ValueError("num_iterations and equilibrium_max_recursion_depth must be >= 0")
        if self.max_bubbles < 8:
            raise ValueError(f"max_bubbles must be >= 8, got {self.max_bubbles}")


# ----------------------------------------------------------------------------
# numba kernels
# ----------------------------------------------------------------------------
@njit(cache=True)
def bubble_radius(cost, ox, oy, res, x, y, weight):
    """eband's calcObstacleKinematicDistance from the cost of the cell at (x, y); 0 = invalid."""
    nx, ny = cost.shape
    i = int(math.floor((x - ox) / res))
    j = int(math.floor((y - oy) / res))
    if i < 0 or j < 0 or i >= nx or j >= ny:
        return 0.0
    c = cost[i, j]
    if c >= 253:
        return 0.0
    if c == 0:
        c = 1
    return -math.log(c / 252.0) / weight


@njit(cache=True)
def _overlap(x1, y1, r1, x2, y2, r2, k):
    return math.hypot(x2 - x1, y2 - y1) < k * (r1 + r2)


@njit(cache=True)
def _force(cost, ox, oy, res, weight, px, py, ax, ay, bx, by, kint, kext, tiny_exp):
    """Total force on a bubble at (px, py) between neighbours a and b, tangential part removed."""
    fx = 0.0
    fy = 0.0
    d1 = math.hypot(ax - px, ay - py)
    d2 = math.hypot(bx - px, by - py)
    if d1 > 1e-9:
        fx += kint * (ax - px) / d1
        fy += kint * (ay - py) / d1
    if d2 > 1e-9:
        fx += kint * (bx - px) / d2
        fy += kint * (by - py) / d2
    r = bubble_radius(cost, ox, oy, res, px, py, weight)
    h = max(r, tiny_exp)
    gx = (bubble_radius(cost, ox, oy, res, px + h, py, weight)
          - bubble_radius(cost, ox, oy, res, px - h, py, weight)) / (2 * h)
    gy = (bubble_radius(cost, ox, oy, res, px, py + h, weight)
          - bubble_radius(cost, ox, oy, res, px, py - h, weight)) / (2 * h)
    fx += kext * gx
    fy += kext * gy
    tx = bx - ax
    ty = by - ay
    tn = math.hypot(tx, ty)
    if tn > 1e-9:
        tx /= tn
        ty /= tn
        p = fx * tx + fy * ty
        fx -= p * tx
        fy -= p * ty
    return fx, fy


@njit(cache=True)
def _move_bubble(xs, ys, rs, i, cost, ox, oy, res, weight, kint, kext, tiny_exp, overlap_k, sig, overshoot,
                 depth_max):
    ax, ay, bx, by = xs[i - 1], ys[i - 1], xs[i + 1], ys[i + 1]
    px, py, r = xs[i], ys[i], rs[i]
    fx, fy = _force(cost, ox, oy, res, weight, px, py, ax, ay, bx, by, kint, kext, tiny_exp)
    fn = math.hypot(fx, fy)
    if fn < sig:
        return False
    step = max(r, tiny_exp)
    for _ in range(depth_max + 1):
        qx = px + step * fx
        qy = py + step * fy
        rq = bubble_radius(cost, ox, oy, res, qx, qy, weight)
        if rq > tiny_exp:
            gx, gy = _force(cost, ox, oy, res, weight, qx, qy, ax, ay, bx, by, kint, kext, tiny_exp)
            back = -(gx * fx + gy * fy) / fn  # component of the new force against the old direction
            if back <= overshoot * fn:
                if (_overlap(ax, ay, rs[i - 1], qx, qy, rq, overlap_k)
                        and _overlap(qx, qy, rq, bx, by, rs[i + 1], overlap_k)):
                    xs[i] = qx
                    ys[i] = qy
                    rs[i] = rq
                    return True
                return False
        step *= 0.5
    return False


@njit(cache=True)
def refine_band(xs, ys, rs, n, cost, ox, oy, res, weight, overlap_k, tiny_dist, cap):
    """Delete bubbles between overlapping pairs, fill gaps with midpoints. (xs, ys, rs, n, ok)."""
    keep = np.empty(n, dtype=np.int64)
    nk = 0
    i = 0
    keep[nk] = 0
    nk += 1
    while i < n - 1:
        j = i + 1
        while j + 1 < n and _overlap(xs[i], ys[i], rs[i], xs[j + 1], ys[j + 1], rs[j + 1], overlap_k):
            j += 1
        keep[nk] = j
        nk += 1
        i = j
    ox_ = np.empty(cap)
    oy_ = np.empty(cap)
    or_ = np.empty(cap)
    m = 0
    ox_[0], oy_[0], or_[0] = xs[0], ys[0], rs[0]
    m = 1
    sx = np.empty(64)
    sy = np.empty(64)
    sr = np.empty(64)
    for t in range(1, nk):
        b = keep[t]
        top = 0
        sx[0], sy[0], sr[0] = xs[b], ys[b], rs[b]
        top = 1
        cx, cy, cr = ox_[m - 1], oy_[m - 1], or_[m - 1]
        while top > 0:
            tx, ty, tr = sx[top - 1], sy[top - 1], sr[top - 1]
            if _overlap(cx, cy, cr, tx, ty, tr, overlap_k):
                if m >= cap:
                    return ox_, oy_, or_, m, False
                ox_[m], oy_[m], or_[m] = tx, ty, tr
                m += 1
                cx, cy, cr = tx, ty, tr
                top -= 1
            else:
                mx = 0.5 * (cx + tx)
                my = 0.5 * (cy + ty)
                mr = bubble_radius(cost, ox, oy, res, mx, my, weight)
                if mr <= tiny_dist or top >= 64:
                    return ox_, oy_, or_, m, False
                sx[top], sy[top], sr[top] = mx, my, mr
                top += 1
    return ox_, oy_, or_, m, True


@njit(cache=True)
def optimize_band(xs, ys, rs, n, cost, ox, oy, res, weight, kint, kext, tiny_exp, overlap_k, sig, overshoot,
                  depth_max):
    """One forward-and-back sweep of force moves over the inner bubbles; number of bubbles moved."""
    moved = 0
    for i in range(1, n - 1):
        if _move_bubble(xs, ys, rs, i, cost, ox, oy, res, weight, kint, kext, tiny_exp, overlap_k, sig,
                        overshoot, depth_max):
            moved += 1
    for i in range(n - 2, 0, -1):
        if _move_bubble(xs, ys, rs, i, cost, ox, oy, res, weight, kint, kext, tiny_exp, overlap_k, sig,
                        overshoot, depth_max):
            moved += 1
    return moved


def _warm_up() -> None:
    cost = np.zeros((16, 16), dtype=np.uint8)
    xs, ys, rs = np.array([0.1, 0.4, 0.7]), np.array([0.4, 0.45, 0.4]), np.array([0.3, 0.3, 0.3])
    optimize_band(xs, ys, rs, 3, cost, 0.0, 0.0, 0.05, 10.0, 1.0, 2.0, 0.01, 0.7, 0.15, 0.75, 4)
    refine_band(xs, ys, rs, 3, cost, 0.0, 0.0, 0.05, 10.0, 0.7, 0.01, 16)


_warm_up()


# ----------------------------------------------------------------------------
class EBandPlanner(Planner):
    """The BARN challenge's E-Band baseline (eband_local_planner with its default parameters)."""

    name = "eband"
    Config = EBandConfig
    uses_global_path = True
    learned = False

    def reset(self, ctx: EpisodeContext) -> None:
        super().reset(ctx)
        cfg: EBandConfig = self.config
        self.mb = MoveBase(cfg, ctx)
        self.fsm = MoveBaseFSM(cfg, self.mb)
        self.vmax = float(ctx.max_speed) if cfg.use_run_speed else min(cfg.max_vel_lin, float(ctx.max_speed))
        self.band = np.zeros((0, 3))  # x, y, r
        self._plan_id = -1
        self.n_band_failures = 0
        self.last_choice = ""

    # -- band ----------------------------------------------------------------
    def _radius(self, x, y):
        lc = self.mb.local
        ox, oy = lc.origin
        return bubble_radius(lc.cost, ox, oy, lc.resolution, x, y, self.config.costmap_weight)

    def _refine(self, band):
        cfg: EBandConfig = self.config
        lc = self.mb.local
        ox, oy = lc.origin
        xs, ys, rs, m, ok = refine_band(
            np.ascontiguousarray(band[:, 0]), np.ascontiguousarray(band[:, 1]), np.ascontiguousarray(band[:, 2]),
            len(band), lc.cost, ox, oy, lc.resolution, cfg.costmap_weight, cfg.min_relative_overlap,
            cfg.tiny_bubble_distance, cfg.max_bubbles)
        return np.column_stack([xs[:m], ys[:m], rs[:m]]), ok

    def _refine_from_robot(self, band):
        """Refine; a broken band keeps its connected part up to the break. Broken right at the robot (it
        stands too close to an obstacle for any bubble to connect): the robot heads for the rest of the
        band, refined among itself."""
        full, _ = self._refine(band)
        if len(full) < 2 and len(band) >= 2:
            rest, _ = self._refine(band[1:])
            full = np.vstack([band[:1], rest])
        return full

    def _band_from_plan(self, pose):
        """convertPlanToBand: bubbles on the plan points within the horizon; a point in collision breaks it."""
        pts = self.mb.local_plan(pose)
        lc = self.mb.local
        inside = lc.in_map(*lc.world_to_map(pts[:, 0], pts[:, 1]))
        out = np.nonzero(~inside)[0]
        if len(out):  # the plan as far as it stays in the local costmap
            pts = pts[: max(1, int(out[0]))]
        if len(pts) > self.config.max_bubbles:
            pts = pts[: self.config.max_bubbles]
        r = np.array([self._radius(x, y) for x, y in pts]) if len(pts) else np.zeros(0)
        band = np.column_stack([pts, r])
        band[0, 2] = max(band[0, 2], self.config.tiny_bubble_expansion)
        # plan points next to a robot standing in an inscribed cell are in collision too: skip them
        ok_after = np.nonzero(band[1:, 2] > 0)[0]
        if len(ok_after) and ok_after[0] > 0:
            band = np.vstack([band[:1], band[1 + int(ok_after[0]):]])
        bad = np.nonzero(band[1:, 2] <= 0)[0]
        if len(bad):  # a plan point in collision: the band ends before it
            band = band[: 1 + int(bad[0])]
        if len(band) < 2:
            return None
        band = self._refine_from_robot(band)
        return band if len(band) >= 2 else None

    def _attach_robot(self, band, pose):
        """Put the robot's bubble at the front; drop the leading bubbles the robot has passed."""
        r0 = max(self._radius(pose[0], pose[1]), self.config.tiny_bubble_expansion)
        rest = band[1:] if len(band) else band
        while len(rest) >= 2:
            ahead = rest[1, :2] - rest[0, :2]
            if np.dot(pose[:2] - rest[0, :2], ahead) > 0 and np.hypot(*(pose[:2] - rest[0, :2])) < rest[0, 2]:
                rest = rest[1:]
            else:
                break
        # radii of the other bubbles follow the (moving) local costmap
        rr = np.array([self._radius(x, y) for x, y in rest[:, :2]]) if len(rest) else np.zeros(0)
        rest = np.column_stack([rest[:, :2], rr])
        rest = rest[rest[:, 2] > 0] if len(rest) else rest
        return np.vstack([[pose[0], pose[1], r0], rest]) if len(rest) else np.array([[pose[0], pose[1], r0]])

    def _update_band(self, pose) -> bool:
        cfg: EBandConfig = self.config
        mb = self.mb
        if mb.n_plans != self._plan_id or len(self.band) == 0:
            self._plan_id = mb.n_plans
            b = self._band_from_plan(pose)
            if b is None:
                self.band = np.zeros((0, 3))
                return False
            self.band = b
        band = self._attach_robot(self.band, pose)
        if len(band) < 2:
            band = np.vstack([band, [mb.goal[0], mb.goal[1], max(self._radius(*mb.goal), cfg.tiny_bubble_expansion)]])
        band = self._refine_from_robot(band)
        if len(band) < 2:
            return False
        lc = mb.local
        ox, oy = lc.origin
        for _ in range(cfg.num_iterations):
            xs, ys, rs = (np.ascontiguousarray(band[:, k]) for k in range(3))
            optimize_band(xs, ys, rs, len(band), lc.cost, ox, oy, lc.resolution, cfg.costmap_weight,
                          cfg.internal_force_gain, cfg.external_force_gain, cfg.tiny_bubble_expansion,
                          cfg.min_relative_overlap, cfg.significant_force, cfg.equilibrium_relative_overshoot,
                          cfg.equilibrium_max_recursion_depth)
            band = self._refine_from_robot(np.column_stack([xs, ys, rs]))
            if len(band) < 2:
                return False
        self.band = band
        return True

    # -- control -------------------------------------------------------------
    def _twist(self, pose):
        cfg: EBandConfig = self.config
        band = self.band
        x, y, th = pose
        nxt = band[1]
        dx, dy = nxt[0] - x, nxt[1] - y
        d1 = math.hypot(dx, dy)
        phi = math.remainder(math.atan2(dy, dx) - th, 2 * math.pi)
        w = float(np.clip(cfg.k_prop * phi, -cfg.max_vel_th, cfg.max_vel_th))
        if abs(phi) > cfg.rotation_threshold_multiplier * math.atan2(cfg.min_relative_overlap * nxt[2], d1):
            self.last_choice = "rotate"
            return 0.0, w
        vmax = self.vmax
        if math.hypot(*(self.mb.goal - pose[:2])) < cfg.slow_down_distance:
            vmax = vmax / 2
        v = cfg.bubble_velocity_multiplier * cfg.min_relative_overlap * band[0, 2] * vmax * math.cos(phi)
        v = float(np.clip(v, min(cfg.min_vel_lin, vmax), vmax))
        self.last_choice = "forward"
        return v, w

    def act(self, obs: Observation) -> tuple[float, float]:
        return self.fsm.step(obs, self._control)

    def episode_info(self) -> dict:
        return self.fsm.info()

    def _control(self, obs: Observation, new_plan: bool) -> tuple[float, float] | None:
        """EBandPlannerROS::computeVelocityCommands: (v, w), or None when no band can be built (move_base
        then stops and replans)."""
        mb = self.mb
        pose = np.asarray(obs.pose, dtype=np.float64)
        if not self._update_band(pose):
            self.n_band_failures += 1
            # the band broke: rebuild it from the current plan (replanning if a replan is allowed now)
            if obs.time - mb._last_blocked_t >= self.config.blocked_replan_period:
                mb._last_blocked_t = float(obs.time)
                mb.replan(pose)
            self._plan_id = -1
            if not self._update_band(pose):
                self.band = np.zeros((0, 3))
                self.last_choice = "fail"
                return None
        return self._twist(pose)
