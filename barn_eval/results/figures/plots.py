"""Result plots (PNG, matplotlib Agg; with difficulty_plots and safety_plots, the only modules that
import matplotlib). Every figure's title ends with its run's simulator profile, rule set and world set
(plot_style.figure_title); every planner has one colour in every figure (its class's plot_style: plot_style.planner_styles).

- ``rates.png``: the paper figure of SR / CR / TO with Wilson 95 % intervals, planners in Table I order,
  one panel per speed (the speed in the panel's title, above the bars), the paper's Table I values as
  labelled marks, N in the title.
- ``trajectories_world_W.png``: the stored trajectories of every planner through trace world W
  (the paper's world-207 figure), one panel per speed, one style per planner, the robot's footprint
  where a run ended in contact, the legend beside the maps.
- ``success_vs_difficulty_S.png``: see :mod:`barn_eval.results.figures.difficulty_plots`.
- ``change_rate_world_W.png``: the environment change rate v_c (CHANGE_RATE_LABEL) of two planners
  through world W.

The ``*_figure`` functions build a figure and return it (tests inspect them); the ``plot_*`` functions
save it.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from barn_eval.results.figures.difficulty_plots import (  # noqa: F401 - re-exported: the figures' functions
    binned_success,
    difficulty_bins,
    plot_success_vs_difficulty,
    success_vs_difficulty_figure,
)
from barn_eval.results.figures.style import (  # noqa: F401 - re-exported: the figures' shared names
    _EXTRA_STYLES,
    BOX_MUTED,
    CHANGE_RATE_DEFINITION,
    CHANGE_RATE_LABEL,
    CHANGE_RATE_PAIR,
    DIFFICULTY_BINS,
    METRIC_LABELS,
    METRICS,
    OBSTACLE_MUTED,
    PAPER_DPI,
    RATE_KEYS,
    REF_PATH_STYLE,
    _n_text,
    _plt,
    _save,
    _set_text,
    display_name,
    figure_title,
    planner_styles,
    run_context,
    table_order,
)
from barn_eval.results.paper_table import (
    method_name,
    paper_row,
    speed_text,
)
from barn_eval.results.planner_meta import planner_meta
from barn_eval.results.scoring import Results, summarize


def rates_figure(results: Results):
    """SR / CR / TO per planner (Table I order), one panel per speed, the paper's values as marks."""
    plt = _plt()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    summ = {(s.planner, s.speed): s for s in summarize(results)}
    speeds, planners = results.speeds, table_order(results.planner_names)
    # 7 in (a page column pair) up to 8 planners, then wider: every label stays apart from its neighbours
    fig, axes = plt.subplots(len(speeds), 1, figsize=(max(7.0, 0.8 * len(planners) + 0.6), 1.2 + 1.4 * len(speeds)),
                             sharex=True,
                             squeeze=False, layout="constrained")
    x = np.arange(len(planners))
    wbar = 0.27
    for ax, speed in zip(axes[:, 0], speeds):
        for j, (key, _lab, col) in enumerate(RATE_KEYS):
            xs = x + (j - 1) * wbar
            vals, lo, hi = [], [], []
            for p in planners:
                s = summ.get((p, speed))
                r = s.rates[key] if s else None
                v = r.value if r else float("nan")
                ci = r.ci if r else (float("nan"), float("nan"))
                vals.append(100 * v)
                lo.append(100 * (v - ci[0]))
                hi.append(100 * (ci[1] - v))
            ax.bar(xs, vals, wbar * 0.92, color=col, yerr=[lo, hi], capsize=1.8,
                   error_kw={"lw": 0.7, "capthick": 0.7, "ecolor": "#222222"}, zorder=2)
            for xi, p in zip(xs, planners):
                pr = paper_row(method_name(p))
                c = pr.cells.get(speed) if pr else None
                if c is None:
                    continue
                v = {"success": c.sr, "collision": c.cr, "timeout": c.to}[key]
                if planner_meta(p).paper_is_other:  # drl_vo and drl_vo_gz: the paper's DRL-VO is another planner
                    ax.plot([xi], [v], "D", ms=3.6, mfc="white", mec="black", mew=0.9, zorder=4)
                else:
                    ax.plot([xi], [v], "_", ms=8.5, mew=2.0, color="black", zorder=4)
        ax.set_ylim(0, 108)
        ax.set_yticks([0, 25, 50, 75, 100])
        ax.set_ylabel("% of episodes", fontsize=8)
        ax.tick_params(labelsize=7.5)
        # the speed above the axes, never on a bar (a 100 % bar reaches the top of the data area)
        ax.set_title(f"max speed {speed_text(speed)} m/s", loc="left", fontsize=8, fontweight="bold", pad=3)
        ax.grid(axis="y", alpha=0.3, zorder=0)
        ax.set_axisbelow(True)
    axes[-1][0].set_xticks(x, [display_name(p).replace(" (gz-trained)", "\n(gz-trained)") for p in planners])
    for ax in axes[:, 0]:
        ax.tick_params(axis="x", length=0)
    ns = [s.n for s in summ.values()]
    worlds = sorted({s.n_worlds for s in summ.values()})
    runs = sorted({s.runs_per_world for s in summ.values()})
    figure_title(fig, results, "Success (SR), collision (CR) and timeout (TO) rates with 95 % Wilson intervals",
                 f"{_n_text(ns)} episodes per bar ({'/'.join(map(str, worlds))} {_set_text(results)} worlds x "
                 f"{'/'.join(map(str, runs))} run)")
    handles = [Patch(color=col, label=lab) for _k, lab, col in RATE_KEYS]
    handles.append(Line2D([], [], ls="none", marker="_", ms=8.5, mew=2.0, color="black",
                          label="paper, Table I (Gazebo)"))
    if any(planner_meta(p).paper_is_other for p in planners):
        handles.append(Line2D([], [], ls="none", marker="D", ms=3.6, mfc="white", mec="black", mew=0.9,
                              label="paper's DRL-VO (another planner)"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=7, frameon=False,
               handlelength=1.4, columnspacing=1.2)
    return fig


def plot_rates(results: Results, out: Path) -> Path:
    return _save(rates_figure(results), out / "rates.png", PAPER_DPI)


def _trace_world(results: Results, world: int):
    """A traced world: the copy the benchmark stored beside its traces, else from the world set when its
    hash still matches the benchmark's (a regenerated set would draw the wrong map)."""
    from barn_eval.bench.files import TRACES_DIR, trace_world_filename
    from barn_eval.worlds.world import World, WorldError, WorldSet, resolve_world_set

    for d in results.dirs:
        p = Path(d) / TRACES_DIR / trace_world_filename(world)
        if p.is_file():
            return World.load(p)
    for meta in results.runs:
        ws_meta = meta.get("world_set", {})
        for ref in (ws_meta.get("name"), ws_meta.get("root")):
            if not ref:
                continue
            try:
                ws = resolve_world_set(ref) if ref == ws_meta.get("name") else WorldSet.open(ref)
            except (WorldError, OSError):
                continue
            if ws.set_hash == ws_meta.get("hash") and world in ws.ids:
                return ws.load(world)
    print(f"barn-eval report: no copy of world {world} as benchmarked (world set changed since?); "
          f"trajectory plot skipped", file=sys.stderr)
    return None


def _traces(results: Results) -> dict[tuple, dict]:
    from barn_eval.bench.files import TRACES_DIR

    out = {}
    for d in results.dirs:
        tdir = Path(d) / TRACES_DIR
        if not tdir.is_dir():
            continue
        for f in sorted(tdir.glob("*__*.npz")):
            planner, speed, world_set, world, run = f.stem.split("__")
            with np.load(f, allow_pickle=False) as z:
                out[(planner, float(speed), world_set, int(world), int(run))] = {k: z[k] for k in z.files}
    return out


def trajectories_figure(results: Results, traces: dict, world_set: str, world: int, w):
    """Every planner's stored run 0 through ``world``, one map per speed; one legend beside the maps."""
    plt = _plt()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from barn_eval.results.figures.render import draw_footprint, draw_trajectory, draw_world

    speeds = sorted({k[1] for k in traces if k[2] == world_set and k[3] == world})
    planners = table_order({k[0] for k in traces if k[2] == world_set and k[3] == world})
    styles = planner_styles(planners)
    fig, axes = plt.subplots(1, len(speeds), figsize=(2.45 * len(speeds) + 2.3, 6.4), squeeze=False,
                             layout="constrained")
    status: dict[str, list[str]] = {p: [] for p in planners}
    contact = timeout = False
    for ax, speed in zip(axes[0], speeds):
        draw_world(ax, w, title=f"max speed {speed_text(speed)} m/s", obstacle_color=OBSTACLE_MUTED,
                   box_color=BOX_MUTED, path_kw=REF_PATH_STYLE)
        ax.title.set_fontsize(9)
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_fontsize(8)
        ax.yaxis.label.set_fontsize(8)
        for i, p in enumerate(planners):
            tr = traces.get((p, speed, world_set, world, 0))
            if tr is None or len(tr["pose"]) == 0:
                status[p].append("-")
                continue
            st = styles[p]
            pose = tr["pose"]
            draw_trajectory(ax, pose[:, :2], color=st["color"], ls=st["ls"], lw=st["lw"], zorder=5 + 0.01 * i)
            outcome = str(tr["status"])
            status[p].append(outcome)
            if outcome == "collision":  # the robot's body where it touched
                draw_footprint(ax, pose[-1], facecolor=st["color"], edgecolor="black", lw=0.9, alpha=0.85,
                               zorder=8)
                contact = True
            elif outcome == "timeout":
                ax.plot([pose[-1, 0]], [pose[-1, 1]], "s", ms=4.5, mfc="white", mec=st["color"], mew=1.4,
                        zorder=8)
                timeout = True
    for ax in axes[0][1:]:
        ax.set_ylabel("")
    handles = [Line2D([], [], color=styles[p]["color"], ls=styles[p]["ls"], lw=styles[p]["lw"],
                      label=f"{display_name(p)}: {' | '.join(status[p])}") for p in planners]
    handles.append(Line2D([], [], label=f"reference path ({w.path_length:.2f} m)",
                          **{k: v for k, v in REF_PATH_STYLE.items() if k != "zorder"}))
    handles.append(Line2D([], [], ls="none", marker="o", color="#1565c0", ms=5, label="start"))
    handles.append(Line2D([], [], ls="none", marker="*", color="#d32f2f", ms=8, label="goal (1 m radius)"))
    if contact:
        handles.append(Patch(facecolor="#bbbbbb", edgecolor="black", label="footprint at contact"))
    if timeout:
        handles.append(Line2D([], [], ls="none", marker="s", mfc="white", mec="black", label="end at timeout"))
    fig.legend(handles=handles, loc="outside right center", fontsize=7, frameon=False, handlelength=3.2,
               title=f"outcome at {' | '.join(speed_text(s) for s in speeds)} m/s", title_fontsize=7)
    figure_title(fig, results, f"{world_set} world {world}: run 0 of every planner", fontsize=9)
    return fig


def plot_trajectories(results: Results, out: Path, traces: dict) -> list[Path]:
    written = []
    for world_set, world in sorted({(k[2], k[3]) for k in traces}):
        w = _trace_world(results, world)
        if w is None:
            continue
        fig = trajectories_figure(results, traces, world_set, world, w)
        written.append(_save(fig, out / f"trajectories_world_{world}.png", PAPER_DPI))
    return written


def change_rate_figure(results: Results, traces: dict, world_set: str, world: int):
    """v_c of two planners (CHANGE_RATE_PAIR first) through ``world``, one panel per speed; None without
    traces."""
    speeds = sorted({k[1] for k in traces if k[2] == world_set and k[3] == world})
    planners = {k[0] for k in traces if k[2] == world_set and k[3] == world}
    pair = [p for p in CHANGE_RATE_PAIR if p in planners]
    pair = (pair + [p for p in table_order(planners) if p not in pair])[:2]
    if not pair:
        return None
    styles = planner_styles(planners)  # the colours of the trajectory figure of the same world
    plt = _plt()
    fig, axes = plt.subplots(len(speeds), 1, figsize=(9.0, 1.0 + 2.4 * len(speeds)), squeeze=False,
                             layout="constrained")
    for ax, speed in zip(axes[:, 0], speeds):
        for p in pair:
            tr = traces.get((p, speed, world_set, world, 0))
            if tr is None or len(tr["change_rate"]) == 0:
                continue
            cr = tr["change_rate"]
            t = tr["t"][1:1 + len(cr)] if len(tr["t"]) > len(cr) else np.arange(len(cr), dtype=float)
            st = styles[p]
            ax.plot(t[: len(cr)], cr[: len(t)], color=st["color"], ls=st["ls"] if planner_meta(p).variant_of else "-",
                    lw=1.0, label=f"{display_name(p)} ({tr['status']}, mean {np.nanmean(cr):.3f})")
        ax.axhline(1.0, color="k", lw=0.5, ls=":", label="$v_c$ = 1: scan unchanged")
        ax.set_xlabel("time [s]", fontsize=8)
        ax.set_ylabel(CHANGE_RATE_LABEL, fontsize=8)
        ax.set_title(f"max speed {speed_text(speed)} m/s", loc="left", fontsize=8, fontweight="bold")
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)  # beside the data
    figure_title(fig, results, f"Environment change rate $v_c$ through {world_set} world {world}, run 0",
                 CHANGE_RATE_DEFINITION)
    return fig


def plot_change_rate(results: Results, out: Path, traces: dict) -> list[Path]:
    written = []
    for world_set, world in sorted({(k[2], k[3]) for k in traces}):
        fig = change_rate_figure(results, traces, world_set, world)
        if fig is not None:
            written.append(_save(fig, out / f"change_rate_world_{world}.png", PAPER_DPI))
    return written


def make_plots(results: Results, out: str | Path) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if not results.episodes:
        return []
    traces = _traces(results)
    written = [plot_rates(results, out)]
    written += plot_success_vs_difficulty(results, out)
    if traces:
        written += plot_trajectories(results, out, traces)
        written += plot_change_rate(results, out, traces)
    return [p for p in written if p is not None and not (isinstance(p, float) and math.isnan(p))]
