"""Result plots (PNG, matplotlib Agg; the only results module that imports matplotlib).

- ``rates.png``: SR / CR / TO bars with Wilson 95 % intervals at each speed, the paper's values as markers.
- ``trajectories_world_W.png``: the stored trajectories of every planner through trace world W
  (the paper's world-207 figure), one panel per speed.
- ``score_vs_difficulty_S.png``: per-world mean score against each difficulty metric, at speed S.
- ``change_rate_world_W.png``: the environment change rate v_c of two planners through world W.
"""

from __future__ import annotations

import math
import os
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from barn_eval.paper_table import method_name, paper_row
from barn_eval.scoring import Results, per_world, summarize


def speed_text(s: float) -> str:
    from barn_eval.paper_table import speed_text as st

    return st(s)

RATE_KEYS = (("success", "SR", "#2e7d32"), ("collision", "CR", "#c62828"), ("timeout", "TO", "#f9a825"))
METRICS = ("distance_to_closest_obstacle", "average_visibility", "dispersion", "characteristic_dimension",
           "tortuosity")
CHANGE_RATE_PAIR = ("drl_nsuo", "dwa")  # preferred planners of the change-rate figure
TRAJECTORY_PREFERRED = ("dwa", "e2e", "drl_nsuo")  # the paper's world-207 figure


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    tmp = path.with_name("." + path.name + f".{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=120, metadata={"Software": None, "Creation Time": None})
    os.replace(tmp, path)
    _plt().close(fig)
    return path


def plot_rates(results: Results, out: Path) -> Path:
    plt = _plt()
    summ = {(s.planner, s.speed): s for s in summarize(results)}
    speeds, planners = results.speeds, results.planner_names
    fig, axes = plt.subplots(1, len(speeds), figsize=(max(5, 1.3 * len(planners)) * len(speeds), 4.2), squeeze=False)
    x = np.arange(len(planners))
    wbar = 0.26
    for ax, speed in zip(axes[0], speeds):
        for j, (key, lab, col) in enumerate(RATE_KEYS):
            vals, lo, hi = [], [], []
            for p in planners:
                s = summ.get((p, speed))
                r = s.rates[key] if s else None
                v = r.value if r else float("nan")
                ci = r.ci if r else (float("nan"), float("nan"))
                vals.append(100 * v)
                lo.append(100 * (v - ci[0]))
                hi.append(100 * (ci[1] - v))
            ax.bar(x + (j - 1) * wbar, vals, wbar, color=col, label=lab, yerr=[lo, hi], capsize=2,
                   error_kw={"lw": 0.8})
            paper = []
            for p in planners:
                pr = paper_row(method_name(p))
                c = pr.cells.get(speed) if pr else None
                paper.append({"success": c.sr, "collision": c.cr, "timeout": c.to}[key] if c else np.nan)
            ax.plot(x + (j - 1) * wbar, paper, "k_", ms=12, mew=2, label="paper" if j == 0 else None)
        ax.set_xticks(x, [method_name(p) for p in planners], rotation=20)
        ax.set_ylim(0, 105)
        ax.set_ylabel("% of episodes")
        ax.set_title(f"max speed {speed_text(speed)} m/s (bars: barn-eval, 95 % Wilson)")
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return _save(fig, out / "rates.png")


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


def _ordered(planners) -> list[str]:
    pref = [p for p in TRAJECTORY_PREFERRED if p in planners]
    return pref + sorted(p for p in planners if p not in pref)


def plot_trajectories(results: Results, out: Path, traces: dict) -> list[Path]:
    plt = _plt()
    from barn_eval.render import draw_trajectory, draw_world

    written = []
    for world_set, world in sorted({(k[2], k[3]) for k in traces}):
        w = _trace_world(results, world)
        if w is None:
            continue
        speeds = sorted({k[1] for k in traces if k[3] == world})
        fig, axes = plt.subplots(1, len(speeds), figsize=(4.2 * len(speeds), 7.0), squeeze=False)
        for ax, speed in zip(axes[0], speeds):
            draw_world(ax, w, title=f"{world_set} world {world}, {speed_text(speed)} m/s")
            planners = _ordered({k[0] for k in traces if k[3] == world and k[1] == speed})
            for i, p in enumerate(planners):
                tr = traces[(p, speed, world_set, world, 0)] if (p, speed, world_set, world, 0) in traces else None
                if tr is None or len(tr["pose"]) == 0:
                    continue
                draw_trajectory(ax, tr["pose"][:, :2], label=f"{method_name(p)} ({tr['status']})",
                                color=f"C{i}")
            ax.legend(loc="lower right", fontsize=6)
        fig.tight_layout()
        written.append(_save(fig, out / f"trajectories_world_{world}.png"))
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


def plot_score_vs_difficulty(results: Results, out: Path) -> list[Path]:
    plt = _plt()
    if not results.world_metrics:
        return []
    names = [m for m in METRICS if any(m in v for v in results.world_metrics.values())]
    if not names:
        names = sorted({k for v in results.world_metrics.values() for k in v if not k.startswith("norm_")
                        and k != "ref_path_m"})[:6]
    if not names:
        return []
    pw = defaultdict(list)
    for r in per_world(results):
        pw[(r.planner, r.speed)].append(r)
    written = []
    for speed in results.speeds:
        fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.2), squeeze=False, sharey=True)
        for ax, m in zip(axes[0], names):
            for i, p in enumerate(results.planner_names):
                rows = pw.get((p, speed), [])
                xs = np.array([results.world_metrics.get((r.world_set, r.world), {}).get(m, np.nan) for r in rows])
                ys = np.array([r.mean_score for r in rows])
                ok = np.isfinite(xs)
                if not ok.any():
                    continue
                ax.scatter(xs[ok], ys[ok], s=8, alpha=0.5, color=f"C{i}", label=method_name(p))
                if ok.sum() >= 20:  # binned mean (quintiles): the trend
                    edges = np.quantile(xs[ok], np.linspace(0, 1, 6))
                    idx = np.clip(np.searchsorted(edges, xs[ok], side="right") - 1, 0, 4)
                    cx = [xs[ok][idx == b].mean() for b in range(5) if (idx == b).any()]
                    cy = [ys[ok][idx == b].mean() for b in range(5) if (idx == b).any()]
                    ax.plot(cx, cy, "-", color=f"C{i}", lw=1.2)
            ax.set_xlabel(m.replace("_", " "))
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel("mean score per world")
        axes[0][0].legend(fontsize=6)
        fig.suptitle(f"score vs difficulty, max speed {speed_text(speed)} m/s", fontsize=10)
        fig.tight_layout()
        written.append(_save(fig, out / f"score_vs_difficulty_{speed_text(speed)}.png"))
    return written


def make_plots(results: Results, out: str | Path) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if not results.episodes:
        return []
    traces = _traces(results)
    written = [plot_rates(results, out)]
    written += plot_score_vs_difficulty(results, out)
    if traces:
        written += plot_trajectories(results, out, traces)
        written += plot_change_rate(results, out, traces)
    return [p for p in written if p is not None and not (isinstance(p, float) and math.isnan(p))]
