"""The BARN world generator: cellular automaton, C-space, connectivity, A* reference path.

Faithful to the BARN dataset (Perille et al., SSRR 2020; rules summarised in
the project's MISSION.md), in the real BARN world frame:

1. 30 x 30 grid; rows 0 and 29 filled (the field's side walls), every other
   cell filled with probability ``fill``.
2. ``smooth`` synchronous CA iterations on the 8-neighbourhood: a cell fills
   at >= 5 filled neighbours and empties at <= 1; off-map cells above and below
   (rows -1 and 30) count as filled, off-map columns as empty.
3. C-space: a cell is blocked if any filled cell lies within 2 cells
   (Chebyshev, i.e. the 5 x 5 window, clipped to the map).
4. Connectivity: the largest 4-connected free C-space region touching
   column 0 and the largest touching column 29 must be the same region;
   otherwise the draw is discarded and redrawn (from the same random stream).
5. Start and end rows: drawn uniformly from that region's open cells in
   column 0 and column 29.
6. A* from (start row, 0) to (end row, 29) on the C-space, 8-connected, with
   turns limited to 45 degrees per step (any first step), no squeezing
   diagonally between two blocked cells, and the near-obstacle penalty 5 / d
   for cells whose distance d to the nearest C-space obstacle is within 0.3 m
   (2 cells): :func:`barn_astar` reproduces BARN's own search step for step
   (it regenerates the six real sample paths cell for cell), quirks included.
   The path cells start with the start cell twice, as BARN's files do. A draw
   whose search fails is redrawn (BARN discarded those worlds too).
   :func:`astar` is a textbook, cost-optimal variant of the same rules.
7. Obstacles: the 96-cylinder containment box of the real worlds, then one
   cylinder per filled field cell, row by row, leaving out interior cells whose
   8 neighbours are all filled (as the real ``.world`` files do).

Every random draw comes from ``numpy.random.default_rng(SeedSequence([seed, index]))``.
The 300-world set is 12 parameter sets (fill 0.15..0.30 x smooth 2..4, fill
varying slowest, as BARN's ``generator.py``) x 25 worlds: world ``index``
uses set ``index // 25``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from barn_eval import protocol as P
from barn_eval.worlds import metrics as M
from barn_eval.worlds.astar import astar, barn_astar, near_obstacle_penalty  # noqa: F401 (G.astar, G.barn_astar)
from barn_eval.worlds.world import World, WorldError

GENERATOR_VERSION = "barn-ca-v2"  # bump when the output of generate_world changes
MAX_ATTEMPTS = 200_000  # draws per world before giving up (fill 0.30 needs ~2000 on average)
BATCH = 128  # candidate grids drawn per batch (part of the output definition: changing it changes worlds)
DEFAULT_COUNT = len(P.CA_FILL_VALUES) * len(P.CA_SMOOTH_VALUES) * P.CA_WORLDS_PER_SET  # 300
COORD_DECIMALS = 6  # cylinder coordinates are rounded like the real files' "%f"


@dataclass(frozen=True)
class CAParams:
    """One BARN parameter set."""

    fill: float  # initial fill probability of an interior cell, 0..1
    smooth: int  # number of CA smoothing iterations


def params_for_index(index: int) -> CAParams:
    """The parameter set of world ``index`` in the BARN order (fill outer, smoothing inner)."""
    if index < 0:
        raise ValueError(f"world index must be >= 0, got {index}")
    k = (index // P.CA_WORLDS_PER_SET) % (len(P.CA_FILL_VALUES) * len(P.CA_SMOOTH_VALUES))
    n_s = len(P.CA_SMOOTH_VALUES)
    return CAParams(fill=P.CA_FILL_VALUES[k // n_s], smooth=P.CA_SMOOTH_VALUES[k % n_s])


# ----------------------------------------------------------------------------
# Cellular automaton
# ----------------------------------------------------------------------------
def neighbour_counts(grid: np.ndarray) -> np.ndarray:
    """Filled 8-neighbours per cell; off-map rows above/below count as filled, off-map columns as empty.

    ``grid`` is (rows, cols) or a batch (n, rows, cols).
    """
    g = np.asarray(grid, dtype=np.int16)
    rows, cols = g.shape[-2:]
    pad = np.zeros(g.shape[:-2] + (rows + 2, cols + 2), dtype=np.int16)
    pad[..., 0, :] = 1
    pad[..., -1, :] = 1
    pad[..., 1:-1, 1:-1] = g
    total = np.zeros_like(g)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            if dr == 1 and dc == 1:
                continue
            total += pad[..., dr : dr + rows, dc : dc + cols]
    return total


def ca_step(grid: np.ndarray) -> np.ndarray:
    """One synchronous smoothing iteration (fill at >= CA_BIRTH, empty at <= CA_DEATH); batches too."""
    g = np.asarray(grid, dtype=bool)
    n = neighbour_counts(g)
    return (g | (n >= P.CA_BIRTH)) & (n > P.CA_DEATH)


def random_fill(
    rng: np.random.Generator, fill: float, size: int = P.GRID_SIZE, batch: int | None = None
) -> np.ndarray:
    """Initial grid(s): rows 0 and size-1 filled, other cells filled with probability ``fill``."""
    shape = (size, size) if batch is None else (batch, size, size)
    g = rng.random(shape) < fill
    g[..., 0, :] = True
    g[..., -1, :] = True
    return g


def cellular_automaton(
    rng: np.random.Generator, params: CAParams, size: int = P.GRID_SIZE, batch: int | None = None
) -> np.ndarray:
    """Random fill then ``params.smooth`` CA iterations; (size, size) or (batch, size, size)."""
    g = random_fill(rng, params.fill, size, batch)
    for _ in range(params.smooth):
        g = ca_step(g)
    return g


# ----------------------------------------------------------------------------
# C-space and connectivity
# ----------------------------------------------------------------------------
def cspace(grid: np.ndarray, radius: int = P.CSPACE_RADIUS_CELLS) -> np.ndarray:
    """Blocked where any filled cell lies in the (2 radius + 1)^2 window (clipped to the map); batches too."""
    g = np.asarray(grid, dtype=bool)
    rows, cols = g.shape[-2:]
    pad = np.zeros(g.shape[:-2] + (rows + 2 * radius, cols + 2 * radius), dtype=bool)
    pad[..., radius : radius + rows, radius : radius + cols] = g
    out = np.zeros_like(g)
    for dr in range(2 * radius + 1):
        for dc in range(2 * radius + 1):
            out |= pad[..., dr : dr + rows, dc : dc + cols]
    return out


_NEIGHBOURS = {
    4: ((-1, 0), (1, 0), (0, -1), (0, 1)),
    8: tuple((dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc),
}


def label_regions(free: np.ndarray, connectivity: int = 4) -> np.ndarray:
    """Connected components (4- or 8-connected) of ``free`` cells: labels 1..k, 0 elsewhere (row-major discovery order)."""
    steps = _NEIGHBOURS[connectivity]
    free = np.asarray(free, dtype=bool)
    rows, cols = free.shape
    labels = np.zeros((rows, cols), dtype=np.int32)
    nxt = 0
    for r0 in range(rows):
        for c0 in range(cols):
            if not free[r0, c0] or labels[r0, c0]:
                continue
            nxt += 1
            labels[r0, c0] = nxt
            stack = [(r0, c0)]
            while stack:
                r, c = stack.pop()
                for dr, dc in steps:
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < rows and 0 <= cc < cols and free[rr, cc] and not labels[rr, cc]:
                        labels[rr, cc] = nxt
                        stack.append((rr, cc))
    return labels


def _largest_touching(labels: np.ndarray, col: int) -> int:
    """Label of the largest region with a cell in column ``col`` (ties: the topmost); 0 if none."""
    sizes = np.bincount(labels.ravel())
    best, best_size = 0, 0
    for r in range(labels.shape[0]):
        lab = int(labels[r, col])
        if lab and sizes[lab] > best_size:
            best, best_size = lab, int(sizes[lab])
    return best


def left_right_region(cs: np.ndarray) -> np.ndarray | None:
    """The free C-space region joining column 0 to the last column (BARN's rule), or None."""
    labels = label_regions(~np.asarray(cs, dtype=bool))
    left = _largest_touching(labels, 0)
    right = _largest_touching(labels, labels.shape[1] - 1)
    if left == 0 or left != right:
        return None
    return labels == left


# ----------------------------------------------------------------------------
# Obstacles in the real BARN frame
# ----------------------------------------------------------------------------
def _round(a) -> np.ndarray:
    return np.round(np.asarray(a, dtype=float), COORD_DECIMALS) + 0.0  # +0.0: no negative zero


def containment_box() -> np.ndarray:
    """(96, 2) x, y of the containment-box cylinders, in the order of the real files.

    The back wall along y = BOX_BACK_Y from x = BOX_SIDE_X[1] to BOX_SIDE_X[0];
    then pairs (right, left) of the side walls, one cell apart, up to the last
    cell before the field's first column (y = FIELD_Y0 - CELL_SIZE).
    """
    x_left, x_right = P.BOX_SIDE_X
    n_back = round((x_right - x_left) / P.CELL_SIZE) + 1  # 30
    n_side = round((P.FIELD_Y0 - P.BOX_BACK_Y) / P.CELL_SIZE) - 1  # 33
    pts = [(x_right - P.CELL_SIZE * i, P.BOX_BACK_Y) for i in range(n_back)]
    for k in range(1, n_side + 1):
        y = P.BOX_BACK_Y + P.CELL_SIZE * k
        pts.append((x_right, y))
        pts.append((x_left, y))
    return _round(pts)


def hidden_cells(grid: np.ndarray) -> np.ndarray:
    """Filled cells whose 8 neighbours are all filled and in the map (left out of BARN .world files)."""
    g = np.asarray(grid, dtype=bool)
    rows, cols = g.shape
    out = np.zeros_like(g)
    core = np.ones((rows - 2, cols - 2), dtype=bool)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            core &= g[dr : dr + rows - 2, dc : dc + cols - 2]
    out[1:-1, 1:-1] = core
    return out


def field_cylinders(grid: np.ndarray) -> np.ndarray:
    """(n, 2) x, y of the visible filled field cells, row-major, in the BARN frame."""
    g = np.asarray(grid, dtype=bool)
    cells = np.argwhere(g & ~hidden_cells(g))  # row-major order
    x, y = P.field_cell_center(cells[:, 0], cells[:, 1])
    return _round(np.column_stack([x, y]).reshape(-1, 2))


def world_cylinders(grid: np.ndarray) -> np.ndarray:
    """(n, 3) x, y, r: the containment box then the field, as in a real BARN world."""
    xy = np.vstack([containment_box(), field_cylinders(grid)])
    return np.column_stack([xy, np.full(len(xy), P.CYLINDER_RADIUS)])


# ----------------------------------------------------------------------------
# One world, one set
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Draw:
    """The outcome of the generator for one world, before it becomes a World."""

    grid: np.ndarray
    cspace: np.ndarray
    dist: np.ndarray  # distance map of the C-space (cells)
    path_cells: np.ndarray
    params: CAParams
    attempts: int


def draw(seed: int, index: int, params: CAParams | None = None) -> Draw:
    """Grid and path of world ``index`` from seed ``seed`` (discard-and-redraw until valid).

    Candidate grids are drawn in batches of :data:`BATCH` from one random stream
    and tried in order; the first valid one is kept and the start and end rows
    are drawn from the same stream after its batch.
    """
    if params is None:
        params = params_for_index(index)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))
    attempt = 0
    while attempt < MAX_ATTEMPTS:
        grids = cellular_automaton(rng, params, batch=BATCH)
        css = cspace(grids)
        # necessary for a left-right connection: no column entirely blocked
        open_cols = ~css.all(axis=1).any(axis=1)
        for k in range(BATCH):
            attempt += 1
            if not open_cols[k]:
                continue
            cs = css[k]
            region = left_right_region(cs)
            if region is None:
                continue
            left_rows = np.flatnonzero(region[:, 0])
            right_rows = np.flatnonzero(region[:, -1])
            r0 = int(left_rows[rng.integers(len(left_rows))])
            r1 = int(right_rows[rng.integers(len(right_rows))])
            dist = M.distance_map(cs)
            path = barn_astar(cs, (r0, 0), (r1, cs.shape[1] - 1), dist)
            if path is None:
                continue
            # BARN's get_path lists the start cell, then the search's path, which starts
            # there again: the real path files begin with the start cell twice
            path = [path[0], *path]
            return Draw(
                grids[k].copy(), cs.copy(), dist, np.array(path, dtype=np.int64), params, attempt
            )
    raise WorldError(
        f"seed {seed} world {index}: no connected world in {MAX_ATTEMPTS} draws with "
        f"fill={params.fill}, smooth={params.smooth}; use a lower fill"
    )


def world_from_draw(
    d: Draw, name: str, seed: int, index: int, metrics: dict | None = None
) -> World:
    path_world = P.reference_path_world(d.path_cells)
    return World(
        name=name,
        cylinders=world_cylinders(d.grid),
        grid=d.grid,
        path=path_world,
        path_cells=d.path_cells,
        path_length=P.path_length(path_world),
        params={
            "source": "generated",
            "generator": GENERATOR_VERSION,
            "fill": d.params.fill,
            "smooth": d.params.smooth,
            "seed": int(seed),
            "index": int(index),
            "attempts": int(d.attempts),
        },
        metrics=metrics or {},
    )


def generate_world(seed: int, index: int, name: str | None = None) -> World:
    """World ``index`` of the set with seed ``seed`` (raw metrics only; sets add the normalised ones)."""
    d = draw(seed, index)
    raw = M.path_metrics(d.cspace, d.path_cells, d.dist)
    return world_from_draw(d, name or f"seed{seed}/{index}", seed, index, raw)


def generate_set(seed: int, count: int = DEFAULT_COUNT, set_name: str = "barn") -> dict[int, World]:
    """``count`` worlds (ids 0..count-1) with raw and set-normalised metrics."""
    if count < 1:
        raise WorldError(f"--count must be >= 1, got {count}")
    draws = [draw(seed, i) for i in range(count)]
    raw = [M.path_metrics(d.cspace, d.path_cells, d.dist) for d in draws]
    full = M.with_normalised(raw)
    return {i: world_from_draw(d, f"{set_name}/{i}", seed, i, full[i]) for i, d in enumerate(draws)}
