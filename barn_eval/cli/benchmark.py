"""``barn-eval benchmark``: run the episode matrix into a folder (resumable)."""

from __future__ import annotations

import argparse

from barn_eval import protocol as P
from barn_eval.cli._args import (
    add_profile_args,
    nonnegative_int,
    positive_int,
    positive_seconds,
    profile_sets,
)


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers like 0.5,1.0, got {text!r}") from None


def _ints(text: str) -> tuple[int, ...]:
    from barn_eval.worlds.world import parse_world_ref

    return tuple(parse_world_ref("x:" + text)[1] or ())


def add_commands(sub) -> None:
    b = sub.add_parser(
        "benchmark",
        help="run planners x speeds x worlds x runs in parallel into DIR/episodes.csv (resumable)",
        description="Run the benchmark matrix. Every episode's seed derives from its identity, so the "
        "numbers do not depend on --workers or --executor; a killed run continues with --resume.",
    )
    from barn_eval.bench.protocols import protocols

    known = protocols()
    b.add_argument("--protocol", choices=tuple(known), default="paper",
                   help="default worlds, runs and rules (barn_eval.bench.protocols; scenario protocols have moving "
                   "obstacles, barn_eval.scenarios): " + "; ".join(f"{n} = {p.summary}" for n, p in known.items())
                   + " (default: paper)")
    b.add_argument("--worlds", default=None, metavar="SET[:IDS]",
                   help="world set name or folder, a scenario file (FILE.toml), optionally with ids "
                   "(SET:0-9,20); without ids the protocol chooses (default: the protocol's set: corner, "
                   "crowd, else barn_real, the 300 real BARN worlds)")
    b.add_argument("--planners", default="builtin",
                   help="'builtin' (the planners barn-eval ships), 'all' (every registered planner, plugins "
                   "too) or a,b (default: builtin)")
    b.add_argument("--speeds", type=_floats, default=P.BENCHMARK_SPEEDS, help="maximal speeds, m/s (default: 0.5,1.0)")
    b.add_argument("--runs", type=positive_int, default=None,
                   help="runs per (planner, speed, world), >= 1 (default: the protocol's)")
    b.add_argument("--out", required=True, metavar="DIR", help="output folder (episodes.csv, run.json, ...)")
    b.add_argument("--workers", type=positive_int, default=None, help="parallel workers, >= 1 (default: all cores)")
    b.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local process pool (default) or Ray tasks (pip install 'barn-eval[ray]')")
    b.add_argument("--ray-address", default=None,
                   help="Ray cluster to join, with the token in $RAY_AUTH_TOKEN or $RAY_AUTH_TOKEN_PATH if it "
                   "has token authentication (default: $RAY_ADDRESS, else a private local Ray with --workers "
                   "CPUs and a token of its own)")
    b.add_argument("--resume", action="store_true", help="continue the benchmark in DIR, running only missing episodes")
    b.add_argument("--retry-errors", action="store_true",
                   help="with --resume: run again the episodes that ended in status error (e.g. a planner "
                   "whose weights were missing then)")
    b.add_argument("--rerun", default="", metavar="PLANNERS",
                   help="with --resume: run again every episode of these planners (comma-separated), whose "
                   "code or config changed; every other row is kept (default: none)")
    add_profile_args(b)
    b.add_argument("--rules", default="", metavar="NAME",
                   help="rule set (start, goal, success radius, clock, timeout; barn_eval.rules): paper, "
                   "challenge (today's run.py), challenge2022 (March 2022, the Gazebo DWA log's) (default: the "
                   "protocol's: challenge and challenge2022 their own, else paper)")
    b.add_argument("--clock", choices=[c.value for c in P.ClockStart], default="",
                   help="when the episode clock starts: zero, or moved (the challenge's 0.1 m rule) "
                   "(default: the rule set's)")
    b.add_argument("--phase", type=float, default=None, metavar="SECONDS",
                   help="--protocol dynabarn: fix the movers' phase (the world's animation clock at navigation "
                   "start, s) instead of drawing it per run from the episode seed")
    b.add_argument("--seed", type=nonnegative_int, default=0, help="base seed of the episode seeds (default: 0)")
    b.add_argument("--act-budget", type=positive_seconds, default=2.0,
                   help="CPU-time budget of one planner reset() or act() call, s; any planner call still "
                   "running after 5x this wall time is interrupted (default: 2)")
    b.add_argument("--planner-config", default=None, metavar="FILE.toml",
                   help="TOML file of planner config fields: a [PLANNER] table per planner (flat 'key = value' "
                   "lines when one planner is benchmarked); --set goes on top")
    b.add_argument("--set", action="append", default=[], metavar="[PLANNER.]KEY=VALUE",
                   help="override a planner config field (repeatable), e.g. dwa.control_rate=10; KEY=VALUE "
                   "alone when exactly one planner is benchmarked")
    b.add_argument("--trace-worlds", type=_ints, default=(), metavar="IDS",
                   help="worlds whose trajectories are stored for the plots (default: 207 if run, else the first)")
    b.add_argument("--episode-wall-limit", type=positive_seconds, default=900.0,
                   help="a worker stuck this many seconds on one episode is killed, episode = error (default: 900)")
    b.add_argument("--no-timing", action="store_true",
                   help="write planner_ms_mean (the one wall-clock column) as nan, so reruns are byte-identical "
                   "in every column")
    b.add_argument("--allow-changed-weights", action="store_true",
                   help="with --resume: continue although a planner's weights or config file changed since "
                   "the run started (run.json records both hashes); refused otherwise")
    b.add_argument("--quiet", action="store_true", help="no progress output")
    b.set_defaults(func=cmd_benchmark)


def _toml_value(v) -> str:
    """A TOML value as the text a --set gives (the config build types it): one run.json for both."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return ",".join(_toml_value(x) for x in v)
    return str(v)


def _file_overrides(path: str, planners: tuple[str, ...]) -> dict[str, dict[str, str]]:
    """--planner-config FILE.toml: a [PLANNER] table per planner (flat 'key = value' lines only when
    exactly one planner is benchmarked, as 'barn-eval run --planner-config' reads them)."""
    from barn_eval.config import ConfigError, load_toml

    data = load_toml(path)
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    flat = {k: v for k, v in data.items() if not isinstance(v, dict)}
    for name in tables:
        if name not in planners:
            raise ConfigError(f"{path}: table [{name}] names a planner that is not benchmarked "
                              f"({', '.join(planners)})")
    if flat:
        if len(planners) != 1 or tables:
            raise ConfigError(f"{path}: flat keys {sorted(flat)} need exactly one benchmarked planner and no "
                              f"tables; write them inside a [PLANNER] table, e.g. [{planners[0]}]")
        tables = {planners[0]: flat}
    out: dict[str, dict[str, str]] = {}
    for name, kv in tables.items():
        nested = sorted(k for k, v in kv.items() if isinstance(v, dict))
        if nested:
            raise ConfigError(f"{path}: [{name}] holds table(s) {nested}, which are not config fields")
        out[name] = {k: _toml_value(v) for k, v in kv.items()}
    return out


def _overrides(items: list[str], planners: tuple[str, ...], config_file: str | None = None) -> tuple:
    """The planner overrides: the --planner-config file, then each --set on top. A --set is
    PLANNER.KEY=VALUE, or KEY=VALUE when exactly one planner is benchmarked (as for 'barn-eval run')."""
    from barn_eval.bench.config import BenchmarkError
    from barn_eval.config import ConfigError

    out: dict[str, dict[str, str]] = _file_overrides(config_file, planners) if config_file else {}
    for item in items:
        head, eq, value = item.partition("=")
        planner, dot, key = head.partition(".")
        if eq and not dot and head.strip() and len(planners) == 1:
            planner, key = planners[0], head
        elif not (eq and dot and planner.strip() and key.strip()):
            one = "" if len(planners) == 1 else " (KEY=VALUE alone only when one planner is benchmarked)"
            raise ConfigError(f"bad --set {item!r}; write PLANNER.KEY=VALUE, e.g. dwa.control_rate=10{one}")
        planner = planner.strip()
        if planner not in planners:
            raise BenchmarkError(f"--set names planner {planner!r}, which is not benchmarked ({', '.join(planners)})")
        out.setdefault(planner, {})[key.strip()] = value.strip()
    return tuple(sorted((p, tuple(sorted(kv.items()))) for p, kv in out.items()))


def cmd_benchmark(args) -> int:
    from barn_eval import registry
    from barn_eval.bench.config import BenchmarkConfig, default_world_set
    from barn_eval.bench.run import run_benchmark
    from barn_eval.worlds.world import parse_world_ref

    worlds = args.worlds or default_world_set(args.protocol)
    set_name, ids = parse_world_ref(worlds)
    if args.planners.strip() == "all":
        planners = tuple(registry.names())
    elif args.planners.strip() == "builtin":
        planners = tuple(registry.builtin_names())
    else:
        planners = tuple(p.strip() for p in args.planners.split(",") if p.strip())
    overrides = _overrides(args.set, planners, args.planner_config)
    cfg = BenchmarkConfig(
        world_set=set_name, worlds=tuple(ids or ()), planners=planners, speeds=tuple(args.speeds),
        runs=args.runs or 0, seed=args.seed, protocol=args.protocol, rules=args.rules, lidar=args.lidar or "", clock_start=args.clock,
        profile=args.profile, profile_overrides=profile_sets(args.profile_set),
        act_budget_s=args.act_budget, planner_overrides=overrides, trace_worlds=tuple(args.trace_worlds),
        phase_s=args.phase,
    )
    s = run_benchmark(cfg, args.out, resume=args.resume, workers=args.workers, executor=args.executor,
                      ray_address=args.ray_address, episode_wall_s=args.episode_wall_limit,
                      progress=not args.quiet, retry_errors=args.retry_errors, timing=not args.no_timing,
                      allow_changed_weights=args.allow_changed_weights,
                      rerun=tuple(p.strip() for p in args.rerun.split(",") if p.strip()))
    rate = s.ran / s.wall_s if s.wall_s > 0 else float("nan")
    counts = ", ".join(f"{k} {v}" for k, v in s.status_counts.items())
    print(f"benchmark: {s.total} episodes in {s.out} ({s.ran} run now, {s.resumed_from} already there) "
          f"in {s.wall_s:.1f} s, {rate:.2f} episodes/s; {counts}")
    print(f"next: barn-eval report {s.out} --out {s.out / 'report'}")
    return 0
