"""``barn-eval calibrate``: fit the gazebo profile's global values on the Gazebo DWA log (``make calibrate``).

The options are those of the former scripts/calibrate.py; the work is barn_eval.results.calibration_search.
"""

from __future__ import annotations

import os


def add_commands(subparsers) -> None:
    from pathlib import Path

    from barn_eval.results.calibration import DEFAULT_PARAMS

    default_data = Path(__file__).resolve().parents[2].parent / "shared" / "gazebo_dwa_calibration"
    ap = subparsers.add_parser(
        "calibrate", help="fit the gazebo profile's global values (lag, slip, latency) on the Gazebo DWA log",
        description="Fit the few global values of a simulator profile that no source gives, on the Gazebo DWA "
                    "log: a coordinate search over --param on the fit half of the worlds, then the chosen values "
                    "on all of them (writes sweep.csv, chosen.json, episodes.csv, scores.md, scatter.png).")
    ap.add_argument("--data", default=str(default_data), help="calibration folder (worlds + dwa_gazebo_log.txt; default: ../shared/gazebo_dwa_calibration)")
    ap.add_argument("--out", default=None, help="output folder (required; refused if it exists, unless --force)")
    ap.add_argument("--force", action="store_true", help="replace --out")
    ap.add_argument("--param", action="append", default=None,
                    help="NAME=V1,V2,... searched in turn (repeatable; default: " + " ".join(DEFAULT_PARAMS) + ")")
    ap.add_argument("--fixed", action="append", default=[], help="NAME=VALUE held fixed (repeatable; default: none)")
    ap.add_argument("--passes", type=int, default=1, help="coordinate-search passes (default 1)")
    ap.add_argument("--planner", default="dwa", help="the planner run (default: dwa, the log's)")
    ap.add_argument("--speed", type=float, default=0.5, help="maximal speed, m/s (default: 0.5, the log's)")
    ap.add_argument("--runs", type=int, default=10, help="runs per world of the final evaluation (default 10, as the log)")
    ap.add_argument("--search-runs", type=int, default=4,
                    help="runs per world while searching (default 4: the search ranks candidates, the final "
                         "evaluation scores the chosen one with --runs)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="worker processes (default: the CPU count)")
    ap.add_argument("--set-name", default="barn_real", help="world set name the seeds derive from (default: barn_real)")
    ap.add_argument("--worlds", default=None, help="only these world ids (comma list; for quick trials)")
    ap.set_defaults(func=_cmd_calibrate)


def _cmd_calibrate(args) -> int:
    from barn_eval.results.calibration import CalibrationDataError
    from barn_eval.results.calibration_search import calibrate

    if args.out is None:
        raise CalibrationDataError("--out is required (e.g. --out results/calibration)")
    return calibrate(args)
