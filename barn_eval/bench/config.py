"""What a benchmark is: its configuration, the protocols' defaults, episode identities and seeds.

An episode's identity is ``(planner, speed, world_set, world, run)``; its seed derives from that
identity (minus the planner, see :func:`episode_seed`), so the result of an episode never depends on
which worker ran it, on the executor or on the order.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from barn_eval import protocol as P
from barn_eval.bench.errors import BenchmarkError  # home: errors; callers import it here
from barn_eval.bench.protocols import (  # noqa: F401 - paper_world_ids re-exported: callers import it from here
    DEFAULT_WORLD_SET,
    paper_world_ids,
    protocol,
    protocol_of,
    supported_protocols,
)

DEFAULT_EPISODE_FN = "barn_eval.episode:run_episode"


def _positive_seconds(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0


@dataclass(frozen=True)
class BenchmarkConfig:
    """Everything that decides the numbers of a benchmark (compared on --resume)."""

    world_set: str = DEFAULT_WORLD_SET  # world set name under worlds/ or a folder path
    worlds: tuple[int, ...] = ()  # world ids of the matrix (empty = the protocol's)
    planners: tuple[str, ...] = ()  # registry names
    speeds: tuple[float, ...] = P.BENCHMARK_SPEEDS  # m/s, the runs' maximal speeds
    runs: int = 0  # runs per (planner, speed, world); 0 = the protocol's (1, or 10 for the challenge)
    seed: int = 0  # base seed; every episode seed derives from it and the episode identity
    protocol: str = "paper"  # a registered protocol (barn_eval.bench.protocols): worlds, runs, rules, moving obstacles
    rules: str = ""  # rule set (barn_eval.rules): start, goal, success radius, clock, timeout; "" = the protocol's
    lidar: str = ""  # LiDAR preset name (barn_eval.sim.specs.LIDAR_PRESETS); "" = the profile's, else "paper"
    profile: str = "ideal"  # simulator profile (barn_eval.sim.specs.PROFILES): ideal | gazebo
    profile_overrides: tuple[tuple[str, str], ...] = ()  # (field, value) changes to the profile
    clock_start: str = ""  # zero | moved (the challenge's rule); "" = the rule set's
    timeout_s: float = 0.0  # s, episode time limit; 0 = the rule set's
    act_budget_s: float = 2.0  # s, CPU-time budget of one reset() / act() call (barn_eval.agents.budget)
    planner_overrides: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ()  # (planner, ((key, value), ...))
    trace_worlds: tuple[int, ...] = ()  # worlds whose trajectories are stored under DIR/traces
    phase_s: float | None = None  # dynabarn: the movers' fixed phase (s); None = drawn per run from the seed

    def __post_init__(self):
        proto = protocol(self.protocol)
        if not self.planners:
            raise BenchmarkError("no planners to benchmark; pass --planners all or a,b")
        if len(set(self.planners)) != len(self.planners):
            raise BenchmarkError(f"planner listed twice in {list(self.planners)}")
        if not self.speeds or any(not (math.isfinite(s) and s > 0) for s in self.speeds):
            raise BenchmarkError(f"speeds must be positive m/s values, got {list(self.speeds)}")
        if len(set(self.speeds)) != len(self.speeds):
            raise BenchmarkError(f"speed listed twice in {list(self.speeds)}")
        if not (isinstance(self.runs, int) and self.runs >= 0):
            raise BenchmarkError(f"--runs must be an integer >= 1, got {self.runs!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise BenchmarkError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if self.clock_start and self.clock_start not in {c.value for c in P.ClockStart}:
            raise BenchmarkError(
                f"unknown clock start {self.clock_start!r}; valid: {', '.join(c.value for c in P.ClockStart)}"
            )
        try:
            self.sim_profile()
        except (KeyError, ValueError) as e:
            raise BenchmarkError(str(e).strip('"')) from None
        if self.rules:
            from barn_eval.rules import RulesError, rule_set

            try:
                rule_set(self.rules)
            except RulesError as e:
                raise BenchmarkError(str(e)) from None
        if self.phase_s is not None:
            if not proto.phase:
                raise BenchmarkError(f"--phase fixes the movers' phase of --protocol dynabarn; protocol "
                                     f"{self.protocol!r} has none: drop --phase")
            if isinstance(self.phase_s, bool) or not isinstance(self.phase_s, (int, float)) or not (
                    math.isfinite(self.phase_s) and self.phase_s >= 0):
                raise BenchmarkError(f"--phase must be a finite number of seconds >= 0, got {self.phase_s!r}")
        if not ((self.timeout_s == 0 or _positive_seconds(self.timeout_s)) and _positive_seconds(self.act_budget_s)):
            raise BenchmarkError(f"timeout_s and act_budget_s must be finite positive seconds, got "
                                 f"{self.timeout_s!r} and {self.act_budget_s!r}")

    def sim_profile(self):
        """The SimProfile of this benchmark (its name with the overrides applied)."""
        from barn_eval.sim.specs import make_profile

        return make_profile(self.profile, self.profile_overrides)

    def overrides_for(self, planner: str) -> dict[str, str]:
        return dict(dict(self.planner_overrides).get(planner, ()))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["planner_overrides"] = {p: dict(kv) for p, kv in self.planner_overrides}
        d["profile_overrides"] = dict(self.profile_overrides)
        if d["phase_s"] is None:  # a run without a fixed phase records none (run.json as before)
            del d["phase_s"]
        return jsonable(d)


def rules_of(config: dict):
    """The RuleSet of a run.json config (a run from before rule sets ran under ``paper``)."""
    from barn_eval.rules import DEFAULT_RULES, rule_set

    return rule_set(config.get("rules") or (protocol_of(config).rules if config.get("protocol") else DEFAULT_RULES))


def default_world_set(name: str) -> str:
    """The set a protocol runs on when --worlds is not given: corner and crowd their built-in
    scenario sets, dynabarn the imported DynaBARN set, every other protocol (dynamic too) DEFAULT_WORLD_SET."""
    return protocol(name).world_set


def profile_text(config: dict) -> str:
    """The simulator profile of a run.json config with its overrides, e.g. ``gazebo, plan_latency_s=0``
    (``ideal`` for a run from before profiles)."""
    over = config.get("profile_overrides") or {}
    return config.get("profile", "ideal") + "".join(f", {k}={v}" for k, v in sorted(over.items()))


def episode_options(config: dict, record_trajectory: bool):
    """The EpisodeOptions of a benchmark from its config dict (run.json's ``config``; an old run.json
    without a profile is the ``ideal`` one)."""
    from barn_eval.episode.loop import EpisodeOptions
    from barn_eval.sim.specs import lidar_preset, make_profile

    profile = make_profile(config.get("profile", "ideal"), config.get("profile_overrides", {}))
    rules = rules_of(config)
    return EpisodeOptions(
        lidar=lidar_preset(config["lidar"]) if config.get("lidar") else None,
        profile=profile,
        clock_start=P.ClockStart(config.get("clock_start") or rules.clock),
        timeout_s=float(config.get("timeout_s") or rules.timeout_s),
        success_radius=rules.success_radius,
        act_budget_s=float(config["act_budget_s"]),
        record_trajectory=record_trajectory,
    )


def jsonable(x):
    return json.loads(json.dumps(x, sort_keys=True, default=str))


def protocol_defaults(name: str, available: Sequence[int]) -> tuple[tuple[int, ...], int]:
    """(world ids, runs) of a registered protocol on a set with ids ``available``."""
    p = protocol(name)
    return tuple(p.worlds(available)), p.runs


def resolve_config(cfg: BenchmarkConfig):
    """(cfg with the protocol's worlds, runs and trace worlds filled in, its WorldSet); ids checked
    against the set and trace worlds against the matrix, before anything is written."""
    from barn_eval.scenarios import ScenarioError, ScenarioSet, open_set
    from barn_eval.sim.specs import lidar_preset, resolve_lidar

    try:
        ws = open_set(cfg.world_set)
    except ScenarioError as e:
        raise BenchmarkError(str(e)) from None
    proto = protocol(cfg.protocol)
    supported = supported_protocols(ws)
    if cfg.protocol not in supported:
        what = "scenario definition" if proto.moving else "definition"
        raise BenchmarkError(f"world set {ws.name!r} has no {cfg.protocol} {what}; it supports the "
                             f"protocol(s) {', '.join(supported)}")
    profile = cfg.sim_profile()
    try:  # the LiDAR: as asked, else the profile's; a profile's own LiDAR refuses another
        resolve_lidar(profile, lidar_preset(cfg.lidar) if cfg.lidar else None)
    except (KeyError, ValueError) as e:
        raise BenchmarkError(str(e).strip('"')) from None
    if not cfg.lidar:
        cfg = dataclasses.replace(cfg, lidar=profile.lidar or "paper")
    if not cfg.worlds:
        cfg = dataclasses.replace(cfg, worlds=tuple(proto.worlds(ws.ids)))
    if not cfg.runs:
        cfg = dataclasses.replace(cfg, runs=proto.runs)
    rules = rules_of(dataclasses.asdict(cfg))  # the rule set fills what the options leave open
    cfg = dataclasses.replace(cfg, rules=rules.name, clock_start=cfg.clock_start or rules.clock.value,
                              timeout_s=cfg.timeout_s or rules.timeout_s)
    unknown = sorted(set(cfg.worlds) - set(ws.ids))
    if unknown:
        raise BenchmarkError(
            f"world ids {unknown[:10]} are not in set {ws.name!r} (ids {min(ws.ids)}..{max(ws.ids)})"
        )
    if not cfg.trace_worlds:
        if isinstance(ws, ScenarioSet):
            tw = tuple(sorted({i for i in ws.trace_ids if i in cfg.worlds} or {min(cfg.worlds)}))
        else:
            dflt = proto.trace_world
            tw = (dflt if dflt in cfg.worlds else min(cfg.worlds),)
        cfg = dataclasses.replace(cfg, trace_worlds=tw)
    untraceable = sorted(set(cfg.trace_worlds) - set(cfg.worlds))
    if untraceable:
        raise BenchmarkError(f"--trace-worlds {untraceable[:10]}: not among this benchmark's worlds "
                             f"({len(cfg.worlds)} worlds of set {ws.name!r}); trace worlds that are run")
    return cfg, ws


# ----------------------------------------------------------------------------
# Episode identities and seeds
# ----------------------------------------------------------------------------
@dataclass(frozen=True, order=True)
class EpisodeKey:
    planner: str
    speed: float  # m/s
    world_set: str
    world: int
    run: int

    def as_tuple(self) -> tuple:
        return (self.planner, self.speed, self.world_set, self.world, self.run)


def _name_code(name: str) -> int:
    """A stable 32-bit code of a string (never Python's salted hash())."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:4], "little")


def episode_seed(base_seed: int, world_set: str, world: int, run: int, speed: float) -> int:
    """The seed of an episode, from its identity.

    The planner is deliberately left out: every planner meets the same random draw
    (sensor noise, moving obstacles) in a given (world, run, speed), which makes the
    paired comparisons between planners fair.
    """
    ss = np.random.SeedSequence(
        [int(base_seed), _name_code(world_set), int(world), int(run), int(round(speed * 1000))]
    )
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def episode_keys(cfg: BenchmarkConfig, world_set_name: str) -> list[EpisodeKey]:
    keys = [
        EpisodeKey(p, float(s), world_set_name, int(w), int(r))
        for p in cfg.planners
        for s in cfg.speeds
        for w in cfg.worlds
        for r in range(cfg.runs)
    ]
    return sorted(keys)
