"""Result plots (PNG, matplotlib Agg; the only results module that imports matplotlib).

- ``rates.png``: the paper figure of SR / CR / TO with Wilson 95 % intervals, planners in Table I order,
  one panel per speed, the paper's Table I values as labelled marks, N in the title.
- ``trajectories_world_W.png``: the stored trajectories of every planner through trace world W
  (the paper's world-207 figure), one panel per speed, one style per planner, the robot's footprint
  where a run ended in contact, the legend beside the maps.
- ``success_vs_difficulty_S.png``: success rate against each difficulty metric (the worlds in quantile
  bins), with Wilson 95 % intervals, at speed S.
- ``change_rate_world_W.png``: the environment change rate v_c of two planners through world W.

The ``*_figure`` functions build a figure and return it (tests inspect them); the ``plot_*`` functions
save it.
"""

from __future__ import annotations

import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.paper_table import (
    method_name,
    paper_row,
    speed_text,  # noqa: F401 - used by the figures' titles
)
from barn_eval.plot_style import (  # noqa: F401 - re-exported: the figures' shared names
    _EXTRA_STYLES,
    BOX_MUTED,
    CHANGE_RATE_PAIR,
    DIFFICULTY_BINS,
    DISPLAY_NAMES,
    METRIC_LABELS,
    METRICS,
    NOT_THE_PAPERS,
    OBSTACLE_MUTED,
    PAPER_DPI,
    PLANNER_STYLES,
    RATE_KEYS,
    REF_PATH_STYLE,
    _n_text,
    _plt,
    _save,
    _set_text,
    display_name,
    planner_styles,
    table_order,
)
from barn_eval.scoring import Results, per_world, summarize, wilson


def rates_figure(results: Results):
    """SR / CR / TO per planner (Table I order), one panel per speed, the paper's values as marks."""
    plt = _plt()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    summ = {(s.planner, s.speed): s for s in summarize(results)}
    speeds, planners = results.speeds, table_order(results.planner_names)
    fig, axes = plt.subplots(len(speeds), 1, figsize=(7.0, 1.2 + 1.4 * len(speeds)), sharex=True,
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
                if p in NOT_THE_PAPERS:
                    ax.plot([xi], [v], "D", ms=3.6, mfc="white", mec="black", mew=0.9, zorder=4)
                else:
                    ax.plot([xi], [v], "_", ms=8.5, mew=2.0, color="black", zorder=4)
        ax.set_ylim(0, 108)
        ax.set_yticks([0, 25, 50, 75, 100])
        ax.set_ylabel("% of episodes", fontsize=8)
        ax.tick_params(labelsize=7.5)
        ax.text(0.005, 0.97, f"max speed {speed_text(speed)} m/s", transform=ax.transAxes, ha="left",
                va="top", fontsize=8, fontweight="bold")
        ax.grid(axis="y", alpha=0.3, zorder=0)
        ax.set_axisbelow(True)
    axes[-1][0].set_xticks(x, [display_name(p) for p in planners])
    for ax in axes[:, 0]:
        ax.tick_params(axis="x", length=0)
    ns = [s.n for s in summ.values()]
    worlds = sorted({s.n_worlds for s in summ.values()})
    runs = sorted({s.runs_per_world for s in summ.values()})
    fig.suptitle(f"Success (SR), collision (CR) and timeout (TO) rates with 95 % Wilson intervals\n"
                 f"{_n_text(ns)} episodes per bar ({'/'.join(map(str, worlds))} {_set_text(results)} worlds x "
                 f"{'/'.join(map(str, runs))} run)", fontsize=8)
    handles = [Patch(color=col, label=lab) for _k, lab, col in RATE_KEYS]
    handles.append(Line2D([], [], ls="none", marker="_", ms=8.5, mew=2.0, color="black",
                          label="paper, Table I (Gazebo)"))
    if any(p in NOT_THE_PAPERS for p in planners):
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
    from barn_eval.runner import TRACES_DIR, trace_world_filename
    from barn_eval.world import World, WorldError, WorldSet, resolve_world_set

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
    from barn_eval.runner import TRACES_DIR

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

    from barn_eval.render import draw_footprint, draw_trajectory, draw_world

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
    fig.suptitle(f"{world_set} world {world}: run 0 of every planner", fontsize=9)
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


def plot_change_rate(results: Results, out: Path, traces: dict) -> list[Path]:
    plt = _plt()
    written = []
    for world_set, world in sorted({(k[2], k[3]) for k in traces}):
        speeds = sorted({k[1] for k in traces if k[3] == world})
        planners = {k[0] for k in traces if k[3] == world}
        pair = [p for p in CHANGE_RATE_PAIR if p in planners]
        pair += [p for p in sorted(planners) if p not in pair]
        pair = pair[:2]
        if not pair:
            continue
        fig, axes = plt.subplots(len(speeds), 1, figsize=(7.5, 2.8 * len(speeds)), squeeze=False)
        for ax, speed in zip(axes[:, 0], speeds):
            for i, p in enumerate(pair):
                tr = traces.get((p, speed, world_set, world, 0))
                if tr is None or len(tr["change_rate"]) == 0:
                    continue
                cr = tr["change_rate"]
                t = tr["t"][1:1 + len(cr)] if len(tr["t"]) > len(cr) else np.arange(len(cr), dtype=float)
                ax.plot(t[: len(cr)], cr[: len(t)], color=f"C{i}", lw=1.0,
                        label=f"{method_name(p)} ({tr['status']}, mean {np.nanmean(cr):.3f})")
            ax.axhline(1.0, color="k", lw=0.5, ls=":")
            ax.set_xlabel("time [s]")
            ax.set_ylabel("change rate $v_c$")
            ax.set_title(f"{world_set} world {world}, {speed_text(speed)} m/s")
            ax.legend(fontsize=7)
        fig.tight_layout()
        written.append(_save(fig, out / f"change_rate_world_{world}.png"))
    return written


def difficulty_bins(values, n_bins: int = DIFFICULTY_BINS) -> np.ndarray:
    """Quantile bin edges of the finite ``values`` (fewer bins when values repeat)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return np.array([])
    return np.unique(np.quantile(v, np.linspace(0.0, 1.0, n_bins + 1)))


def binned_success(xs, successes, runs, edges) -> list[dict]:
    """Per bin of ``edges`` (the last bin closed): the bin's range, its median x, successes k of n
    episodes, the rate and its Wilson 95 % interval. Worlds whose x is not finite are left out."""
    xs, k_, n_ = (np.asarray(a, dtype=float) for a in (xs, successes, runs))
    ok = np.isfinite(xs)
    xs, k_, n_ = xs[ok], k_[ok], n_[ok]
    nb = len(edges) - 1
    if nb < 1:
        return []
    idx = np.clip(np.searchsorted(edges, xs, side="right") - 1, 0, nb - 1)
    out = []
    for b in range(nb):
        m = idx == b
        k, n = int(k_[m].sum()), int(n_[m].sum())
        if n == 0:
            continue
        lo, hi = wilson(k, n)
        out.append({"lo": float(edges[b]), "hi": float(edges[b + 1]), "x": float(np.median(xs[m])),
                    "worlds": int(m.sum()), "k": k, "n": n, "rate": k / n, "ci": (lo, hi)})
    return out


def _metric_names(results: Results) -> list[str]:
    names = [m for m in METRICS if any(m in v for v in results.world_metrics.values())]
    if not names:
        names = sorted({k for v in results.world_metrics.values() for k in v if not k.startswith("norm_")
                        and k != "ref_path_m"})[:5]
    return names


def success_vs_difficulty_figure(results: Results, speed: float, n_bins: int = DIFFICULTY_BINS):
    """Success rate of each planner in quantile bins of each difficulty metric, at one speed."""
    plt = _plt()
    from matplotlib.lines import Line2D

    names = _metric_names(results)
    planners = table_order(results.planner_names)
    styles = planner_styles(planners)
    rows = defaultdict(list)
    for r in per_world(results):
        if r.speed == speed:
            rows[r.planner].append(r)
    worlds = sorted({(r.world_set, r.world) for rs in rows.values() for r in rs})
    ncol = 3
    nrow = math.ceil((len(names) + 1) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(7.5, 2.35 * nrow + 0.5), squeeze=False, sharey=True,
                             layout="constrained")
    flat = list(axes.ravel())
    lowest = 100.0
    for ax, m in zip(flat, names):
        edges = difficulty_bins([results.world_metrics.get(wk, {}).get(m, np.nan) for wk in worlds], n_bins)
        span = (edges[-1] - edges[0]) if len(edges) > 1 else 1.0
        for i, p in enumerate(planners):
            rs = rows.get(p, [])
            xs = [results.world_metrics.get((r.world_set, r.world), {}).get(m, np.nan) for r in rs]
            bins = binned_success(xs, [r.successes for r in rs], [r.runs for r in rs], edges)
            if not bins:
                continue
            dx = 0.022 * span * (i - (len(planners) - 1) / 2)  # dodge: intervals side by side
            bx = np.array([b["x"] for b in bins]) + dx
            by = np.array([100 * b["rate"] for b in bins])
            err = np.array([[100 * (b["rate"] - b["ci"][0]) for b in bins],
                            [100 * (b["ci"][1] - b["rate"]) for b in bins]])
            lowest = min(lowest, float(np.min(by - err[0])))
            st = styles[p]
            ax.errorbar(bx, by, yerr=err, color=st["color"], ls=st["ls"], lw=0.9, marker=st["marker"], ms=3.2,
                        capsize=1.5, elinewidth=0.6)
        for e in edges[1:-1]:
            ax.axvline(e, color="#999999", lw=0.5, ls=":", zorder=0)
        ax.set_xlabel(METRIC_LABELS.get(m, m.replace("_", " ")), fontsize=7.5)
        ax.tick_params(labelsize=7)
        ax.grid(axis="y", alpha=0.3)
    flat[0].set_ylim(max(0.0, 10 * math.floor(lowest / 10) - 2), 102)  # shared by every panel
    for row in axes:
        row[0].set_ylabel("success rate [%]", fontsize=7.5)
    for ax in flat[len(names):]:
        ax.axis("off")
    handles = [Line2D([], [], color=styles[p]["color"], ls=styles[p]["ls"], lw=0.9, marker=styles[p]["marker"],
                      ms=3.5, label=display_name(p)) for p in planners]
    handles.append(Line2D([], [], color="#999999", lw=0.5, ls=":", label="bin edges"))
    legend_ax = flat[len(names)] if len(names) < len(flat) else None
    if legend_ax is not None:
        legend_ax.legend(handles=handles, loc="center", fontsize=7.5, frameon=False, handlelength=3.0)
    else:
        fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=7, frameon=False)
    per_bin = len(worlds) / max(1, n_bins)
    fig.suptitle(f"Success rate against difficulty at max speed {speed_text(speed)} m/s, 95 % Wilson intervals\n"
                 f"{len(worlds)} worlds in {n_bins} quantile bins per metric (~{per_bin:.0f} worlds each; points at "
                 f"the bin median); 1 cell = {P.CELL_SIZE:g} m", fontsize=8)
    return fig


def plot_success_vs_difficulty(results: Results, out: Path) -> list[Path]:
    if not results.world_metrics or not _metric_names(results):
        return []
    written = []
    for speed in results.speeds:
        fig = success_vs_difficulty_figure(results, speed)
        written.append(_save(fig, out / f"success_vs_difficulty_{speed_text(speed)}.png", PAPER_DPI))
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
