"""Score one candidate change, of the gazebo profile or of the planner, on every calibration world.

    python scripts/calibration_trial.py --profile-set icr_offset_m=0.1 --runs 2
    python scripts/calibration_trial.py --planner-set blind_backup=true --runs 2 --log results/calibration/trials.log

The same episodes and scores as scripts/calibrate.py (DWA at 0.5 m/s, the challenge's clock, seeds from
the episode identity), on all logged worlds at once: a quick look at an effect before it earns a place
in the coordinate search. Prints one line (and appends it to --log): the candidate, MAD against the
constant guess, Pearson r, SR, CR, TO, the mean success time, and each world's outcomes (s/c/t).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import calibrate as K  # noqa: E402  (the calibration's own workers and scores)

from barn_eval.config import parse_overrides  # noqa: E402
from barn_eval.results import calibration as C  # noqa: E402
from barn_eval.sim.specs import profile_preset  # noqa: E402
from barn_eval.worlds import barn_io  # noqa: E402
from barn_eval.worlds.world import write_world_set  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=str(K.DEFAULT_DATA), help="calibration folder (worlds + dwa_gazebo_log.txt)")
    ap.add_argument("--profile-set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a gazebo-profile field changed (repeatable; lag_s sets both lags)")
    ap.add_argument("--planner-set", action="append", default=[], metavar="KEY=VALUE",
                    help="a planner config field changed (repeatable)")
    ap.add_argument("--planner", default="dwa")
    ap.add_argument("--speed", type=float, default=0.5)
    ap.add_argument("--runs", type=int, default=2, help="runs per world (default 2)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--set-name", default="barn_real", help="world set name the seeds derive from")
    ap.add_argument("--log", default=None, help="append the result line to this file")
    args = ap.parse_args(argv)
    if min(args.runs, args.workers) < 1:
        print("calibration_trial: --runs and --workers must be >= 1", file=sys.stderr)
        return 2
    try:
        fields = {}
        for item in args.profile_set:
            name, vals = K.parse_param(item)
            fields[name] = vals[0]
        fields = K.expand(fields)
        profile_preset("gazebo").replace(**fields)  # refuse an unknown field or a value out of range now
        planner_overrides = parse_overrides(args.planner_set) if args.planner_set else None
        worlds_map = barn_io.import_barn_dir(args.data, set_name=args.set_name)
        ref = C.read_log(args.data, worlds_map.keys())
    except (C.CalibrationDataError, ValueError, OSError) as e:
        print(f"calibration_trial: {e}", file=sys.stderr)
        return 2
    worlds = sorted({r.world for r in ref})
    world_dir = Path(tempfile.mkdtemp(prefix="barn_trial_")) / args.set_name
    write_world_set(world_dir, worlds_map, {"source": str(args.data)})
    t0 = time.time()
    with ProcessPoolExecutor(args.workers, initializer=K._init, initargs=(str(world_dir), args.set_name)) as pool:
        rows = K.evaluate(pool, args.planner, args.speed, worlds, args.runs, fields, planner_overrides)
    c = C.compare(K.to_runs(rows), ref, worlds)
    per = defaultdict(str)
    for w, _r, _s, status, *_ in rows:
        per[w] += status[0]
    what = " ".join(args.profile_set + [f"{args.planner}.{x}" for x in args.planner_set]) or "the gazebo profile"
    line = (f"{what} ({len(worlds)} worlds x {args.runs} runs, {time.time() - t0:.0f} s): {K.fmt(c)}; per world "
            + " ".join(f"{w}:{per[w]}" for w in worlds))
    print(line)
    if args.log:
        with open(args.log, "a") as f:
            f.write(line + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
