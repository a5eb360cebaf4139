"""The five BARN difficulty metrics, computed on the C-space along the reference path.

Definitions follow the BARN dataset (Perille et al., SSRR 2020, and the
metric code of its generator), all in grid cells on the robot's C-space
(``True`` = the robot centre cannot be there), averaged over the cells of the
path (every listed cell counts, so a repeated cell counts twice, as in BARN):

1. ``distance_to_closest_obstacle``: Euclidean distance (cells) from the cell
   centre to the nearest C-space obstacle cell.
2. ``average_visibility``: mean over the 8 directions (4 axes both ways) of
   the free run starting at the cell itself, up to an obstacle or the map edge,
   each step weighted by its length (1 or sqrt 2).
3. ``dispersion``: along 16 rays (the 8 compass directions and the 8 knight
   moves in between, in circular order) look up to ``radius`` = 3 cells (a
   knight step counts as 2); count how often "ray hits an obstacle" changes
   from one ray to the next around the circle.
4. ``characteristic_dimension``: for each of the 4 axes (horizontal, vertical,
   two diagonals) the free length through the cell (both ways, not counting
   the cell, steps weighted by length); the minimum over the axes.
5. ``tortuosity``: path arc length / chord length (first to last cell).

Normalised values are z-scores over a set: (x - mean) / std, population std
(as BARN's ``normalize_metrics``); a metric with zero spread normalises to 0.
"""

from __future__ import annotations

import math

import numpy as np

METRIC_NAMES = (
    "distance_to_closest_obstacle",
    "average_visibility",
    "dispersion",
    "characteristic_dimension",
    "tortuosity",
)
NORM_PREFIX = "norm_"  # normalised metric keys: "norm_" + name
DISPERSION_RADIUS = 3  # cells (BARN)

# The 8 directions for visibility (row step, col step).
_DIRS8 = tuple((dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0))
# The 16 dispersion rays in circular order, starting at +col.
_DIRS16 = (
    (0, 1), (1, 2), (1, 1), (2, 1), (1, 0), (2, -1), (1, -1), (1, -2),
    (0, -1), (-2, -1), (-1, -1), (-1, -2), (-1, 0), (-2, 1), (-1, 1), (-1, 2),
)  # fmt: skip
_AXES4 = ((0, 1), (1, 1), (1, 0), (1, -1))


def _check_grid(cspace) -> np.ndarray:
    g = np.asarray(cspace, dtype=bool)
    if g.ndim != 2:
        raise ValueError(f"C-space must be a 2-D grid, got shape {g.shape}")
    return g


def distance_map(cspace) -> np.ndarray:
    """(rows, cols) Euclidean distance in cells to the nearest obstacle cell (0 on obstacles).

    With no obstacle at all, every cell gets (rows - 1) / 2 (BARN's fallback).
    """
    g = _check_grid(cspace)
    rows, cols = g.shape
    obs = np.argwhere(g)
    if len(obs) == 0:
        return np.full(g.shape, (rows - 1) / 2.0)
    # exact squared distance: per column offset, the nearest obstacle row (two passes), then min over columns
    big = (rows + cols) ** 2
    inf_r = rows + cols
    # nearest obstacle row distance within each column: forward and backward scans
    near = np.full((rows, cols), inf_r, dtype=np.int64)
    last = np.full(cols, -inf_r, dtype=np.int64)
    for r in range(rows):
        last = np.where(g[r], r, last)
        near[r] = r - last
    last = np.full(cols, 2 * inf_r + rows, dtype=np.int64)
    for r in range(rows - 1, -1, -1):
        last = np.where(g[r], r, last)
        near[r] = np.minimum(near[r], last - r)
    near2 = np.minimum(near**2, big)
    cidx = np.arange(cols)
    d2 = np.min(near2[:, None, :] + (cidx[:, None] - cidx[None, :])[None, :, :] ** 2, axis=2)
    return np.sqrt(d2.astype(float))


def _free_run(g: np.ndarray, r: int, c: int, dr: int, dc: int, include_self: bool) -> int:
    """Number of free cells from (r, c) along (dr, dc) before an obstacle or the edge."""
    rows, cols = g.shape
    n = 0
    if include_self:
        if g[r, c]:
            return 0
        n = 1
    rr, cc = r + dr, c + dc
    while 0 <= rr < rows and 0 <= cc < cols and not g[rr, cc]:
        n += 1
        rr += dr
        cc += dc
    return n


def cell_visibility(cspace, r: int, c: int) -> float:
    """Average visibility of cell (r, c) (cells)."""
    g = _check_grid(cspace)
    total = 0.0
    for dr, dc in _DIRS8:
        total += _free_run(g, r, c, dr, dc, include_self=True) * math.hypot(dr, dc)
    return total / len(_DIRS8)


def cell_dispersion(cspace, r: int, c: int, radius: int = DISPERSION_RADIUS) -> int:
    """Dispersion of cell (r, c): changes of "ray blocked" around the 16 rays (-1 on an obstacle)."""
    g = _check_grid(cspace)
    rows, cols = g.shape
    if g[r, c]:
        return -1
    blocked = []
    for dr, dc in _DIRS16:
        step_cost = 2 if (abs(dr) == 2 or abs(dc) == 2) else 1
        count, hit, rr, cc = 0, False, r, c
        while count < radius and not hit:
            rr += dr
            cc += dc
            if not (0 <= rr < rows and 0 <= cc < cols):
                break
            hit = bool(g[rr, cc])
            count += step_cost
        blocked.append(hit)
    return sum(blocked[i] != blocked[i - 1] for i in range(len(blocked)))


def cell_characteristic_dimension(cspace, r: int, c: int) -> float:
    """Characteristic dimension of cell (r, c): min over 4 axes of the free length through it (-1 on an obstacle)."""
    g = _check_grid(cspace)
    if g[r, c]:
        return -1.0
    best = math.inf
    for dr, dc in _AXES4:
        n = _free_run(g, r, c, dr, dc, False) + _free_run(g, r, c, -dr, -dc, False)
        best = min(best, n * math.hypot(dr, dc))
    return float(best)


def tortuosity(path_cells) -> float:
    """Arc length / chord length of a cell path (1.0 for a straight one; nan if the chord is 0)."""
    p = np.asarray(path_cells, dtype=float)
    if len(p) < 2:
        return float("nan")
    arc = float(np.sum(np.hypot(*np.diff(p, axis=0).T)))
    chord = float(np.hypot(*(p[-1] - p[0])))
    return arc / chord if chord > 0 else float("nan")


def grid_fill(grid) -> float:
    """Share of filled cells of an occupancy grid (the whole 30 x 30 BARN grid, wall rows included)."""
    g = np.asarray(grid, dtype=bool)
    if g.size == 0:
        raise ValueError("empty grid")
    return float(g.mean())


def path_metrics(cspace, path_cells, dist: np.ndarray | None = None) -> dict[str, float]:
    """The five raw metrics of a path (averages over its cells), keyed by :data:`METRIC_NAMES`."""
    g = _check_grid(cspace)
    cells = np.asarray(path_cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) == 0:
        raise ValueError("path has no cells")
    rows, cols = g.shape
    if cells.min() < 0 or cells[:, 0].max() >= rows or cells[:, 1].max() >= cols:
        raise ValueError(f"path cells outside the {rows} x {cols} grid")
    dmap = distance_map(g) if dist is None else dist
    out = {
        "distance_to_closest_obstacle": float(np.mean([dmap[r, c] for r, c in cells])),
        "average_visibility": float(np.mean([cell_visibility(g, r, c) for r, c in cells])),
        "dispersion": float(np.mean([cell_dispersion(g, r, c) for r, c in cells])),
        "characteristic_dimension": float(
            np.mean([cell_characteristic_dimension(g, r, c) for r, c in cells])
        ),
        "tortuosity": tortuosity(cells),
    }
    return {k: round(v, 12) for k, v in out.items()}


def normalise(raw: list[dict[str, float]]) -> list[dict[str, float]]:
    """z-scores over a set: for each metric name, ``norm_<name>`` = (x - mean) / std (population)."""
    out = [dict() for _ in raw]
    for name in METRIC_NAMES:
        vals = np.array([m.get(name, np.nan) for m in raw], dtype=float)
        ok = np.isfinite(vals)
        mean = float(vals[ok].mean()) if ok.any() else 0.0
        std = float(vals[ok].std()) if ok.any() else 0.0
        for i, v in enumerate(vals):
            z = (
                (v - mean) / std
                if (std > 0 and np.isfinite(v))
                else (0.0 if np.isfinite(v) else np.nan)
            )
            out[i][NORM_PREFIX + name] = round(float(z), 12)
    return out


def with_normalised(raw: list[dict[str, float]]) -> list[dict[str, float]]:
    """Each raw dict merged with its normalised values (the form stored in World.metrics)."""
    return [{**r, **n} for r, n in zip(raw, normalise(raw))]
