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
    r.add_argument("--out", default="results",
                   help="output folder (default: results); a folder that already holds a report (table.md, "
                   "or profiles.md with --compare-profiles) and any folder in the repository's results/ "
                   "(the committed runs' reports) are refused unless --force: make results passes it")
    r.add_argument("--force", action="store_true", help="replace the report already in --out")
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


def _report_kind(dirs) -> str:
    """The report the folders belong to (barn_eval.bench.protocols.REPORTS: each protocol names its
    own): "table" (Table I), "safety" (the scenario protocols) or "dynabarn"; folders of two kinds are
    refused (one report each)."""
    import json
    from pathlib import Path

    from barn_eval.bench.config import BenchmarkError
    from barn_eval.bench.files import RUN_JSON_NAME
    from barn_eval.bench.protocols import report_of

    kinds: dict[str, list[str]] = {}
    for d in dirs:
        p = Path(d) / RUN_JSON_NAME
        if p.is_file():
            kinds.setdefault(report_of(json.loads(p.read_text()).get("config", {})), []).append(str(d))
    if len(kinds) > 1:
        raise BenchmarkError("folders of different reports mixed: " + "; ".join(
            f"{k} ({', '.join(ds)})" for k, ds in kinds.items()) + "; report them separately")
    return next(iter(kinds), "table")


def check_out(out, marker: str, force: bool) -> None:
    """One output-exists rule: a folder that already holds a report (``marker``) needs --force, and so
    does any folder in the repository's results/ (the committed runs' reports: ``make results``)."""
    from pathlib import Path

    from barn_eval.bench.config import BenchmarkError

    if force:
        return
    p = Path(out) / marker
    if _in_repo_results(out):
        raise BenchmarkError(f"{out} is in the repository's results folder ({REPO_RESULTS}), which holds the "
                             f"committed runs' reports (make results); pass --force to write there, or "
                             f"report into your own folder, e.g. --out DIR/report")
    if p.exists():
        raise BenchmarkError(f"{out} already holds a report ({p}); pass --force to replace it "
                             f"or choose another --out, e.g. DIR/report")


def _repo_results():
    """The repository's results/ folder (resolved), or None when barn_eval is not run from a clone."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    return root / "results" if (root / "pyproject.toml").is_file() else None


REPO_RESULTS = _repo_results()


def _in_repo_results(out) -> bool:
    from pathlib import Path

    return REPO_RESULTS is not None and Path(out).resolve().is_relative_to(REPO_RESULTS)


def cmd_report(args) -> int:
    _check_run_json(args.dirs)
    check_out(args.out, "profiles.md" if args.compare_profiles else "table.md", args.force)
    if args.compare_profiles:
        from barn_eval.results.profile_table import write_profiles

        written = write_profiles(args.dirs, args.out)
    elif (kind := _report_kind(args.dirs)) == "dynabarn":  # SR / CR / TO by level, the movers' figure
        from barn_eval.results.dynabarn_report import write_dynabarn_report

        written = write_dynabarn_report(args.dirs, args.out, plots=not args.no_plots)
    elif kind == "safety":  # scenario protocols: the "Unexpected obstacles" report
        from barn_eval.results.safety import write_safety_report

        written = write_safety_report(args.dirs, args.out, plots=not args.no_plots)
    else:
        from barn_eval.results.report import write_report

        written = write_report(args.dirs, args.out, plots=not args.no_plots)
    for p in written:
        print(p)
    return 0
