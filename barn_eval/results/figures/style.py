"""What every result figure shares: labels, units, planner styles and the matplotlib set-up."""

from __future__ import annotations

import os
from pathlib import Path

from barn_eval.bench.config import profile_text
from barn_eval.results.paper_table import PAPER_ROWS
from barn_eval.results.planner_meta import VARIANT_STYLE, planner_meta, related_shade  # noqa: F401 - related_shade re-exported
from barn_eval.results.scoring import Results

RATE_KEYS = (("success", "SR", "#2e7d32"), ("collision", "CR", "#c62828"), ("timeout", "TO", "#f9a825"))
METRICS = ("distance_to_closest_obstacle", "average_visibility", "dispersion", "characteristic_dimension",
           "tortuosity")
# axis labels with the units of barn_eval/worlds/metrics.py (C-space grid cells of protocol.CELL_SIZE m)
METRIC_LABELS = {
    "distance_to_closest_obstacle": "distance to closest obstacle [cells]",
    "average_visibility": "average visibility [cells]",
    "dispersion": "dispersion [changes in 16 rays]",
    "characteristic_dimension": "characteristic dimension [cells]",
    "tortuosity": "tortuosity [1] (arc / chord)",
}
# the environment change rate of barn_eval/episode/change_rate.py as the episode loop records it (c1 = 1, c2 = 10,
# every beam, ranges clipped at the LiDAR's range_max), between the scans of consecutive control steps
CHANGE_RATE_LABEL = "change rate $v_c$ [1]"
CHANGE_RATE_DEFINITION = (r"$v_c = 1 + 10\,(S_{t+1} / S_t - 1)$, $S$ = sum of one scan's LiDAR ranges [m] (clipped at "
                          "the range max), $t$ = the planner's control steps;" "\n"
                          "dimensionless: 1 = scan unchanged, < 1 = free space shrinking, > 1 = growing")
DIFFICULTY_BINS = 4  # quantile bins of the benchmarked worlds per metric
CHANGE_RATE_PAIR = ("drl_nsuo", "dwa")  # preferred planners of the change-rate figure
PAPER_DPI = 200  # rates, trajectories, success vs difficulty
MIN_WORLDS_FOR_LINE = 10  # success vs difficulty: a line joins two bins only when both hold this many worlds

# One colour per planner in every figure (Okabe-Ito, none shared with the reference path): each built-in
# planner's class carries its style (plot_style, read through barn_eval.results.planner_meta), read by plots,
# difficulty_plots and safety_plots through planner_styles. A variant of a planner (X_gz: X with its weights
# trained under the gazebo profile) gets a related shade of X's colour (darker; IPAPRec's black: grey) and X's
# marker, hollow, on a dotted line (GZ_TRAINED_STYLE; no built-in planner is dotted): the hue says which
# planner, the shade and the dots which weights.
GZ_TRAINED_STYLE = VARIANT_STYLE
# widths fall in drawing order and dashes leave gaps, so no planner hides another one drawn before it
REF_PATH_STYLE = {"color": "#bdbdbd", "lw": 5.0, "alpha": 0.9, "solid_capstyle": "round", "zorder": 3}
_EXTRA_STYLES = (  # planners beyond the built-ins, in order
    {"color": "#7f3c8d", "ls": (0, (2, 1, 2, 3)), "marker": "h"},
    {"color": "#6b4c2a", "ls": (0, (6, 1)), "marker": "*"},
    {"color": "#3969ac", "ls": (0, (1, 3)), "marker": "p"},
)
OBSTACLE_MUTED = "#505050"
BOX_MUTED = "#cdb891"  # the containment box: apart from the grey reference path


def display_name(planner: str) -> str:
    """The name a figure prints: the planner class's label (the paper's method name; DRL-VO-style for the
    DRL-VO-style planner), a variant's with "(gz-trained)" after it (barn_eval.results.planner_meta)."""
    return planner_meta(planner).label


def table_order(planners) -> list[str]:
    """Planners in the paper's Table I order (a variant right after its planner), then the others
    alphabetically."""
    methods = [r.method for r in PAPER_ROWS]

    def key(p):
        m = planner_meta(p)
        return (methods.index(m.method) if m.method in methods else len(methods), m.variant_of is not None, p)

    return sorted(planners, key=key)


def planner_styles(planners) -> dict[str, dict]:
    """A distinct style (color, ls, lw, marker) per planner: those the planner classes carry, then extras."""
    out, extra = {}, 0
    for p in table_order(planners):
        style = planner_meta(p).style
        if style is not None:
            out[p] = dict(style)
        else:
            st = _EXTRA_STYLES[extra % len(_EXTRA_STYLES)]
            out[p] = {"lw": 1.2, **st, "color": f"C{extra % 10}" if extra >= len(_EXTRA_STYLES) else st["color"]}
            extra += 1
    return out


def planner_color(planner: str, planners=()) -> str:
    """The colour of ``planner`` in every figure (``planners``: the figure's others, for an extra's colour)."""
    return planner_styles({planner, *planners})[planner]["color"]


def rules_name(meta: dict) -> str:
    """The rule set of one benchmark folder (its run.json): the field ``rules`` when the run recorded one
    (e.g. "paper", "challenge2022"), else the protocol's name."""
    c = meta.get("config", {})
    rules = meta.get("rules") or c.get("rules") or c.get("protocol") or "?"
    if isinstance(rules, dict):  # a rule set recorded with its parameters: its name
        rules = rules.get("name", "?")
    return str(rules)


def run_context(results: Results, runs=None) -> str:
    """What a reader needs to place a figure: the simulator profile(s), rule set(s) and world set(s) of
    ``runs`` (run.json dicts; default: every folder of ``results``)."""
    runs = results.runs if runs is None else runs

    def each(f) -> str:
        return ", ".join(dict.fromkeys(f(m) for m in runs)) or "?"

    return (f"simulator profile {each(lambda m: profile_text(m.get('config', {})))} | "
            f"rules {each(rules_name)} | worlds {each(lambda m: m.get('world_set', {}).get('name', '?'))}")


def figure_title(fig, results: Results, *lines: str, fontsize: float = 8, runs=None):
    """The one title of every result figure: ``lines``, then the profile, rules and world set of the
    folders it draws (``runs``, default all of ``results``)."""
    return fig.suptitle("\n".join([*lines, run_context(results, runs)]), fontsize=fontsize)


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
