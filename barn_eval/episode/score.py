"""The scores of one episode: the paper's and the challenge's, by the formulas of barn_eval.protocol.

The benchmark writes them into each episode row (bench.worker.make_row), the scorer recomputes them from
the rows it loads (results.scoring); both call :func:`episode_scores`.
"""

from __future__ import annotations

import math

from barn_eval import protocol as P


class ScoreError(ValueError):
    """An episode record that cannot be scored (a success without a finite time or path length)."""


def episode_scores(status: str, time_s: float, ref_path_m: float, speed: float,
                   protocol: str = "") -> tuple[float, float]:
    """(paper score, challenge score) of one episode, via barn_eval.protocol. Under ``protocol`` dynabarn
    the challenge score is run.py's own DynaBARN formula, its bug included (0.125 for every success:
    protocol.dynabarn_runpy_score); the paper score is the intended one (OT = 20 m / max speed)."""
    success = P.Status(status) == P.Status.SUCCESS
    if not success:
        return 0.0, 0.0
    if not (math.isfinite(time_s) and math.isfinite(ref_path_m) and ref_path_m > 0):
        raise ScoreError(f"a successful episode needs a finite time and a positive path length, "
                         f"got time {time_s!r}, path {ref_path_m!r}")
    challenge = (P.dynabarn_runpy_score(True, time_s) if protocol == "dynabarn"
                 else P.challenge_score(True, time_s, ref_path_m))
    return P.paper_score(True, time_s, ref_path_m, speed), challenge
