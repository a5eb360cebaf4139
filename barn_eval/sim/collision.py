"""Contact of the robot box with the world: python-fcl, checked every physics step.

Static obstacles (cylinders and oriented boxes) go into one fcl broad-phase
manager (a dynamic AABB tree) built once per World and shared by every
simulator of that world in the process; moving obstacles are separate fcl
objects tested pairwise after a bounding-circle prefilter. Everything is
extruded to the same height at z = 0, so a 3D fcl contact is the planar contact.

``clearance`` (the smallest footprint-to-obstacle distance) is exact planar
geometry in numba: rectangle vs circle and rectangle vs rectangle distances.
"""

from __future__ import annotations

import math
import weakref

import fcl
import numpy as np
from numba import njit

from barn_eval.sim.specs import Footprint
from barn_eval.worlds.world import World

HEIGHT = 1.0  # m, extrusion height of every shape (any positive value gives the same planar contact)


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _tf(x: float, y: float, yaw: float) -> fcl.Transform:
    return fcl.Transform(_rot(yaw), np.array([x, y, 0.0]))


class StaticScene:
    """fcl objects and broad-phase manager of a world's static obstacles."""

    def __init__(self, world: World):
        self.objects = []
        for x, y, r in world.cylinders:
            self.objects.append(fcl.CollisionObject(fcl.Cylinder(float(r), HEIGHT), _tf(x, y, 0.0)))
        for cx, cy, ln, wd, yaw in world.boxes:
            self.objects.append(
                fcl.CollisionObject(fcl.Box(float(ln), float(wd), HEIGHT), _tf(cx, cy, yaw))
            )
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        if self.objects:
            self.manager.registerObjects(self.objects)
        self.manager.setup()


_SCENES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def static_scene(world: World) -> StaticScene:
    """The (cached) static scene of ``world``: built once per World value."""
    scene = _SCENES.get(world)
    if scene is None:
        scene = StaticScene(world)
        _SCENES[world] = scene
    return scene


class RobotCollider:
    """The robot's fcl shape against a static scene and moving obstacles.

    The shape is the footprint box, or (``body``) a union of rectangles (cx, cy, length, width) in
    the robot frame: then one fcl box bounding them all is tested first, and the parts only when
    that bound is in contact (most steps touch nothing, so a step costs one broad-phase query).
    """

    def __init__(self, world: World, footprint: Footprint, body=None):
        self.scene = static_scene(world)
        self.has_static = bool(self.scene.objects)
        self._req = fcl.CollisionRequest()
        if body is None:
            self.box = fcl.CollisionObject(fcl.Box(footprint.length, footprint.width, HEIGHT), fcl.Transform())
            self.bound = footprint.half_diagonal
            self._parts = ()
            self._off = (0.0, 0.0)
            return
        b = np.asarray(body, dtype=np.float64)
        x0, x1 = float(np.min(b[:, 0] - b[:, 2] / 2)), float(np.max(b[:, 0] + b[:, 2] / 2))
        y0, y1 = float(np.min(b[:, 1] - b[:, 3] / 2)), float(np.max(b[:, 1] + b[:, 3] / 2))
        self._off = (0.5 * (x0 + x1), 0.5 * (y0 + y1))
        self.box = fcl.CollisionObject(fcl.Box(x1 - x0, y1 - y0, HEIGHT), fcl.Transform())
        self.bound = float(np.max(np.hypot(np.abs(b[:, 0]) + b[:, 2] / 2, np.abs(b[:, 1]) + b[:, 3] / 2)))
        self._parts = tuple((fcl.CollisionObject(fcl.Box(float(r[2]), float(r[3]), HEIGHT), fcl.Transform()),
                             float(r[0]), float(r[1])) for r in b)
        self._pose = (0.0, 0.0, 0.0)

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        if not self._parts:
            _set_pose(self.box, x, y, yaw)
            return
        self._pose = (x, y, yaw)
        c, s = math.cos(yaw), math.sin(yaw)
        ox, oy = self._off
        _set_pose(self.box, x + c * ox - s * oy, y + s * ox + c * oy, yaw)

    def _place_parts(self) -> None:
        x, y, yaw = self._pose
        c, s = math.cos(yaw), math.sin(yaw)
        for obj, px, py in self._parts:
            _set_pose(obj, x + c * px - s * py, y + s * px + c * py, yaw)

    def _static_hit(self, obj) -> bool:
        cd = fcl.CollisionData(request=self._req)
        self.scene.manager.collide(obj, cd, fcl.defaultCollisionCallback)
        return bool(cd.result.is_collision)

    def hits_static(self) -> bool:
        if not self.has_static:
            return False
        if not self._static_hit(self.box):
            return False
        if not self._parts:
            return True
        self._place_parts()
        return any(self._static_hit(obj) for obj, _, _ in self._parts)

    def hits_object(self, obj: fcl.CollisionObject) -> bool:
        if fcl.collide(self.box, obj, self._req, fcl.CollisionResult()) <= 0:
            return False
        if not self._parts:
            return True
        self._place_parts()
        return any(fcl.collide(p, obj, self._req, fcl.CollisionResult()) > 0 for p, _, _ in self._parts)


def moving_object(shape: str, size: tuple[float, float]) -> fcl.CollisionObject:
    """An fcl object for a moving obstacle: 'circle' (radius, _) or 'rectangle' (length, width)."""
    geom = fcl.Cylinder(size[0], HEIGHT) if shape == "circle" else fcl.Box(size[0], size[1], HEIGHT)
    return fcl.CollisionObject(geom, fcl.Transform())


def _set_pose(obj: fcl.CollisionObject, x: float, y: float, yaw: float) -> None:
    # translation + quaternion (w, x, y, z) about z: much cheaper than building an fcl.Transform
    obj.setTranslation(np.array([x, y, 0.0]))
    obj.setQuatRotation(np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)]))


def set_object_pose(obj: fcl.CollisionObject, x: float, y: float, yaw: float) -> None:
    _set_pose(obj, x, y, yaw)


# ---------------------------------------------------------------------------
# Exact planar clearance
# ---------------------------------------------------------------------------
@njit(cache=True)
def _seg_point_dist(ax, ay, bx, by, px, py):
    ex, ey = bx - ax, by - ay
    l2 = ex * ex + ey * ey
    t = 0.0
    if l2 > 0.0:
        t = ((px - ax) * ex + (py - ay) * ey) / l2
        t = min(1.0, max(0.0, t))
    qx, qy = ax + t * ex - px, ay + t * ey - py
    return math.sqrt(qx * qx + qy * qy)


@njit(cache=True)
def _corners(cx, cy, hl, hw, yaw, out):
    c, s = math.cos(yaw), math.sin(yaw)
    sx = (1.0, -1.0, -1.0, 1.0)
    sy = (1.0, 1.0, -1.0, -1.0)
    for k in range(4):
        px, py = sx[k] * hl, sy[k] * hw
        out[k, 0] = cx + c * px - s * py
        out[k, 1] = cy + s * px + c * py


@njit(cache=True)
def _rect_rect_dist(a, b, ca_, cb_):
    """Distance between two rectangles (cx, cy, hl, hw, yaw); 0 if they overlap."""
    _corners(a[0], a[1], a[2], a[3], a[4], ca_)
    _corners(b[0], b[1], b[2], b[3], b[4], cb_)
    # overlap: separating axis test over the 4 edge normals
    sep = False
    for r in range(2):
        yaw = a[4] if r == 0 else b[4]
        for ax_ in range(2):
            ang = yaw + ax_ * 0.5 * math.pi
            nx, ny = math.cos(ang), math.sin(ang)
            amin, amax, bmin, bmax = 1e300, -1e300, 1e300, -1e300
            for k in range(4):
                pa = ca_[k, 0] * nx + ca_[k, 1] * ny
                pb = cb_[k, 0] * nx + cb_[k, 1] * ny
                amin, amax = min(amin, pa), max(amax, pa)
                bmin, bmax = min(bmin, pb), max(bmax, pb)
            if amax < bmin or bmax < amin:
                sep = True
    if not sep:
        return 0.0
    d = 1e300
    for k in range(4):
        k2 = (k + 1) % 4
        for q in range(4):
            d = min(d, _seg_point_dist(ca_[k, 0], ca_[k, 1], ca_[k2, 0], ca_[k2, 1], cb_[q, 0], cb_[q, 1]))
            d = min(d, _seg_point_dist(cb_[k, 0], cb_[k, 1], cb_[k2, 0], cb_[k2, 1], ca_[q, 0], ca_[q, 1]))
    return d


@njit(cache=True)
def clearance_kernel(x, y, yaw, hl, hw, cyl, boxes):
    """Min distance from the robot rectangle to circles (k, 3) and rectangles (m, 5); 0 on contact."""
    c, s = math.cos(yaw), math.sin(yaw)
    best = 1e300
    for j in range(cyl.shape[0]):
        dx, dy = cyl[j, 0] - x, cyl[j, 1] - y
        lx = abs(c * dx + s * dy) - hl
        ly = abs(-s * dx + c * dy) - hw
        lx = max(lx, 0.0)
        ly = max(ly, 0.0)
        d = math.sqrt(lx * lx + ly * ly) - cyl[j, 2]
        if d < best:
            best = d
    if boxes.shape[0]:
        a = np.array([x, y, hl, hw, yaw])
        b = np.empty(5)
        ca_ = np.empty((4, 2))
        cb_ = np.empty((4, 2))
        for j in range(boxes.shape[0]):
            b[0], b[1] = boxes[j, 0], boxes[j, 1]
            b[2], b[3], b[4] = 0.5 * boxes[j, 2], 0.5 * boxes[j, 3], boxes[j, 4]
            # a cheap lower bound first
            lb = math.hypot(b[0] - x, b[1] - y) - math.hypot(hl, hw) - math.hypot(b[2], b[3])
            if lb >= best:
                continue
            d = _rect_rect_dist(a, b, ca_, cb_)
            if d < best:
                best = d
    return max(best, 0.0)


@njit(cache=True)
def _rect_circle(px, py, c, s, hl, hw, cx, cy, r):
    dx, dy = cx - px, cy - py
    lx = max(abs(c * dx + s * dy) - hl, 0.0)
    ly = max(abs(-s * dx + c * dy) - hw, 0.0)
    return math.sqrt(lx * lx + ly * ly) - r


@njit(cache=True)
def body_clearance_kernel(x, y, yaw, parts, bound, cyl, boxes):
    """Min distance from a union of rectangles to the obstacles; 0 on contact. parts (n, 4): centre
    x, y and half length, half width in the robot frame (all parts share the robot's yaw); bound (4,):
    the rectangle bounding them all, same layout. An obstacle is measured against the parts only when
    its distance to the bound (a lower bound of the true one) could beat the best so far."""
    c, s = math.cos(yaw), math.sin(yaw)
    bx = x + c * bound[0] - s * bound[1]
    by = y + s * bound[0] + c * bound[1]
    best = 1e300
    for j in range(cyl.shape[0]):
        if _rect_circle(bx, by, c, s, bound[2], bound[3], cyl[j, 0], cyl[j, 1], cyl[j, 2]) >= best:
            continue
        for k in range(parts.shape[0]):
            px = x + c * parts[k, 0] - s * parts[k, 1]
            py = y + s * parts[k, 0] + c * parts[k, 1]
            d = _rect_circle(px, py, c, s, parts[k, 2], parts[k, 3], cyl[j, 0], cyl[j, 1], cyl[j, 2])
            if d < best:
                best = d
    if boxes.shape[0]:
        for k in range(parts.shape[0]):
            px = x + c * parts[k, 0] - s * parts[k, 1]
            py = y + s * parts[k, 0] + c * parts[k, 1]
            d = clearance_kernel(px, py, yaw, parts[k, 2], parts[k, 3], cyl[:0], boxes)
            if d < best:
                best = d
    return max(best, 0.0)
