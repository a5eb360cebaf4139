"""The protocol module: frame mappings, path length, score formulas against hand computations."""

import math

import numpy as np
import pytest

from barn_eval import protocol as P


def test_field_and_path_frames_match_the_challenge():
    x, y = P.field_cell_center(0, 0)
    assert (x, y) == pytest.approx((-4.425, 5.175))
    x, y = P.field_cell_center(29, 29)
    assert (x, y) == pytest.approx((-4.425 + 0.15 * 29, 5.175 + 0.15 * 29))
    # the challenge's run.py maps path cells with x = 0.15 r - 4.575, y = 0.15 c + 5.075
    x, y = P.path_cell_to_world(26, 0)
    assert (x, y) == pytest.approx((0.15 * 26 - 4.575, 5.075))


def test_reference_path_prepends_start_and_appends_goal():
    cells = np.array([[15, 0], [15, 29]])
    pts = P.reference_path_world(cells)
    assert pts.shape == (4, 2)
    assert tuple(pts[0]) == pytest.approx(P.START_POSE[:2])
    assert tuple(pts[-1]) == pytest.approx(P.GOAL_XY)
    # hand computation: start (-2.25, 3) -> (-2.325, 5.075) -> (-2.325, 9.425) -> goal (-2.25, 13)
    expect = math.hypot(0.075, 2.075) + 4.35 + math.hypot(0.075, 3.575)
    assert P.path_length(pts) == pytest.approx(expect, abs=1e-12)


@pytest.mark.parametrize(
    "t, expect",
    [
        (5.0, 10 / 0.5 / (2 * 20)),  # faster than 2 OT -> clipped to 2 OT: score 0.5
        (40.0, 0.5),  # exactly 2 OT
        (80.0, 20 / 80),  # between the clips: OT / AT
        (500.0, 1 / 8),  # slower than 8 OT -> clipped: 0.125
    ],
)
def test_paper_score_clips_at_2_and_8_ot(t, expect):
    # path 10 m at 0.5 m/s: OT = 20 s
    assert P.paper_score(True, t, 10.0, 0.5) == pytest.approx(expect)


def test_failure_scores_zero_and_challenge_uses_2_mps():
    assert P.paper_score(False, 30.0, 10.0, 0.5) == 0.0
    # OT = 12 / 2 = 6 s; AT 30 s lies in [12, 48] -> 6 / 30
    assert P.challenge_score(True, 30.0, 12.0) == pytest.approx(0.2)
    with pytest.raises(ValueError, match="positive"):
        P.optimal_time(10.0, 0.0)
