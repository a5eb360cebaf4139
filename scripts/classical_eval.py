"""Success / collision / timeout of the classical planners on the first generated worlds (issue 4 report).

usage: OMP_NUM_THREADS=1 python scripts/classical_eval.py [--set barn300] [--ids 0-49] [--out FILE.json]
Single process; one line per episode on stdout, a JSON summary at the end.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter

from barn_eval import registry
from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.worlds.world import parse_world_ref, resolve_world_set

PAPER = {("dwa", 0.5): 55.0, ("dwa", 1.0): 43.0, ("fast_dwa", 0.5): 55.6, ("fast_dwa", 1.0): 44.0,
         ("eband", 0.5): 65.0, ("eband", 1.0): 45.0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--world", default="barn300:0-49")
    ap.add_argument("--planners", default="dwa,fast_dwa,eband")
    ap.add_argument("--speeds", default="0.5,1.0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="")
    ap.add_argument("--lidar", default="paper", help="LiDAR preset (paper | ust10)")
    ap.add_argument("--body", default="", help="collision body LENGTHxWIDTH in m (default: RobotSpec's)")
    a = ap.parse_args()
    set_name, ids = parse_world_ref(a.world)
    ws = resolve_world_set(set_name)
    ids = ids if ids is not None else ws.ids
    worlds = {i: ws.load(i) for i in ids}
    from barn_eval.sim.specs import Footprint, RobotSpec, lidar_preset

    robot = RobotSpec()
    if a.body:
        length, width = (float(v) for v in a.body.lower().split("x"))
        robot = RobotSpec(footprint=Footprint(length, width))
    opts = EpisodeOptions(robot=robot, lidar=lidar_preset(a.lidar), record_trajectory=False)
    rows = []
    for speed in [float(s) for s in a.speeds.split(",")]:
        for name in a.planners.split(","):
            t0 = time.perf_counter()
            for i in ids:
                p = registry.make(name)
                t = time.perf_counter()
                r = run_episode(worlds[i], p, max_speed=speed, seed=a.seed, options=opts)
                rows.append({"planner": name, "speed": speed, "world": i, "status": r.status.value,
                             "time_s": r.time_s, "min_clearance_m": r.min_clearance_m,
                             "planner_ms_mean": r.planner_ms_mean, "wall_s": time.perf_counter() - t,
                             "error": r.error})
                print(f"{name} {speed} {set_name}/{i} {r.status.value} t={r.time_s:.1f}s "
                      f"clear={r.min_clearance_m:.3f} act={r.planner_ms_mean:.2f}ms "
                      f"wall={time.perf_counter() - t:.1f}s {r.error}", flush=True)
            c = Counter(x["status"] for x in rows if x["planner"] == name and x["speed"] == speed)
            n = sum(c.values())
            print(f"== {name} {speed}: success {100 * c['success'] / n:.1f}% collision "
                  f"{100 * c['collision'] / n:.1f}% timeout {100 * c['timeout'] / n:.1f}% error "
                  f"{100 * c['error'] / n:.1f}% (n={n}, paper SR {PAPER.get((name, speed), float('nan'))}%) "
                  f"wall {time.perf_counter() - t0:.0f}s", flush=True)
    if a.out:
        with open(a.out, "w") as f:
            json.dump({"world": a.world, "seed": a.seed, "lidar": a.lidar, "body": a.body or "default",
                       "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
