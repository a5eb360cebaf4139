"""``barn-eval run``: one episode, its verdict, a picture.

    barn-eval run --planner NAME --world SET:ID --speed 0.5 [--seed S] [--png out.png]
                  [--planner-config file.toml] [--set key=value ...] [--lidar paper|ust10] [--json]

The planner config is built strictly (unknown keys and bad values are errors
naming the valid keys): first the TOML file (flat ``key = value`` lines, or a
``[NAME]`` table for the planner), then each ``--set`` on top.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from barn_eval import registry
from barn_eval.cli._args import add_profile_args, profile_sets
from barn_eval.config import ConfigError, load_toml, parse_overrides
from barn_eval.sim.specs import LIDAR_PRESETS


class UserError(ValueError):
    """Bad command-line input (the message says what to write instead)."""


# ----------------------------------------------------------------------------
# barn-eval run
# ----------------------------------------------------------------------------
def planner_overrides(name: str, config_file: str | None, sets: list[str] | None) -> dict:
    """The config dict of ``name`` from a TOML file and ``--set`` items (typed later by config.build)."""
    values: dict = {}
    if config_file:
        data = load_toml(config_file)
        if isinstance(data.get(name), dict):
            flat = sorted(k for k in data if k != name)
            if flat:
                raise ConfigError(f"{config_file}: keys {flat} beside the [{name}] table would be ignored; "
                                  f"write every field inside [{name}], or all as flat 'key = value' lines")
            data = data[name]
        nested = [k for k, v in data.items() if isinstance(v, dict)]
        if nested:
            raise ConfigError(f"{config_file}: table(s) {nested} are not config fields of {name!r}; "
                              f"write flat 'key = value' lines or one [{name}] table")
        values.update(data)
    for key, value in parse_overrides(sets).items():
        prefix, dot, field = key.partition(".")
        if dot:  # PLANNER.KEY=VALUE, the form 'barn-eval benchmark --set' takes
            if prefix != name:
                raise ConfigError(f"--set {key}={value}: names planner {prefix!r}, but this run's planner is "
                                  f"{name!r}; write {field}={value} or {name}.{field}={value}")
            key = field
        values[key] = value
    return values


def _speed(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise UserError(f"--speed {s!r} is not a number of m/s (e.g. 0.5 or 1.0)") from None
    if not (math.isfinite(v) and v > 0):
        raise UserError(f"--speed must be a positive number of m/s, got {s}")
    return v


def load_one_world(ref: str):
    from barn_eval.worlds.world import WorldError, parse_world_ref, resolve_world_set

    set_name, ids = parse_world_ref(ref)
    if ids is None or len(ids) != 1:
        raise WorldError(f"--world {ref!r} must name one world, as SET:ID (e.g. barn300:17)")
    return resolve_world_set(set_name).load(ids[0])


def draw_episode_png(world, result, path: str, title: str) -> None:
    """The world, the driven trajectory and the verdict, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from barn_eval.results.figures.render import draw_trajectory, draw_world

    fig, ax = plt.subplots(figsize=(5, 8))
    try:
        draw_world(ax, world, title=title)
        xy = result.trajectory.pose[:, :2]
        if len(xy):
            draw_trajectory(ax, xy, label=result.status.value, color="#ff8f00")
            ax.plot(xy[-1, 0], xy[-1, 1], "o", color="#ff8f00", ms=4, zorder=6)
            ax.legend(loc="lower right", fontsize=8)
        fig.savefig(path, dpi=120, bbox_inches="tight")
    finally:
        plt.close(fig)


def _finite(x: float, digits: int) -> float | None:
    """Rounded, or None (JSON null) for nan / inf: ``run --json`` is always valid JSON."""
    return round(float(x), digits) if math.isfinite(x) else None


def _applied(planner, overrides: dict) -> dict:
    """The overridden config fields as the planner holds them (typed), JSON-ready."""
    cfg = getattr(planner, "config", None)
    out = {}
    for k in sorted(overrides):
        v = getattr(cfg, k, overrides[k])
        if isinstance(v, tuple):
            v = list(v)
        elif isinstance(v, float) and not math.isfinite(v):
            v = None
        elif not isinstance(v, (bool, int, float, str, list)) and v is not None:
            v = str(v)
        out[k] = v
    return out


def cmd_run(args) -> int:
    from barn_eval.bench.provenance import load_planner
    from barn_eval.bench.worker import score_fields
    from barn_eval.episode.loop import EpisodeOptions, run_episode
    from barn_eval.sim.specs import lidar_preset, make_profile

    speed = _speed(args.speed)
    if args.seed is not None and args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")
    seed = 0 if args.seed is None else args.seed
    profile = make_profile(args.profile, profile_sets(args.profile_set))
    lidar = lidar_preset(args.lidar) if args.lidar else None
    if args.png and not args.force and Path(args.png).exists():  # before the episode: nothing is run
        raise UserError(f"{args.png}: file exists; use --force to overwrite or choose another --png")
    overrides = planner_overrides(args.planner, args.planner_config, args.set)
    registry.get(args.planner)  # KeyError listing the valid names, before anything is constructed
    from barn_eval.rules import rule_set

    raw = load_one_world(args.world)
    dyna = bool(raw.params.get("movers")) if isinstance(raw.params, dict) else False  # a DynaBARN world
    if args.phase is not None and not dyna:
        raise UserError(f"--phase fixes the movers' phase of a DynaBARN world; {raw.name} has no movers: drop --phase")
    rules = rule_set(args.rules or ("dynabarn" if dyna else "paper"))
    world = rules.apply(raw)
    moving, phase = (), None
    if dyna:  # its movers at the phase drawn from --seed (as the benchmark's run with that episode seed), or --phase
        from barn_eval.scenarios.dynabarn import dynabarn_instance
        from barn_eval.worlds.world import parse_world_ref

        inst = dynabarn_instance(world, parse_world_ref(args.world)[1][0], seed, args.phase)
        moving, phase = inst.moving, inst.notes["phase_s"]
    opts = EpisodeOptions(lidar=lidar, profile=profile, record_trajectory=True, clock_start=rules.clock,
                          timeout_s=rules.timeout_s, success_radius=rules.success_radius, moving=moving)
    lidar_name = next(k for k, v in LIDAR_PRESETS.items() if v == opts.lidar)
    # constructed (ConfigError names the keys) and warmed up: unusable weights are a WeightsError, a
    # hang a BudgetExceeded, both one-line errors; the planner's other faults are the episode's to record
    planner, _files = load_planner(args.planner, overrides, world=world, max_speed=speed, options=opts)
    result = run_episode(world, planner, max_speed=speed, seed=seed, options=opts)
    out = {
        "planner": args.planner,
        "world": world.name,
        "speed": speed,
        "seed": seed,
        "lidar": lidar_name,
        "profile": profile.name,
        "rules": rules.name,
        **({"phase_s": phase} if dyna else {}),
        "profile_overrides": dict(profile_sets(args.profile_set)),
        "status": result.status.value,
        "time_s": _finite(result.time_s, 3),
        "distance_m": _finite(result.distance_m, 3),
        "min_clearance_m": _finite(result.min_clearance_m, 4),
        "planner_ms_mean": _finite(result.planner_ms_mean, 4),
        **{k: _finite(v, 6) for k, v in score_fields(result.status.value, result.time_s,
                                                       float(world.path_length), speed,
                                                       "dynabarn" if dyna else "").items()},
        "planner_overrides": _applied(planner, overrides),
        "error": result.error,
    }
    cv = result.info.get("contact_velocity")
    if cv is not None:  # a collision: the body's (v, w) when it touched (v < 0: while reversing)
        out["contact_velocity"] = [_finite(cv[0], 4), _finite(cv[1], 4)]
    if args.json:
        print(json.dumps(out, allow_nan=False))
    else:
        line = (f"{world.name}  {args.planner} @ {speed:g} m/s (seed {seed}, profile {profile.name}, lidar {lidar_name}): "
                f"{result.status.value.upper()} after {result.time_s:.2f} s, {result.distance_m:.2f} m driven, "
                f"min clearance {result.min_clearance_m:.3f} m, act {result.planner_ms_mean:.2f} ms mean, "
                f"score {out['score']:.3f} (challenge {out['score_challenge']:.3f})")
        print(line)
        if cv is not None:
            from barn_eval.bench.replay import motion_of

            print(f"  contact {motion_of(cv)}: body v {cv[0]:+.3f} m/s, w {cv[1]:+.3f} rad/s")
        if result.error:
            print(f"  error: {result.error}")
    if args.png:
        draw_episode_png(world, result, args.png,
                         f"{world.name}: {args.planner} @ {speed:g} m/s -> {result.status.value}")
        if not args.json:
            print(f"  wrote {args.png}", file=sys.stderr)
    return 0


def add_commands(subparsers) -> None:
    r = subparsers.add_parser(
        "run", help="run one episode of a planner in one world and print the verdict",
        description="Run one episode of PLANNER in one world at one maximal speed and print the verdict "
        "(status, time, distance, clearance) and its scores; --png draws the trajectory on the map. The "
        "planner's config comes from --planner-config (flat 'key = value' lines or a [PLANNER] table), "
        "then each --set on top; unknown keys are errors naming the valid ones.")
    r.add_argument("--planner", required=True, help="planner name (see 'barn-eval planners')")
    r.add_argument("--world", required=True, help="one world as SET:ID, e.g. barn300:17 or barn_real_sample:1")
    r.add_argument("--speed", required=True, help="maximal linear speed of the run, m/s (0.5 or 1.0 in the paper)")
    r.add_argument("--seed", type=int, default=None, help="episode seed (default: 0)")
    r.add_argument("--png", default=None, help="draw the trajectory on the map into this PNG file (an "
                   "existing file is refused unless --force)")
    r.add_argument("--force", action="store_true", help="overwrite the --png file if it exists")
    r.add_argument("--planner-config", default=None, metavar="FILE.toml",
                   help="TOML file of planner config fields: flat 'key = value' lines or a [PLANNER] table "
                   "(default: none, the planner's defaults)")
    r.add_argument("--set", action="append", default=[], metavar="[PLANNER.]KEY=VALUE",
                   help="override one config field (repeatable), on top of --planner-config; PLANNER. is "
                   "optional (as in 'barn-eval benchmark --set')")
    add_profile_args(r)
    r.add_argument("--rules", default="", metavar="NAME",
                   help="rule set (barn_eval.rules): paper, challenge, challenge2022, dynabarn (default: dynabarn for "
                   "a DynaBARN world, else paper)")
    r.add_argument("--phase", type=float, default=None, metavar="SECONDS",
                   help="a DynaBARN world: the movers' phase (default: drawn from --seed, as the benchmark does)")
    r.add_argument("--json", action="store_true", help="print the verdict as one JSON object")
    r.set_defaults(func=cmd_run)
