"""Tiny hand-made worlds with known outcomes (fixtures for tests and smoke runs).

All use the BARN start pose and goal from protocol (start (-2.25, 3) facing +y,
goal 10 m ahead), so any planner can be pointed at them unchanged.
"""

from __future__ import annotations

import numpy as np

from barn_eval import protocol as P
from barn_eval.worlds.world import World

_SX, _SY = P.START_POSE[0], P.START_POSE[1]
_GX, _GY = P.GOAL_XY
WALL = 0.1  # m, wall thickness


def _wall(x0, y0, x1, y1, thickness=WALL):
    """A box from (x0, y0) to (x1, y1) (its centre line), ``thickness`` wide."""
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    ln = float(np.hypot(x1 - x0, y1 - y0))
    return (cx, cy, ln + thickness, thickness, float(np.arctan2(y1 - y0, x1 - x0)))


def corridor_world(half_width: float = 1.0) -> World:
    """An empty straight corridor from behind the start to beyond the goal (box walls)."""
    x0, x1 = _SX - half_width, _SX + half_width
    y0, y1 = _SY - 1.0, _GY + 2.0
    boxes = [_wall(x0, y0, x0, y1), _wall(x1, y0, x1, y1)]
    return World(name="test/corridor", cylinders=np.zeros((0, 3)), boxes=boxes)


def wall_world(distance: float = 3.0) -> World:
    """The corridor with a wall across it ``distance`` m ahead of the start (plus a cylinder row)."""
    x0, x1 = _SX - 1.0, _SX + 1.0
    y0, y1 = _SY - 1.0, _GY + 2.0
    yw = _SY + distance
    boxes = [_wall(x0, y0, x0, y1), _wall(x1, y0, x1, y1), _wall(x0, yw, x1, yw)]
    return World(name="test/wall_ahead", cylinders=np.zeros((0, 3)), boxes=boxes)


def sealed_world(half_size: float = 0.8) -> World:
    """The start enclosed on all four sides by a small square of walls: the goal is unreachable."""
    a, b = _SX - half_size, _SX + half_size
    c, d = _SY - half_size, _SY + half_size
    boxes = [_wall(a, c, b, c), _wall(a, d, b, d), _wall(a, c, a, d), _wall(b, c, b, d)]
    return World(name="test/sealed", cylinders=np.zeros((0, 3)), boxes=boxes)


def cylinder_field(n: int = 120, seed: int = 0) -> World:
    """Random BARN-radius cylinders in the BARN field area, kept clear of the start."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    pts = []
    while len(pts) < n:
        x, y = rng.uniform(-4.5, 0.0), rng.uniform(4.0, 9.5)
        if np.hypot(x - _SX, y - _SY) > 0.8:
            pts.append((x, y, P.CYLINDER_RADIUS))
    return World(name=f"test/cylinders_{seed}", cylinders=np.array(pts))
