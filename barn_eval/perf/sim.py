"""``barn-eval bench sim [--json]``: the simulator's speed (a benchmark, not a timed test).

The median wall time of one simulation step (kinematics + contact: the exact clearance, fcl only near an
obstacle + one LiDAR scan) and of each part
on BARN worlds of the default set, the same step with a straightforward dense numpy ray caster (every beam
against every obstacle) in place of the LiDAR kernel, the cost per physics step of the whole episode loop
with a zero-cost planner, each simulator profile against ``ideal``, and a DynaBARN world with its movers
against the same world static.
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import time

import numpy as np

TARGET_STEP_US = 50.0  # issue 3: <= 50 us per step median on the 2-core machine


# ----------------------------------------------------------------------------
# The comparator: a straightforward dense numpy ray caster
# ----------------------------------------------------------------------------
def dense_scan(spec, x, y, yaw, cylinders, boxes) -> np.ndarray:
    """Every beam against every obstacle with numpy broadcasting (misses = range_max)."""
    c, s = math.cos(yaw), math.sin(yaw)
    ox = x + c * spec.offset_x - s * spec.offset_y
    oy = y + s * spec.offset_x + c * spec.offset_y
    a = yaw + spec.angles
    ux, uy = np.cos(a)[:, None], np.sin(a)[:, None]
    best = np.full(spec.n_beams, np.inf)
    if len(cylinders):
        fx, fy = ox - cylinders[:, 0], oy - cylinders[:, 1]
        cc = fx * fx + fy * fy - cylinders[:, 2] ** 2
        b = ux * fx + uy * fy
        disc = b * b - cc
        with np.errstate(invalid="ignore"):
            t = -b - np.sqrt(disc)
        t = np.where((disc >= 0) & (t >= 0), t, np.inf)
        t = np.where(cc <= 0, 0.0, t)
        best = np.minimum(best, t.min(axis=1))
    if len(boxes):
        bc, bs = np.cos(boxes[:, 4]), np.sin(boxes[:, 4])
        dx, dy = ox - boxes[:, 0], oy - boxes[:, 1]
        lx, ly = bc * dx + bs * dy, -bs * dx + bc * dy
        vx, vy = bc * ux + bs * uy, -bs * ux + bc * uy
        hl, hw = boxes[:, 2] / 2, boxes[:, 3] / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-hl - lx) / vx, (hl - lx) / vx
            t3, t4 = (-hw - ly) / vy, (hw - ly) / vy
        tmin = np.maximum(np.maximum(np.minimum(t1, t2), np.minimum(t3, t4)), 0.0)
        tmax = np.minimum(np.maximum(t1, t2), np.maximum(t3, t4))
        t = np.where(tmin <= tmax, tmin, np.inf)
        best = np.minimum(best, np.nan_to_num(t, nan=np.inf).min(axis=1))
    return np.where(best <= spec.range_max, best, spec.range_max)


def _free_poses(sim, world, n, rng):
    """Poses along the world's reference path (or random), each collision-free."""
    path = world.path if len(world.path) >= 2 else None
    out = []
    tries = 0
    while len(out) < n and tries < 50 * n:
        tries += 1
        if path is not None:
            k = int(rng.integers(0, len(path) - 1))
            u = rng.uniform()
            p = path[k] + u * (path[k + 1] - path[k])
            d = path[k + 1] - path[k]
            yaw = math.atan2(d[1], d[0]) + rng.normal(0, 0.3)
            pose = (p[0] + rng.normal(0, 0.05), p[1] + rng.normal(0, 0.05), yaw)
        else:
            x0, y0, x1, y1 = world.bounds()
            pose = (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi))
        try:
            sim.reset(pose)
        except Exception:  # noqa: BLE001 - in collision: draw again
            continue
        out.append(pose)
    return out


def _median_us(xs):
    return 1e6 * statistics.median(xs)


def bench_sim(set_name: str = "barn300", n_worlds: int = 10, poses_per_world: int = 50,
              repeats: int = 20, seed: int = 0) -> dict:
    from barn_eval.agents.api import Planner, PlannerConfig
    from barn_eval.episode.loop import EpisodeOptions, run_episode
    from barn_eval.protocol import CHALLENGE_WORLDS
    from barn_eval.sim import Simulator
    from barn_eval.worlds.world import resolve_world_set

    ws = resolve_world_set(set_name)
    ids = [i for i in CHALLENGE_WORLDS if i in set(ws.ids)][:n_worlds] or ws.ids[:n_worlds]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 3]))
    perf = time.perf_counter
    t_kin, t_col, t_scan, t_step, t_dense, t_dense_step = [], [], [], [], [], []
    max_diff = 0.0
    n_obst = []
    for wid in ids:
        world = ws.load(wid)
        sim = Simulator(world)
        spec = sim.lidar_spec
        base = sim._base
        cyl, box = sim._obstacle_arrays()
        n_obst.append(len(cyl) + len(box))
        sim.scan()  # compile / warm up
        for pose in _free_poses(sim, world, poses_per_world, rng):
            for _ in range(repeats):
                sim.reset(pose)
                sim.command(0.5, 0.2)
                # the three parts, separately
                t0 = perf()
                base.step()
                t1 = perf()
                sim._contact_now()  # the step's contact check: exact clearance, fcl only when near
                t2 = perf()
                sim.scan()
                t3 = perf()
                t_kin.append(t1 - t0)
                t_col.append(t2 - t1)
                t_scan.append(t3 - t2)
                # one whole simulation step, as an episode would run it
                sim.reset(pose)
                sim.command(0.5, 0.2)
                t0 = perf()
                sim.step()
                sim.scan()
                t1 = perf()
                t_step.append(t1 - t0)
            # the dense caster on the same pose (fewer repeats: it is slow)
            sim.reset(pose)
            for _ in range(max(1, repeats // 4)):
                t0 = perf()
                sim.step()
                r_dense = dense_scan(spec, base.x, base.y, base.yaw, cyl, box)
                t1 = perf()
                t_dense_step.append(t1 - t0)
            t0 = perf()
            r_dense = dense_scan(spec, base.x, base.y, base.yaw, cyl, box)
            t1 = perf()
            t_dense.append(t1 - t0)
            r_fast = sim.lidar.exact(base.x, base.y, base.yaw, cyl, box)
            max_diff = max(max_diff, float(np.max(np.abs(r_fast - r_dense))))

    # the whole episode loop with a zero-cost planner, per physics step
    class _Const(Planner):
        name = "bench_constant"

        def act(self, obs):
            return (0.3, 0.0)

    ep_us = []
    for wid in ids[:3]:
        world = ws.load(wid)
        t0 = perf()
        res = run_episode(world, _Const(PlannerConfig()), max_speed=0.5, seed=0,
                          options=EpisodeOptions(timeout_s=20.0, record_trajectory=False))
        ep_us.append(1e6 * (perf() - t0) / max(1, res.info["physics_steps"]))

    profiles = _bench_profiles(ws, ids, rng, poses_per_world, repeats, _Const)
    movers = _bench_movers(repeats)
    step = _median_us(t_step)
    scan = _median_us(t_scan)
    dense_step = _median_us(t_dense_step)
    dense = _median_us(t_dense)
    out = {
        "world_set": ws.name,
        "world_ids": ids,
        "obstacles_per_world_median": float(np.median(n_obst)),
        "lidar_beams": int(Simulator(ws.load(ids[0])).lidar_spec.n_beams),
        "samples_per_part": len(t_step),
        "median_us": {
            "step": step,
            "kinematics": _median_us(t_kin),
            "collision": _median_us(t_col),
            "scan": scan,
            "dense_numpy_scan": dense,
            "dense_numpy_step": dense_step,
        },
        "speedup_vs_dense": {"step": dense_step / step, "scan": dense / scan},
        "dense_max_abs_diff_m": max_diff,
        "episode_loop_us_per_physics_step": float(np.median(ep_us)),
        "profiles": profiles,
        "dynabarn_movers": movers,
        "target_step_us": TARGET_STEP_US,
        "meets_target": step <= TARGET_STEP_US,
        "irsim": _irsim_note(),
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                    # other work on the machine inflates the memory-bound dense caster most
                    "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None},
    }
    return out


def _bench_profiles(ws, ids, rng, poses_per_world, repeats, const_planner) -> dict:
    """Every simulator profile on the same worlds and poses, interleaved (so machine load hits them
    alike): the median of one step plus what the planner is given (``observe``: the scan, and under
    a profile the estimate), and the episode loop per physics step; ratios against ``ideal``."""
    from barn_eval.agents.api import PlannerConfig
    from barn_eval.episode.loop import EpisodeOptions, run_episode
    from barn_eval.sim import Simulator
    from barn_eval.sim.specs import PROFILES, resolve_lidar

    perf = time.perf_counter
    t = {name: [] for name in PROFILES}
    loop = {name: [] for name in PROFILES}
    for wid in ids:
        world = ws.load(wid)
        sims = {n: Simulator(world, lidar=resolve_lidar(p, None), profile=p) for n, p in PROFILES.items()}
        for sim in sims.values():
            sim.observe()  # compile / warm up
        for pose in _free_poses(sims["ideal"], world, poses_per_world, rng):
            try:
                for sim in sims.values():
                    sim.reset(pose)
            except Exception:  # noqa: BLE001 - a pose free for one body may touch another's
                continue
            for _ in range(repeats):
                for name, sim in sims.items():
                    sim.reset(pose)
                    sim.command(0.5, 0.2)
                    t0 = perf()
                    sim.step()
                    sim.observe()
                    t[name].append(perf() - t0)
    for wid in ids[:3]:
        world = ws.load(wid)
        for name, p in PROFILES.items():
            t0 = perf()
            res = run_episode(world, const_planner(PlannerConfig()), max_speed=0.5, seed=0,
                              options=EpisodeOptions(profile=p, timeout_s=20.0, record_trajectory=False))
            loop[name].append(1e6 * (perf() - t0) / max(1, res.info["physics_steps"]))
    ideal = _median_us(t["ideal"])
    ideal_loop = float(np.median(loop["ideal"]))
    return {name: {"step_with_observe_us": _median_us(t[name]), "ratio_to_ideal": _median_us(t[name]) / ideal,
                   "episode_loop_us_per_physics_step": float(np.median(loop[name])),
                   "episode_loop_ratio_to_ideal": float(np.median(loop[name])) / ideal_loop,
                   "lidar_beams": resolve_lidar(PROFILES[name], None).n_beams, "samples": len(t[name])}
            for name in PROFILES}


def _bench_movers(repeats: int, world_id: int = 49) -> dict | None:
    """One step (and one step + scan) in DynaBARN world ``world_id`` (24 keyframed movers) against the same
    world without its movers: the movers' cost (pose updates in place, the bounding-circle cull, fcl on
    the near ones, and the LiDAR seeing them). None when the dynabarn set is not installed."""
    from barn_eval.scenarios.dynabarn import dynabarn_instance
    from barn_eval.sim import Simulator
    from barn_eval.worlds.world import WorldError, resolve_world_set

    try:
        world = resolve_world_set("dynabarn").load(world_id)
    except WorldError:
        return None
    perf = time.perf_counter
    out = {"world": world_id}
    for label, moving in (("static", ()), ("movers", dynabarn_instance(world, world_id, 0, phase_s=0.0).moving)):
        sim = Simulator(world, moving=moving)
        sim.scan()
        step, both = [], []
        for _rep in range(max(1, repeats // 4)):
            sim.reset((11.0, 0.0, 3.14))
            sim.command(0.0, 0.0)
            for _ in range(200):  # the movers sweep the arena: steps at many phases
                t0 = perf()
                sim.step()
                t1 = perf()
                sim.scan()
                t2 = perf()
                step.append(t1 - t0)
                both.append(t2 - t0)
        out[label] = {"n_movers": len(moving), "step_us": _median_us(step), "step_and_scan_us": _median_us(both),
                      "samples": len(step)}
    out["step_ratio"] = out["movers"]["step_us"] / out["static"]["step_us"]
    out["step_and_scan_ratio"] = out["movers"]["step_and_scan_us"] / out["static"]["step_and_scan_us"]
    return out


def _irsim_note():
    try:
        import irsim  # noqa: F401
    except ImportError:
        return "not installed (no IR-SIM ratio measured)"
    return "installed; IR-SIM comparison not implemented in this bench"


def main(args) -> int:
    """``barn-eval bench sim`` (its options: barn_eval/cli/bench.py)."""
    out = bench_sim(args.worlds, args.n_worlds, args.poses, args.repeats)
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    m = out["median_us"]
    print(f"bench sim: {out['world_set']} worlds {out['world_ids']} "
          f"({out['obstacles_per_world_median']:.0f} obstacles median), {out['lidar_beams']} beams, "
          f"{out['samples_per_part']} samples")
    for k in ("step", "kinematics", "collision", "scan", "dense_numpy_scan", "dense_numpy_step"):
        print(f"  {k:18s} {m[k]:10.2f} us (median)")
    print(f"  speed-up vs dense numpy: step x{out['speedup_vs_dense']['step']:.1f}, "
          f"scan x{out['speedup_vs_dense']['scan']:.1f} (max |diff| {out['dense_max_abs_diff_m']:.1e} m)")
    print(f"  episode loop: {out['episode_loop_us_per_physics_step']:.2f} us per physics step "
          f"(zero-cost planner, 20 Hz scans)")
    for name, pr in out["profiles"].items():
        print(f"  profile {name:7s} step + observe {pr['step_with_observe_us']:8.2f} us (x{pr['ratio_to_ideal']:.2f} "
              f"ideal), episode loop {pr['episode_loop_us_per_physics_step']:.2f} us per physics step "
              f"(x{pr['episode_loop_ratio_to_ideal']:.2f}), {pr['lidar_beams']} beams")
    mv = out.get("dynabarn_movers")
    if mv:
        print(f"  DynaBARN world {mv['world']}: step {mv['movers']['step_us']:.2f} us with {mv['movers']['n_movers']} "
              f"movers vs {mv['static']['step_us']:.2f} us static (x{mv['step_ratio']:.2f}); step + scan "
              f"{mv['movers']['step_and_scan_us']:.2f} vs {mv['static']['step_and_scan_us']:.2f} us "
              f"(x{mv['step_and_scan_ratio']:.2f})")
    print(f"  target {TARGET_STEP_US:g} us per step: {'met' if out['meets_target'] else 'NOT met'}; "
          f"IR-SIM: {out['irsim']}")
    return 0

