"""What the classical planners share, as move_base runs them in the BARN challenge.

:class:`MoveBaseConfig` holds the costmap, global-planner and move_base fields common to
DWA, Fast-DWA and E-Band; :class:`MoveBase` is the per-episode machinery: a
10 x 10 m rolling local costmap (updated at every control step) and a 40 x 40 m
global costmap (at ``global_update_rate``), both built from the scans only, with
costmap_2d's footprint clearing, and the navfn global plan. When navfn finds no
path the previous plan is kept (move_base keeps following its last plan). The
state machine around them (planning, controlling, recoveries, abort) is
:class:`barn_eval.nav.movebase_fsm.MoveBaseFSM`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from barn_eval.agents.api import EpisodeContext, Observation, PlannerConfig
from barn_eval.nav.costmap import INSCRIBED, Costmap, CostmapParams, sensor_pose
from barn_eval.nav.navfn import NavFn
from barn_eval.sim.specs import FOOTPRINTS, footprint_preset


def F(default, help: str):  # noqa: A002 - a dataclass field with its help text for `barn-eval planners`
    return field(default=default, metadata={"help": help})


@dataclass(frozen=True)
class MoveBaseConfig(PlannerConfig):
    control_rate: float = F(20.0, "Hz, controller frequency")
    planner_rate: float = F(20.0, "Hz, navfn replanning frequency: move_base's planner_frequency, 20 Hz in the "
                                  "challenge's move_base_params.yaml, which its DWA and E-Band launches share "
                                  "(0 = plan once)")
    blocked_replan_period: float = F(0.25, "s, shortest interval between replans caused by a blocked plan")
    footprint: str = F("barn_costmap", "footprint preset of the costmaps (specs.FOOTPRINTS)")
    footprint_padding: float = F(0.1, "m, added on every side of the footprint")
    resolution: float = F(0.05, "m, costmap cell size")
    obstacle_range: float = F(2.5, "m, scan returns closer than this mark obstacles")
    raytrace_range: float = F(3.0, "m, scan rays clear free space up to this far")
    inflation_radius: float = F(0.30, "m, inflation radius")
    cost_scaling: float = F(10.0, "1/m, inflation cost scaling factor")
    local_size: float = F(10.0, "m, side of the rolling local costmap")
    global_size: float = F(40.0, "m, side of the global costmap (grown to hold start and goal)")
    allow_unknown: bool = F(True, "navfn may plan through unknown cells")
    plan_margin: float = F(4.0, "m, navfn searches the start-goal box grown by this (0 = whole map; "
                                "the whole map is tried when the box has no path)")
    plan_horizon: float = F(5.0, "m, the local planner keeps the plan within this distance")
    footprint_clearing: bool = F(True, "costmap_2d's footprint_clearing_enabled: every map update frees the cells "
                                       "of the padded footprint (the default, in both maps)")
    legacy_raytrace: bool = F(False, "ray-trace with a textbook Bresenham to the return clipped at raytrace_range "
                                     "(barn-eval before issue 18) instead of costmap_2d's")
    global_update_rate: float = F(10.0, "Hz, global costmap update_frequency (the challenge's; the local map "
                                        "updates at every control step, 20 Hz)")
    # move_base (move_base.cpp 1.16.7 defaults; the challenge sets none of them)
    controller_patience: float = F(15.0, "s, controller failures tolerated before the recovery behaviours")
    planner_patience: float = F(5.0, "s, navfn failures tolerated (while planning) before the recoveries")
    recovery_behavior_enabled: bool = F(True, "run move_base's recovery behaviours (then abort the goal)")
    # rotate_recovery: reads TrajectoryPlannerROS's max_vel_theta, min_in_place_vel_theta, acc_lim_theta and
    # yaw_goal_tolerance, which the challenge's base_local_planner_params.yaml sets
    recovery_max_vel_theta: float = F(1.57, "rad/s, rotate recovery's top speed")
    recovery_min_vel_theta: float = F(0.314, "rad/s, rotate recovery's slowest speed")
    recovery_acc_lim_theta: float = F(20.0, "rad/s^2, rotate recovery's deceleration for its speed profile")
    recovery_yaw_tolerance: float = F(0.157, "rad, rotate recovery ends this close to its start angle")
    recovery_sim_granularity: float = F(0.017, "rad, rotate recovery's collision check step")

    def validate(self) -> None:
        super().validate()
        pos = ("control_rate", "resolution", "obstacle_range", "raytrace_range", "cost_scaling",
               "local_size", "global_size", "plan_horizon")
        for f in pos:
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{f} must be a positive number, got {v!r}")
        for f in ("planner_rate", "blocked_replan_period", "plan_margin", "footprint_padding", "inflation_radius"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{f} must be a number >= 0, got {v!r}")
        for f in ("global_update_rate", "recovery_max_vel_theta", "recovery_min_vel_theta", "recovery_acc_lim_theta",
                  "recovery_sim_granularity"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{f} must be a positive number, got {v!r} (range: > 0)")
        for f in ("controller_patience", "planner_patience", "recovery_yaw_tolerance"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{f} must be a number >= 0, got {v!r} (range: >= 0)")
        if self.recovery_min_vel_theta > self.recovery_max_vel_theta:
            raise ValueError(f"recovery_min_vel_theta {self.recovery_min_vel_theta} exceeds recovery_max_vel_theta "
                             f"{self.recovery_max_vel_theta}")
        if self.footprint not in FOOTPRINTS:
            raise ValueError(f"footprint: unknown preset {self.footprint!r}; valid: {sorted(FOOTPRINTS)}")
        if self.local_size < 4 * self.resolution:
            raise ValueError(f"local_size {self.local_size} m is too small for cells of {self.resolution} m")


def padded_corners(cfg: MoveBaseConfig, padding: float | None = None) -> np.ndarray:
    """(4, 2) corners of the padded costmap footprint in the robot frame, counter-clockwise
    (``padding`` overrides cfg.footprint_padding)."""
    fp = footprint_preset(cfg.footprint)
    pad = cfg.footprint_padding if padding is None else padding
    hx = fp.length / 2 + pad
    hy = fp.width / 2 + pad
    return np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]], dtype=np.float64)


def densify(path: np.ndarray, step: float) -> np.ndarray:
    """Insert points so that consecutive points are at most ``step`` apart (base_local_planner's adjustPlanResolution)."""
    if len(path) < 2:
        return path
    return _densify(np.ascontiguousarray(path, dtype=np.float64), float(step))


@njit(cache=True)
def _densify(path, step):
    """Segment s of length L gets n = max(1, ceil(L / step)) points path[s] + (r / n) (path[s+1] - path[s]),
    r = 0..n-1; then the last point."""
    nseg = path.shape[0] - 1
    counts = np.empty(nseg, dtype=np.int64)
    total = 0
    for s in range(nseg):
        c = int(np.ceil(np.hypot(path[s + 1, 0] - path[s, 0], path[s + 1, 1] - path[s, 1]) / step))
        counts[s] = max(1, c)
        total += counts[s]
    if total == nseg:  # no segment longer than step: the path itself
        return path
    out = np.empty((total + 1, 2))
    k = 0
    for s in range(nseg):
        n = counts[s]
        dx = path[s + 1, 0] - path[s, 0]
        dy = path[s + 1, 1] - path[s, 1]
        for r in range(n):
            t = r / n
            out[k, 0] = path[s, 0] + dx * t
            out[k, 1] = path[s, 1] + dy * t
            k += 1
    out[total, 0] = path[nseg, 0]
    out[total, 1] = path[nseg, 1]
    return out


_WARM = False
_NAVFN: dict[tuple[int, int, bool], NavFn] = {}


def _navfn_for(nx: int, ny: int, allow_unknown: bool) -> NavFn:
    """One NavFn (and its ~50 MB of search buffers) per grid size per process, reused by every episode
    (planners run one at a time in a process; a plan depends only on the costs, not on the buffers)."""
    key = (nx, ny, allow_unknown)
    if key not in _NAVFN:
        if len(_NAVFN) >= 4:
            _NAVFN.clear()
        _NAVFN[key] = NavFn(nx, ny, allow_unknown)
    return _NAVFN[key]


def warm_up_nav() -> None:
    """Compile (or load from numba's cache) the costmap and navfn kernels once per process, so that
    the first act() of an episode is not charged for it."""
    global _WARM
    if _WARM:
        return
    p = CostmapParams()
    cm = Costmap(1.0, 1.0, (0.0, 0.0), p, rolling=True)  # the rolling map's scan, shift and inflation
    cm.update_scan((0.0, 0.0), np.array([0.3, 5.0]), np.array([0.0, 1.0]), 0.0, 30.0)
    cm.update_origin((0.1, 0.0))
    cm.inflate()
    # navfn's logged search and its other paths (a search from scratch, the costs compared, the log rolled
    # back, a resumed run), on a free 2 x 2 m map: a cold cache would otherwise compile them inside a
    # timed act(), over its CPU budget
    cm = Costmap(2.0, 2.0, (0.0, 0.0), p)
    nf = NavFn(cm.nx, cm.ny)
    goal = (0.6, 0.6)
    for start in ((-0.6, -0.6), (-0.6, -0.6), (-0.8, -0.7)):
        if nf.plan(cm, start, goal) is None:
            raise RuntimeError("warm_up_nav: no path on the free warm-up map")
        cm.update_scan((0.0, 0.0), np.array([0.5]), np.array([0.9]), 0.0, 30.0)  # near the goal: an early divergence
        cm.inflate_changed()
    _WARM = True


class MoveBase:
    """The costmaps and the global plan of one episode."""

    def __init__(self, cfg: MoveBaseConfig, ctx: EpisodeContext):
        warm_up_nav()
        self.cfg = cfg
        self.ctx = ctx
        self.corners = padded_corners(cfg)
        self.inscribed_radius = float(np.min(np.abs(self.corners)))
        self.params = CostmapParams(
            resolution=cfg.resolution, obstacle_range=cfg.obstacle_range, raytrace_range=cfg.raytrace_range,
            inflation_radius=cfg.inflation_radius, cost_scaling=cfg.cost_scaling,
            inscribed_radius=self.inscribed_radius, legacy_raytrace=cfg.legacy_raytrace,
        )
        self.goal = np.asarray(ctx.goal, dtype=np.float64)[:2].copy()
        self.local: Costmap | None = None
        self.global_: Costmap | None = None
        self.navfn: NavFn | None = None
        self.plan: np.ndarray | None = None  # world (k, 2), robot first, goal last, <= 1 cell apart
        self.plan_ok = False  # whether self.plan came from navfn (else straight-line stand-in)
        self.n_plans = 0
        self.n_plan_failures = 0
        self._next_global_t = -math.inf
        self._next_plan_t = -math.inf  # update(): when navfn is next due
        self._last_blocked_t = -math.inf  # update() and E-Band: when the plan last forced a replan
        self.wiped_cells = 0  # obstacle cells footprint clearing removed from the local map
        self._plan_key: tuple | None = None  # (global cost version, start cell) of the last navfn search
        self._plan_cells: np.ndarray | None = None  # and its path (None: no path)

    def _init_maps(self, pose: np.ndarray) -> None:
        cfg = self.cfg
        self.local = Costmap(cfg.local_size, cfg.local_size, (pose[0], pose[1]), self.params, rolling=True)
        mid = 0.5 * (pose[:2] + self.goal)
        span = float(np.max(np.abs(pose[:2] - self.goal))) + 2 * cfg.raytrace_range + 2.0
        size = max(cfg.global_size, span)
        self.global_ = Costmap(size, size, (mid[0], mid[1]), self.params)
        self.navfn = _navfn_for(self.global_.nx, self.global_.ny, cfg.allow_unknown)

    def update_maps(self, obs: Observation) -> None:
        """Fold the scan into the costmaps as their update threads do: the local map at every control
        step, the global map at ``global_update_rate``; each update clears along the rays, marks the
        returns, then (``footprint_clearing``) frees the padded footprint at the pose the robot believes."""
        pose = np.asarray(obs.pose, dtype=np.float64)
        if self.local is None:
            self._init_maps(pose)
        lid = self.ctx.lidar
        sx, sy, sth = sensor_pose(pose, lid.offset_x, lid.offset_y)
        wa = sth + np.asarray(obs.angles, dtype=np.float64)
        ranges = np.asarray(obs.ranges, dtype=np.float64)
        self.local.update_origin((pose[0], pose[1]))
        self.local.update_scan((sx, sy), ranges, wa, lid.range_min, lid.range_max)
        if self.cfg.footprint_clearing:
            self.wiped_cells += self.local.clear_footprint(pose, self.corners)
        self.local.inflate_changed()
        t = float(obs.time)
        if t + 1e-9 >= self._next_global_t:
            self.global_.update_scan((sx, sy), ranges, wa, lid.range_min, lid.range_max)
            if self.cfg.footprint_clearing:
                self.global_.clear_footprint(pose, self.corners)
            self._next_global_t = t + 1.0 / self.cfg.global_update_rate

    def update(self, obs: Observation) -> None:
        """The maps and plan of a learned planner's sub-goal (DRL-VO-style), outside move_base's state
        machine: both maps at every call (footprint clearing as configured), navfn at ``planner_rate``
        and early when the plan crosses an inscribed or lethal local cell (at most every
        ``blocked_replan_period``)."""
        pose = np.asarray(obs.pose, dtype=np.float64)
        self._next_global_t = -math.inf  # the global map too, at every call
        self.update_maps(obs)
        t = float(obs.time)
        due = t >= self._next_plan_t
        # a blocked plan replans early, unless the last replan failed already (then only at planner_rate:
        # a failed search floods the whole map)
        if (not due and self.plan_ok and t - self._last_blocked_t >= self.cfg.blocked_replan_period):
            if self.plan_blocked(pose):
                self._last_blocked_t = t
                due = True
        if due:
            self.replan(pose)
            rate = self.cfg.planner_rate
            self._next_plan_t = t + (1.0 / rate if rate > 0 else math.inf)

    def replan(self, pose: np.ndarray) -> bool:
        """navfn on the (re-inflated) global map from ``pose`` to the goal; False, keeping the last plan,
        when it finds none (the controller keeps following its last plan, as in move_base)."""
        g = self.global_
        g.inflate_changed()
        si, sj = (int(v) for v in g.world_to_map(pose[0], pose[1]))
        key = (g.version, si, sj)
        if key == self._plan_key:  # the same costs and start cell: navfn would find the same cells
            path = None if self._plan_cells is None else self._plan_cells.copy()
            if path is not None:
                path[0] = pose[:2]
        else:
            path = None
            if self.cfg.plan_margin > 0:
                path = self.navfn.plan(g, pose[:2], self.goal, margin=self.cfg.plan_margin)
            if path is None:
                path = self.navfn.plan(g, pose[:2], self.goal)
            self._plan_key, self._plan_cells = key, path
        self.n_plans += 1
        if path is None:
            self.n_plan_failures += 1
            if self.plan is None:
                self.plan = densify(np.vstack([pose[:2], self.goal]), self.cfg.resolution)
                self.plan_ok = False
            return False
        self.plan = densify(path, self.cfg.resolution)  # consecutive points <= one cell apart
        self.plan_ok = True
        return True

    def local_plan(self, pose: np.ndarray, horizon: float | None = None) -> np.ndarray:
        """The plan as base_local_planner sees it: from the first point within 1 m of the robot
        (prunePlan), up to the first point beyond ``horizon`` (transformGlobalPlan)."""
        plan = self.plan
        horizon = self.cfg.plan_horizon if horizon is None else horizon
        d = np.hypot(plan[:, 0] - pose[0], plan[:, 1] - pose[1])
        near = np.nonzero(d < 1.0)[0]
        start = int(near[0]) if len(near) else int(np.argmin(d))
        far = np.nonzero(d[start:] > horizon)[0]
        stop = start + int(far[0]) if len(far) else len(plan)
        return plan[start:max(stop, start + 1)]

    def plan_blocked(self, pose: np.ndarray) -> bool:
        """Whether the plan within the local map crosses an inscribed or lethal local cell."""
        pts = self.local_plan(pose, horizon=self.cfg.local_size / 2)
        ix, iy = self.local.world_to_map(pts[:, 0], pts[:, 1])
        ok = self.local.in_map(ix, iy)
        if not np.any(ok):
            return False
        c = self.local.cost[ix[ok], iy[ok]]
        # the cells under the robot itself do not count (the robot may stand in an inscribed cell)
        far = np.hypot(pts[ok, 0] - pose[0], pts[ok, 1] - pose[1]) > self.inscribed_radius
        return bool(np.any((c >= INSCRIBED) & far))

