"""The scorer: score per episode, Wilson and bootstrap intervals, summaries, paired comparisons, loading rules."""

import itertools
import json
import math

import numpy as np
import pytest

from barn_eval import protocol as P
from barn_eval.bench.config import BenchmarkError, EpisodeKey
from barn_eval.bench.files import COLUMNS, write_episode_file
from barn_eval.bench.worker import make_row
from barn_eval.results.scoring import (
    Episode,
    Results,
    bootstrap_ci,
    episode_scores,
    load_results,
    mcnemar_exact,
    paired,
    per_world,
    summarize,
    wilson,
)


# --------------------------------------------------------------------------- score per episode
@pytest.mark.parametrize(
    "status, t, speed, paper, challenge",
    [
        # path 10 m. Paper OT = 10 / speed; challenge OT = 10 / 2 = 5 s.
        ("success", 30.0, 0.5, 20 / 40, 5 / 30),  # paper: 30 < 2 OT = 40 -> clipped to 40
        ("success", 100.0, 0.5, 20 / 100, 5 / 40),  # challenge: 100 > 8 OT = 40 -> clipped to 40
        ("success", 200.0, 0.5, 20 / 160, 5 / 40),  # paper: 200 > 8 OT = 160 -> clipped
        ("success", 5.0, 1.0, 10 / 20, 5 / 10),  # both clipped at 2 OT
        ("success", 35.0, 1.0, 10 / 35, 5 / 35),  # paper inside the clip range; challenge 35 < 40
        ("collision", 30.0, 0.5, 0.0, 0.0),
        ("timeout", 100.0, 1.0, 0.0, 0.0),
        ("error", float("nan"), 1.0, 0.0, 0.0),
    ],
)
def test_episode_scores_match_hand_computation(status, t, speed, paper, challenge):
    s, c = episode_scores(status, t, 10.0, speed)
    assert s == pytest.approx(paper, abs=1e-15)
    assert c == pytest.approx(challenge, abs=1e-15)


def test_success_without_a_finite_time_is_refused():
    with pytest.raises(BenchmarkError, match="finite time"):
        episode_scores("success", float("nan"), 10.0, 0.5)


def test_rows_carry_both_scores_and_ot():
    row = make_row(EpisodeKey("p", 0.5, "s", 3, 0), 7, 10.0, status="success", time_s=100.0, distance_m=11.0,
                   min_clearance_m=0.2, mean_change_rate=1.0, planner_ms_mean=1.5)
    assert list(row) == list(COLUMNS)
    assert row["ot_s"] == "20.0" and row["score"] == "0.2" and row["score_challenge"] == "0.125"


# --------------------------------------------------------------------------- intervals
def test_wilson_hand_values():
    z2 = 1.959963984540054**2
    assert wilson(0, 10) == (0.0, pytest.approx(z2 / (10 + z2)))  # 0.27753
    assert wilson(10, 10) == (pytest.approx(10 / (10 + z2)), 1.0)
    lo, hi = wilson(5, 10)
    assert (lo, hi) == (pytest.approx(0.236593, abs=1e-6), pytest.approx(0.763407, abs=1e-6))
    # 1/4 by the formula written out: centre (p + z2/2n)/(1+z2/n), half-width z sqrt(p q/n + z2/4n^2)/(1+z2/n)
    p, n = 0.25, 4
    c = (p + z2 / (2 * n)) / (1 + z2 / n)
    h = math.sqrt(z2) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    assert wilson(1, 4) == (pytest.approx(c - h), pytest.approx(c + h))
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_bootstrap_constant_and_two_point_cases():
    assert bootstrap_ci([0.3, 0.3, 0.3]) == (pytest.approx(0.3), pytest.approx(0.3))
    # two worlds with scores 0 and 1: resampled means 0, 0.5, 1 w.p. 1/4, 1/2, 1/4 -> 95 % interval [0, 1]
    assert bootstrap_ci([0.0, 1.0]) == (0.0, 1.0)


def test_bootstrap_resamples_worlds_not_episodes():
    # 2 runs x 2 worlds; world means 0 and 0.5 -> resampled means {0, .25, .5}: interval [0, 0.5].
    # (Resampling episodes instead would reach 1.0.)
    m = np.array([[0.0, 1.0], [0.0, 0.0]])
    assert bootstrap_ci(m) == (0.0, 0.5)


def test_bootstrap_matches_the_exact_bootstrap_distribution():
    x = np.array([0.0, 0.1, 0.25, 0.4, 0.5, 0.9])
    means = np.array([np.mean(c) for c in itertools.product(x, repeat=len(x))])  # all 6^6 resamples
    exact = np.quantile(means, [0.025, 0.975])
    lo, hi = bootstrap_ci(x)
    assert lo == pytest.approx(exact[0], abs=0.01)
    assert hi == pytest.approx(exact[1], abs=0.01)
    assert bootstrap_ci(x) == (lo, hi)  # fixed random state: reproducible


def test_mcnemar_exact_hand_values():
    assert mcnemar_exact(5, 0) == pytest.approx(2 / 32)
    assert mcnemar_exact(1, 4) == pytest.approx(2 * (1 + 5) / 32)  # C(5,0) + C(5,1)
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(0, 0) == 1.0


# --------------------------------------------------------------------------- summaries
def _ep(planner, world, status, t=30.0, speed=0.5, run=0, error=""):
    s, c = episode_scores(status, t, 10.0, speed)
    return Episode(planner, speed, "set", world, run, 1, status, t, 10.0, 10.0 / speed, s, c, 10.0, 0.1, 1.0, 1.0,
                   error)


def _results(eps):
    return Results(sorted(eps, key=lambda e: (e.planner, e.speed, e.world, e.run)), [], {})


def test_summary_rates_and_mean_score_by_hand():
    eps = [_ep("a", 0, "success", 30.0), _ep("a", 1, "success", 100.0), _ep("a", 2, "collision"),
           _ep("a", 3, "error", float("nan"), error="boom")]
    (s,) = summarize(_results(eps))
    assert (s.n, s.n_worlds, s.runs_per_world) == (4, 4, 1)
    assert s.rates["success"].value == 0.5 and s.rates["collision"].value == 0.25
    assert s.rates["timeout"].value == 0.0 and s.rates["error"].k == 1
    assert s.score == pytest.approx((0.5 + 0.2 + 0 + 0) / 4)
    assert s.score_challenge == pytest.approx((5 / 30 + 5 / 40) / 4)
    assert s.mean_time_success_s == pytest.approx(65.0)
    assert s.error_examples == ("boom",)
    assert s.rates["success"].ci == wilson(2, 4)


def test_mean_at_over_ot_of_the_successes_by_hand():
    # path 10 m at 0.5 m/s: OT = 20 s. Successes at 30 s, 50 s, 100 s -> AT / OT 1.5, 2.5, 5.0; the
    # collision and the timeout do not count.
    eps = [_ep("a", 0, "success", 30.0), _ep("a", 1, "success", 50.0), _ep("a", 2, "success", 100.0),
           _ep("a", 3, "collision", 12.0), _ep("a", 4, "timeout", 100.0)]
    (s,) = summarize(_results(eps))
    assert s.mean_at_ot_success == pytest.approx((1.5 + 2.5 + 5.0) / 3)
    assert s.successes_at_clip == 1 and not s.saturated  # only the 30 s run is at most 2 OT = 40 s
    # every success at most 2 OT (40 s and exactly 40 s): each scores 0.5, Metric = SR / 2
    fast = [_ep("b", 0, "success", 25.0), _ep("b", 1, "success", 40.0), _ep("b", 2, "collision", 3.0)]
    (f,) = summarize(_results(fast))
    assert f.mean_at_ot_success == pytest.approx((1.25 + 2.0) / 2)
    assert f.saturated and f.score == pytest.approx(f.rates["success"].value / 2)
    # no success: no mean, never saturated
    (n,) = summarize(_results([_ep("c", 0, "collision", 3.0)]))
    assert math.isnan(n.mean_at_ot_success) and not n.saturated


def test_paired_comparison_on_common_episodes():
    eps = [_ep("a", 0, "success", 30.0), _ep("a", 1, "success", 100.0), _ep("a", 2, "collision"),
           _ep("b", 0, "collision"), _ep("b", 1, "success", 30.0), _ep("b", 2, "collision"),
           _ep("b", 9, "success", 30.0)]  # world 9 only b ran: not compared
    (p,) = paired(_results(eps))
    assert (p.a, p.b, p.n) == ("a", "b", 3)
    assert p.mean_diff == pytest.approx((0.5 + (0.2 - 0.5) + 0) / 3)
    assert (p.a_only_success, p.b_only_success) == (1, 0)
    assert p.p_mcnemar == 1.0


def test_per_world_breakdown():
    eps = [_ep("a", 0, "success", 30.0, run=0), _ep("a", 0, "timeout", 100.0, run=1)]
    (r,) = per_world(_results(eps))
    assert (r.runs, r.successes, r.timeouts, r.mean_score) == (2, 1, 1, pytest.approx(0.25))


# --------------------------------------------------------------------------- loading rules
def _write_dir(d, rows, version=P.METRIC_VERSION):
    d.mkdir(parents=True, exist_ok=True)
    write_episode_file(d / "episodes.csv", rows)
    (d / "run.json").write_text(json.dumps({"metric_version": version, "planners": {}, "config": {}}))


def _row(planner="a", world=0, status="success", t=30.0):
    return make_row(EpisodeKey(planner, 0.5, "set", world, 0), 1, 10.0, status=status, time_s=t, distance_m=1.0,
                    min_clearance_m=0.1, mean_change_rate=1.0, planner_ms_mean=1.0)


def test_load_refuses_another_metric_version(tmp_path):
    _write_dir(tmp_path / "old", [_row()], version="barn-eval-score-v0")
    with pytest.raises(BenchmarkError, match="metric version 'barn-eval-score-v0'"):
        load_results([tmp_path / "old"])


def test_load_refuses_the_same_episode_twice(tmp_path):
    _write_dir(tmp_path / "a", [_row()])
    _write_dir(tmp_path / "b", [_row()])
    with pytest.raises(BenchmarkError, match="in both"):
        load_results([tmp_path / "a", tmp_path / "b"])


def test_load_refuses_a_score_that_does_not_match_the_formula(tmp_path):
    row = _row()
    row["score"] = "0.9"
    _write_dir(tmp_path / "x", [row])
    with pytest.raises(BenchmarkError, match="differs from the formula"):
        load_results([tmp_path / "x"])


def test_load_merges_two_folders_of_different_planners(tmp_path):
    _write_dir(tmp_path / "a", [_row("a", 0), _row("a", 1, "collision")])
    _write_dir(tmp_path / "b", [_row("b", 0, "timeout", 100.0)])
    res = load_results([tmp_path / "a", tmp_path / "b"])
    assert res.planner_names == ["a", "b"] and len(res.episodes) == 3
    assert [p.n for p in paired(res)] == [1]


def test_effective_n_counts_worlds_not_runs():
    from barn_eval.results.scoring import Rate, effective_n, wilson

    # two worlds x two runs; one world always succeeds, the other never: only 2 independent outcomes
    m = np.array([[1.0, 0.0], [1.0, 0.0]])
    assert effective_n(m) == pytest.approx(2.0)
    # the same rate with runs that disagree within each world: no clustering, n_eff = n
    assert effective_n(np.array([[1.0, 0.0], [0.0, 1.0]])) == pytest.approx(4.0)
    # one run per world: the plain n
    assert effective_n(np.array([[1.0, 0.0, 1.0]])) == 3.0
    r = Rate(2, 4, effective_n(m))
    assert r.ci == wilson(1.0, 2.0)
    assert r.ci[1] - r.ci[0] > Rate(2, 4).ci[1] - Rate(2, 4).ci[0]
