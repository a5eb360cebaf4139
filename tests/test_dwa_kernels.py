"""DWA's fast rollout kernel against a plain reference: generateTrajectory written out pose by pose, with
the footprint rasterised at every pose (no summed-area shortcut, no reuse of the last pose's cost)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import planners.dwa as D
from barn_eval.nav.footprint import footprint_cost

CORNERS = np.array([[0.3375, 0.29], [-0.3375, 0.29], [-0.3375, -0.29], [0.3375, -0.29]])


def _new_vel(vg, vi, a, dt):
    return min(vg, vi + a * dt) if vg >= vi else max(vg, vi - a * dt)


def rollouts_reference(cost, ox, oy, res, pdist, gdist, corners, x, y, th, vx, vth, samp_v, samp_w,
                       acc_x, acc_th, sim_time, sim_gran, ang_gran, pscale, gscale, oscale):
    nx, ny = cost.shape
    impossible = float(nx * ny)
    out_cost = np.empty(len(samp_v))
    out_end = np.zeros((len(samp_v), 3))
    for s, (vs, ws) in enumerate(zip(samp_v, samp_w)):
        steps = max(int(max(abs(vs) * sim_time / sim_gran, abs(ws) / ang_gran) + 0.5), 1)
        dt = sim_time / steps
        xi, yi, ti, vi, wi = x, y, th, vx, vth
        occ = pd = gd = 0.0
        result = 0.0
        for _ in range(steps):
            ci, cj = int(math.floor((xi - ox) / res)), int(math.floor((yi - oy) / res))
            if ci < 0 or cj < 0 or ci >= nx or cj >= ny:
                result = -1.0
                break
            fc = footprint_cost(cost, ox, oy, res, corners, xi, yi, ti)
            if fc < 0:
                result = -1.0
                break
            occ = max(occ, float(fc), float(cost[ci, cj]))
            pd, gd = pdist[ci, cj], gdist[ci, cj]
            if pd >= impossible or gd >= impossible:
                result = -2.0
                break
            out_end[s] = xi, yi, ti
            vi = _new_vel(vs, vi, acc_x, dt)
            wi = _new_vel(ws, wi, acc_th, dt)
            xi += vi * math.cos(ti) * dt
            yi += vi * math.sin(ti) * dt
            ti += wi * dt
        out_cost[s] = result if result < 0 else pscale * pd + gscale * gd + oscale * occ
    return out_cost, out_end


def _check(args):
    n = len(args[12])
    got_c, got_e = np.empty(n), np.zeros((n, 3))
    D.score_rollouts(*args, got_c, got_e)
    ref_c, ref_e = rollouts_reference(*args)
    assert np.array_equal(got_c, ref_c)
    assert np.array_equal(got_e, ref_e)
    return got_c


def test_rollouts_equal_the_reference_on_a_real_barn_episode(monkeypatch):
    calls = _real_calls(monkeypatch)
    kinds = set()
    for args, _n_fwd in calls[::3]:
        c = _check(args)
        kinds |= {"valid" if v >= 0 else str(v) for v in c}
    assert "valid" in kinds and "-1.0" in kinds  # rollouts near walls as well as free ones


def _real_calls(monkeypatch, n: int = 60) -> list:
    """The first ``n`` rollout calls (with more than 10 samples) of DWA on real BARN world 251 at 1 m/s:
    (the arguments before the outputs, n_fwd)."""
    from barn_eval import registry
    from barn_eval.episode.loop import EpisodeOptions, run_episode
    from barn_eval.worlds.world import resolve_world_set

    calls = []
    real = D.score_rollouts_pruned

    def capture(*a):
        if len(a[12]) > 10 and len(calls) < n:
            calls.append((tuple(np.copy(v) if isinstance(v, np.ndarray) else v for v in a[:-3]), a[-1]))
        return real(*a)

    monkeypatch.setattr(D, "score_rollouts_pruned", capture)
    ws = resolve_world_set("barn_real_sample")
    run_episode(ws.load(251), registry.make("dwa"), max_speed=1.0, seed=0,
                options=EpisodeOptions(timeout_s=20.0, record_trajectory=False))
    assert len(calls) == n
    return calls


def _choice(costs, n_fwd):
    """findBestPath's cost tests (planners/dwa.py): the best forward sample (first strict minimum), the
    rotations that may replace it (cost no more than the best forward one), the backup's cost."""
    best = -1
    for k in range(n_fwd):
        if costs[k] >= 0 and (best < 0 or costs[k] < costs[best]):
            best = k
    bound = costs[best] if best >= 0 else math.inf
    rot = [k for k in range(n_fwd, len(costs) - 1) if costs[k] >= 0 and costs[k] <= bound]
    return best, rot, costs[-1]


def _check_pruned(args, n_fwd):
    """The pruned kernel: every finished cost equal to the full one, the same choice, and a pruned
    sample (+inf) one that could not have been chosen."""
    n = len(args[12])
    full_c, full_e = np.empty(n), np.zeros((n, 3))
    D.score_rollouts(*args, full_c, full_e)
    got_c, got_e = np.empty(n), np.zeros((n, 3))
    D.score_rollouts_pruned(*args, got_c, got_e, n_fwd)
    done = got_c != math.inf
    assert np.array_equal(got_c[done], full_c[done]) and np.array_equal(got_e[done], full_e[done])
    assert done[-1]  # the backup is always finished
    assert _choice(got_c, n_fwd) == _choice(full_c, n_fwd)
    best, _, _ = _choice(full_c, n_fwd)
    for k in np.nonzero(~done)[0]:
        assert best >= 0 and (full_c[k] < 0 or full_c[k] > full_c[best] or (k < n_fwd and k > best))
    return int(np.sum(~done))


def test_pruned_rollouts_choose_as_the_full_kernel_on_a_real_barn_episode(monkeypatch):
    calls = _real_calls(monkeypatch)
    pruned = sum(_check_pruned(args, n_fwd) for args, n_fwd in calls)
    assert pruned > 0  # the bound does stop rollouts on real maps


@pytest.mark.parametrize("seed", range(4))
def test_pruned_rollouts_choose_as_the_full_kernel_on_random_maps(seed):
    rng = np.random.default_rng(100 + seed)
    nx = ny = 60
    pruned = 0
    for trial in range(20):
        cost = np.zeros((nx, ny), dtype=np.uint8)
        for _ in range(25):
            i, j = rng.integers(0, nx, size=2)
            cost[i:i + rng.integers(1, 5), j:j + rng.integers(1, 5)] = rng.choice([254, 253, 180, 60, 1])
        pdist = rng.integers(0, 40, size=(nx, ny)).astype(np.float64)
        gdist = rng.integers(0, 40, size=(nx, ny)).astype(np.float64)
        pdist[rng.random((nx, ny)) < 0.02] = nx * ny  # impossible cells
        n_fwd = 5 * 8
        sv = np.concatenate([np.repeat(np.linspace(0.05, 1.0, 5), 8), np.zeros(8), [-0.5]])
        sw = np.concatenate([np.tile(np.linspace(-1.5, 1.5, 8), 5), np.linspace(-1.5, 1.5, 8), [0.0]])
        if trial % 5 == 0:  # ties: every cost made of the obstacle term alone
            pdist[:] = 0.0
            gdist[:] = 0.0
        x, y = rng.uniform(0.8, 2.2, size=2)
        th = rng.uniform(-math.pi, math.pi)
        oscale = rng.choice([0.01, 0.1, 1.0])
        pruned += _check_pruned((cost, 0.0, 0.0, 0.05, pdist, gdist, CORNERS, x, y, th, rng.uniform(0, 0.5),
                                 rng.uniform(-1, 1), sv, sw, 2.5, 3.2, 1.7, 0.025, 0.1, 0.75, 1.0, oscale), n_fwd)
        # n_fwd = -1 prunes nothing: the full kernel's costs
        c = np.empty(len(sv))
        D.score_rollouts_pruned(cost, 0.0, 0.0, 0.05, pdist, gdist, CORNERS, x, y, th, 0.2, 0.0, sv, sw, 2.5, 3.2,
                                1.7, 0.025, 0.1, 0.75, 1.0, oscale, c, np.zeros((len(sv), 3)), -1)
        assert np.all(c != math.inf)
    assert pruned > 0


@pytest.mark.parametrize("seed", range(4))
def test_rollouts_equal_the_reference_on_random_maps(seed):
    rng = np.random.default_rng(seed)
    nx = ny = 60
    cost = np.zeros((nx, ny), dtype=np.uint8)
    for _ in range(25):
        i, j = rng.integers(0, nx, size=2)
        cost[i:i + rng.integers(1, 5), j:j + rng.integers(1, 5)] = rng.choice([254, 253, 180, 60])
    pdist = rng.integers(0, 40, size=(nx, ny)).astype(np.float64)
    gdist = rng.integers(0, 40, size=(nx, ny)).astype(np.float64)
    pdist[rng.random((nx, ny)) < 0.02] = nx * ny  # impossible cells
    sv = np.concatenate([np.repeat(np.linspace(0.05, 1.0, 5), 8), np.zeros(8), [-0.5]])
    sw = np.concatenate([np.tile(np.linspace(-1.5, 1.5, 8), 5), np.linspace(-1.5, 1.5, 8), [0.0]])
    for _ in range(5):
        x, y = rng.uniform(0.8, 2.2, size=2)
        th = rng.uniform(-math.pi, math.pi)
        _check((cost, 0.0, 0.0, 0.05, pdist, gdist, CORNERS, x, y, th, rng.uniform(0, 0.5), rng.uniform(-1, 1),
                sv, sw, 2.5, 3.2, 1.7, 0.025, 0.1, 0.75, 1.0, 0.01))


def _densify_reference(path, step):
    """adjustPlanResolution in numpy, as barn-eval wrote it before its numba kernel."""
    seg = np.diff(path, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step).astype(np.int64))
    if np.all(n == 1):
        return path
    idx = np.repeat(np.arange(len(seg)), n)
    first = np.cumsum(n) - n
    t = (np.arange(int(n.sum())) - first[idx]) / n[idx]
    return np.vstack([path[idx] + seg[idx] * t[:, None], path[-1:]])


def test_densify_equals_the_numpy_reference_bit_for_bit():
    from barn_eval.nav.movebase import densify

    rng = np.random.default_rng(0)
    for k in range(500):
        p = np.cumsum(rng.normal(0, rng.choice([0.01, 0.05, 0.3]), size=(rng.integers(2, 40), 2)), axis=0)
        assert densify(p, 0.05).tobytes() == _densify_reference(p, 0.05).tobytes(), k


def test_sample_grid_equals_the_python_loops():
    rng = np.random.default_rng(1)
    for _ in range(200):
        min_vx, dvx, min_vth, dth = rng.uniform(0, 0.5), rng.uniform(0, 0.2), rng.uniform(-2, 0), rng.uniform(0, 0.3)
        forward = bool(rng.integers(0, 2))
        sv, sw, n_fwd, rot = D.sample_grid(min_vx, dvx, 6, min_vth, dth, 20, 0.314, -0.5, forward)
        ev, ew = [], []
        if forward:
            for i in range(6):
                vx = min_vx + i * dvx
                ev += [vx] * 20
                ew += [0.0] + [min_vth + j * dth for j in range(19)]
        raw = [min_vth + i * dth for i in range(20)]
        ev += [0.0] * 20 + [-0.5]
        ew += [max(t, 0.314) if t > 0 else min(t, -0.314) for t in raw] + [0.0]
        assert sv.tolist() == ev and sw.tolist() == ew and rot.tolist() == raw and n_fwd == (120 if forward else 0)


@pytest.mark.parametrize("seed", range(4))
def test_zero_cost_shortcut_on_a_window_answers_as_a_brute_force_check(seed):
    """nonzero_table_box + _all_free (the rollouts' shortcut, its table only around the robot): True only
    when the whole square is on the map, inside the window and zero-cost, and then exactly as a
    cell-by-cell check says; a square leaving the window is False (the caller rasterises instead)."""
    from planners._dwa_kernels import _all_free, nonzero_table_box

    rng = np.random.default_rng(seed)
    nx, ny, res, ox, oy = 60, 50, 0.05, -1.0, 2.0
    cost = np.where(rng.random((nx, ny)) < 0.02, rng.integers(1, 255, (nx, ny)), 0).astype(np.uint8)
    cost[20:40, 10:30] = 0  # a clear patch, so that True answers occur
    n_true = 0
    for _ in range(40):
        bi0, bj0 = int(rng.integers(-5, nx)), int(rng.integers(-5, ny))
        bi1, bj1 = bi0 + int(rng.integers(0, 40)), bj0 + int(rng.integers(0, 40))
        sat, ci0, cj0 = nonzero_table_box(cost, bi0, bi1, bj0, bj1)
        wi0, wj0 = max(bi0, 0), max(bj0, 0)
        wi1, wj1 = min(bi1, nx - 1), min(bj1, ny - 1)
        assert (ci0, cj0) == (wi0, wj0)
        for _ in range(30):
            x = ox + rng.uniform(-0.2, nx * res + 0.2)
            y = oy + rng.uniform(-0.2, ny * res + 0.2)
            r = rng.uniform(0.0, 0.4)
            i0, i1 = math.floor((x - r - ox) / res), math.floor((x + r - ox) / res)
            j0, j1 = math.floor((y - r - oy) / res), math.floor((y + r - oy) / res)
            inside = wi0 <= i0 and i1 <= wi1 and wj0 <= j0 and j1 <= wj1
            want = inside and not cost[i0:i1 + 1, j0:j1 + 1].any()
            got = _all_free(sat, ci0, cj0, ox, oy, res, x, y, r)
            assert got == want, (bi0, bi1, bj0, bj1, x, y, r)
            n_true += want
    assert n_true > 0
