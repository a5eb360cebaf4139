"""``barn-eval bench episode [--json]``: where an episode's CPU time goes, component by component.

Each planner drives real episodes (the real loop, its own decisions) on real BARN worlds under each
profile, while the functions that do the work are wrapped by timers that count *exclusive* CPU time
(a component's time without the components it calls). The components:

- ``sim physics+collision``: Simulator.step (kinematics, odometry, fcl contact), Simulator.clearance;
- ``sim lidar``: Simulator.scan;
- ``costmap scan update`` (ray tracing and marking), ``costmap inflation``, ``costmap footprint clearing``;
- ``navfn``: NavFn.plan (the wavefront and the descent);
- ``dwa rollouts`` (score_rollouts, score_rollouts_pruned), ``dwa distance grids`` (grid_distance, grid_distance_box);
- ``eband band`` (the force sweep and the gap filling kernels);
- ``network``: the top-level torch module call of a learned planner;
- ``planner other``: the rest of act() (the planner's own Python: state machine, samples, observation);
- ``episode loop``: the rest of run_episode (the runner's loop, verdicts, records).

Reported per planner and profile: the episode CPU time per control step, each component's share and
time per step, and the statuses of the episodes (worlds that time out are the expensive ones). The
runner's own overhead across processes (spawn, pickling, CSV) is measured apart: a benchmark of the
same episodes through the process pool against the same episodes in this process.
"""

from __future__ import annotations

import importlib
import json
import platform
import time

from barn_eval import registry

DEFAULT_WORLDS = "barn_real:0,3,101,207"  # world 0: DWA times out there (2000 steps of 20 Hz)
DEFAULT_PLANNERS = "dwa,fast_dwa,eband,e2e,drl_vo,drl_nsuo"

# (component, module, attribute path): wrapped for the duration of a measurement
COMPONENTS = (
    ("sim physics+collision", "barn_eval.sim.simulator", "Simulator.step"),
    ("sim physics+collision", "barn_eval.sim.simulator", "Simulator.clearance"),
    ("sim lidar", "barn_eval.sim.simulator", "Simulator.scan"),
    ("costmap scan update", "barn_eval.nav.costmap", "Costmap.update_scan"),
    ("costmap inflation", "barn_eval.nav.costmap", "Costmap.inflate"),
    ("costmap inflation", "barn_eval.nav.costmap", "Costmap.inflate_changed"),
    ("costmap footprint clearing", "barn_eval.nav.costmap", "Costmap.clear_footprint"),
    ("navfn", "barn_eval.nav.navfn", "NavFn.plan"),
    ("dwa rollouts", "planners.dwa", "score_rollouts"),  # the blind backup's short check
    ("dwa rollouts", "planners.dwa", "score_rollouts_pruned"),
    ("dwa distance grids", "planners.dwa", "grid_distance"),
    ("dwa distance grids", "planners.dwa", "grid_distance_box"),
    ("eband band", "planners.eband", "force_sweep"),
    ("eband band", "planners.eband", "_fill"),
)
ACT = "planner other"
LOOP = "episode loop"


class _Clock:
    """Exclusive CPU time per component: a stack of running components, each charged its own time."""

    def __init__(self):
        self.total: dict[str, float] = {}
        self.stack: list[list] = []  # [name, start, children's time]

    def wrap(self, name, fn):
        clock = self

        def timed(*a, **kw):
            clock.stack.append([name, time.process_time(), 0.0])
            try:
                return fn(*a, **kw)
            finally:
                nm, t0, inner = clock.stack.pop()
                dt = time.process_time() - t0
                clock.total[nm] = clock.total.get(nm, 0.0) + dt - inner
                if clock.stack:
                    clock.stack[-1][2] += dt

        return timed


def _patch(clock: _Clock) -> list[tuple]:
    undo = []
    for name, mod, attr in COMPONENTS:
        try:
            m = importlib.import_module(mod)
        except ImportError:
            continue
        owner, _, leaf = attr.rpartition(".")
        obj = getattr(m, owner, None) if owner else m
        if obj is None or not hasattr(obj, leaf):  # a component this tree does not have
            continue
        orig = obj.__dict__[leaf] if hasattr(obj, "__dict__") and leaf in obj.__dict__ else getattr(obj, leaf)
        setattr(obj, leaf, clock.wrap(name, orig))
        undo.append((obj, leaf, orig))
    try:
        import torch

        orig_call = torch.nn.Module.__call__
        depth = [0]
        timed_call = clock.wrap("network", orig_call)

        def call(self, *a, **kw):  # only the outermost module call is a "network" call
            depth[0] += 1
            try:
                return timed_call(self, *a, **kw) if depth[0] == 1 else orig_call(self, *a, **kw)
            finally:
                depth[0] -= 1

        torch.nn.Module.__call__ = call
        undo.append((torch.nn.Module, "__call__", orig_call))
    except ImportError:
        pass
    return undo


def profile_planner(name: str, worlds, speed: float, profile: str, timeout_s: float) -> dict:
    from barn_eval.episode.loop import EpisodeOptions, run_episode
    from barn_eval.sim.specs import make_profile

    planner = registry.make(name)
    opts = EpisodeOptions(profile=make_profile(profile, {}), timeout_s=timeout_s, record_trajectory=False)
    clock = _Clock()
    act = planner.act
    calls = [0]
    timed_act = clock.wrap(ACT, act)

    def counted(obs):
        calls[0] += 1
        return timed_act(obs)

    planner.act = counted  # an instance attribute: the planner's own act, timed and counted
    run_episode(worlds[0], planner, max_speed=speed, seed=1, options=EpisodeOptions(timeout_s=1.0))  # warm-up
    undo = _patch(clock)
    clock.total.clear()
    calls[0] = 0
    statuses = []
    t0 = time.process_time()
    try:
        for i, w in enumerate(worlds):
            clock.stack.append([LOOP, time.process_time(), 0.0])
            r = run_episode(w, planner, max_speed=speed, seed=i, options=opts)
            nm, ts, inner = clock.stack.pop()
            clock.total[LOOP] = clock.total.get(LOOP, 0.0) + time.process_time() - ts - inner
            statuses.append(r.status.value)
    finally:
        for obj, leaf, orig in reversed(undo):
            setattr(obj, leaf, orig)
        planner.act = act
    cpu = time.process_time() - t0
    steps = max(calls[0], 1)
    parts = _parts(clock.total, cpu, steps)
    return {"planner": name, "profile": profile, "speed": speed, "episodes": statuses, "control_steps": steps,
            "cpu_s": round(cpu, 3), "us_per_step": round(1e6 * cpu / steps, 1), "components": parts}


def _parts(total: dict[str, float], cpu: float, steps: int | None = None) -> dict:
    """Each component's seconds and share of ``cpu``, largest first (and per control step, given ``steps``)."""
    out = {}
    for k, v in sorted(total.items(), key=lambda kv: -kv[1]):
        out[k] = {"s": round(v, 4), "share": round(v / cpu, 4) if cpu > 0 else 0.0}
        if steps is not None:
            out[k]["us_per_step"] = round(1e6 * v / max(steps, 1), 1)
    return out


def benchmark_split(folder, every: int, planners: tuple[str, ...] = ()) -> dict:
    """Where a finished benchmark's own CPU time goes: the rows of every ``every``-th world of ``folder``
    (all its planners, speeds and runs, or ``planners``), replayed in this process exactly as the worker
    ran them (each checked against its row), with the components of :func:`profile_planner`; per planner
    and over all of them, so each planner weighs as much as its episodes cost the benchmark."""
    from pathlib import Path

    from barn_eval.agents import budget
    from barn_eval.bench.errors import BenchmarkError
    from barn_eval.bench.files import EPISODES_NAME, read_episode_file
    from barn_eval.bench.replay import replayed

    try:
        rows = read_episode_file(Path(folder) / EPISODES_NAME)
    except FileNotFoundError:
        raise BenchmarkError(f"--from {folder}: no {EPISODES_NAME} there; give a folder written by "
                             f"'barn-eval benchmark --out'") from None
    worlds = sorted({int(r["world"]) for r in rows})[::every]
    chosen = set(worlds)
    clock = _Clock()
    undo = _patch(clock)
    call = budget.CallGuard.call
    budget.CallGuard.call = clock.wrap(ACT, call)  # every call into a planner: its own code beyond the components
    per: dict[str, dict] = {}
    try:
        # an episode's time is from the end of the one before (the replay's own work, e.g. loading its world,
        # included); what no component took of it is the episode loop's
        before, t0 = dict(clock.total), time.process_time()
        for row, ep in replayed(folder, lambda r: int(r["world"]) in chosen, planners):
            dt = time.process_time() - t0
            spent = {k: v - before.get(k, 0.0) for k, v in clock.total.items() if v != before.get(k, 0.0)}
            spent[LOOP] = dt - sum(spent.values())
            clock.total[LOOP] = clock.total.get(LOOP, 0.0) + spent[LOOP]
            d = per.setdefault(row["planner"], {"episodes": 0, "cpu_s": 0.0, "sim_s": 0.0, "steps": 0, "total": {}})
            d["episodes"] += 1
            d["cpu_s"] += dt
            d["sim_s"] += float(row["time_s"])
            d["steps"] += int((ep.result.info or {}).get("control_steps", 0))
            for k, v in spent.items():
                d["total"][k] = d["total"].get(k, 0.0) + v
            before, t0 = dict(clock.total), time.process_time()
    finally:
        budget.CallGuard.call = call
        for obj, leaf, orig in reversed(undo):
            setattr(obj, leaf, orig)
    cpu = sum(d["cpu_s"] for d in per.values())
    out = {"folder": str(folder), "every": every, "worlds": worlds, "cpu_s": round(cpu, 4),
           "episodes": sum(d["episodes"] for d in per.values()),
           "components": _parts(clock.total, cpu), "planners": {}}
    for name, d in sorted(per.items(), key=lambda kv: -kv[1]["cpu_s"]):
        out["planners"][name] = {"episodes": d["episodes"], "cpu_s": round(d["cpu_s"], 4),
                                 "share_of_run": round(d["cpu_s"] / cpu, 4) if cpu > 0 else 0.0,
                                 "simulated_s": round(d["sim_s"], 1), "control_steps": d["steps"],
                                 "ms_per_control_step": round(1e3 * d["cpu_s"] / max(d["steps"], 1), 3),
                                 "components": _parts(d["total"], d["cpu_s"])}
    return out


def add_arguments(parser) -> None:
    parser.add_argument("--worlds", default=DEFAULT_WORLDS, help="worlds as SET:ID,ID (default %(default)s)")
    parser.add_argument("--planners", default=None,
                        help=f"comma-separated planner names (default: {DEFAULT_PLANNERS}; with --from: all of the run's)")
    parser.add_argument("--profiles", default="ideal,gazebo", help="simulator profiles (default: %(default)s)")
    parser.add_argument("--speed", type=float, default=0.5, help="maximal speed, m/s (default: 0.5)")
    parser.add_argument("--max-time", type=float, default=100.0, help="episode timeout, s (default: 100)")
    parser.add_argument("--from", dest="from_run", metavar="DIR", default=None,
                        help="instead: a finished benchmark folder, whose own episodes (of every --every-th world; "
                             "--planners to choose among its planners) are replayed and split")
    parser.add_argument("--every", type=int, default=10, help="with --from: every N-th world (default: %(default)s)")


def _print_parts(parts: dict) -> None:
    for k, c in parts.items():
        print(f"    {k:<28s} {100 * c['share']:5.1f} %  ({c['s']:.2f} s)")


def split_main(args) -> int:
    """``bench episode --from DIR``: :func:`benchmark_split`."""
    from barn_eval.worlds.world import WorldError

    if args.every < 1:
        raise WorldError(f"--every must be >= 1, got {args.every}")
    chosen = tuple(p for p in args.planners.split(",") if p) if args.planners else ()
    out = benchmark_split(args.from_run, args.every, chosen)
    if args.json:
        print(json.dumps({"bench": "episode", "machine": platform.machine(), "python": platform.python_version(),
                          **out}, indent=1))
        return 0
    print(f"{out['folder']}: {out['episodes']} episodes of worlds {out['worlds']} in {out['cpu_s']} s of CPU")
    _print_parts(out["components"])
    for name, p in out["planners"].items():
        print(f"{name:<12s} {100 * p['share_of_run']:5.1f} % of the CPU  ({p['episodes']} episodes, "
              f"{p['simulated_s']} simulated s, {p['cpu_s']} s, {p['ms_per_control_step']} ms a control step)")
        _print_parts(p["components"])
    return 0


def main(args) -> int:
    from barn_eval.worlds.world import parse_world_ref, resolve_world_set

    if args.from_run is not None:
        return split_main(args)
    set_name, ids = parse_world_ref(args.worlds)
    ws = resolve_world_set(set_name)
    worlds = [ws.load(i) for i in (ids if ids is not None else ws.ids[:3])]
    rows = [profile_planner(n, worlds, float(args.speed), p, float(args.max_time))
            for p in args.profiles.split(",") for n in (args.planners or DEFAULT_PLANNERS).split(",")]
    if args.json:
        print(json.dumps({"bench": "episode", "worlds": args.worlds, "speed": args.speed,
                          "machine": platform.machine(), "python": platform.python_version(), "results": rows},
                         indent=1))
        return 0
    for r in rows:
        print(f"{r['planner']:<9s} {r['profile']:<7s} {r['us_per_step']:9.1f} us/step  cpu {r['cpu_s']:.2f} s  "
              f"({r['control_steps']} steps; {','.join(r['episodes'])})")
        for k, c in r["components"].items():
            print(f"    {k:<28s} {c['us_per_step']:9.1f} us/step  {100 * c['share']:5.1f} %")
    return 0


def _rss_mb() -> float:
    """This process's resident set size now (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        import os

        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return 0.0


def memory(planner_names, worlds, n: int, speed: float, timeout_s: float, every: int) -> dict:
    """``n`` episodes in this process, as one benchmark worker runs them (planners made once, worlds and
    planners in turn), the resident set size sampled every ``every`` episodes."""
    import resource

    from barn_eval.episode.loop import EpisodeOptions, run_episode

    planners = [registry.make(p) for p in planner_names]
    opts = EpisodeOptions(timeout_s=timeout_s, record_trajectory=True)
    samples = []
    t0 = time.perf_counter()
    for k in range(n):
        p = planners[k % len(planners)]
        run_episode(worlds[(k // len(planners)) % len(worlds)], p, max_speed=speed, seed=k, options=opts)
        if (k + 1) % every == 0 or k == 0:
            samples.append((k + 1, round(_rss_mb(), 1)))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
    first = next((mb for k, mb in samples if k >= n // 10), samples[0][1])
    return {"episodes": n, "planners": list(planner_names), "peak_rss_mb": round(peak, 1),
            "rss_mb": samples, "growth_mb_after_first_tenth": round(samples[-1][1] - first, 1),
            "wall_s": round(time.perf_counter() - t0, 1)}


def add_memory_arguments(parser) -> None:
    parser.add_argument("--worlds", default="barn_real:0-9", help="worlds as SET:IDS (default: %(default)s)")
    parser.add_argument("--planners", default="e2e,drl_nsuo,eband,dwa,drl_vo,fast_dwa,ipaprec",
                        help="planners in turn (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=1000, help="episodes, >= 1 (default: 1000)")
    parser.add_argument("--every", type=int, default=50, help="sample the RSS every N episodes (default: 50)")
    parser.add_argument("--speed", type=float, default=1.0, help="maximal speed, m/s (default: 1.0)")
    parser.add_argument("--max-time", type=float, default=30.0, help="episode timeout, s (default: 30)")


def memory_main(args) -> int:
    """``bench memory``: :func:`memory` on the worlds and planners of ``args``."""
    from barn_eval.worlds.world import WorldError, parse_world_ref, resolve_world_set

    if args.episodes < 1 or args.every < 1:
        raise WorldError(f"--episodes and --every must be >= 1, got {args.episodes} and {args.every}")
    set_name, ids = parse_world_ref(args.worlds)
    ws = resolve_world_set(set_name)
    worlds = [ws.load(i) for i in (ids if ids is not None else ws.ids[:10])]
    out = memory(args.planners.split(","), worlds, args.episodes, args.speed, args.max_time, args.every)
    print(json.dumps(out, indent=1) if args.json else
          f"{out['episodes']} episodes ({','.join(out['planners'])}) in {out['wall_s']} s: peak RSS "
          f"{out['peak_rss_mb']} MB, growth after the first tenth {out['growth_mb_after_first_tenth']} MB; "
          f"samples (episodes, MB): {out['rss_mb']}")
    return 0
