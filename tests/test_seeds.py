"""The over-seeds report of DRL-NSUO against IPAPRec (barn_eval.results.seeds), on hand-made episodes."""

import math

import pytest

from barn_eval.results.scoring import Episode
from barn_eval.results.seeds import (
    SeedsError,
    find_runs,
    mean_t_interval,
    paired_over_seeds,
    seed_rows,
    table_md,
)


def _ep(planner, status, world, contact="", vc=float("nan"), speed=0.5, world_set="corner"):
    return Episode(planner=planner, speed=speed, world_set=world_set, world=world, run=0, seed=world, status=status,
                   time_s=10.0, ref_path_m=10.0, ot_s=5.0, score=0.0, score_challenge=0.0, distance_m=5.0,
                   min_clearance_m=0.1, mean_change_rate=1.0, planner_ms_mean=0.0, error="", scenario="env2",
                   contact=contact, region_change_rate=vc)


def _corner(agent, hits, vcs):
    return [_ep(agent, "collision" if h else "success", i, "moving" if h else "", vc)
            for i, (h, vc) in enumerate(zip(hits, vcs))]


def test_mean_t_interval_by_hand():
    m, lo, hi = mean_t_interval([0.1, 0.2, 0.3])
    half = 4.303 * 0.1 / math.sqrt(3)  # t(0.975, 2) x sd / sqrt(n)
    assert m == pytest.approx(0.2) and lo == pytest.approx(0.2 - half) and hi == pytest.approx(0.2 + half)
    m1, lo1, _ = mean_t_interval([0.4])
    assert m1 == 0.4 and math.isnan(lo1)


def test_rows_and_pairs_pool_over_seeds_by_hand():
    # seed 0: A hits instances 0, 1; B hits 1, 2, 3.  seed 1: A hits 0; B hits 0, 2.
    eps = {
        ("drl_nsuo", 0, "corner"): _corner("drl_nsuo", [1, 1, 0, 0], [1.0, 1.0, 1.0, 1.0]),
        ("ipaprec", 0, "corner"): _corner("ipaprec", [0, 1, 1, 1], [1.1, 1.1, 1.1, 1.1]),
        ("drl_nsuo", 1, "corner"): _corner("drl_nsuo", [1, 0, 0, 0], [1.0, 1.0, 1.0, float("nan")]),
        ("ipaprec", 1, "corner"): _corner("ipaprec", [1, 0, 1, 0], [1.2, 1.2, 1.2, 1.2]),
        ("drl_nsuo", 0, "paper"): [_ep("drl_nsuo", s, i, world_set="barn_real")
                                    for i, s in enumerate(["success"] * 3 + ["collision"])],
    }
    rows = {(r.agent, r.seed): r for r in seed_rows(eps)}
    r = rows[("drl_nsuo", 0)]
    assert (r.corner_n, r.corner_moving, r.corner_sr) == (4, 2, 0.5)
    assert (r.paper_sr, r.paper_cr) == (0.75, 0.25)
    assert rows[("drl_nsuo", 1)].corner_vc == pytest.approx(1.0)  # the nan instance left out
    c = paired_over_seeds(eps, 0.5)
    # pairs: seed 0 (A,B) = (1,0) (1,1) (0,1) (0,1); seed 1 = (1,1) (0,0) (0,1) (0,0)
    assert c["pairs"] == 8 and c["hits_a"] == 3 and c["hits_b"] == 5
    assert (c["only_a"], c["only_b"]) == (1, 3)
    assert c["p"] == pytest.approx(2 * (1 + 4) / 16)  # exact McNemar on 1 vs 3 discordant pairs: 0.625
    assert c["dvc"] == pytest.approx((4 * -0.1 + 3 * -0.2) / 7)
    text = table_md(eps)
    assert "| drl_nsuo | 0 | 0.5 m/s | 4 | 2 / 4 | 50.0 |" in text
    assert "not shown lower than IPAPRec's (3 against 5 of 8 paired instances, McNemar p = 0.625)" in text
    assert text == table_md(eps)  # a pure function (fixed bootstrap state)


def test_an_empty_folder_names_what_it_wants(tmp_path):
    with pytest.raises(SeedsError, match="seed<N>/<protocol>"):
        find_runs(tmp_path)


def test_rate_intervals_stay_in_0_100():
    from barn_eval.results.seeds import _ci_pct

    m, lo, hi = mean_t_interval([0.0, 0.5])  # the t interval runs far below 0 and above 1
    assert lo < 0 and hi > 1
    assert _ci_pct(m, lo, hi) == "25.0 [0.0, 100.0]"
