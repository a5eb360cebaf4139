"""The five difficulty metrics on hand-computed cases, and the normalisation."""

import math

import numpy as np
import pytest

from barn_eval.worlds import metrics as M


def test_distance_map_hand_case_and_brute_force():
    g = np.zeros((3, 3), dtype=bool)
    g[0, 0] = True
    d = M.distance_map(g)
    assert d[0, 0] == 0
    assert d[2, 2] == pytest.approx(math.sqrt(8))
    assert d[1, 2] == pytest.approx(math.sqrt(5))
    assert d[0, 1] == 1
    rng = np.random.default_rng(2)
    for _ in range(50):
        g = rng.random((int(rng.integers(1, 20)), int(rng.integers(1, 20)))) < 0.15
        if not g.any():
            continue
        obs = np.argwhere(g)
        rr, cc = np.mgrid[0 : g.shape[0], 0 : g.shape[1]]
        ref = np.sqrt(
            ((rr.reshape(-1, 1) - obs[:, 0]) ** 2 + (cc.reshape(-1, 1) - obs[:, 1]) ** 2).min(1)
        )
        assert np.array_equal(M.distance_map(g), ref.reshape(g.shape))


def test_distance_map_without_obstacles_uses_barn_fallback():
    assert np.all(M.distance_map(np.zeros((7, 5), dtype=bool)) == 3.0)


def test_visibility_hand_case():
    g = np.zeros((3, 3), dtype=bool)
    # centre: every direction sees itself and one more cell before the edge
    assert M.cell_visibility(g, 1, 1) == pytest.approx((4 * 2 + 4 * 2 * math.sqrt(2)) / 8)
    g[1, 2] = True  # blocks the +col direction after the cell itself
    assert M.cell_visibility(g, 1, 1) == pytest.approx((3 * 2 + 1 + 4 * 2 * math.sqrt(2)) / 8)
    # corner (0,0) of the free 3x3: right 3, down 3, down-right 3 sqrt 2; the 5 directions
    # off the map see only the cell itself: 1 (orthogonal, twice) or sqrt 2 (diagonal, three times)
    g = np.zeros((3, 3), dtype=bool)
    expect = (3 + 3 + 3 * math.sqrt(2) + 2 * 1 + 3 * math.sqrt(2)) / 8
    assert M.cell_visibility(g, 0, 0) == pytest.approx(expect)


def test_dispersion_hand_cases():
    g = np.zeros((7, 7), dtype=bool)
    assert M.cell_dispersion(g, 3, 3) == 0  # nothing within reach
    g[3, 4] = True  # only the +col ray is blocked: two changes around the circle
    assert M.cell_dispersion(g, 3, 3) == 2
    g[3, 2] = True  # and the -col ray: four changes
    assert M.cell_dispersion(g, 3, 3) == 4
    g2 = np.zeros((7, 7), dtype=bool)
    g2[5, 4] = True  # knight ray (1, 2)? no: (2, 1) from (3,3) lands on (5,4) at its first step
    assert M.cell_dispersion(g2, 3, 3) == 2
    g3 = np.zeros((7, 7), dtype=bool)
    g3[3, 6] = True  # 3 cells away on +col: inside radius 3
    assert M.cell_dispersion(g3, 3, 3) == 2
    g4 = np.zeros((9, 9), dtype=bool)
    g4[4, 8] = True  # 4 cells away: outside radius 3
    assert M.cell_dispersion(g4, 4, 4) == 0
    assert M.cell_dispersion(g, 3, 4) == -1  # on an obstacle


def test_characteristic_dimension_hand_case():
    g = np.zeros((5, 5), dtype=bool)
    g[0, :] = True
    g[4, :] = True
    # horizontal: 2 + 2 = 4; vertical: 1 + 1 = 2; diagonals: (1 + 1) * sqrt 2 each
    assert M.cell_characteristic_dimension(g, 2, 2) == pytest.approx(2.0)
    g[2, 3] = True
    # horizontal now 2 (left only)
    assert M.cell_characteristic_dimension(g, 2, 2) == pytest.approx(2.0)
    g[1, 2] = True  # vertical 1
    assert M.cell_characteristic_dimension(g, 2, 2) == pytest.approx(1.0)
    assert M.cell_characteristic_dimension(g, 0, 0) == -1.0


def test_tortuosity_hand_cases():
    assert M.tortuosity([(0, 0), (0, 5)]) == 1.0
    assert M.tortuosity([(0, 0), (0, 3), (4, 3)]) == pytest.approx(7 / 5)
    assert math.isnan(M.tortuosity([(1, 1), (1, 1)]))


def test_path_metrics_average_over_the_cells():
    g = np.zeros((5, 5), dtype=bool)
    g[0, :] = True
    g[4, :] = True
    path = [(2, 0), (2, 1), (2, 2), (2, 3), (2, 4)]
    m = M.path_metrics(g, path)
    assert m["distance_to_closest_obstacle"] == pytest.approx(2.0)
    assert m["tortuosity"] == pytest.approx(1.0)
    vis = [M.cell_visibility(g, *c) for c in path]
    assert m["average_visibility"] == pytest.approx(np.mean(vis))
    # centre cell by hand: +-col 3 cells each (incl. itself), +-row 2 each, diagonals 2 * sqrt 2 each
    assert M.cell_visibility(g, 2, 2) == pytest.approx((3 + 3 + 2 + 2 + 4 * 2 * math.sqrt(2)) / 8)
    cd = [M.cell_characteristic_dimension(g, *c) for c in path]
    # (2,0): horizontal 0 + 4, vertical 1 + 1, each diagonal (1 + 0) sqrt 2 -> sqrt 2
    assert cd[0] == pytest.approx(math.sqrt(2))
    assert cd[2] == pytest.approx(2.0)
    assert m["characteristic_dimension"] == pytest.approx(np.mean(cd))
    assert set(m) == set(M.METRIC_NAMES)


def test_path_metrics_rejects_bad_paths():
    g = np.zeros((5, 5), dtype=bool)
    with pytest.raises(ValueError, match="outside"):
        M.path_metrics(g, [(0, 0), (5, 0)])
    with pytest.raises(ValueError, match="no cells"):
        M.path_metrics(g, np.zeros((0, 2)))


def test_normalise_z_scores():
    raw = [{k: v for k in M.METRIC_NAMES} for v in (1.0, 2.0, 3.0)]
    raw[0]["tortuosity"] = raw[1]["tortuosity"] = raw[2]["tortuosity"] = 1.5  # no spread
    out = M.normalise(raw)
    z = math.sqrt(3 / 2)  # population std of (1, 2, 3) is sqrt(2/3)
    assert out[0]["norm_dispersion"] == pytest.approx(-z)
    assert out[1]["norm_dispersion"] == pytest.approx(0.0)
    assert out[2]["norm_dispersion"] == pytest.approx(z)
    assert all(o["norm_tortuosity"] == 0.0 for o in out)
    full = M.with_normalised(raw)
    assert full[2]["dispersion"] == 3.0 and full[2]["norm_dispersion"] == pytest.approx(z)
