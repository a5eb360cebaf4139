"""The BARN generator: CA rule, C-space, connectivity, A*, frame, determinism, the committed sets."""

import heapq
import json
import math
from pathlib import Path

import numpy as np
import pytest

from barn_eval import protocol as P
from barn_eval.worlds import generator as G
from barn_eval.worlds.world import WorldSet

ROOT = Path(__file__).resolve().parent.parent
BARN300 = ROOT / "worlds" / "barn300"
TRAIN = ROOT / "worlds" / "train"
REAL = ROOT / "worlds" / "barn_real_sample"

# sha256 over the content hashes of worlds/barn300 (seed 0, 300 worlds). Changing the
# generator output changes this: benchmark results depend on it (bump GENERATOR_VERSION).
BARN300_SET_HASH = "b041bc2ddb62a5c7fef6c687c55c8950f26c698a84ccc7abdcfe50577a6199d6"


# ----------------------------------------------------------------------------
# Cellular automaton
# ----------------------------------------------------------------------------
def _slow_ca_step(g):
    """The BARN rule written out cell by cell (the oracle)."""
    rows, cols = g.shape
    out = g.copy()
    for r in range(rows):
        for c in range(cols):
            n = 0
            for i in range(r - 1, r + 2):
                for j in range(c - 1, c + 2):
                    if (i, j) == (r, c):
                        continue
                    if 0 <= i < rows and 0 <= j < cols:
                        n += int(g[i, j])
                    elif i < 0 or i >= rows:  # off-map rows above/below count as filled
                        n += 1
            if n >= 5:
                out[r, c] = True
            elif n <= 1:
                out[r, c] = False
    return out


def test_neighbour_counts_hand_grid():
    g = np.zeros((4, 5), dtype=bool)
    g[1, 1] = g[1, 2] = g[2, 1] = True
    n = G.neighbour_counts(g)
    assert n[0, 2] == 3 + 2  # 3 off-map cells above + (1,1), (1,2)
    assert (
        n[0, 0] == 3 + 1
    )  # corner: off-map above at cols -1, 0, 1 + (1,1); off-map column not counted
    assert n[2, 2] == 3  # (1,1), (1,2), (2,1)
    assert n[1, 1] == 2  # (1,2), (2,1)
    assert n[3, 4] == 3  # bottom corner: off-map below at cols 3, 4, 5
    assert n[2, 4] == 0


def test_ca_step_fill_and_empty_thresholds():
    g = np.zeros((5, 5), dtype=bool)
    g[2, 1] = g[2, 3] = g[1, 2] = g[3, 2] = True  # (2,2) has exactly 4 filled neighbours
    out = G.ca_step(g)
    assert not out[2, 2]  # 4: unchanged (was empty)
    g2 = g.copy()
    g2[1, 1] = True  # now 5
    assert G.ca_step(g2)[2, 2]
    lone = np.zeros((5, 5), dtype=bool)
    lone[2, 2] = True  # 0 neighbours -> empties
    assert not G.ca_step(lone)[2, 2]
    # a filled cell with 4 neighbours stays filled
    g3 = g.copy()
    g3[2, 2] = True
    assert G.ca_step(g3)[2, 2]


def test_ca_step_matches_slow_oracle_single_and_batched():
    rng = np.random.default_rng(3)
    batch = rng.random((20, 30, 30)) < 0.3
    fast = G.ca_step(batch)
    for k in range(len(batch)):
        assert np.array_equal(fast[k], _slow_ca_step(batch[k]))
        assert np.array_equal(G.ca_step(batch[k]), fast[k])


def test_side_wall_rows_stay_filled_after_smoothing():
    rng = np.random.default_rng(0)
    for fill in P.CA_FILL_VALUES:
        g = G.cellular_automaton(rng, G.CAParams(fill, 4))
        assert g[0].all() and g[-1].all()


def test_params_for_index_follows_barn_order():
    assert G.params_for_index(0) == G.CAParams(0.15, 2)
    assert G.params_for_index(24) == G.CAParams(0.15, 2)
    assert G.params_for_index(25) == G.CAParams(0.15, 3)
    assert G.params_for_index(75) == G.CAParams(0.20, 2)
    assert G.params_for_index(251) == G.CAParams(0.30, 3)
    assert G.params_for_index(299) == G.CAParams(0.30, 4)


# ----------------------------------------------------------------------------
# C-space and connectivity
# ----------------------------------------------------------------------------
def test_cspace_blocks_the_5x5_window_clipped_to_the_map():
    g = np.zeros((9, 9), dtype=bool)
    g[4, 4] = True
    g[0, 8] = True
    cs = G.cspace(g)
    expect = np.zeros((9, 9), dtype=bool)
    expect[2:7, 2:7] = True
    expect[0:3, 6:9] = True
    assert np.array_equal(cs, expect)


def test_left_right_region_wall_and_gap():
    cs = np.zeros((6, 8), dtype=bool)
    cs[:, 4] = True  # full wall: no connection
    assert G.left_right_region(cs) is None
    cs[3, 4] = False  # a one-cell gap (4-connected)
    region = G.left_right_region(cs)
    assert region is not None and region[3, 4] and region[0, 0] and region[5, 7]
    # diagonal-only gap is not a 4-connection
    cs3 = np.ones((3, 3), dtype=bool)
    cs3[0, 0] = cs3[1, 1] = cs3[2, 2] = False
    assert G.left_right_region(cs3) is None


def test_largest_left_region_must_be_the_right_one():
    # two left regions: the big one reaches only halfway; the small one crosses
    cs = np.ones((7, 10), dtype=bool)
    cs[0:4, 0:5] = False  # big, touches column 0 only
    cs[6, :] = False  # small corridor across
    assert (
        G.left_right_region(cs) is None
    )  # BARN rule: the largest left region must reach the right
    cs[4, 2] = cs[5, 2] = False  # join them
    assert G.left_right_region(cs) is not None


# ----------------------------------------------------------------------------
# A*
# ----------------------------------------------------------------------------
def _turns_ok(path):
    moves = [tuple(np.subtract(b, a)) for a, b in zip(path[:-1], path[1:])]
    for m in moves:
        assert max(abs(m[0]), abs(m[1])) == 1
    for a, b in zip(moves[:-1], moves[1:]):
        ang = math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))
        assert abs(ang) <= 45 + 1e-9
    return True


def _cost(path, cs, penalty=True):
    dist = G.M.distance_map(cs)
    total = 0.0
    for a, b in zip(path[:-1], path[1:]):
        total += math.hypot(b[0] - a[0], b[1] - a[1])
        if penalty:
            total += G.near_obstacle_penalty(dist[b])
    return total


def _slow_optimal_cost(cs, start, goal, penalty=True):
    """Dijkstra over (cell, heading) with the same move rules, written plainly (the oracle)."""
    rows, cols = cs.shape
    dist = G.M.distance_map(cs)
    moves = [(0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1)]
    best = {}
    heap = [(0.0, start, None)]
    while heap:
        g, cell, d = heapq.heappop(heap)
        if (cell, d) in best:
            continue
        best[(cell, d)] = g
        if cell == goal:
            return g
        for nd, (dr, dc) in enumerate(moves):
            if d is not None and min((nd - d) % 8, (d - nd) % 8) > 1:
                continue
            r, c = cell[0] + dr, cell[1] + dc
            if not (0 <= r < rows and 0 <= c < cols) or cs[r, c]:
                continue
            if dr and dc and cs[cell[0] + dr, cell[1]] and cs[cell[0], cell[1] + dc]:
                continue
            step = math.hypot(dr, dc) + (G.near_obstacle_penalty(dist[r, c]) if penalty else 0.0)
            heapq.heappush(heap, (g + step, (r, c), nd))
    return None


def test_astar_straight_line_on_free_grid():
    cs = np.zeros((5, 7), dtype=bool)
    path = G.astar(cs, (2, 0), (2, 6), penalty=False)
    assert path == [(2, c) for c in range(7)]


def test_astar_l_corridor_known_path():
    cs = np.ones((3, 3), dtype=bool)
    for cell in [(0, 0), (0, 1), (0, 2), (1, 2), (2, 2)]:
        cs[cell] = False
    path = G.astar(cs, (0, 0), (2, 2), penalty=False)
    # the 90-degree corner is cut by the 45-degree diagonal (0,1) -> (1,2)
    assert path == [(0, 0), (0, 1), (1, 2), (2, 2)]
    assert _cost(path, cs, penalty=False) == pytest.approx(2 + math.sqrt(2))


def test_astar_no_squeezing_between_diagonal_blocks():
    cs = np.array([[0, 1], [1, 0]], dtype=bool)
    assert G.astar(cs, (0, 0), (1, 1), penalty=False) is None


def test_astar_turn_limit_needs_room_for_a_hairpin():
    # a U-turn takes four 45-degree turns: (0,1) -> (1,1) -> (1,0) -> (1,-1) -> (0,-1)
    def hairpin(rows):
        cs = np.ones((rows, 5), dtype=bool)
        cs[0, :] = False  # corridor out
        cs[rows - 1, :] = False  # corridor back
        cs[:, 3:5] = False  # turning area
        return cs

    tight = hairpin(3)
    assert G.astar(tight, (0, 0), (2, 0), penalty=False) is None
    assert _slow_optimal_cost(tight, (0, 0), (2, 0), penalty=False) is None
    roomy = hairpin(4)
    path = G.astar(roomy, (0, 0), (3, 0), penalty=False)
    assert path is not None and _turns_ok(path)
    assert path[0] == (0, 0) and path[-1] == (3, 0)


def test_barn_astar_regenerates_the_real_path_files_cell_for_cell():
    for w in WorldSet.open(REAL):
        cs = G.cspace(w.grid)
        real = [tuple(int(v) for v in cell) for cell in w.path_cells]
        assert real[0] == real[1]  # BARN's files list the start cell twice
        path = G.barn_astar(cs, real[0], real[-1])
        assert [real[0], *path] == real, w.name


def test_barn_astar_paths_obey_the_rules_on_random_grids():
    rng = np.random.default_rng(5)
    found = 0
    for _ in range(40):
        cs = rng.random((12, 12)) < 0.2
        free = np.argwhere(~cs)
        a, b = (tuple(int(v) for v in free[k]) for k in rng.choice(len(free), 2, replace=False))
        path = G.barn_astar(cs, a, b)
        if path is None:
            continue
        found += 1
        assert path[0] == a and path[-1] == b and _turns_ok(path)
        assert not any(cs[c] for c in path)
        for p, q in zip(path[:-1], path[1:]):
            dr, dc = q[0] - p[0], q[1] - p[1]
            assert not (dr and dc and cs[p[0] + dr, p[1]] and cs[p[0], p[1] + dc])
        # never shorter than the optimum of the same rules without penalty
        assert _cost(path, cs, penalty=False) >= _slow_optimal_cost(cs, a, b, penalty=False) - 1e-9
    assert found > 20


def test_near_obstacle_penalty_values():
    assert G.near_obstacle_penalty(1.0) == 5.0
    assert G.near_obstacle_penalty(math.sqrt(2)) == pytest.approx(5 / math.sqrt(2))
    assert G.near_obstacle_penalty(2.0) == 2.5  # 2 cells = 0.3 m: still inside
    assert G.near_obstacle_penalty(math.sqrt(5)) == 0.0
    assert G.near_obstacle_penalty(0.0) == 0.0


def test_astar_is_optimal_against_slow_oracle_on_random_grids():
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(60):
        cs = rng.random((9, 9)) < 0.25
        free = np.argwhere(~cs)
        if len(free) < 2:
            continue
        a, b = (tuple(int(v) for v in free[k]) for k in rng.choice(len(free), 2, replace=False))
        for pen in (False, True):
            path = G.astar(cs, a, b, penalty=pen)
            ref = _slow_optimal_cost(cs, a, b, penalty=pen)
            if ref is None:
                assert path is None
                continue
            assert path[0] == a and path[-1] == b
            assert not any(cs[c] for c in path)
            assert _turns_ok(path)
            assert _cost(path, cs, penalty=pen) == pytest.approx(ref, abs=1e-9)
            checked += 1
    assert checked > 40


def test_penalty_moves_the_path_away_from_obstacles():
    cs = np.zeros((7, 9), dtype=bool)
    cs[0, :] = True  # a wall along the top row
    near = G.astar(cs, (1, 0), (1, 8), penalty=False)
    away = G.astar(cs, (1, 0), (1, 8))
    assert near == [(1, c) for c in range(9)]
    assert max(r for r, _ in away) >= 3  # steps out of the 2-cell band where it can


# ----------------------------------------------------------------------------
# Frame and obstacles
# ----------------------------------------------------------------------------
def test_containment_box_is_the_real_box():
    box = G.containment_box()
    assert box.shape == (96, 2)
    assert np.all(box[:30, 1] == 0.075)
    assert set(box[30:, 0]) == {-0.075, -4.425}
    assert box[:, 1].max() == 5.025
    real = WorldSet.open(REAL)
    for w in real:
        assert np.array_equal(w.cylinders[:96, :2], box)  # same cylinders, same order, same floats


def test_world_cylinders_reproduce_the_real_files_exactly():
    for w in WorldSet.open(REAL):
        assert np.array_equal(G.world_cylinders(w.grid), w.cylinders)


def test_hidden_cells_rule():
    g = np.zeros((6, 6), dtype=bool)
    g[0:4, 0:4] = True
    hid = G.hidden_cells(g)
    # (1,1), (1,2), (2,1), (2,2) have 8 filled neighbours; border cells are never hidden
    assert np.argwhere(hid).tolist() == [[1, 1], [1, 2], [2, 1], [2, 2]]


def test_generated_world_frame():
    w = G.generate_world(0, 3)
    xy = w.cylinders[96:, :2]
    r = (xy[:, 0] - P.FIELD_X0) / P.CELL_SIZE
    c = (xy[:, 1] - P.FIELD_Y0) / P.CELL_SIZE
    assert np.allclose(r, np.round(r), atol=1e-9) and np.allclose(c, np.round(c), atol=1e-9)
    assert np.all(w.cylinders[:, 2] == P.CYLINDER_RADIUS)
    cells = np.round(np.column_stack([r, c])).astype(int)
    assert np.all(w.grid[cells[:, 0], cells[:, 1]])
    assert len(cells) + int(G.hidden_cells(w.grid).sum()) == int(w.grid.sum())
    assert tuple(w.start) == P.START_POSE and tuple(w.goal) == P.GOAL_XY
    assert np.array_equal(w.path, P.reference_path_world(w.path_cells))
    assert w.path_length == P.path_length(w.path)
    assert w.path_cells[0, 1] == 0 and w.path_cells[-1, 1] == P.GRID_SIZE - 1
    assert tuple(w.path_cells[0]) == tuple(w.path_cells[1])  # start cell twice, like BARN's files
    assert not G.cspace(w.grid)[w.path_cells[:, 0], w.path_cells[:, 1]].any()
    assert w.params["fill"] == 0.15 and w.params["smooth"] == 2
    assert w.params["seed"] == 0 and w.params["index"] == 3


# ----------------------------------------------------------------------------
# Determinism and the committed sets
# ----------------------------------------------------------------------------
def test_same_seed_same_world_different_seed_different_world():
    a = G.generate_world(0, 120)
    b = G.generate_world(0, 120)
    c = G.generate_world(1, 120)
    assert a.content_hash == b.content_hash
    assert a.content_hash != c.content_hash


@pytest.mark.slow
def test_default_set_regenerates_byte_identically(tmp_path):
    from barn_eval.worlds.world import write_world_set

    worlds = G.generate_set(0, G.DEFAULT_COUNT, set_name="barn300")
    meta = json.loads((BARN300 / "index.json").read_text())
    meta.pop("worlds")
    ws = write_world_set(tmp_path / "barn300", worlds, meta)
    assert ws.set_hash == BARN300_SET_HASH
    committed = WorldSet.open(BARN300)
    assert committed.set_hash == ws.set_hash
    for name in ("index.json", "world_000.npz", "world_151.npz", "world_299.npz"):
        assert (tmp_path / "barn300" / name).read_bytes() == (BARN300 / name).read_bytes()


def test_committed_sets_look_like_barn():
    ws = WorldSet.open(BARN300)
    assert ws.ids == list(range(300))
    lengths, counts = [], []
    for w in ws:
        lengths.append(w.path_length)
        counts.append(len(w.cylinders))
    # BARN: 181..365 cylinders, reference paths 10.0..13.7 m
    assert 170 <= min(counts) and max(counts) <= 380
    assert 10.0 <= min(lengths) and np.median(lengths) < 12.0 and max(lengths) < 16.0


def test_train_set_is_disjoint_from_test_set():
    test_hashes = {w["hash"] for w in json.loads((BARN300 / "index.json").read_text())["worlds"]}
    train = json.loads((TRAIN / "index.json").read_text())
    assert train["seed"] == 1 and len(train["worlds"]) == 300
    assert not test_hashes & {w["hash"] for w in train["worlds"]}
    # also no identical obstacle grid
    grids = {WorldSet.open(BARN300).load(i).grid.tobytes() for i in range(0, 300, 7)}
    tr = WorldSet.open(TRAIN)
    assert not any(tr.load(i).grid.tobytes() in grids for i in range(300))


def test_path_centers_keep_the_c_space_clearance():
    # a free C-space cell has no filled cell within 2 cells (Chebyshev), so its centre is
    # at least 3 cells = 0.45 m from every obstacle centre
    ws = WorldSet.open(BARN300)
    for i in range(0, 300, 10):
        w = ws.load(i)
        pts = w.path_centers()[1:-1]
        assert len(pts) == len(w.path_cells)
        assert tuple(w.path_centers()[0]) == tuple(w.start[:2]) and tuple(
            w.path_centers()[-1]
        ) == tuple(w.goal)
        field = w.cylinders[96:, :2]
        d = np.hypot(pts[:, None, 0] - field[None, :, 0], pts[:, None, 1] - field[None, :, 1])
        assert d.min() >= 3 * P.CELL_SIZE - 1e-9
