"""``barn-eval replay DIR``: run a finished benchmark's episodes again and tell how its collisions began."""

from __future__ import annotations

import json


def add_commands(sub) -> None:
    r = sub.add_parser(
        "replay",
        help="replay a benchmark folder's episodes (by default its collisions) and tell how each collision began",
        description="Run again the episodes of DIR (a folder of 'barn-eval benchmark --out') whose status is "
        "--status, each exactly as the benchmark ran it (run.json's config, the episode's seed), check that "
        "it reproduces its row (status and time), and print the body's true velocity at contact: a "
        "collision while reversing (v < 0), turning in place (v = 0) or driving forward; then the counts per "
        "planner and speed. A replay that differs from its row (the code or a planner changed since the run) "
        "exits 2 naming the row.",
    )
    r.add_argument("dir", metavar="DIR", help="benchmark folder (episodes.csv + run.json)")
    r.add_argument("--status", default="collision", choices=("collision", "success", "timeout", "error"),
                   help="which rows to replay (default: collision)")
    r.add_argument("--planners", default="", help="comma-separated planner names (default: all of DIR's)")
    r.add_argument("--json", action="store_true", help="one JSON object: the episodes and the counts")
    r.set_defaults(func=cmd_replay)


def cmd_replay(args) -> int:
    from barn_eval.bench.replay import MOTIONS, motion_counts, replay

    planners = tuple(p for p in args.planners.split(",") if p)
    records = replay(args.dir, status=args.status, planners=planners)
    counts = motion_counts(records)
    if args.json:
        print(json.dumps({"dir": args.dir, "status": args.status, "episodes": records,
                          "motions": [{"planner": p, "speed": s, **{m: c.get(m, 0) for m in MOTIONS}}
                                      for (p, s), c in sorted(counts.items())]}))
        return 0
    for rec in records:
        line = (f"{rec['planner']} @ {rec['speed']:g} m/s, world {rec['world']} run {rec['run']} (seed {rec['seed']}): "
                f"{rec['status']} at {rec['time_s']:.2f} s, reproduced")
        if "motion" in rec:
            v, w = rec["contact_velocity"]
            line += f"; {rec['motion']} (body v {v:+.3f} m/s, w {w:+.3f} rad/s)"
        print(line)
    if not records:
        print(f"no {args.status} episode in {args.dir}" + (f" of {','.join(planners)}" if planners else ""))
    for (p, s), c in sorted(counts.items()):
        print(f"{p} @ {s:g} m/s: {sum(c.values())} collisions: "
              + ", ".join(f"{c.get(m, 0)} {m}" for m in MOTIONS))
    return 0
