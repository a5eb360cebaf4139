"""worlds compare: the KS test against slow exact oracles and known values; the report; bad input."""

import itertools
import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from barn_eval.cli import main
from barn_eval.worlds import compare as C
from barn_eval.worlds.world import WorldError, WorldSet

ROOT = Path(__file__).resolve().parent.parent


# ----------------------------------------------------------------------------
# The KS statistic
# ----------------------------------------------------------------------------
def _slow_d(a, b) -> Fraction:
    """max |F_a - F_b| evaluated at every pooled value, in fractions (the oracle)."""
    best = Fraction(0)
    for x in set(a) | set(b):
        fa = Fraction(sum(v <= x for v in a), len(a))
        fb = Fraction(sum(v <= x for v in b), len(b))
        best = max(best, abs(fa - fb))
    return best


def test_statistic_by_hand():
    assert C.ks_statistic([1, 2, 3], [4, 5]) == 1.0  # disjoint samples
    assert C.ks_statistic([1, 2, 3], [1, 2, 3]) == 0.0
    # after 1: 1/3 - 0; after 2: 1 - 1/2 = 1/2 (both 2s of a step with the 2 of b); after 3: 0
    assert C.ks_statistic([1, 2, 2], [2, 3]) == 0.5
    assert C.ks_k([1, 2, 2], [2, 3]) == 3  # m n D = 3 * 2 * 1/2
    # a = [0.1, 0.4, 0.7], b = [0.2, 0.3, 0.5, 0.9]: gaps 1/3, 1/12, 1/6 (after 0.3: 1/3 - 1/2), ...
    assert C.ks_statistic([0.1, 0.4, 0.7], [0.2, 0.3, 0.5, 0.9]) == pytest.approx(1 / 3)


def test_statistic_matches_the_oracle_on_random_tied_samples():
    rng = np.random.default_rng(0)
    for _ in range(200):
        m, n = rng.integers(1, 12, 2)
        a = list(rng.integers(0, 6, m))  # many ties
        b = list(rng.integers(0, 6, n))
        assert C.ks_k(a, b) == _slow_d(a, b) * m * n


# ----------------------------------------------------------------------------
# The exact p-value
# ----------------------------------------------------------------------------
def _slow_exact(m, n):
    """{K: P(m n D >= K)} by enumerating every arrangement of m + n distinct ranks (the oracle)."""
    counts = {}
    ranks = range(m + n)
    combos = list(itertools.combinations(ranks, m))
    for pos in combos:
        a = list(pos)
        b = [r for r in ranks if r not in pos]
        k = C.ks_k(a, b)
        counts[k] = counts.get(k, 0) + 1
    total = len(combos)
    return {k: Fraction(sum(c for kk, c in counts.items() if kk >= k), total) for k in counts}


@pytest.mark.parametrize("m,n", [(1, 1), (2, 2), (3, 4), (4, 3), (5, 5), (2, 7), (6, 4), (7, 8)])
def test_exact_pvalue_equals_enumeration(m, n):
    for k, p in _slow_exact(m, n).items():
        assert C.ks_exact_fraction(m, n, k) == p, (m, n, k)
    assert C.ks_exact_fraction(m, n, 0) == 1


def test_exact_pvalue_by_hand():
    # m = n = 2: 6 arrangements; D = 1 for aabb and bbaa only -> P(D >= 1) = 1/3; D >= 1/2 always
    assert C.ks_exact_fraction(2, 2, 4) == Fraction(1, 3)
    assert C.ks_exact_fraction(2, 2, 2) == 1
    assert C.ks_pvalue_exact(2, 2, 1.0) == pytest.approx(1 / 3)
    # m = 1, n = 3: D = 1 when the single a value is first or last: 2 of 4
    assert C.ks_exact_fraction(1, 3, 3) == Fraction(1, 2)


def _gnedenko_korolyuk(n, h):
    """P(D_nn >= h / n) = 2 sum_j (-1)^(j+1) C(2n, n - j h) / C(2n, n) (closed form for m = n)."""
    s = sum((-1) ** (j + 1) * math.comb(2 * n, n - j * h) for j in range(1, n // h + 1))
    return Fraction(2 * s, math.comb(2 * n, n))


@pytest.mark.parametrize("n,h", [(10, 3), (50, 7), (300, 12), (300, 15), (300, 21), (300, 40)])
def test_exact_pvalue_equals_the_closed_form_for_equal_sizes(n, h):
    assert C.ks_exact_fraction(n, n, h * n) == _gnedenko_korolyuk(n, h)


# ----------------------------------------------------------------------------
# The asymptotic p-value
# ----------------------------------------------------------------------------
def test_kolmogorov_distribution_known_values():
    # the classical critical values of sqrt(n) D: K(1.2238) = 0.90, K(1.3581) = 0.95, K(1.6276) = 0.99
    assert C.kolmogorov_sf(1.2238) == pytest.approx(0.10, abs=2e-4)
    assert C.kolmogorov_sf(1.3581) == pytest.approx(0.05, abs=2e-4)
    assert C.kolmogorov_sf(1.6276) == pytest.approx(0.01, abs=2e-4)
    assert C.kolmogorov_sf(0.5) == pytest.approx(1 - 0.036055, abs=1e-5)  # K(0.5) = 0.036055
    assert C.kolmogorov_sf(0.0) == 1.0 and 0 < C.kolmogorov_sf(10.0) < 1e-80  # 2 exp(-200)
    # the two series agree where they meet
    for x in (0.9, 0.99, 1.0, 1.01, 1.1):
        theta = 1 - math.sqrt(2 * math.pi) / x * sum(
            math.exp(-((2 * k - 1) ** 2) * math.pi**2 / (8 * x * x)) for k in range(1, 30))
        alt = 2 * sum((-1) ** (k - 1) * math.exp(-2 * k * k * x * x) for k in range(1, 100))
        assert theta == pytest.approx(alt, abs=1e-12)
        assert C.kolmogorov_sf(x) == pytest.approx(alt, abs=1e-12)
    xs = np.linspace(0.05, 3, 200)
    assert np.all(np.diff([C.kolmogorov_sf(x) for x in xs]) <= 0)


def test_asymptotic_approaches_exact_for_large_samples():
    for k in (15, 20, 25, 30):
        d = k / 300
        assert C.ks_pvalue_asymptotic(300, 300, d) == pytest.approx(
            C.ks_pvalue_exact(300, 300, d), abs=0.01)


def test_ks_2samp_end_to_end():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=40), rng.normal(size=50)
    r = C.ks_2samp(a, b)
    assert r.d == float(_slow_d(list(a), list(b)))
    assert r.p == r.p_exact == C.ks_pvalue_exact(40, 50, k=C.ks_k(a, b))
    shifted = C.ks_2samp(a, b + 2.0)
    assert shifted.p < 1e-6 < r.p
    with pytest.raises(ValueError, match="empty"):
        C.ks_2samp([], [1.0])
    with pytest.raises(ValueError, match="non-finite"):
        C.ks_2samp([1.0, np.nan], [1.0])


# ----------------------------------------------------------------------------
# Sets, report, CLI
# ----------------------------------------------------------------------------
def test_world_statistics_of_a_real_world():
    w = WorldSet.open(ROOT / "worlds" / "barn_real").load(120)
    s = C.world_statistics(w)
    assert s["fill"] == pytest.approx(269 / 900)  # the 0.299
    assert s["cylinders"] == len(w.cylinders) and s["path_length"] == w.path_length
    assert list(s) == [k for k, _, _ in C.STATISTICS]


def test_compare_of_a_set_with_itself_is_identical():
    ws = WorldSet.open(ROOT / "worlds" / "barn_real_sample")
    c = C.compare_sets(ws, ws.ids, ws, ws.ids)
    for r in c.rows:
        assert r.ks.d == 0.0 and r.ks.p == 1.0
        assert r.a.mean() == r.b.mean()


@pytest.mark.slow
def test_committed_report_reproduces(tmp_path, capsys):
    out = tmp_path / "worlds_compare.md"
    assert main(["worlds", "compare", "barn_real", "barn300", "--out", str(out)]) == 0
    committed = (ROOT / "results" / "worlds_compare.md").read_text()
    fresh = out.read_text().replace(str(out), "results/worlds_compare.md")
    assert fresh == committed
    png = out.with_suffix(".png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the figures: p between 0.44 and 0.97 on every statistic
    ws_a, ws_b = WorldSet.open(ROOT / "worlds" / "barn_real"), WorldSet.open(ROOT / "worlds" / "barn300")
    c = C.compare_sets(ws_a, ws_a.ids, ws_b, ws_b.ids)
    ps = [r.ks.p for r in c.rows]
    assert 0.44 <= min(ps) and max(ps) <= 0.975
    assert len(c.rows) == 8


@pytest.mark.slow
def test_compare_refuses_an_existing_output_and_bad_sets(tmp_path, capsys):
    out = tmp_path / "c.md"
    out.write_text("mine")
    assert main(["worlds", "compare", "barn_real_sample", "barn_real_sample", "--out", str(out)]) == 2
    assert "file exists" in capsys.readouterr().err and out.read_text() == "mine"
    assert main(["worlds", "compare", "barn_real_sample", "barn_real_sample", "--out", str(out), "--force"]) == 0
    assert out.read_text().startswith("# World sets compared")
    assert main(["worlds", "compare", "barn_real_sample", "barn300", "--out", str(tmp_path / "c.txt")]) == 2
    assert "give a .md file" in capsys.readouterr().err


@pytest.mark.parametrize("a,b,msg", [
    ("no_such_set", "barn300", "unknown world set 'no_such_set'"),
    ("barn300", "no_such_set", "unknown world set 'no_such_set'"),
    ("barn300:5", "barn_real", "barn300:5: 1 world(s); worlds compare needs at least 2"),
    ("barn300", "barn_real:7", "barn_real:7: 1 world(s)"),
    ("barn300:999", "barn_real", "unknown world id 999"),
])
def test_bad_input_exits_2_with_the_reason(tmp_path, capsys, a, b, msg):
    out = tmp_path / "c.md"
    assert main(["worlds", "compare", a, b, "--out", str(out)]) == 2
    assert msg in capsys.readouterr().err
    assert not out.exists() and not out.with_suffix(".png").exists()


def test_a_set_folder_with_one_world_exits_2(tmp_path, capsys):
    from barn_eval.worlds.world import write_world_set

    one = WorldSet.open(ROOT / "worlds" / "barn300").load(3)
    write_world_set(tmp_path / "one", {3: one}, {"name": "one"})
    assert main(["worlds", "compare", str(tmp_path / "one"), "barn300"]) == 2
    assert "one: 1 world(s)" in capsys.readouterr().err
    with pytest.raises(WorldError, match="at least 2"):
        C.compare_worlds([one], [one, one])
