"""The figures of the "Unexpected obstacles" report (see barn_eval.results.safety): the change rate through Env2,
the speed through the corner, REnv1 / REnv3 trajectories. matplotlib is imported only here. Each
``*_figure`` function returns the figure (tests read its title: plot_style.figure_title, the run's
profile, rules and world set), each ``plot_*`` function saves it; the planners' colours are
plot_style's, as in the BARN figures."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from barn_eval.results.paper_table import speed_text
from barn_eval.results.scoring import Results

PAIR = ("drl_nsuo", "ipaprec")  # the paper's comparison (the change-rate chart and the paired table)


# ----------------------------------------------------------------------------
def _corner_traces(results: Results) -> tuple[dict, Path | None]:
    """{(planner, speed, world): trace} of the corner folder, and that folder."""
    from barn_eval.bench.files import TRACES_DIR

    for d, meta in zip(results.dirs, results.runs):
        if meta["config"]["protocol"] != "corner":
            continue
        out = {}
        for f in sorted((Path(d) / TRACES_DIR).glob("*__*.npz")):
            planner, speed, _ws, world, run = f.stem.split("__")
            with np.load(f, allow_pickle=False) as z:
                out[(planner, float(speed), int(world))] = {k: z[k] for k in z.files}
        return out, Path(d)
    return {}, None


def _corner_runs(results: Results) -> list[dict]:
    """The run.json of the corner folder(s): what the corner figures draw (their title's context)."""
    return [m for m in results.runs if m["config"]["protocol"] == "corner"] or results.runs


def _scenario_of(tr) -> str:
    return str(tr["scenario"]) if "scenario" in tr else ""


def change_rate_env2_figure(results: Results, traces: dict):
    """v_c of the PAIR through Env2 (the closed corner, no moving obstacle), one panel per speed."""
    from barn_eval.results.figures.style import (
        CHANGE_RATE_DEFINITION,
        CHANGE_RATE_LABEL,
        _plt,
        display_name,
        figure_title,
        planner_styles,
    )
    from barn_eval.scenarios.corner import CORNER, CORNER_RADIUS

    env2 = {k: t for k, t in traces.items() if _scenario_of(t) == "corner/env2/static"}
    pair = [p for p in PAIR if any(k[0] == p for k in env2)]
    if not pair:
        return None
    speeds = sorted({k[1] for k in env2})
    plt = _plt()
    fig, axes = plt.subplots(1, len(speeds), figsize=(5.5 * len(speeds), 4.0), squeeze=False, layout="constrained")
    styles = planner_styles({k[0] for k in traces})
    for ax, s in zip(axes[0], speeds):
        for p in pair:
            tr = next((t for k, t in sorted(env2.items()) if k[0] == p and k[1] == s), None)
            if tr is None:
                continue
            cr = np.asarray(tr["change_rate"], float)
            t = np.asarray(tr["t"], float)[1 : len(cr) + 1]
            pose = np.asarray(tr["pose"], float)[1 : len(cr) + 1]
            near = np.hypot(pose[:, 0] - CORNER[0], pose[:, 1] - CORNER[1]) <= CORNER_RADIUS
            st = styles[p]
            mean = float(np.mean(cr[near])) if near.any() else float("nan")
            ax.plot(t, cr, color=st["color"], lw=0.8, alpha=0.6)
            ax.plot(np.where(near, t, np.nan), np.where(near, cr, np.nan), color=st["color"], lw=2.0,
                    label=f"{display_name(p)} (corner mean {mean:.3f})")
        ax.axhline(1.0, color="grey", lw=0.6, label="$v_c$ = 1: scan unchanged")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(CHANGE_RATE_LABEL)
        ax.set_title(f"Env2 at max speed {speed_text(s)} m/s (thick: within {CORNER_RADIUS:g} m of the corner)",
                     fontsize=9)
        ax.legend(fontsize=8)
    figure_title(fig, results, "Environment change rate $v_c$ through the closed corner (Env2, static)",
                 CHANGE_RATE_DEFINITION, runs=_corner_runs(results))
    return fig


def plot_change_rate_env2(results: Results, traces: dict, out: Path) -> Path | None:
    from barn_eval.results.figures.style import _save

    fig = change_rate_env2_figure(results, traces)
    return None if fig is None else _save(fig, out / "change_rate_env2.png", dpi=110)


def corner_speed_figure(results: Results, traces: dict):
    """Every planner's speed against the distance it drove through Env2, one panel per speed."""
    from barn_eval.results.figures.style import (
        _plt,
        display_name,
        figure_title,
        planner_styles,
        table_order,
    )
    from barn_eval.scenarios import arc_lengths
    from barn_eval.scenarios.corner import CORNER, CORNER_RADIUS, REF_PATH

    env2 = {k: t for k, t in traces.items() if _scenario_of(t) == "corner/env2/static"}
    if not env2:
        return None
    speeds = sorted({k[1] for k in env2})
    planners = table_order({k[0] for k in env2})
    styles = planner_styles(planners)
    # the corner's span along the reference path
    ref = np.array(REF_PATH)
    dense = np.vstack([np.linspace(a, b, 200) for a, b in zip(ref[:-1], ref[1:])])
    s_dense = arc_lengths(dense)
    inside = np.hypot(dense[:, 0] - CORNER[0], dense[:, 1] - CORNER[1]) <= CORNER_RADIUS
    plt = _plt()
    fig, axes = plt.subplots(1, len(speeds), figsize=(5.5 * len(speeds), 4.6), squeeze=False, layout="constrained")
    for ax, s in zip(axes[0], speeds):
        ax.axvspan(float(s_dense[inside].min()), float(s_dense[inside].max()), color="#eeeeee", zorder=0,
                   label="corner (reference path)")
        for p in planners:
            tr = next((t for k, t in env2.items() if k[0] == p and k[1] == s), None)
            if tr is None:
                continue
            pose = np.asarray(tr["pose"], float)
            dist = arc_lengths(pose[:, :2])
            st = styles[p]
            ax.plot(dist, np.asarray(tr["vel"], float)[:, 0], color=st["color"], ls=st.get("ls", "-"), lw=1.1,
                    label=display_name(p))
        ax.set_xlabel("distance driven [m]")
        ax.set_ylabel("speed v [m/s]")
        ax.set_title(f"Env2 at max speed {speed_text(s)} m/s", fontsize=9)
        ax.set_ylim(0, 1.1 * s + 0.05)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(6, len(labels)), fontsize=7, frameon=False)
    figure_title(fig, results, "Speed through the closed corner (Env2, static), run 0 of every planner",
                 fontsize=9, runs=_corner_runs(results))
    return fig


def plot_corner_speed(results: Results, traces: dict, out: Path) -> Path | None:
    from barn_eval.results.figures.style import _save

    fig = corner_speed_figure(results, traces)
    return None if fig is None else _save(fig, out / "corner_speed.png", dpi=110)


def trajectories_figure(results: Results, traces: dict, folder: Path, variant: str):
    """One run per planner through the first instance of the corner suite's ``variant`` (renv1, renv3)."""
    from matplotlib.patches import Circle, Polygon

    from barn_eval.bench.files import TRACES_DIR, trace_world_filename
    from barn_eval.results.figures.render import draw_footprint, draw_world
    from barn_eval.results.figures.style import (
        OBSTACLE_MUTED,
        REF_PATH_STYLE,
        _plt,
        display_name,
        figure_title,
        planner_styles,
        table_order,
    )
    from barn_eval.worlds.world import World

    sel = {k: t for k, t in traces.items() if _scenario_of(t).startswith(f"corner/{variant}/")}
    if not sel:
        return None
    speeds = sorted({k[1] for k in sel})
    planners = table_order({k[0] for k in sel})
    styles = planner_styles(planners)
    plt = _plt()
    fig, axes = plt.subplots(1, len(speeds), figsize=(4.6 * len(speeds) + 2.6, 4.2), squeeze=False,
                             layout="constrained")
    status: dict[str, list[str]] = {p: [] for p in planners}
    for ax, s in zip(axes[0], speeds):
        keys = sorted(k for k in sel if k[1] == s)
        wid = keys[0][2]
        wpath = folder / TRACES_DIR / trace_world_filename(wid)
        world = World.load(wpath)
        draw_world(ax, world, title=f"{_scenario_of(sel[keys[0]])} at max speed {speed_text(s)} m/s",
                   obstacle_color=OBSTACLE_MUTED, path_kw=REF_PATH_STYLE)  # the BARN figures' grey path
        ax.title.set_fontsize(9)
        longest = max((sel[k] for k in keys), key=lambda t: len(t["t"]))
        if "moving" in longest:
            mv = np.asarray(longest["moving"], float)
            for j in range(mv.shape[1]):
                ax.plot(mv[:, j, 0], mv[:, j, 1], ":", color="#7b1fa2", lw=1.0,
                        label="moving obstacle (longest run)" if j == 0 else None)
        for p in planners:
            k = next((k for k in keys if k[0] == p), None)
            if k is None:
                status[p].append("-")
                continue
            tr = sel[k]
            st = styles[p]
            pose = np.asarray(tr["pose"], float)
            status[p].append(str(tr["status"]))
            ax.plot(pose[:, 0], pose[:, 1], color=st["color"], ls=st.get("ls", "-"), lw=1.2, zorder=5)
            if str(tr["status"]) == "collision":
                draw_footprint(ax, pose[-1], facecolor="none", edgecolor=st["color"], lw=1.2)
                if "moving" in tr:
                    size = np.asarray(tr.get("moving_size", np.zeros((0, 3))), float)
                    for j, (x, y, yaw, _, _) in enumerate(np.asarray(tr["moving"], float)[-1]):
                        if j < len(size) and size[j, 0] == 1.0:
                            ln, wd = size[j, 1], size[j, 2]
                            c, sn = math.cos(yaw), math.sin(yaw)
                            pts = [(x + c * dx * ln / 2 - sn * dy * wd / 2, y + sn * dx * ln / 2 + c * dy * wd / 2)
                                   for dx, dy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
                            ax.add_patch(Polygon(pts, closed=True, fill=False, ec="#7b1fa2", lw=0.8, zorder=6))
                        elif j < len(size):
                            ax.add_patch(Circle((x, y), size[j, 1], fill=False, ec="#7b1fa2", lw=0.8, zorder=6))
        ax.set_xlim(-2.0, 10.5)
        ax.set_ylim(-1.5, 8.5)
    for ax in axes[0][1:]:
        ax.set_ylabel("")
    from matplotlib.lines import Line2D

    handles, _labels = axes[0][0].get_legend_handles_labels()  # reference path, start, goal, moving obstacle
    handles += [Line2D([], [], color=styles[p]["color"], ls=styles[p].get("ls", "-"), lw=1.2,
                       label=f"{display_name(p)}: {' | '.join(status[p])}") for p in planners]
    fig.legend(handles=handles, loc="outside right center", fontsize=7, frameon=False, handlelength=3.0,
               title=f"outcome at {' | '.join(speed_text(s) for s in speeds)} m/s (hollow body: contact)",
               title_fontsize=7)
    figure_title(fig, results, f"Corner suite, {variant.upper()}: one run of every planner", fontsize=9,
                 runs=_corner_runs(results))
    return fig


def plot_trajectories(results: Results, traces: dict, folder: Path, variant: str, out: Path) -> Path | None:
    from barn_eval.results.figures.style import _save

    fig = trajectories_figure(results, traces, folder, variant)
    return None if fig is None else _save(fig, out / f"trajectories_{variant}.png", dpi=110)


