"""NavFn's logged, resumable search (barn_eval.nav.wavefront) against the plain search from scratch.

Each case runs a sequence of plans through one NavFn (which takes over what the previous search left)
and through `plan_cells_reference` (navfn.py's kernels, nothing kept): every plan must be the same
cells, on random costmap sequences and on the global costmaps of a real BARN episode."""

from __future__ import annotations

import numpy as np
import pytest

from barn_eval.nav.costmap import Costmap, CostmapParams
from barn_eval.nav.navfn import NavFn, cost_table, navfn_costs, plan_cells_reference, window_costs


def _reference_plan(cost: np.ndarray, start, goal, window, allow_unknown=True):
    x0, x1, y0, y1 = window
    c = navfn_costs(cost[x0:x1, y0:y1], allow_unknown)
    cells = plan_cells_reference(c, (start[0] - x0, start[1] - y0), (goal[0] - x0, goal[1] - y0))
    return cells


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and bool(np.all(a == b))


def test_cost_table_and_window_costs_equal_navfn_costs():
    rng = np.random.default_rng(0)
    cost = rng.integers(0, 256, size=(37, 29), dtype=np.uint8)
    for allow in (True, False):
        tab = cost_table(allow)
        ref = navfn_costs(cost, allow)
        assert np.array_equal(tab[cost][1:-1, 1:-1], ref[1:-1, 1:-1])
        for (x0, x1, y0, y1) in ((0, 37, 0, 29), (3, 30, 5, 21)):
            w = window_costs(cost, x0, x1, y0, y1, tab, x0 + 4, y0 + 6)
            r = navfn_costs(cost[x0:x1, y0:y1], allow)
            r[4, 6] = 50
            assert np.array_equal(w, r)


def _random_map(rng, nx, ny):
    cost = np.zeros((nx, ny), dtype=np.uint8)
    for _ in range(40):  # blobs of inscribed / lethal / inflated cost
        i, j = rng.integers(0, nx), rng.integers(0, ny)
        r = rng.integers(1, 4)
        cost[max(0, i - r):i + r, max(0, j - r):j + r] = rng.choice([254, 253, 200, 90, 255])
    return cost


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_sequences_equal_the_plain_search(seed):
    """A robot walking towards the goal while cells change near it, with equal-cost ties everywhere
    (integer costs on an open grid), window changes and the odd goal change: every plan the same."""
    rng = np.random.default_rng(seed)
    nx, ny = 90, 70
    cost = _random_map(rng, nx, ny)
    nf = NavFn(nx, ny)
    params = CostmapParams(resolution=0.1)
    cm = Costmap(nx * 0.1, ny * 0.1, (nx * 0.05, ny * 0.05), params)
    assert cm.nx == nx and cm.ny == ny
    goal = np.array([80, 60])
    start = np.array([8, 6])
    branches = set()
    for step in range(120):
        if rng.random() < 0.5:  # cells change near the robot, as a scan changes them
            i, j = start + rng.integers(-8, 9, size=2)
            cost[max(0, i - 1):i + 2, max(0, j - 1):j + 2] = rng.choice([0, 0, 254, 120, 253])
        if rng.random() < 0.6:
            start = np.clip(start + rng.integers(-1, 3, size=2), 1, [nx - 2, ny - 2])
        if rng.random() < 0.03:
            goal = rng.integers(1, [nx - 1, ny - 1])
        cost[start[0], start[1]] = min(int(cost[start[0], start[1]]), 120)  # the robot is not inside a wall
        cm.cost[:, :] = cost
        margin = 0.0 if step % 7 == 0 else 1.5
        sx, sy = cm.map_to_world(start[0], start[1])
        gx, gy = cm.map_to_world(goal[0], goal[1])
        before = nf.search.reused
        got = nf.plan(cm, np.array([sx, sy]), np.array([gx, gy]), margin=margin)
        m = int(np.ceil(margin / 0.1)) if margin > 0 else None
        if m is None:
            win = (0, nx, 0, ny)
        else:
            win = (max(0, min(start[0], goal[0]) - m), min(nx, max(start[0], goal[0]) + m + 1),
                   max(0, min(start[1], goal[1]) - m), min(ny, max(start[1], goal[1]) + m + 1))
        ref = _reference_plan(cost, tuple(start), tuple(goal), win)
        if ref is None:
            assert got is None, step
        else:
            assert got is not None, step
            x, y = cm.map_to_world(ref[:, 0] + win[0], ref[:, 1] + win[2])
            expect = np.column_stack([x, y])
            assert np.array_equal(got[1:-1], expect[1:]), step
        if nf.search.reused > before:
            branches.add("reused")
    assert "reused" in branches  # the log was used, not only fresh searches


def test_a_real_barn_episode_plans_equal_the_plain_search(monkeypatch):
    """The global costmaps, starts and windows navfn saw in a DWA episode on real BARN world 0 (the
    robot stalls there: long runs of small changes), replanned by the plain search."""
    from barn_eval import registry
    from barn_eval.episode.loop import EpisodeOptions, run_episode
    from barn_eval.worlds.world import resolve_world_set

    calls = []
    real_plan = NavFn.plan

    def recording(self, costmap, start_xy, goal_xy, margin=0.0):
        got = real_plan(self, costmap, start_xy, goal_xy, margin)
        if len(calls) < 150:
            calls.append((costmap.cost.copy(), costmap.world_to_map(start_xy[0], start_xy[1]),
                          costmap.world_to_map(goal_xy[0], goal_xy[1]), margin, costmap.resolution,
                          None if got is None else costmap.world_to_map(got[1:-1, 0], got[1:-1, 1])))
        return got

    monkeypatch.setattr(NavFn, "plan", recording)
    ws = resolve_world_set("barn_real_sample")
    wid = ws.ids[0]
    run_episode(ws.load(wid), registry.make("dwa"), max_speed=0.5, seed=0,
                options=EpisodeOptions(timeout_s=40.0, record_trajectory=False))
    assert len(calls) >= 100
    for k, (cost, (si, sj), (gi, gj), margin, res, got) in enumerate(calls):
        si, sj, gi, gj = int(si), int(sj), int(gi), int(gj)
        nx, ny = cost.shape
        if margin > 0:
            m = int(np.ceil(margin / res))
            win = (max(0, min(si, gi) - m), min(nx, max(si, gi) + m + 1),
                   max(0, min(sj, gj) - m), min(ny, max(sj, gj) + m + 1))
        else:
            win = (0, nx, 0, ny)
        ref = _reference_plan(cost, (si, sj), (gi, gj), win)
        if ref is None:
            assert got is None, k
        else:
            assert got is not None, k
            assert np.array_equal(np.asarray(got[0]), ref[1:, 0] + win[0]), k
            assert np.array_equal(np.asarray(got[1]), ref[1:, 1] + win[2]), k


@pytest.mark.parametrize("seed", range(3))
def test_the_hole_sift_heap_equals_the_swapping_heap(seed):
    """navfn's heap (wavefront._heap_push / _heap_pop) against its frozen swapping version
    (tests/legacy_heap.py): the same pops and the same arrays after every operation, on random
    interleavings with many equal keys (a tie's order decides which of two equal potentials settles
    first)."""
    from legacy_heap import heap_pop, heap_push

    from barn_eval.nav.wavefront import _heap_pop, _heap_push

    rng = np.random.default_rng(np.random.SeedSequence([seed, 17]))
    cap = 4096
    a_k, a_v = np.empty(cap), np.empty(cap, dtype=np.int64)
    b_k, b_v = np.empty(cap), np.empty(cap, dtype=np.int64)
    na = nb = 0
    pops = 0
    for step in range(20000):
        if na == 0 or (na < cap and rng.random() < 0.55):
            key = float(rng.integers(0, 40)) if rng.random() < 0.7 else float(rng.random() * 40)
            val = int(rng.integers(0, 1 << 40))
            na = _heap_push(a_k, a_v, na, key, val)
            nb = heap_push(b_k, b_v, nb, key, val)
        else:
            ka, va, na = _heap_pop(a_k, a_v, na)
            kb, vb, nb = heap_pop(b_k, b_v, nb)
            assert (ka, va) == (kb, vb), step
            pops += 1
        assert na == nb
        assert np.array_equal(a_k[:na], b_k[:nb]) and np.array_equal(a_v[:na], b_v[:nb]), step
    assert pops > 5000


def test_warm_up_nav_compiles_every_path_of_the_logged_search():
    """A worker's first plans after warm_up_nav compile nothing: on a cold numba cache a kernel compiled
    inside a timed act() costs seconds, over the 2 s budget (an error row). In a fresh process, so that
    no other test has compiled them first."""
    import subprocess
    import sys

    code = ("from barn_eval.nav import movebase as M, navfn as NF, wavefront as W\n"
            "M.warm_up_nav()\n"
            "fs = (W._run, W.first_divergence, W._rollback, W.descend, W._snapshot, W._clear, NF.window_costs)\n"
            "print(' '.join(f.__name__ for f in fs if not f.signatures))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"not compiled by warm_up_nav: {out.stdout.strip()}"
