"""Result figures: Table I order, one legend, N in the title, distinct planner styles, the footprint at a
contact, success rate in difficulty bins with Wilson intervals, the labelled curriculum events."""

import math
from pathlib import Path

import numpy as np
import pytest

from barn_eval import plots
from barn_eval.render import footprint_corners
from barn_eval.scoring import load_results, wilson

ROOT = Path(__file__).resolve().parent.parent
FIXTURE = ROOT / "tests" / "fixtures" / "results_small"
PAPER_RUN = ROOT / "results" / "paper"


@pytest.fixture(scope="module")
def fixture_results():
    return load_results([FIXTURE])


def _texts(legend):
    return [t.get_text() for t in legend.get_texts()]


def test_table_order_and_display_names():
    got = plots.table_order(["zzz", "ipaprec", "drl_vo", "dwa", "e2e", "eband", "fast_dwa", "drl_nsuo"])
    assert got == ["dwa", "fast_dwa", "eband", "e2e", "drl_vo", "drl_nsuo", "ipaprec", "zzz"]
    assert plots.display_name("drl_vo") == "DRL-VO-style" and plots.display_name("fast_dwa") == "Fast-DWA"


def test_planner_styles_are_distinct_and_never_the_reference_paths():
    names = ["dwa", "fast_dwa", "eband", "e2e", "drl_vo", "drl_nsuo", "ipaprec", "mine_a", "mine_b"]
    st = plots.planner_styles(names)
    colors = [s["color"] for s in st.values()]
    assert len(set(colors)) == len(colors)
    assert plots.REF_PATH_STYLE["color"] not in colors
    assert len({str(s["ls"]) for s in st.values() if s["ls"] != "-"}) == sum(s["ls"] != "-" for s in st.values())
    builtin = [st[p]["lw"] for p in names[:7]]  # drawn in this order: each line thinner than the ones below
    assert builtin == sorted(builtin, reverse=True) and len(set(builtin)) == len(builtin)


def test_rates_figure_is_a_paper_figure(fixture_results):
    fig = plots.rates_figure(fixture_results)
    try:
        assert tuple(fig.get_size_inches()) == (7.0, 4.0)
        assert len(fig.legends) == 1 and not any(ax.get_legend() for ax in fig.axes)
        labels = [t.get_text() for t in fig.axes[-1].get_xticklabels()]
        assert labels == ["DWA", "Fast-DWA"]
        assert "N = 8 episodes per bar" in fig._suptitle.get_text()
        assert "paper, Table I (Gazebo)" in _texts(fig.legends[0])
        assert [t.get_text() for ax in fig.axes for t in ax.texts] == ["max speed 0.5 m/s", "max speed 1.0 m/s"]
    finally:
        plots._plt().close(fig)


def test_rates_figure_keeps_the_drl_vo_style_planner_apart_from_the_papers_drl_vo():
    if not (PAPER_RUN / "episodes.csv").is_file():
        pytest.skip("no committed results/paper")
    fig = plots.rates_figure(load_results([PAPER_RUN]))
    try:
        labels = [t.get_text() for t in fig.axes[-1].get_xticklabels()]
        assert labels == ["DWA", "Fast-DWA", "E-Band", "E2E", "DRL-VO-style", "DRL-NSUO", "IPAPRec"]
        assert "paper's DRL-VO (another planner)" in _texts(fig.legends[0])
        assert "N = 100 episodes per bar" in fig._suptitle.get_text()
    finally:
        plots._plt().close(fig)


def test_footprint_corners():
    c = footprint_corners((1.0, 2.0, math.pi / 2))
    assert np.allclose(sorted(map(tuple, c.round(9))), sorted([(1.105, 2.21), (0.895, 2.21), (0.895, 1.79),
                                                                (1.105, 1.79)]))


def test_trajectories_draw_the_footprint_at_contact_and_the_legend_beside_the_maps(fixture_results):
    from matplotlib.patches import Polygon

    traces = plots._traces(fixture_results)
    key = ("fast_dwa", 1.0, "barn300", 207, 0)
    crash = dict(traces[key])
    crash["pose"] = crash["pose"][: len(crash["pose"]) // 2]
    crash["status"] = np.array("collision")
    traces[key] = crash
    w = plots._trace_world(fixture_results, 207)
    fig = plots.trajectories_figure(fixture_results, traces, "barn300", 207, w)
    try:
        polys = [p for ax in fig.axes for p in ax.patches if type(p) is Polygon]  # not the start arrows
        assert len(polys) == 1
        assert np.allclose(polys[0].get_xy()[:4], footprint_corners(crash["pose"][-1]))
        assert polys[0].axes is fig.axes[1]  # the 1.0 m/s map
        assert len(fig.legends) == 1 and not any(ax.get_legend() for ax in fig.axes)
        texts = _texts(fig.legends[0])
        assert "DWA: success | success" in texts and "Fast-DWA: success | collision" in texts
        assert "footprint at contact" in texts
        fig.canvas.draw()
        lb = fig.legends[0].get_window_extent()
        for ax in fig.axes:
            assert not lb.overlaps(ax.get_window_extent())
        lines = {ln.get_label(): ln for ln in fig.legends[0].get_lines()}
        dwa, fast = lines["DWA: success | success"], lines["Fast-DWA: success | collision"]
        assert dwa.get_color() != fast.get_color() and dwa.get_linewidth() > fast.get_linewidth()
    finally:
        plots._plt().close(fig)


def test_binned_success_counts_and_wilson_intervals():
    edges = plots.difficulty_bins([1.0, 2.0, 3.0, 4.0], n_bins=2)
    assert np.allclose(edges, [1.0, 2.5, 4.0])
    bins = plots.binned_success([1.0, 2.0, 3.0, 4.0, np.nan], [1, 0, 2, 1, 1], [1, 1, 2, 1, 1], edges)
    assert [(b["k"], b["n"], b["worlds"]) for b in bins] == [(1, 2, 2), (3, 3, 2)]
    assert bins[0]["rate"] == 0.5 and bins[0]["ci"] == wilson(1, 2) and bins[1]["ci"] == wilson(3, 3)
    assert bins[0]["x"] == 1.5 and bins[1]["x"] == 3.5
    assert len(plots.difficulty_bins([2.0] * 10, n_bins=4)) == 1  # one value: no bin, no crash
    assert plots.binned_success([2.0], [1], [1], np.array([2.0])) == []


def test_success_vs_difficulty_names_units(fixture_results):
    fig = plots.success_vs_difficulty_figure(fixture_results, 0.5)
    try:
        xlabels = [ax.get_xlabel() for ax in fig.axes if ax.get_xlabel()]
        assert xlabels == [plots.METRIC_LABELS[m] for m in plots.METRICS]
        assert all("[" in x for x in xlabels)
        assert {ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()} == {"success rate [%]"}
        assert "Wilson" in fig._suptitle.get_text()
        assert any(ax.get_legend() for ax in fig.axes) + len(fig.legends) == 1
    finally:
        plots._plt().close(fig)


def test_drl_nsuo_curve_labels_the_curriculum_switches(tmp_path, monkeypatch):
    import csv

    import matplotlib.pyplot as plt

    from planners.drl_nsuo.train import curve_events, plot_curve

    log = tmp_path / "log.csv"
    with open(log, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "success_rate", "collision_rate", "mean_return", "c"])
        for i in range(1, 11):
            w.writerow([1000 * i, i / 10, 1 - i / 10, i, 1.5 if i < 4 else 2.0])
    events = [{"step": 3500, "c_before": 1.5, "c_after": 2.0, "rate": 0.9, "completed": False},
              {"step": 6000, "c_before": 2.0, "c_after": 2.0, "rate": 0.95, "completed": True},
              {"step": 8000, "c_before": 2.0, "c_after": 2.0, "rate": 0.97, "completed": True},
              {"step": 9000, "c_before": 2.0, "c_after": 2.0, "rate": 0.96, "completed": True}]
    kinds = curve_events(events)
    assert [e["step"] for e in kinds["raises"]] == [3500] and kinds["first_completion"]["step"] == 6000
    assert [e["step"] for e in kinds["repeats"]] == [8000, 9000]
    figs = []
    real_close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    plot_curve(log, tmp_path / "curve.png", events, "drl_nsuo")
    assert (tmp_path / "curve.png").is_file()
    fig = figs[-1]
    texts = _texts(fig.axes[0].get_legend())
    assert "c 1.5 → 2.0 at step 3,500 (window success 0.90)" in texts
    assert any("first reached" in t and "6,000" in t for t in texts)
    assert any("reached again (2x" in t and "9,000" in t for t in texts)
    assert sum(len(ax.lines) for ax in fig.axes) < 20  # three labelled event lines per panel, not one per event
    real_close(fig)
