"""Scenario protocols: static worlds with scripted moving obstacles, runnable by every planner.

Three families (one module each), all of the simulator layer, none inside a planner:

- ``corner`` (:mod:`barn_eval.scenarios.corner`): the seed paper's closed corner (Env2) with SRob1
  over a fixed sweep of arrival times and lanes, and the REnv1/REnv2/REnv3-like variants;
- ``crowd`` (:mod:`barn_eval.scenarios.crowd`): REnv4/REnv5-like open rooms with pedestrians on
  seeded smooth paths crossing the robot's line, and a sequential-goal chain scored leg by leg;
- ``dynamic`` (:mod:`barn_eval.scenarios.dynamic`): any BARN world set (generated or imported)
  with moving cylinders on seeded trajectories across the reference path (DynaBARN-like);
- ``dynabarn`` (:mod:`barn_eval.scenarios.dynabarn`): the challenge's 60 DynaBARN worlds (the imported
  set ``dynabarn``), their keyframed movers at a phase drawn from the episode seed (or fixed).

A scenario *set* is what ``--worlds`` names: the built-in ``corner`` and ``crowd`` sets (their
instances are made in code: :class:`ScenarioSet`), a BARN world set (for ``dynamic``), or a
scenario file (``FILE.toml``, :mod:`barn_eval.scenarios.file`). An instance is a pure function of
(set, instance id, max speed, episode seed): the static world with its reference path (whose
length gives OT, exactly that of the static world), the moving obstacles, and the marked region
over which the environment change rate is averaged. Nothing in it depends on the planner under
test: timings come from the robot's *nominal* travel, the reference path driven at the run's
maximal speed (``nominal_time``). Which protocol builds which instance is the protocol registry's
(:mod:`barn_eval.bench.protocols`: ``scenario_instance``).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np

from barn_eval.sim.moving import MovingObstacle
from barn_eval.worlds.world import World

BUILTIN_SETS = ("corner", "crowd")  # scenario sets made in code; `dynamic` runs on BARN world sets


class ScenarioError(ValueError):
    """A scenario that cannot run as defined; the message names the scenario and the obstacle."""


@dataclass(frozen=True)
class ScenarioInstance:
    """One scenario episode's setting (everything but planner, speed and seed of the episode)."""

    name: str  # e.g. "corner/env2/lane7.0/t+0.15"
    variant: str  # e.g. "env2", "renv3", "renv4", "seq", "barn"
    world: World  # the static world, with start, goal and reference path
    moving: tuple[MovingObstacle, ...] = ()
    region: tuple[float, float, float] | None = None  # (x, y, radius) m: the marked region (change rate)
    notes: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------
# Checks
# ----------------------------------------------------------------------------
def check_obstacle(scenario: str, ob: MovingObstacle, index: int) -> None:
    """A moving obstacle a scenario may use: a path of at least two points and a positive finite
    speed (per segment). MovingObstacle itself accepts a parked obstacle (one point)."""
    label = f"scenario {scenario!r}: moving obstacle {ob.name or index!r}"
    if len(ob.waypoints) < 2:
        raise ScenarioError(f"{label}: its path has {len(ob.waypoints)} point(s); a moving obstacle needs at "
                            f"least two")
    speeds = ob.speed if isinstance(ob.speed, tuple) else (ob.speed,)
    for s in speeds:
        if not (isinstance(s, (int, float)) and math.isfinite(s) and s > 0):
            raise ScenarioError(f"{label}: speed must be a positive finite number of m/s, got {s!r}")


def make_obstacle(scenario: str, index: int, **kw) -> MovingObstacle:
    """MovingObstacle(**kw), its errors (bad speed, path, shape) as ScenarioError naming the obstacle."""
    label = f"scenario {scenario!r}: moving obstacle {kw.get('name') or index!r}"
    wp = kw.get("waypoints", ())
    try:
        n = len(wp)
    except TypeError:
        n = -1
    if n < 2:
        raise ScenarioError(f"{label}: its path has {max(n, 0)} point(s); a moving obstacle needs at least two")
    sp = kw.get("speed", 1.0)
    for s in (sp if isinstance(sp, (list, tuple)) else (sp,)):
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s <= 0:
            raise ScenarioError(f"{label}: speed must be a positive finite number of m/s, got {s!r}")
    try:
        ob = MovingObstacle(**kw)
    except (TypeError, ValueError) as e:
        raise ScenarioError(f"{label}: {e}") from None
    check_obstacle(scenario, ob, index)
    return ob


def validate(inst: ScenarioInstance, robot=None) -> ScenarioInstance:
    """Refuse an instance whose moving obstacle starts inside a static obstacle or inside the robot
    (at its start pose), or has a path of fewer than two points or a bad speed."""
    from barn_eval.sim.collision import clearance_kernel
    from barn_eval.sim.moving import MovingPath
    from barn_eval.sim.specs import RobotSpec

    robot = RobotSpec() if robot is None else robot
    fp = robot.footprint
    w = inst.world
    cyl = np.ascontiguousarray(w.cylinders, dtype=np.float64)
    box = np.ascontiguousarray(w.boxes, dtype=np.float64)
    sx, sy, syaw = (float(v) for v in w.start)
    for i, ob in enumerate(inst.moving):
        if not isinstance(ob, MovingObstacle):  # keyframed: checked when made; passes through walls, and
            continue  # overlapping the robot at the start is a collision (as in Gazebo), not a bad instance
        check_obstacle(inst.name, ob, i)
        x, y, yaw, _, _ = MovingPath(ob).state(0.0)
        hl, hw = (ob.radius, ob.radius) if ob.shape == "circle" else (0.5 * ob.length, 0.5 * ob.width)
        label = f"scenario {inst.name!r}: moving obstacle {ob.name or i!r} starts at ({x:.2f}, {y:.2f})"
        if ob.shape == "circle":
            hit_static = clearance_kernel(x, y, 0.0, 0.0, 0.0, cyl, box) < ob.radius
        else:
            hit_static = clearance_kernel(x, y, yaw, hl, hw, cyl, box) <= 0.0
        if hit_static:
            raise ScenarioError(f"{label} inside a static obstacle; move its first waypoint")
        # against the robot's footprint at the start pose
        if ob.shape == "circle":
            d = clearance_kernel(sx, sy, syaw, 0.5 * fp.length, 0.5 * fp.width,
                                 np.array([[x, y, ob.radius]]), np.zeros((0, 5)))
        else:
            d = clearance_kernel(sx, sy, syaw, 0.5 * fp.length, 0.5 * fp.width, np.zeros((0, 3)),
                                 np.array([[x, y, ob.length, ob.width, yaw]]))
        if d <= 0.0:
            raise ScenarioError(f"{label} inside the robot (start pose ({sx:.2f}, {sy:.2f})); move its "
                                f"first waypoint or its start time")
    return inst


# ----------------------------------------------------------------------------
# Shared geometry helpers
# ----------------------------------------------------------------------------
def wall(x0, y0, x1, y1, t: float = 0.1) -> tuple:
    """A wall box (cx, cy, length, width, yaw) of thickness ``t`` centred on the segment."""
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    ln = math.hypot(x1 - x0, y1 - y0)
    return (cx, cy, ln + t, t, math.atan2(y1 - y0, x1 - x0))


def arc_lengths(path: np.ndarray) -> np.ndarray:
    path = np.asarray(path, dtype=float)
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])


def point_at(path: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit tangent) at arc length ``s`` along a polyline (clamped to its ends)."""
    path = np.asarray(path, dtype=float)
    cum = arc_lengths(path)
    s = min(max(float(s), 0.0), float(cum[-1]))
    k = int(min(max(np.searchsorted(cum, s, side="right") - 1, 0), len(path) - 2))
    seg = path[k + 1] - path[k]
    ln = float(np.hypot(*seg)) or 1.0
    u = seg / ln
    return path[k] + u * (s - cum[k]), u


def nominal_time(path: np.ndarray, s: float, max_speed: float) -> float:
    """When a robot driving the reference path at ``max_speed`` reaches arc length ``s`` (s)."""
    return float(s) / float(max_speed)


def cut_polyline(pts: np.ndarray, s0: float) -> np.ndarray:
    """The polyline from arc length ``s0`` on."""
    pts = np.asarray(pts, dtype=float)
    cum = arc_lengths(pts)
    if s0 <= 0:
        return pts
    p, _ = point_at(pts, s0)
    rest = pts[cum > s0 + 1e-9]
    return np.vstack([p[None, :], rest]) if len(rest) else np.vstack([p[None, :], pts[-1:]])


def timed_obstacle(scenario: str, index: int, pts: np.ndarray, s_meet: float, t_meet: float, speed: float,
                   **kw) -> MovingObstacle:
    """An obstacle following polyline ``pts`` at ``speed`` that is at arc length ``s_meet`` of it at
    sim time ``t_meet``: it waits at its first point until it starts, or, when it would have to
    start before t = 0, starts at t = 0 from further along its path."""
    start = t_meet - s_meet / speed
    if start < 0:
        pts = cut_polyline(pts, -start * speed)
        start = 0.0
    return make_obstacle(scenario, index, waypoints=tuple(map(tuple, np.asarray(pts, float).tolist())),
                         speed=float(speed), start_time=float(start), **kw)


def region_change_rate(result, region) -> float:
    """Mean environment change rate v_c of the control steps taken with the robot's centre inside
    the marked region (x, y, radius); nan when it never entered or there is no region.

    ``change_rate[i]`` lies between the scans of control steps i and i + 1, i.e. poses i and i + 1 of
    the trajectory; a step counts when pose i + 1 is inside."""
    if region is None:
        return float("nan")
    rates = np.asarray(result.change_rate, dtype=float)
    pose = np.asarray(result.trajectory.pose, dtype=float)
    n = min(len(rates), max(len(pose) - 1, 0))
    if n == 0:
        return float("nan")
    cx, cy, r = region
    near = np.hypot(pose[1 : n + 1, 0] - cx, pose[1 : n + 1, 1] - cy) <= r
    sel = rates[:n][near]
    sel = sel[np.isfinite(sel)]
    return float(np.mean(sel)) if len(sel) else float("nan")


# ----------------------------------------------------------------------------
# Scenario sets
# ----------------------------------------------------------------------------
class ScenarioSet:
    """A set of scenario instances that looks like a WorldSet to the benchmark (name, ids, set_hash,
    load) and makes each instance's moving obstacles for a speed and seed (``instance``)."""

    protocols: tuple[str, ...] = ()
    root = None  # no folder: the instances are made in code (or read from a scenario file)

    def __init__(self, name: str, protocol: str, n: int, ref: str | None = None):
        self._name = name
        self.protocol = protocol
        self.protocols = (protocol,)
        self._ids = list(range(n))
        self.ref = ref or name  # what a worker passes to open_set to get this set back

    @property
    def name(self) -> str:
        return self._name

    @property
    def ids(self) -> list[int]:
        return list(self._ids)

    def __len__(self) -> int:
        return len(self._ids)

    def __iter__(self):
        for i in self._ids:
            yield self.load(i)

    def _check_id(self, i: int) -> int:
        if int(i) not in self._ids:
            raise ScenarioError(f"scenario set {self.name!r}: unknown instance id {i}; ids 0..{len(self) - 1}")
        return int(i)

    def load(self, i: int) -> World:
        """The static world of instance ``i``."""
        return self.instance(i, 1.0, 0).world

    def instance(self, i: int, max_speed: float, seed: int) -> ScenarioInstance:  # pragma: no cover
        raise NotImplementedError

    @property
    def trace_ids(self) -> tuple[int, ...]:
        """Instances whose trajectories the benchmark stores by default (for the plots)."""
        return (0,)

    @property
    def set_hash(self) -> str:
        """sha256 over every instance's static world and its moving obstacles at 1 m/s, seed 0."""
        h = hashlib.sha256(self.name.encode())
        for i in self._ids:
            inst = self.instance(i, 1.0, 0)
            h.update(inst.name.encode())
            h.update(inst.world.content_hash.encode())
            h.update(repr(inst.moving).encode())
        return h.hexdigest()


def builtin_set(name: str) -> ScenarioSet:
    if name == "corner":
        from barn_eval.scenarios.corner import CornerSet

        return CornerSet()
    if name == "crowd":
        from barn_eval.scenarios.crowd import CrowdSet

        return CrowdSet()
    raise KeyError(name)


def open_set(ref: str):
    """The set ``--worlds`` names: a built-in scenario set (corner, crowd), a scenario file
    (``*.toml``), or a BARN world set (name under worlds/ or folder)."""
    from pathlib import Path

    if ref in BUILTIN_SETS:
        return builtin_set(ref)
    if ref.endswith(".toml"):
        from barn_eval.scenarios.file import load_scenario_file

        return load_scenario_file(Path(ref))
    from barn_eval.worlds.world import resolve_world_set

    return resolve_world_set(ref)
