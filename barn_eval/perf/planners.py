"""``barn-eval bench planners [--json]``: wall time of one ``act()`` call of each planner in a BARN world.

Each planner drives one episode (its own decisions, the real episode loop) in
each benchmark world; every ``act()`` call is timed with ``perf_counter``.
Reported per planner: median, 90th percentile and mean of the wall time of a
call, the median CPU time of a call (this process only: the honest number on a
busy machine), its control period, and whether the wall median is under the
target (the issue's
targets: each planner well under its control period; DWA under 5 ms at 20 Hz).
The first call of every episode is left out of the statistics (one-time
lazy set-up such as loading weights); planners that fail to load are listed
with their error.
"""

from __future__ import annotations

import json
import platform
import time

import numpy as np

from barn_eval import registry

DEFAULT_WORLDS = "barn_real_sample:1,151,251"
TARGET_MS = {"dwa": 5.0, "fast_dwa": 5.0}  # hard targets of issue 4; others: the control period


class _Timed:
    """Wraps a planner: same interface, every act() call timed."""

    def __init__(self, inner):
        self.inner = inner
        self.times: list[float] = []  # wall seconds per call
        self.cpu: list[float] = []  # CPU seconds of this process per call (robust to a busy machine)

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def reset(self, ctx):
        self._first = True
        return self.inner.reset(ctx)

    def act(self, obs):
        c = time.process_time()
        t = time.perf_counter()
        out = self.inner.act(obs)
        dt = time.perf_counter() - t
        dc = time.process_time() - c
        if not self._first:
            self.times.append(dt)
            self.cpu.append(dc)
        self._first = False
        return out


def add_arguments(parser) -> None:
    parser.add_argument("--worlds", default=DEFAULT_WORLDS, help="worlds as SET:ID,ID (default %(default)s)")
    parser.add_argument("--planners", default=None, help="comma-separated planner names (default: all)")
    parser.add_argument("--speed", type=float, default=0.5, help="maximal speed of the runs, m/s (default: 0.5)")
    parser.add_argument("--max-time", type=float, default=30.0, help="s of simulated time per episode at most (default: 30)")


def bench(names: list[str], world_ref: str, speed: float, max_time: float) -> list[dict]:
    from barn_eval.episode.loop import EpisodeOptions, run_episode
    from barn_eval.worlds.world import WorldError, parse_world_ref, resolve_world_set

    set_name, ids = parse_world_ref(world_ref)
    ws = resolve_world_set(set_name)
    worlds = [ws.load(i) for i in (ids if ids is not None else ws.ids[:3])]
    if not worlds:
        raise WorldError(f"--worlds {world_ref!r} selects no world")
    opts = EpisodeOptions(timeout_s=max_time, record_trajectory=False)
    rows = []
    for name in names:
        try:
            planner = registry.make(name)
        except Exception as e:  # a broken plugin is reported, not fatal
            rows.append({"planner": name, "ok": False, "error": f"{type(e).__name__}: {e}"})
            continue
        timed = _Timed(planner)
        statuses = []
        t0 = time.perf_counter()
        for w in worlds:
            r = run_episode(w, timed, max_speed=speed, seed=0, options=opts)
            statuses.append(r.status.value)
            if r.status.value == "error":
                rows.append({"planner": name, "ok": False, "error": r.error})
                break
        else:
            ms = np.asarray(timed.times) * 1e3
            cpu_ms = np.asarray(timed.cpu) * 1e3
            period = 1e3 / planner.control_rate
            target = TARGET_MS.get(name, period)
            med = float(np.median(ms)) if len(ms) else float("nan")
            rows.append({
                "planner": name, "ok": True, "calls": int(len(ms)),
                "median_ms": round(med, 4),
                "p90_ms": round(float(np.percentile(ms, 90)), 4) if len(ms) else float("nan"),
                "mean_ms": round(float(np.mean(ms)), 4) if len(ms) else float("nan"),
                "cpu_median_ms": round(float(np.median(cpu_ms)), 4) if len(ms) else float("nan"),
                "control_period_ms": round(period, 3), "target_ms": target,
                "meets_target": bool(med < target),
                "statuses": statuses, "wall_s": round(time.perf_counter() - t0, 2),
            })
    return rows


def main(args) -> int:
    names = args.planners.split(",") if getattr(args, "planners", None) else registry.names()
    rows = bench(names, getattr(args, "worlds", DEFAULT_WORLDS) or DEFAULT_WORLDS,
                 float(getattr(args, "speed", 0.5)), float(getattr(args, "max_time", 30.0)))
    if args.json:
        print(json.dumps({"bench": "planners", "worlds": getattr(args, "worlds", DEFAULT_WORLDS),
                          "machine": platform.machine(), "python": platform.python_version(),
                          "results": rows}, indent=1))
        return 0
    for r in rows:
        if not r["ok"]:
            print(f"{r['planner']:<10s} FAILED: {r['error']}")
            continue
        print(f"{r['planner']:<10s} act median {r['median_ms']:.3f} ms  p90 {r['p90_ms']:.3f} ms  "
              f"mean {r['mean_ms']:.3f} ms  cpu median {r['cpu_median_ms']:.3f} ms  ({r['calls']} calls; period {r['control_period_ms']:g} ms, "
              f"target < {r['target_ms']:g} ms: {'met' if r['meets_target'] else 'NOT met'})  "
              f"episodes {','.join(r['statuses'])}")
    return 0
