"""``success_vs_difficulty_S.png``: the success rate of each planner against each difficulty metric at
speed S, the worlds in quantile bins, every bin a point with its Wilson 95 % interval; a line joins two
neighbouring bins only when both hold at least MIN_WORLDS_FOR_LINE worlds (a bin of a few worlds is a
point with its wide interval, not a trend)."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.results.figures.style import (
    DIFFICULTY_BINS,
    METRIC_LABELS,
    METRICS,
    MIN_WORLDS_FOR_LINE,
    PAPER_DPI,
    _plt,
    _save,
    display_name,
    figure_title,
    planner_styles,
    table_order,
)
from barn_eval.results.paper_table import speed_text
from barn_eval.results.scoring import Results, per_world, wilson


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
            ax.errorbar(bx, by, yerr=err, color=st["color"], ls="none", marker=st["marker"], ms=3.2,
                        mfc=st.get("mfc", st["color"]), capsize=1.5, elinewidth=0.6, zorder=3)
            for j in range(len(bins) - 1):  # lines only between well-filled neighbouring bins
                if min(bins[j]["worlds"], bins[j + 1]["worlds"]) >= MIN_WORLDS_FOR_LINE:
                    ax.plot(bx[j:j + 2], by[j:j + 2], color=st["color"], ls=st["ls"], lw=0.9, zorder=2)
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
                      mfc=styles[p].get("mfc", styles[p]["color"]), ms=3.5, label=display_name(p)) for p in planners]
    handles.append(Line2D([], [], color="#999999", lw=0.5, ls=":", label="bin edges"))
    handles.append(Line2D([], [], color="none", label=f"lines only between bins\nof >= {MIN_WORLDS_FOR_LINE} worlds"))
    legend_ax = flat[len(names)] if len(names) < len(flat) else None
    if legend_ax is not None:
        legend_ax.legend(handles=handles, loc="center", fontsize=7.5, frameon=False, handlelength=3.0)
    else:
        fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=7, frameon=False)
    per_bin = len(worlds) / max(1, n_bins)
    figure_title(fig, results,
                 f"Success rate against difficulty at max speed {speed_text(speed)} m/s, 95 % Wilson intervals",
                 f"{len(worlds)} worlds in {n_bins} quantile bins per metric (~{per_bin:.0f} worlds each; points at "
                 f"the bin median); 1 cell = {P.CELL_SIZE:g} m")
    return fig


def plot_success_vs_difficulty(results: Results, out: Path) -> list[Path]:
    if not results.world_metrics or not _metric_names(results):
        return []
    written = []
    for speed in results.speeds:
        fig = success_vs_difficulty_figure(results, speed)
        written.append(_save(fig, out / f"success_vs_difficulty_{speed_text(speed)}.png", PAPER_DPI))
    return written
