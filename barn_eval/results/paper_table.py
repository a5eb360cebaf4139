"""The DRL-NSUO paper's Table I: the one home of its reported numbers.

Values as printed in the paper (BARN, 100 worlds, Gazebo): per method and
maximal speed (m/s) the metric (mean BARN score), SR, CR and TO in percent, and
whether the method is DRL-based and uses a global path. E2E was trained on the
test environments.
"""

from __future__ import annotations

from dataclasses import dataclass

from barn_eval.results.planner_meta import planner_meta


@dataclass(frozen=True)
class PaperCell:
    metric: float  # mean score
    sr: float  # success rate, %
    cr: float  # collision rate, %
    to: float  # timeout rate, %


@dataclass(frozen=True)
class PaperRow:
    method: str  # as printed in the paper
    cells: dict  # speed (m/s) -> PaperCell
    drl: bool  # DRL-based
    global_path: bool  # uses a global path


PAPER_ROWS: tuple[PaperRow, ...] = (
    PaperRow("DWA", {0.5: PaperCell(0.2354, 55.0, 9.0, 36.0), 1.0: PaperCell(0.2070, 43.0, 26.0, 31.0)},
             False, True),
    PaperRow("Fast-DWA", {0.5: PaperCell(0.2471, 55.6, 11.1, 33.3), 1.0: PaperCell(0.2095, 44.0, 23.0, 33.0)},
             False, True),
    PaperRow("E-Band", {0.5: PaperCell(0.3244, 65.0, 8.0, 27.0), 1.0: PaperCell(0.2250, 45.0, 7.0, 48.0)},
             False, True),
    PaperRow("E2E", {0.5: PaperCell(0.2520, 53.0, 42.0, 5.0), 1.0: PaperCell(0.3439, 69.0, 27.0, 4.0)},
             True, False),
    PaperRow("DRL-VO", {0.5: PaperCell(0.4444, 88.9, 8.1, 3.0), 1.0: PaperCell(0.4301, 86.1, 10.9, 3.0)},
             True, True),
    PaperRow("DRL-NSUO", {0.5: PaperCell(0.4685, 94.0, 3.0, 3.0), 1.0: PaperCell(0.4474, 91.0, 4.0, 5.0)},
             True, False),
)
PAPER_SPEEDS = (0.5, 1.0)  # m/s
PAPER_NOTE = ("Paper: E2E was trained on the test environments. barn-eval: the learned planners (E2E, "
              "DRL-VO-style, DRL-NSUO, IPAPRec) were trained on worlds/train (DRL-NSUO and IPAPRec also in random "
              "10 x 10 m rooms), disjoint from the test set "
              "worlds/barn300 but from the same generator; DRL-VO here is a DRL-VO-style planner trained "
              "by barn-eval (see planners/drl_vo/README.md).")

_TRAINED = ("Paper: E2E was trained on the test environments. barn-eval: the learned planners (E2E, "
            "DRL-VO-style, DRL-NSUO, IPAPRec) were trained on worlds/train (DRL-NSUO and IPAPRec also in random "
            "10 x 10 m rooms), ")
_DRL_VO = "DRL-VO here is a DRL-VO-style planner trained by barn-eval (see planners/drl_vo/README.md)."


def paper_note(world_sets) -> str:
    """The table's note on what the learned planners saw, for the test sets the results were run on."""
    names = sorted(set(world_sets))
    if names == ["barn300"] or not names:
        return PAPER_NOTE
    if names == ["barn_real"]:
        return (_TRAINED + "generated worlds; the test set worlds/barn_real is the real BARN dataset, "
                "which none of them saw (their trainers refuse it by content hash); " + _DRL_VO)
    return (_TRAINED + "generated worlds; test set(s) here: " + ", ".join(names) + " (trainers refuse "
            "worlds/barn300 and worlds/barn_real by content hash); " + _DRL_VO)


def method_name(planner: str) -> str:
    """The paper's method of a planner (its class's ``paper_method``); a variant's is its planner's."""
    return planner_meta(planner).method


def paper_row(method: str) -> PaperRow | None:
    for r in PAPER_ROWS:
        if r.method == method:
            return r
    return None


def speed_text(s: float) -> str:
    """0.5 -> '0.5', 1.0 -> '1.0' (as the paper prints speeds)."""
    return f"{s:.1f}" if abs(s * 10 - round(s * 10)) < 1e-9 else f"{s:g}"
