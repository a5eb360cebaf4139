"""Evaluate drl_nsuo / ipaprec weights on a world set through barn_eval.episode.loop.run_episode.

    python -m planners.drl_nsuo.evaluate --planner drl_nsuo --worlds barn300:0-99 --speed 0.5 1.0 \
        [--weights FILE] [--csv OUT.csv]      (--worlds barn300:paper = the benchmark's 100-world draw)

Prints SR / CR / TO per speed (the BARN protocol of barn_eval.episode.loop: success
within protocol.SUCCESS_RADIUS, any contact a collision, TIMEOUT_S), and writes
one CSV row per episode when asked. Seeds derive from (world id, speed).
"""

from __future__ import annotations

import csv
import sys
import time

import numpy as np

from barn_eval.episode.loop import EpisodeOptions, run_episode
from barn_eval.worlds.world import parse_world_ref, resolve_world_set


def evaluate(planner_name: str, world_ref: str, speeds, weights: str = "", csv_path: str | None = None,
             quiet: bool = False) -> dict:
    from barn_eval import registry

    if world_ref.endswith(":paper"):  # the benchmark's draw of the paper's 100 random worlds
        from barn_eval.bench.config import paper_world_ids

        set_name = world_ref[: -len(":paper")]
        ws = resolve_world_set(set_name)
        ids = list(paper_world_ids(ws.ids))
    else:
        set_name, ids = parse_world_ref(world_ref)
        ws = resolve_world_set(set_name)
        ids = ws.ids if ids is None else ids
    planner = registry.make(planner_name, {"weights": weights} if weights else None)
    opts = EpisodeOptions(record_trajectory=False)
    rows = []
    summary = {}
    for speed in speeds:
        t0 = time.perf_counter()
        counts = {"success": 0, "collision": 0, "timeout": 0, "error": 0}
        times = []
        for wid in ids:
            world = ws.load(wid)
            seed = int(np.random.SeedSequence([int(wid), int(round(speed * 1000))]).generate_state(1)[0])
            res = run_episode(world, planner, max_speed=float(speed), seed=seed, options=opts)
            counts[res.status.value] += 1
            if res.success:
                times.append(res.time_s)
            rows.append({"planner": planner_name, "world": world.name, "id": wid, "speed": speed,
                         "status": res.status.value, "time_s": round(res.time_s, 3),
                         "mean_change_rate": round(res.mean_change_rate, 4), "error": res.error})
        n = len(ids)
        summary[float(speed)] = {k: v / n for k, v in counts.items()} | {
            "n": n, "mean_success_time_s": float(np.mean(times)) if times else float("nan"),
            "wall_s": time.perf_counter() - t0}
        if not quiet:
            s = summary[float(speed)]
            print(f"{planner_name} {speed:.1f} m/s on {set_name} ({n} worlds): SR {s['success']:.1%} "
                  f"CR {s['collision']:.1%} TO {s['timeout']:.1%} ERR {s['error']:.1%} "
                  f"mean success time {s['mean_success_time_s']:.1f} s ({s['wall_s']:.0f} s wall)",
                  flush=True)
    if csv_path:
        with open(csv_path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return summary


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--planner", default="drl_nsuo")
    p.add_argument("--worlds", default="barn300:0-99")
    p.add_argument("--speed", type=float, nargs="+", default=[0.5, 1.0])
    p.add_argument("--weights", default="")
    p.add_argument("--csv", default=None)
    a = p.parse_args(argv)
    evaluate(a.planner, a.worlds, a.speed, a.weights, a.csv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
