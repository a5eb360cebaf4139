"""Evaluate a learned planner (registered or not) on test worlds with barn_eval.episode.loop.run_episode.

    python -m planners.e2e.evaluate e2e --ids 0-19 --speed 0.5
    python -m planners.e2e.evaluate drl_vo --weights /tmp/x/drl_vo.pt --ids 0-19

Prints one line per episode and the success / collision / timeout counts.
"""

from __future__ import annotations

import argparse
import sys
import time

PLANNERS = {"e2e": ("planners.e2e", "E2EPlanner"), "drl_vo": ("planners.drl_vo", "DRLVOPlanner")}


def parse_ids(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def evaluate(planner_name: str, weights: str, world_set: str, ids: list[int], speed: float, seed: int,
             log=print) -> dict:
    import importlib

    from barn_eval.episode.loop import EpisodeOptions, run_episode
    from barn_eval.worlds.world import resolve_world_set

    mod, cls_name = PLANNERS[planner_name]
    cls = getattr(importlib.import_module(mod), cls_name)
    planner = cls(cls.Config(weights=weights))
    ws = resolve_world_set(world_set)
    counts: dict[str, int] = {}
    rows = []
    for i in ids:
        t = time.perf_counter()
        res = run_episode(ws.load(i), planner, max_speed=speed, seed=seed,
                          options=EpisodeOptions(record_trajectory=False))
        st = res.status.value
        counts[st] = counts.get(st, 0) + 1
        rows.append((i, st, res.time_s))
        log(f"world {i:3d} {st:9s} t={res.time_s:6.1f}s  wall={time.perf_counter() - t:5.1f}s "
            f"act={res.planner_ms_mean:.2f}ms {res.error}")
    log(f"{planner_name} on {world_set} {ids[0]}..{ids[-1]} at {speed} m/s: {counts} "
        f"(success {counts.get('success', 0)}/{len(ids)})")
    return {"counts": counts, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m planners.e2e.evaluate", description=__doc__.splitlines()[0])
    p.add_argument("planner", choices=sorted(PLANNERS))
    p.add_argument("--weights", default="", help="weights file ('' = the shipped one)")
    p.add_argument("--world-set", default="barn300")
    p.add_argument("--ids", default="0-19", help="world ids, e.g. 0-19 or 0,6,12")
    p.add_argument("--speed", type=float, default=0.5, help="m/s, the run's maximal speed")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    evaluate(a.planner, a.weights, a.world_set, parse_ids(a.ids), a.speed, a.seed,
             log=lambda s: print(s, flush=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
