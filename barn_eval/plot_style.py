"""What every result figure shares: labels, units, planner styles and the matplotlib set-up."""

from __future__ import annotations

import os
from pathlib import Path

from barn_eval.paper_table import PAPER_ROWS, gazebo_trained_base, method_name
from barn_eval.scoring import Results

RATE_KEYS = (("success", "SR", "#2e7d32"), ("collision", "CR", "#c62828"), ("timeout", "TO", "#f9a825"))
METRICS = ("distance_to_closest_obstacle", "average_visibility", "dispersion", "characteristic_dimension",
           "tortuosity")
# axis labels with the units of barn_eval/metrics.py (C-space grid cells of protocol.CELL_SIZE m)
METRIC_LABELS = {
    "distance_to_closest_obstacle": "distance to closest obstacle [cells]",
    "average_visibility": "average visibility [cells]",
    "dispersion": "dispersion [changes in 16 rays]",
    "characteristic_dimension": "characteristic dimension [cells]",
    "tortuosity": "tortuosity [1] (arc / chord)",
}
DIFFICULTY_BINS = 4  # quantile bins of the benchmarked worlds per metric
CHANGE_RATE_PAIR = ("drl_nsuo", "dwa")  # preferred planners of the change-rate figure
PAPER_DPI = 200  # rates, trajectories, success vs difficulty

# Labels where a barn-eval planner is not the paper's method of the same name.
DISPLAY_NAMES = {"drl_vo": "DRL-VO-style"}
NOT_THE_PAPERS = {"drl_vo"}  # its Table I row is another planner's (the real DRL-VO)


# One style per planner in every figure (Okabe-Ito colours, none shared with the reference path); widths
# fall in drawing order and dashes leave gaps, so no planner hides another one drawn before it.
REF_PATH_STYLE = {"color": "#bdbdbd", "lw": 5.0, "alpha": 0.9, "solid_capstyle": "round", "zorder": 3}
PLANNER_STYLES = {
    "dwa": {"color": "#0072B2", "ls": "-", "lw": 2.8, "marker": "o"},
    "fast_dwa": {"color": "#E69F00", "ls": (0, (5, 2.5)), "lw": 2.0, "marker": "s"},
    "eband": {"color": "#CC79A7", "ls": (0, (7, 2, 1.5, 2)), "lw": 1.8, "marker": "^"},
    "e2e": {"color": "#D55E00", "ls": (0, (1.5, 1.5)), "lw": 1.7, "marker": "v"},
    "drl_vo": {"color": "#56B4E9", "ls": (0, (4, 1.5, 1.5, 1.5, 1.5, 1.5)), "lw": 1.6, "marker": "D"},
    "drl_nsuo": {"color": "#009E73", "ls": "-", "lw": 1.4, "marker": "P"},
    "ipaprec": {"color": "#000000", "ls": (0, (3, 1.5)), "lw": 1.0, "marker": "X"},
}
_EXTRA_STYLES = (  # planners beyond the built-ins, in order
    {"color": "#7f3c8d", "ls": (0, (2, 1, 2, 3)), "marker": "h"},
    {"color": "#6b4c2a", "ls": (0, (6, 1)), "marker": "*"},
    {"color": "#3969ac", "ls": (0, (1, 3)), "marker": "p"},
)
OBSTACLE_MUTED = "#505050"
BOX_MUTED = "#cdb891"  # the containment box: apart from the grey reference path


def display_name(planner: str) -> str:
    """The name a figure prints: the paper's method name, but DRL-VO-style for the DRL-VO-style planner,
    and "(gz-trained)" after a planner whose weights were trained under the gazebo profile."""
    base = gazebo_trained_base(planner)
    if base is not None:
        return display_name(base) + " (gz-trained)"
    return DISPLAY_NAMES.get(planner, method_name(planner))


def table_order(planners) -> list[str]:
    """Planners in the paper's Table I order (a gazebo-trained variant right after its planner), then the
    others alphabetically."""
    methods = [r.method for r in PAPER_ROWS]

    def key(p):
        base = gazebo_trained_base(p)
        m = method_name(base or p)
        return (methods.index(m), base is not None, p) if m in methods else (len(methods), base is not None, p)

    return sorted(planners, key=key)


def planner_styles(planners) -> dict[str, dict]:
    """A distinct style (color, ls, lw, marker) per planner: the built-ins' fixed ones, then extras."""
    out, extra = {}, 0
    ordered = table_order(planners)
    for p in ordered:
        base = gazebo_trained_base(p)
        if p in PLANNER_STYLES:
            out[p] = dict(PLANNER_STYLES[p])
        elif base is not None:  # its planner's colour and marker, a thin dotted line
            out[p] = {**PLANNER_STYLES[base], "ls": (0, (1, 1)), "lw": 1.0}
        else:
            st = _EXTRA_STYLES[extra % len(_EXTRA_STYLES)]
            out[p] = {"lw": 1.2, **st, "color": f"C{extra % 10}" if extra >= len(_EXTRA_STYLES) else st["color"]}
            extra += 1
    return out


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, dpi: int = 120) -> Path:
    tmp = path.with_name("." + path.name + f".{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=dpi, metadata={"Software": None, "Creation Time": None})
    os.replace(tmp, path)
    _plt().close(fig)
    return path


def _n_text(ns: list[int]) -> str:
    ns = sorted(set(ns))
    return f"N = {ns[0]}" if len(ns) == 1 else f"N = {ns[0]}-{ns[-1]}"


def _set_text(results: Results) -> str:
    names = sorted({m.get("world_set", {}).get("name", "?") for m in results.runs})
    return ", ".join(names) if names else "?"
