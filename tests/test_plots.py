"""Result figures: Table I order, one legend, N in the title, distinct planner styles, the footprint at a
contact, success rate in difficulty bins with Wilson intervals, the labelled curriculum events."""

import math
from pathlib import Path

import numpy as np
import pytest

from barn_eval.results.figures import plots
from barn_eval.results.figures.render import footprint_corners
from barn_eval.results.scoring import load_results, wilson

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
        # the speed labels are the panels' titles, above the data area: never on a (100 %) bar
        assert [ax.get_title(loc="left") for ax in fig.axes] == ["max speed 0.5 m/s", "max speed 1.0 m/s"]
        assert not [t for ax in fig.axes for t in ax.texts]
        fig.canvas.draw()
        for ax in fig.axes:
            assert ax._left_title.get_window_extent().y0 >= ax.get_window_extent().y1 - 0.5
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


def test_success_vs_difficulty_points_with_intervals_lines_only_between_full_bins(fixture_results, monkeypatch):
    from barn_eval.results.figures import difficulty_plots

    colors = {s["color"] for s in plots.planner_styles(fixture_results.planner_names).values()}

    def joined(fig):  # planner-coloured lines through two or more bins
        return [ln for ax in fig.axes for ln in ax.lines
                if ln.get_color() in colors and ln.get_linestyle() != "None" and len(ln.get_xdata()) >= 2]

    fig = plots.success_vs_difficulty_figure(fixture_results, 0.5)  # 8 worlds in 4 bins: 2 worlds a bin
    try:
        assert joined(fig) == []
        assert all(c for ax in fig.axes[:5] for c in ax.containers)  # every planner's points carry intervals
        legend = next(ax.get_legend() for ax in fig.axes if ax.get_legend())
        assert "lines only between bins\nof >= 10 worlds" in _texts(legend)
    finally:
        plots._plt().close(fig)
    monkeypatch.setattr(difficulty_plots, "MIN_WORLDS_FOR_LINE", 2)
    fig = plots.success_vs_difficulty_figure(fixture_results, 0.5)
    try:
        assert joined(fig)  # bins of 2 worlds now count as full: joined
    finally:
        plots._plt().close(fig)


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


# --------------------------------------------------------------------------- every figure names its run
SAFETY_CORNER = ROOT / "results" / "safety" / "runs" / "corner"


def _with_rules(results, rules=None, profile=None):
    import copy

    results.runs = copy.deepcopy(results.runs)
    for m in results.runs:
        if rules is not None:
            m["rules"] = rules
        if profile is not None:
            m["config"]["profile"] = profile
    return results


def _barn_figures(results):
    traces = plots._traces(results)
    w = plots._trace_world(results, 207)
    return {"rates": plots.rates_figure(results),
            "success_vs_difficulty": plots.success_vs_difficulty_figure(results, 0.5),
            "trajectories": plots.trajectories_figure(results, traces, "barn300", 207, w),
            "change_rate": plots.change_rate_figure(results, traces, "barn300", 207)}


def _safety_figures(results):
    from barn_eval.results.figures import safety_plots

    traces, folder = safety_plots._corner_traces(results)
    return {"change_rate_env2": safety_plots.change_rate_env2_figure(results, traces),
            "corner_speed": safety_plots.corner_speed_figure(results, traces),
            "trajectories_renv1": safety_plots.trajectories_figure(results, traces, folder, "renv1"),
            "trajectories_renv3": safety_plots.trajectories_figure(results, traces, folder, "renv3")}


def _check_titles(figs, *expected):
    try:
        for name, fig in figs.items():
            assert fig is not None, name
            title = fig._suptitle.get_text()
            last = title.splitlines()[-1]
            for e in expected:
                assert e in last, (name, title)
    finally:
        for fig in figs.values():
            if fig is not None:
                plots._plt().close(fig)


def test_every_barn_figure_names_profile_rules_and_world_set(fixture_results):
    # the fixture's run.json has no profile (an ideal run from before profiles) and no rules: the protocol
    _check_titles(_barn_figures(fixture_results), "simulator profile ideal", "rules paper", "worlds barn300")
    # a run.json that records its rule set and another profile
    res = _with_rules(load_results([FIXTURE]), rules="challenge2022", profile="gazebo")
    _check_titles(_barn_figures(res), "simulator profile gazebo", "rules challenge2022", "worlds barn300")


def test_every_safety_figure_names_profile_rules_and_world_set():
    if not (SAFETY_CORNER / "episodes.csv").is_file():
        pytest.skip("no committed results/safety/runs/corner")
    res = load_results([SAFETY_CORNER])
    # the committed corner suite ran under the rule set paper (its own start and goal, 1 m, clock from 0)
    _check_titles(_safety_figures(res), "simulator profile ideal", "rules paper", "worlds corner")
    _check_titles(_safety_figures(_with_rules(res, rules="challenge")), "rules challenge")


def test_change_rate_figure_defines_v_c_and_draws_the_trajectory_figures_colours(fixture_results):
    traces = plots._traces(fixture_results)
    cr = plots.change_rate_figure(fixture_results, traces, "barn300", 207)
    tj = plots.trajectories_figure(fixture_results, traces, "barn300", 207, plots._trace_world(fixture_results, 207))
    try:
        assert {ax.get_ylabel() for ax in cr.axes} == {"change rate $v_c$ [1]"}  # dimensionless, said so
        title = cr._suptitle.get_text()
        assert "S_{t+1} / S_t" in title and "LiDAR ranges [m]" in title and "1 = scan unchanged" in title
        cr_colors = {ln.get_label().split(" (")[0]: ln.get_color() for ax in cr.axes for ln in ax.lines
                     if not ln.get_label().startswith(("_", "$"))}
        tj_colors = {ln.get_label().split(":")[0]: ln.get_color() for ln in tj.legends[0].get_lines()}
        assert cr_colors and all(tj_colors[p] == c for p, c in cr_colors.items())
        assert cr_colors == {"DWA": "#0072B2", "Fast-DWA": "#E69F00"}  # the planner classes' plot_style
    finally:
        plots._plt().close(cr)
        plots._plt().close(tj)


def test_one_colour_table_for_every_planner_and_its_gazebo_trained_variant():
    from barn_eval.results.figures import style as plot_style

    names = ["dwa", "e2e", "e2e_gz", "drl_vo", "drl_vo_gz", "drl_nsuo", "drl_nsuo_gz", "ipaprec", "ipaprec_gz"]
    st = plot_style.planner_styles(names)
    assert [st[p]["color"] for p in names] == ["#0072B2", "#D55E00", "#8a3d00", "#56B4E9", "#387597", "#009E73",
                                               "#00674b", "#000000", "#7a7a7a"]  # as before the classes carried them
    assert len({st[p]["color"] for p in names}) == len(names)  # the gz shade is not its planner's colour
    for p in ("e2e", "drl_vo", "drl_nsuo", "ipaprec"):
        gz = st[p + "_gz"]
        assert gz["marker"] == st[p]["marker"] and gz["mfc"] == "white"  # related: same marker, hollow
        assert gz["ls"] == plot_style.GZ_TRAINED_STYLE["ls"] != st[p]["ls"]
    assert plot_style.related_shade("#D55E00") == "#8a3d00" and plot_style.related_shade("#000000") == "#7a7a7a"
    builtin = plot_style.planner_styles(["dwa", "fast_dwa", "eband", "e2e", "drl_vo", "drl_nsuo", "ipaprec"])
    assert plot_style.GZ_TRAINED_STYLE["ls"] not in [s["ls"] for s in builtin.values()]
    # the labels of every table and figure, read from the classes: a variant is its planner's, "(gz-trained)"
    assert [plot_style.display_name(p) for p in names] == [
        "DWA", "E2E", "E2E (gz-trained)", "DRL-VO-style", "DRL-VO-style (gz-trained)", "DRL-NSUO",
        "DRL-NSUO (gz-trained)", "IPAPRec", "IPAPRec (gz-trained)"]
    # Table I's order, a variant after its planner's peers (IPAPRec has no Table I row: with the others)
    assert plot_style.table_order(["ipaprec_gz", "zzz", "e2e_gz", "dwa", "e2e"]) == ["dwa", "e2e", "e2e_gz",
                                                                                  "zzz", "ipaprec_gz"]
