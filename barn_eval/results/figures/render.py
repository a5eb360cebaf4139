"""Matplotlib drawing helpers for worlds and trajectories (the only place they draw).

Stable, simple API used by other modules' plots:

- ``draw_world(ax, world)``: obstacles (cylinders as circles, boxes as
  rectangles), the reference path, the start pose and the goal (with the
  success radius); sets an equal aspect and the world's bounds.
- ``draw_trajectory(ax, xy, label=None, **kw)``: a driven (n, 2) path.
- ``draw_footprint(ax, pose, footprint=None, **kw)``: the robot's rectangle at a pose (x, y, yaw).
- ``save_world_png(world, path)``: one world to a PNG.

matplotlib is imported inside the functions, with the Agg backend for files.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from barn_eval import protocol as P

OBSTACLE_COLOR = "#7a3b2e"
BOX_COLOR = "#2f5d9e"
PATH_COLOR = "#1f9e4a"
START_COLOR = "#1565c0"
GOAL_COLOR = "#d32f2f"


def draw_world(
    ax, world, *, path: bool = True, start: bool = True, goal: bool = True, title: str | None = None,
    obstacle_color: str = OBSTACLE_COLOR, box_color: str = BOX_COLOR, path_kw: dict | None = None,
):
    """Draw ``world`` on ``ax``; returns ``ax``. ``obstacle_color``, ``box_color`` (the containment box)
    and ``path_kw`` (keywords of the reference path's ``ax.plot``) restyle a figure."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle, Polygon

    cyl = world.cylinders
    if len(cyl):
        box = (
            cyl[:, 1] < P.FIELD_Y0 - P.CELL_SIZE / 2
        )  # containment box cylinders (behind the field)
        colors = np.where(box, box_color, obstacle_color)
        patches = [Circle((x, y), r) for x, y, r in cyl]
        ax.add_collection(PatchCollection(patches, facecolors=colors, edgecolors="none", zorder=2))
    if len(world.boxes):
        polys = []
        for cx, cy, length, width, yaw in world.boxes:
            c, s = math.cos(yaw), math.sin(yaw)
            corners = [
                (dx * length / 2, dy * width / 2) for dx, dy in ((1, 1), (-1, 1), (-1, -1), (1, -1))
            ]
            polys.append(Polygon([(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners]))
        ax.add_collection(
            PatchCollection(polys, facecolors=obstacle_color, edgecolors="none", zorder=2)
        )
    if path and len(world.path) >= 2:
        kw = {"color": PATH_COLOR, "lw": 1.5, "zorder": 3,
              "label": f"reference path ({world.path_length:.2f} m)", **(path_kw or {})}
        ax.plot(world.path[:, 0], world.path[:, 1], "-", **kw)
    if start:
        x, y, yaw = world.start
        ax.plot([x], [y], "o", color=START_COLOR, ms=6, zorder=4, label="start")
        ax.arrow(
            x, y, 0.4 * math.cos(yaw), 0.4 * math.sin(yaw), color=START_COLOR, width=0.03, zorder=4
        )
    if goal:
        gx, gy = world.goal
        ax.plot([gx], [gy], "*", color=GOAL_COLOR, ms=10, zorder=4, label="goal")
        ax.add_patch(
            Circle((gx, gy), P.SUCCESS_RADIUS, fill=False, ls="--", color=GOAL_COLOR, lw=0.8)
        )
    xmin, ymin, xmax, ymax = world.bounds(margin=0.5)
    gx, gy = world.goal
    ax.set_xlim(min(xmin, gx - P.SUCCESS_RADIUS), max(xmax, gx + P.SUCCESS_RADIUS))
    ax.set_ylim(min(ymin, gy - P.SUCCESS_RADIUS), max(ymax, gy + P.SUCCESS_RADIUS))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title if title is not None else world.name)
    return ax


def draw_trajectory(ax, xy, label: str | None = None, **kw):
    """Draw a driven path (n, 2) on ``ax``; extra keywords go to ``ax.plot``. Returns the line."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    kw.setdefault("lw", 1.2)
    kw.setdefault("zorder", 5)
    (line,) = ax.plot(xy[:, 0], xy[:, 1], label=label, **kw)
    return line


def footprint_corners(pose, footprint=None) -> np.ndarray:
    """(4, 2) corners of the robot's rectangle (``specs.Footprint``, default the Jackal's) at (x, y, yaw)."""
    from barn_eval.sim.specs import Footprint

    fp = footprint if footprint is not None else Footprint()
    x, y, yaw = (float(v) for v in np.asarray(pose, dtype=float)[:3])
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([(1, 1), (-1, 1), (-1, -1), (1, -1)], dtype=float) * (fp.length / 2, fp.width / 2)
    return np.column_stack([x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]])


def draw_footprint(ax, pose, footprint=None, **kw):
    """Draw the robot's footprint at ``pose`` (x, y, yaw) as a polygon; keywords go to ``Polygon``.
    Returns the patch."""
    from matplotlib.patches import Polygon

    kw.setdefault("zorder", 7)
    patch = Polygon(footprint_corners(pose, footprint), closed=True, **kw)
    ax.add_patch(patch)
    return patch


def save_world_png(world, path: str | os.PathLike, dpi: int = 120) -> Path:
    """Draw one world to a PNG file (written atomically); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from barn_eval.worlds.world import _atomic_write_bytes

    path = Path(path)
    fig, ax = plt.subplots(figsize=(4.2, 7.0))
    try:
        draw_world(ax, world)
        from barn_eval.worlds.metrics import METRIC_NAMES

        m = world.metrics
        if all(k in m for k in METRIC_NAMES):
            short = ("dist", "vis", "disp", "cdim", "tort")
            text = "  ".join(f"{s}={float(m[k]):.2f}" for s, k in zip(short, METRIC_NAMES))
            ax.text(0.02, 0.01, text, transform=ax.transAxes, fontsize=6, va="bottom")
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 0.03), fontsize=6)
        fig.tight_layout()
        import io

        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    _atomic_write_bytes(path, buf.getvalue())
    return path
