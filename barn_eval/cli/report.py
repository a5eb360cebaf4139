"""``barn-eval report DIR... --out OUT``: tables (md, tex, csv) and plots from benchmark folders."""

from __future__ import annotations


def add_commands(sub) -> None:
    r = sub.add_parser(
        "report",
        help="tables (md, tex, csv) and plots from benchmark folders",
        description="Score DIR/episodes.csv (one or more folders, e.g. the shipped results and your own "
        "planner's) and write table.md, table.tex, table.csv, per-world and paired breakdowns and plots.",
    )
    r.add_argument("dirs", nargs="+", metavar="DIR", help="benchmark folders (from barn-eval benchmark --out)")
    r.add_argument("--out", default="results", help="output folder (default: results)")
    r.add_argument("--no-plots", action="store_true", help="tables only")
    r.add_argument("--compare-profiles", action="store_true",
                   help="the DIRs are one benchmark under different simulator profiles (e.g. ideal and "
                   "gazebo): write OUT/profiles.md and profiles.csv side by side with the paper's Table I")
    r.set_defaults(func=cmd_report)


def _check_run_json(dirs) -> None:
    """A run.json that is not JSON is named before the scorer reads it."""
    import json
    from pathlib import Path

    from barn_eval.bench.config import BenchmarkError
    from barn_eval.bench.files import RUN_JSON_NAME

    for d in dirs:
        p = Path(d) / RUN_JSON_NAME
        if p.is_file():
            try:
                json.loads(p.read_text())
            except ValueError as e:
                raise BenchmarkError(f"{p}: not a readable run.json ({e})") from None


def cmd_report(args) -> int:
    _check_run_json(args.dirs)
    if args.compare_profiles:
        from barn_eval.profile_table import write_profiles

        written = write_profiles(args.dirs, args.out)
    else:
        from barn_eval.report import write_report

        written = write_report(args.dirs, args.out, plots=not args.no_plots)
    for p in written:
        print(p)
    return 0
