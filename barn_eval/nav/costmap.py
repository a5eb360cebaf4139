"""A scan-built costmap in the manner of ROS costmap_2d (obstacle layer + inflation layer).

The obstacle layer is built from LiDAR scans only (no prior map): every valid
return (``range_min <= r < range_max``; misses are dropped, as laser_geometry
does) first clears the cells along its ray by costmap_2d's Bresenham ray tracing (the ray's end
clipped to the map, at most ceil(raytrace_range / resolution) cells of the dominant axis scaled by the
ray's slope, the hit cell included), then every
return closer than ``obstacle_range`` marks its cell lethal. Clearing of the
whole scan happens before its marking, as in ``ObstacleLayer::updateBounds``.
Then footprint clearing (``clear_footprint``; ObstacleLayer's ``footprint_clearing_enabled``, true by
default) sets free every cell of the padded footprint at the robot's pose, permanently.
Unknown space is not tracked (``track_unknown_space: false``, the costmap_2d
default): a cell never seen is free.

The inflation layer gives each cell the costmap_2d cost of its distance ``d``
(metres between cell centres) to the nearest lethal cell::

    254                                  d == 0            (LETHAL)
    253                                  d <= inscribed    (INSCRIBED)
    int(252 * exp(-scaling (d - inscribed)))   d <= inflation radius
    0                                    beyond

A :class:`Costmap` is either a fixed window (the global map) or a rolling
window that follows the robot (the local map); when the window moves, cells
that enter it start free, as in costmap_2d's ``updateOrigin``. Grids are indexed
``[ix, iy]`` with ``ix`` along world x; the window origin is always a whole
multiple of the resolution, so the local and global maps share cell edges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from barn_eval.nav.raytrace import _scan_update

FREE = 0
INSCRIBED = 253
LETHAL = 254
NO_INFORMATION = 255


@dataclass(frozen=True)
class CostmapParams:
    resolution: float = 0.05  # m per cell
    obstacle_range: float = 2.5  # m, returns closer than this mark their cell lethal
    raytrace_range: float = 3.0  # m, rays clear free space up to this far
    inflation_radius: float = 0.30  # m, cells farther than this from an obstacle cost 0
    cost_scaling: float = 10.0  # 1/m, exponential decay of the inflated cost
    inscribed_radius: float = 0.265  # m, of the (padded) footprint
    # False: costmap_2d's ray tracing (its Bresenham tie rule, the end clipped to the map, the length cap
    # scaled along the dominant axis); True: the textbook Bresenham to the return clipped at raytrace_range,
    # barn-eval's before issue 18 (DRL-VO-style's sub-goal planner keeps it: its weights were trained on it)
    legacy_raytrace: bool = False

    def __post_init__(self):
        for name in ("resolution", "obstacle_range", "raytrace_range", "cost_scaling"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"costmap {name} must be positive and finite, got {v!r}")
        for name in ("inflation_radius", "inscribed_radius"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"costmap {name} must be >= 0 and finite, got {v!r}")


def inflation_cost(d: float | np.ndarray, inscribed: float, scaling: float, radius: float) -> np.ndarray:
    """The costmap_2d cost at distance ``d`` (m) from the nearest lethal cell (the formula, vectorised)."""
    d = np.asarray(d, dtype=np.float64)
    decay = np.floor(252.0 * np.exp(-scaling * (d - inscribed)))
    out = np.where(d <= radius + 1e-9, decay, 0.0)
    out = np.where(d <= inscribed, INSCRIBED, out)
    out = np.where(d == 0, LETHAL, out)
    return out.astype(np.uint8)


def inflation_kernel(res: float, inscribed: float, scaling: float, radius: float) -> np.ndarray:
    """(2k+1, 2k+1) costs of the cells around one lethal cell, k = ceil(radius / res)."""
    k = int(math.ceil(radius / res - 1e-9))
    ii, jj = np.mgrid[-k : k + 1, -k : k + 1]
    return inflation_cost(np.hypot(ii, jj) * res, inscribed, scaling, radius)


@njit(cache=True)
def _inflate(obs, kernel, cost, x_lo, x_hi, y_lo, y_hi):
    """cost[x_lo:x_hi, y_lo:y_hi] = max over lethal cells of the kernel stamp (cells within kernel reach)."""
    nx, ny = obs.shape
    k = kernel.shape[0] // 2
    for i in range(x_lo, x_hi):
        for j in range(y_lo, y_hi):
            cost[i, j] = 0
    a0 = max(0, x_lo - k)
    a1 = min(nx, x_hi + k)
    b0 = max(0, y_lo - k)
    b1 = min(ny, y_hi + k)
    for i in range(a0, a1):
        for j in range(b0, b1):
            if obs[i, j] < 254:
                continue
            # an interior lethal cell (4 lethal neighbours) is never the nearest obstacle of a free cell
            if 0 < i < nx - 1 and 0 < j < ny - 1:
                if obs[i - 1, j] >= 254 and obs[i + 1, j] >= 254 and obs[i, j - 1] >= 254 and obs[i, j + 1] >= 254:
                    cost[i, j] = 254 if (x_lo <= i < x_hi and y_lo <= j < y_hi) else cost[i, j]
                    continue
            u0 = max(x_lo, i - k)
            u1 = min(x_hi, i + k + 1)
            v0 = max(y_lo, j - k)
            v1 = min(y_hi, j + k + 1)
            for u in range(u0, u1):
                ku = u - i + k
                for v in range(v0, v1):
                    c = kernel[ku, v - j + k]
                    if c > cost[u, v]:
                        cost[u, v] = c


@njit(cache=True)
def _shift(obs, di, dj, fill):
    """Move the window by (di, dj) cells: new[i, j] = old[i + di, j + dj], new cells = fill."""
    nx, ny = obs.shape
    out = np.full_like(obs, fill)
    for i in range(nx):
        si = i + di
        if si < 0 or si >= nx:
            continue
        for j in range(ny):
            sj = j + dj
            if 0 <= sj < ny:
                out[i, j] = obs[si, sj]
    return out


class Costmap:
    """A costmap_2d-style grid: obstacle layer from scans, inflation on demand.

    ``obs`` holds 0 (free / never seen) or 254 (lethal); ``cost`` the inflated
    costs after :meth:`inflate`. ``origin`` is the world position of the
    lower-left corner of cell (0, 0).
    """

    def __init__(self, size_x: float, size_y: float, center: tuple[float, float], params: CostmapParams,
                 rolling: bool = False):
        self.params = params
        res = params.resolution
        self.nx = int(round(size_x / res))
        self.ny = int(round(size_y / res))
        if self.nx < 1 or self.ny < 1:
            raise ValueError(f"costmap of {size_x} x {size_y} m has no cells at {res} m resolution")
        self.rolling = rolling
        self._ci = self._cj = 0  # integer cell index of the origin on the world grid of pitch res
        self._set_origin_cells(*self._corner_cells(center))
        self.obs = np.zeros((self.nx, self.ny), dtype=np.uint8)
        self.cost = np.zeros((self.nx, self.ny), dtype=np.uint8)
        self._mask = None  # scratch of clear_footprint
        self._dirty: list[list[int]] | None = None  # windows [x0, x1, y0, y1] of costs due at inflate_changed()
        self.version = 0  # counts the inflations: equal versions, equal costs
        self.kernel = inflation_kernel(res, params.inscribed_radius, params.cost_scaling, params.inflation_radius)

    # -- frames ---------------------------------------------------------------
    @property
    def resolution(self) -> float:
        return self.params.resolution

    @property
    def origin(self) -> tuple[float, float]:
        return self._ci * self.params.resolution, self._cj * self.params.resolution

    def _corner_cells(self, center):
        res = self.params.resolution
        return (int(math.floor(center[0] / res + 1e-9)) - self.nx // 2,
                int(math.floor(center[1] / res + 1e-9)) - self.ny // 2)

    def _set_origin_cells(self, ci, cj):
        self._ci, self._cj = int(ci), int(cj)

    def world_to_map(self, x, y):
        """Cell indices (ix, iy) of world points (no bounds check)."""
        res = self.params.resolution
        return (np.floor(np.asarray(x) / res).astype(np.int64) - self._ci,
                np.floor(np.asarray(y) / res).astype(np.int64) - self._cj)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """world_to_map of one point, in plain Python (the same cell)."""
        res = self.params.resolution
        return int(math.floor(x / res)) - self._ci, int(math.floor(y / res)) - self._cj

    def map_to_world(self, ix, iy):
        """World position of cell centres."""
        ox, oy = self.origin
        res = self.params.resolution
        return ox + (np.asarray(ix) + 0.5) * res, oy + (np.asarray(iy) + 0.5) * res

    def in_map(self, ix, iy):
        return (ix >= 0) & (iy >= 0) & (ix < self.nx) & (iy < self.ny)

    # -- updates --------------------------------------------------------------
    def update_origin(self, center: tuple[float, float]) -> None:
        """Rolling window: centre the window on ``center``; cells that enter it start free. The costs move
        with the cells; only those whose inflation reach changed are recomputed at the next
        :meth:`inflate_changed`: the cells that entered, and the ``k`` cells next to the edge the
        others left from (their reach lost those cells; a cell off the map and a free one inflate alike)."""
        ci, cj = self._corner_cells(center)
        di, dj = ci - self._ci, cj - self._cj
        if di == 0 and dj == 0:
            return
        self.obs = _shift(self.obs, di, dj, FREE)
        self.cost = _shift(self.cost, di, dj, FREE)
        self._set_origin_cells(ci, cj)
        if self._dirty:
            self._dirty = [[a - di, b - di, c - dj, d - dj] for a, b, c, d in self._dirty]
        k = self.kernel.shape[0] // 2
        nx, ny = self.nx, self.ny
        if abs(di) >= nx or abs(dj) >= ny:
            self._add_window(0, nx, 0, ny)
            return
        if di > 0:
            self._add_window(nx - di, nx, 0, ny)
            self._add_window(0, k, 0, ny)
        elif di < 0:
            self._add_window(0, -di, 0, ny)
            self._add_window(nx - k, nx, 0, ny)
        if dj > 0:
            self._add_window(0, nx, ny - dj, ny)
            self._add_window(0, nx, 0, k)
        elif dj < 0:
            self._add_window(0, nx, 0, -dj)
            self._add_window(0, nx, ny - k, ny)

    def update_scan(self, sensor_xy, ranges: np.ndarray, world_angles: np.ndarray,
                    range_min: float, range_max: float) -> None:
        """Clear along every valid return's ray (<= raytrace_range), then mark returns < obstacle_range."""
        p = self.params
        box = np.array([self.nx, -1, self.ny, -1], dtype=np.int64)
        _scan_update(self.obs, self._ci, self._cj, p.resolution, float(sensor_xy[0]), float(sensor_xy[1]),
                     np.ascontiguousarray(ranges, dtype=np.float64),
                     np.ascontiguousarray(world_angles, dtype=np.float64),
                     float(range_min), float(range_max), p.obstacle_range, p.raytrace_range, p.legacy_raytrace, box)
        if box[1] >= 0:  # the cells it changed (costmap_2d's updateBounds, exact)
            self._touch_cells(int(box[0]), int(box[1]) + 1, int(box[2]), int(box[3]) + 1)

    def _add_window(self, x0: int, x1: int, y0: int, y1: int) -> None:
        """Cells [x0, x1) x [y0, y1) whose costs the next inflate_changed recomputes."""
        if self._dirty is None:
            self._dirty = []
        self._dirty.append([x0, x1, y0, y1])

    def _touch_cells(self, i0: int, i1: int, j0: int, j1: int) -> None:
        """Obstacle cells [i0, i1) x [j0, j1) changed: every cost within the inflation reach is due."""
        k = self.kernel.shape[0] // 2
        self._add_window(i0 - k, i1 + k, j0 - k, j1 + k)

    def inflate_changed(self) -> np.ndarray:
        """Recompute ``cost`` where it may have changed since the last inflation (the windows of changed
        obstacle cells grown by the inflation reach, and the cells a rolling shift brought in or cut
        off): the same costs as :meth:`inflate` of the whole map, since a cell's cost depends only on
        the lethal cells within that reach (tested)."""
        if self._dirty:
            for x0, x1, y0, y1 in self._dirty:
                x0, y0 = max(0, x0), max(0, y0)
                x1, y1 = min(self.nx, x1), min(self.ny, y1)
                if x0 < x1 and y0 < y1:
                    _inflate(self.obs, self.kernel, self.cost, x0, x1, y0, y1)
            self.version += 1
        self._dirty = None
        return self.cost

    def clear_footprint(self, pose, corners: np.ndarray) -> int:
        """ObstacleLayer's footprint clearing (footprint_clearing_enabled, true by default): the cells of
        the polygon ``corners`` (robot frame; the padded footprint) at ``pose`` become free in the
        obstacle layer, as convexFillCells rasterises it; nothing when a corner is off the map.
        Returns how many obstacle cells it wiped."""
        from barn_eval.nav.footprint import clear_polygon

        if self._mask is None:
            self._mask = np.zeros((self.nx, self.ny), dtype=np.uint8)
        ox, oy = self.origin
        box = np.zeros(4, dtype=np.int64)
        wiped = int(clear_polygon(self.obs, self._mask, ox, oy, self.params.resolution,
                                  np.ascontiguousarray(corners, dtype=np.float64), float(pose[0]), float(pose[1]),
                                  float(pose[2]), box))
        if wiped:  # obstacle cells hold FREE or LETHAL only: nothing else changed
            i0, i1, j0, j1 = (int(v) for v in box)  # inclusive bounds of every wiped cell
            self._touch_cells(i0, i1 + 1, j0, j1 + 1)
        return wiped

    def inflate(self, window: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """Recompute ``cost`` (all cells, or cells [x0:x1, y0:y1] of ``window``) and return it."""
        x0, x1, y0, y1 = window if window is not None else (0, self.nx, 0, self.ny)
        if window is None:
            self._dirty = None
        x0, y0 = max(0, x0), max(0, y0)
        x1, y1 = min(self.nx, x1), min(self.ny, y1)
        _inflate(self.obs, self.kernel, self.cost, x0, x1, y0, y1)
        self.version += 1
        return self.cost

    def reset(self) -> None:
        """Costmap2DROS::resetLayers: every cell of every layer back to free (the next update re-marks)."""
        self.obs.fill(FREE)
        self.cost.fill(FREE)
        self._dirty = None
        self.version += 1

    def cost_at(self, x: float, y: float) -> int:
        """Inflated cost of the cell holding world point (x, y); NO_INFORMATION off the map."""
        i, j = self.world_to_map(x, y)
        if not (0 <= i < self.nx and 0 <= j < self.ny):
            return NO_INFORMATION
        return int(self.cost[i, j])


def sensor_pose(pose: np.ndarray, offset_x: float, offset_y: float) -> tuple[float, float, float]:
    """World (x, y, yaw) of a sensor mounted at (offset_x, offset_y) in the robot frame."""
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = math.cos(th), math.sin(th)
    return x + c * offset_x - s * offset_y, y + s * offset_x + c * offset_y, th
