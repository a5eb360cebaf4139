"""The DynaBARN report (``barn-eval report DIR`` of a ``--protocol dynabarn`` benchmark): table.md and
dynabarn.csv (SR / CR / TO with intervals over worlds, overall and by level: easy 0-19, medium 20-39,
hard 40-59; both score columns; the mover columns), and a trajectory figure of the trace world (a hard
one) with the movers' paths drawn over time.

Rates, intervals and mean scores come from :func:`barn_eval.results.scoring.summarize` (Wilson intervals on the
world-level effective n when runs repeat worlds; bootstrap over worlds for the scores), as in every
other table; this module only splits the episodes by level. Everything written is a pure function of
the episode files, so a rerun writes the same bytes.
"""

from __future__ import annotations

import dataclasses
import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.bench.config import BenchmarkError, profile_text
from barn_eval.bench.protocols import report_of
from barn_eval.results.figures.style import display_name, table_order
from barn_eval.results.scoring import Results, load_results, summarize, write_texts

LEVELS = ("all",) + tuple(name for name, _lo, _hi in P.DYNABARN_LEVELS)
DASH = "—"


def is_dynabarn_run(meta: dict) -> bool:
    return report_of(meta.get("config", {})) == "dynabarn"


def _level_results(results: Results, level: str) -> Results:
    if level == "all":
        return results
    eps = [e for e in results.episodes if P.dynabarn_level(e.world) == level]
    return dataclasses.replace(results, episodes=eps)


def _pct(rate) -> str:
    lo, hi = rate.ci
    if not rate.n:
        return DASH
    return f"{100 * rate.value:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"


def _num(x, ci=None, nd=3) -> str:
    if not math.isfinite(x):
        return DASH
    return f"{x:.{nd}f}" + (f" [{ci[0]:.{nd}f}, {ci[1]:.{nd}f}]" if ci and all(map(math.isfinite, ci)) else "")


def rows(results: Results) -> list[dict]:
    """One row per (planner, speed, level): the summary and the mover columns."""
    out = []
    for level in LEVELS:
        sub = _level_results(results, level)
        if not sub.episodes:
            continue
        by_key = {(e.planner, e.speed): [] for e in sub.episodes}
        for e in sub.episodes:
            by_key[(e.planner, e.speed)].append(e)
        for s in summarize(sub):
            eps = by_key[(s.planner, s.speed)]
            coll = [e for e in eps if e.status == "collision"]
            near = np.array([e.min_moving_dist_m for e in eps if math.isfinite(e.min_moving_dist_m)])
            out.append({"planner": s.planner, "speed": s.speed, "level": level, "summary": s,
                        "mover_share": (sum(e.contact == "moving" for e in coll) / len(coll)) if coll else math.nan,
                        "median_nearest_m": float(np.median(near)) if len(near) else math.nan,
                        "start_hits": sum(e.status == "collision" and e.time_s == 0.0 for e in eps)})
    order = {p: i for i, p in enumerate(table_order({r["planner"] for r in out}))}
    out.sort(key=lambda r: (r["speed"], LEVELS.index(r["level"]), order[r["planner"]]))
    return out


def _provenance(results: Results) -> list[str]:
    lines = []
    for d, m in zip(results.dirs, results.runs):
        c = m.get("config", {})
        phase = f"fixed phase {c['phase_s']:g} s" if c.get("phase_s") is not None else "phase drawn per run from the seed"
        lines.append(f"- `{d}`: {len(c.get('worlds', []))} worlds x {c.get('runs')} runs, {phase}; planners "
                     f"{', '.join(c.get('planners', []))}; speeds {', '.join(f'{s:g}' for s in c.get('speeds', []))} "
                     f"m/s; simulator profile {profile_text(c)}; rules {m.get('rules', {}).get('name', '?')}; "
                     f"world set {m.get('world_set', {}).get('name', '?')} ({m.get('world_set', {}).get('hash', '?')[:16]})")
    return lines


def table_md(results: Results) -> str:
    out = io.StringIO()
    w = out.write
    w("# DynaBARN: the challenge's 60 dynamic worlds\n\n")
    w("\n".join(_provenance(results)) + "\n\n")
    w("SR / CR / TO: success, collision and timeout rates with 95% Wilson intervals on the world-level effective n "
      "(runs of one world are not independent). Levels: easy = worlds 0-19, medium 20-39, hard 40-59. "
      f"**Score**: the intended metric, OT = {P.DYNABARN_PATH_M:g} m (the straight start-goal line) / the run's "
      f"maximal speed, 1[success] OT / clip(AT, {P.SCORE_CLIP_LOW:g} OT, {P.SCORE_CLIP_HIGH:g} OT), with a bootstrap "
      "interval over worlds. **run.py score (broken)**: the challenge's own formula for these worlds as written "
      f"(episodes.csv column `score_challenge`): its path length is "
      f"{P.DYNABARN_RUNPY_GOAL_X - P.DYNABARN_RUNPY_INIT_X:g} m, so every success scores "
      f"{P.dynabarn_runpy_score(True, 1.0):g} whatever its time; given only to compare with the challenge's reports. "
      "Mover share: the share of collisions that touched a mover (the rest touched a wall). Nearest: the median "
      "over episodes of the nearest approach of the robot's body to any mover. Start hits: collisions at t = 0 (a "
      "mover over the start pose at that phase).\n\n")
    speeds = sorted({r["speed"] for r in rows(results)})
    all_rows = rows(results)
    for speed in speeds:
        w(f"## {speed:g} m/s\n\n")
        w("| planner | level | N | SR | CR | TO | error | score | run.py score (broken) | mover share | nearest m "
          "| start hits |\n")
        w("|---|---|---|---|---|---|---|---|---|---|---|---|\n")
        for r in (r for r in all_rows if r["speed"] == speed):
            s = r["summary"]
            w(f"| {display_name(r['planner'])} | {r['level']} | {s.n} | {_pct(s.rates['success'])} | "
              f"{_pct(s.rates['collision'])} | {_pct(s.rates['timeout'])} | {s.rates['error'].k} | "
              f"{_num(s.score, s.score_ci)} | {_num(s.score_challenge, nd=4)} | "
              f"{_num(r['mover_share'], nd=2)} | {_num(r['median_nearest_m'], nd=2)} | {r['start_hits']} |\n")
        w("\n")
    inc = [(d, have, want) for d, (have, want, _m) in zip(results.dirs, results.counts) if want and have < want]
    for d, have, want in inc:
        w(f"**Incomplete**: `{d}` holds {have} of {want} episodes.\n\n")
    return out.getvalue()


def dynabarn_csv(results: Results) -> str:
    out = io.StringIO()
    out.write("planner,speed,level,n,n_worlds,runs_per_world,sr,sr_lo,sr_hi,cr,cr_lo,cr_hi,to,to_lo,to_hi,errors,"
              "score,score_lo,score_hi,score_runpy_broken,mover_share,median_nearest_m,start_hits\n")
    for r in rows(results):
        s = r["summary"]
        rates = [v for k in ("success", "collision", "timeout") for v in (s.rates[k].value, *s.rates[k].ci)]
        vals = [r["planner"], f"{r['speed']:g}", r["level"], s.n, s.n_worlds, s.runs_per_world, *rates,
                s.rates["error"].k, s.score, *s.score_ci, s.score_challenge, r["mover_share"],
                r["median_nearest_m"], r["start_hits"]]
        out.write(",".join(v if isinstance(v, str) else repr(round(float(v), 6)) if isinstance(v, float) else str(v)
                           for v in vals) + "\n")
    return out.getvalue()


def trajectories_figure(results: Results, traces: dict, world_id: int, world):
    """Run 0 of every planner through ``world``, one map per speed, the movers' paths coloured by time."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    from barn_eval.results.figures.style import _plt, figure_title, planner_styles

    plt = _plt()
    speeds = sorted({k[1] for k in traces if k[3] == world_id})
    planners = table_order({k[0] for k in traces if k[3] == world_id})
    styles = planner_styles(planners)
    fig, axes = plt.subplots(1, len(speeds), figsize=(6.2 * len(speeds) + 1.5, 6.4), squeeze=False,
                             layout="constrained")
    cmap, lc = plt.get_cmap("viridis"), None
    t_end = max((float(tr["t"][-1]) for k, tr in traces.items() if k[3] == world_id and k[4] == 0), default=1.0)
    norm = plt.Normalize(0.0, max(t_end, 1e-6))  # one time scale for every panel (one colour bar)
    for ax, speed in zip(axes[0], speeds):
        trs = {p: traces[k] for k in sorted(traces) if k[1] == speed and k[3] == world_id and k[4] == 0
               for p in [k[0]]}
        for cx, cy, ln, wd, yaw in world.boxes:
            ax.add_patch(Rectangle((cx - ln / 2, cy - wd / 2), ln, wd, angle=math.degrees(yaw), rotation_point="center",
                                   color="0.35", zorder=2))
        longest = max(trs.values(), key=lambda tr: float(tr["t"][-1]), default=None)
        if longest is not None and "moving" in longest:
            t, mv = np.asarray(longest["t"]), np.asarray(longest["moving"])
            for j in range(mv.shape[1]):
                xy = mv[:, j, :2]
                seg = np.stack([xy[:-1], xy[1:]], axis=1)
                keep = np.hypot(*(xy[1:] - xy[:-1]).T) < 2.0  # not across an open path's wrap-around jump
                lc = LineCollection(seg[keep], cmap=cmap, norm=norm, lw=1.0, alpha=0.8, zorder=3)
                lc.set_array(t[:-1][keep])
                ax.add_collection(lc)
        for p, tr in trs.items():
            pose = np.asarray(tr["pose"])
            st = str(tr["status"])
            ax.plot(pose[:, 0], pose[:, 1], color=styles[p]["color"], lw=1.6, zorder=5,
                    label=f"{display_name(p)}: {st}")
            ax.plot(pose[-1, 0], pose[-1, 1], marker="x" if st == "collision" else "o", color=styles[p]["color"],
                    ms=6, zorder=6)
        ax.plot(*world.start[:2], marker=">", color="k", ms=8, zorder=7)
        ax.add_patch(plt.Circle(tuple(world.goal), P.DYNABARN_SUCCESS_RADIUS, fill=False, ls="--", color="k"))
        ax.set_xlim(-12, 12.5)
        ax.set_ylim(-12, 12)
        ax.set_aspect("equal")
        ax.set_title(f"{speed:g} m/s (run 0)", fontsize=9)
        ax.legend(fontsize=7, loc="lower left")
    if lc is not None:
        fig.colorbar(lc, ax=axes[0].tolist(), label="sim time of the movers' positions [s]", shrink=0.8)
    level = P.dynabarn_level(world_id) if world_id < P.DYNABARN_N_WORLDS else "?"
    figure_title(fig, results, f"DynaBARN world {world_id} ({level}, {len(world.params.get('movers', ()))} movers, "
                 f"challenge index {P.DYNABARN_INDEX0 + world_id}): the robots' paths (x = collision) and the "
                 "movers' paths over time, until the longest run ends")
    return fig


def write_dynabarn_report(dirs: Sequence[str | Path], out: str | Path, *, plots: bool = True) -> list[Path]:
    results = load_results(dirs)
    bad = [str(d) for d, m in zip(results.dirs, results.runs) if not is_dynabarn_run(m)]
    if bad:
        raise BenchmarkError(f"{', '.join(bad)}: not a --protocol dynabarn benchmark; report it separately")
    out = Path(out)
    written = write_texts(out, {"table.md": table_md(results), "dynabarn.csv": dynabarn_csv(results)})
    if plots:
        from barn_eval.results.figures.plots import _traces
        from barn_eval.results.figures.style import _save
        from barn_eval.worlds.world import WorldSet, resolve_world_set

        traces = _traces(results)
        for m in results.runs[:1]:  # the first folder's trace worlds (one world set)
            for wid in m["config"].get("trace_worlds", []):
                if not any(k[3] == wid for k in traces):
                    continue
                try:
                    ws = resolve_world_set(m["world_set"]["name"])
                except Exception:  # noqa: BLE001 - the set is not here: the figure needs its walls
                    continue
                assert isinstance(ws, WorldSet)
                fig = trajectories_figure(results, traces, wid, ws.load(wid))
                written.append(_save(fig, out / f"trajectories_world{wid}.png"))
    return written
