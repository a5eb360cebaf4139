"""The benchmark protocols: one registered value each, in this one module.

A :class:`Protocol` says everything a protocol decides: the world set it runs on by default, its world
ids (a function of the set's ids), its runs, its rule set (:mod:`barn_eval.rules`), the sets it can run
on, its scenario builder (moving obstacles; None for a static protocol), the report its folders belong
to, its default trace world, whether it takes ``--phase``, and its challenge score. Every module that
used to test a protocol's name asks this registry instead (:func:`protocol`).

Adding a protocol is one :func:`register_protocol` call, here for a built-in one or at run time from a
plugin; a benchmark's spawned workers get the runtime-registered values the run uses with their payload
(:func:`runtime_registrations`), so their functions must be importable (module-level, not lambdas).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from barn_eval import protocol as P
from barn_eval.bench.errors import BenchmarkError
from barn_eval.names import unknown_name

DEFAULT_WORLD_SET = "barn_real"  # the real BARN dataset; barn300 is the generated stand-in
DYNAMIC_SET_SIZE = 10  # worlds of the dynamic protocol by default (drawn like the paper's set)
DYNAMIC_SET_SEED = 11  # their draw's seed
TRACE_WORLD_DEFAULT = 207  # the paper's trajectory figure shows BARN world 207
DYNABARN_TRACE_WORLD = 56  # the DynaBARN figure: a hard world (24 movers, the most of any world)
REPORTS = ("table", "safety", "dynabarn")  # Table I (results.report), unexpected obstacles (results.safety), DynaBARN
SET_KINDS = ("barn", "dynabarn", "scenario")  # a BARN world set, the imported DynaBARN set, a scenario set naming it


@dataclass(frozen=True)
class Protocol:
    """One protocol. ``worlds(available_ids) -> ids``; ``scenario(ws, world_id, world, max_speed, seed,
    phase_s) -> ScenarioInstance`` (None: static worlds); ``challenge_score(success, time_s, ref_path_m)``
    (None: :func:`barn_eval.protocol.challenge_score`)."""

    name: str
    worlds: Callable[[Sequence[int]], tuple[int, ...]]
    runs: int = 1  # runs per (planner, speed, world) unless --runs
    rules: str = "paper"  # rule set (barn_eval.rules) unless --rules
    world_set: str = DEFAULT_WORLD_SET  # the set --worlds defaults to
    sets: str = "barn"  # SET_KINDS: the kind of set it runs on
    scenario: Callable | None = None
    report: str = "table"  # REPORTS: which report its folders belong to
    trace_world: int = TRACE_WORLD_DEFAULT  # stored trajectories by default (if run, else the first world)
    phase: bool = False  # takes --phase (a fixed phase of keyframed movers)
    challenge_score: Callable | None = None
    challenge_score_text: str = ""  # run.json's description of the challenge score ("" = the challenge's)
    summary: str = ""  # one line of --help

    def __post_init__(self):
        o = f"protocol {self.name!r}"
        if not (isinstance(self.name, str) and self.name.replace("_", "").isalnum()):
            raise BenchmarkError(f"{o}: a protocol name is letters, digits and underscores")
        if not callable(self.worlds):
            raise BenchmarkError(f"{o}: worlds must be a function of the set's ids")
        if isinstance(self.runs, bool) or not (isinstance(self.runs, int) and self.runs >= 1):
            raise BenchmarkError(f"{o}: runs must be an integer >= 1, got {self.runs!r}")
        if self.sets not in SET_KINDS:
            raise BenchmarkError(f"{o}: sets must be one of {', '.join(SET_KINDS)}, got {self.sets!r}")
        if self.report not in REPORTS:
            raise BenchmarkError(f"{o}: report must be one of {', '.join(REPORTS)}, got {self.report!r}")
        if self.sets == "scenario" and self.scenario is None:
            raise BenchmarkError(f"{o}: a protocol on scenario sets needs a scenario builder")
        for f in ("scenario", "challenge_score"):
            if getattr(self, f) is not None and not callable(getattr(self, f)):
                raise BenchmarkError(f"{o}: {f} must be a function or None")

    @property
    def moving(self) -> bool:
        """True for a scenario protocol (moving obstacles, the scenario columns of the episode file)."""
        return self.scenario is not None

    @property
    def score_text(self) -> str:
        return self.challenge_score_text or f"OT = path / {P.CHALLENGE_OPTIMAL_SPEED} m/s"


_PROTOCOLS: dict[str, Protocol] = {}
_BUILTIN: set[str] = set()


def register_protocol(p: Protocol, *, overwrite: bool = False) -> Protocol:
    """Add protocol ``p`` (BenchmarkError if its name is taken, unless ``overwrite``; a built-in one is never
    replaced). Its rule set must be registered (barn_eval.rules.register_rules) first."""
    from barn_eval.rules import RulesError, rule_set

    if not isinstance(p, Protocol):
        raise BenchmarkError(f"register_protocol takes a Protocol, got {type(p).__name__}")
    if p.name in _BUILTIN or (p.name in _PROTOCOLS and not overwrite):
        raise BenchmarkError(f"protocol {p.name!r} is already registered; choose another name")
    try:
        rule_set(p.rules)
    except RulesError as e:
        raise BenchmarkError(f"protocol {p.name!r}: {e}") from None
    _PROTOCOLS[p.name] = p
    return p


def unregister_protocol(name: str) -> None:
    """Remove a protocol registered at run time (a built-in one stays)."""
    if name not in _BUILTIN:
        _PROTOCOLS.pop(name, None)


def protocol_names() -> tuple[str, ...]:
    return tuple(_PROTOCOLS)


def protocols() -> dict[str, Protocol]:
    """Every registered protocol by name, in registration order (the built-ins first)."""
    return dict(_PROTOCOLS)


def protocol(name: str) -> Protocol:
    """The protocol ``name``; BenchmarkError naming the valid ones (and the closest) otherwise."""
    try:
        return _PROTOCOLS[name]
    except (KeyError, TypeError):
        raise BenchmarkError(unknown_name("protocol", name, _PROTOCOLS)) from None


def protocol_of(config: dict) -> Protocol:
    """The protocol of a run.json config (a run from before protocols ran ``paper``)."""
    return protocol(config.get("protocol") or "paper")


def report_of(config: dict) -> str:
    """Which report (REPORTS) the folder of a run.json config belongs to."""
    return protocol_of(config).report


def challenge_score(protocol_name: str, success: bool, time_s: float, ref_path_m: float) -> float:
    """An episode's challenge score under its protocol (``""``: the challenge's formula)."""
    fn = protocol(protocol_name).challenge_score if protocol_name else None
    return P.challenge_score(success, time_s, ref_path_m) if fn is None else float(fn(success, time_s, ref_path_m))


def episode_scores(status: str, time_s: float, ref_path_m: float, speed: float,
                   protocol: str = "") -> tuple[float, float]:
    """(paper score, challenge score) of one episode, via barn_eval.protocol. The challenge score is the
    protocol's (:func:`challenge_score`: dynabarn's is run.py's own DynaBARN formula, its bug included,
    0.125 for every success); the paper score is the intended one (OT = path / max speed)."""
    success = P.Status(status) == P.Status.SUCCESS
    if not success:
        return 0.0, 0.0
    if not (math.isfinite(time_s) and math.isfinite(ref_path_m) and ref_path_m > 0):
        raise BenchmarkError(f"a successful episode needs a finite time and a positive path length, "
                           f"got time {time_s!r}, path {ref_path_m!r}")
    challenge = challenge_score(protocol, True, time_s, ref_path_m)
    return P.paper_score(True, time_s, ref_path_m, speed), challenge



# ----------------------------------------------------------------------------
# Sets, scenarios
# ----------------------------------------------------------------------------
def supported_protocols(ws) -> tuple[str, ...]:
    """The protocols a set can run: a scenario set its own; the imported DynaBARN set those on ``dynabarn``
    sets; a BARN world set those on ``barn`` sets (the static ones and ``dynamic``)."""
    from barn_eval.scenarios import ScenarioSet
    from barn_eval.scenarios.dynabarn import is_dynabarn_set

    if isinstance(ws, ScenarioSet):
        return tuple(ws.protocols)
    kind = "dynabarn" if is_dynabarn_set(ws) else "barn"
    return tuple(n for n, p in _PROTOCOLS.items() if p.sets == kind)


def scenario_instance(protocol_name: str, ws, world_id: int, world, max_speed: float, seed: int,
                      phase_s: float | None = None):
    """The (validated) scenario instance of one episode of a scenario protocol (``phase_s``: a fixed phase
    of keyframed movers; None draws it from the seed)."""
    from barn_eval.scenarios import ScenarioError, validate

    p = protocol(protocol_name)
    if p.scenario is None:
        raise ScenarioError(f"protocol {protocol_name!r} is not a scenario protocol")
    return validate(p.scenario(ws, world_id, world, max_speed, seed, phase_s))


def instances_for(protocol_name: str, ws, ids: Sequence[int], speeds: Sequence[float], seed_of,
                  phase_s: float | None = None) -> list:
    """Every instance of a benchmark (validated), for checking before anything runs.
    ``seed_of(world_id, speed)`` gives the episode seed (run 0)."""
    out = []
    for wid in ids:
        world = ws.load(wid)
        for s in speeds:
            out.append(scenario_instance(protocol_name, ws, wid, world, s, seed_of(wid, s), phase_s))
    return out


def runtime_registrations(config: dict) -> dict:
    """The runtime-registered protocol, simulator profile and rule set a run.json config uses (built-ins
    left out): what a spawned worker must register before it runs an episode (:func:`install_registrations`)."""
    from barn_eval.rules import RULES, builtin_rules
    from barn_eval.sim.specs import PROFILES, builtin_profiles

    out = {}
    name = config.get("protocol") or "paper"
    if name not in _BUILTIN and name in _PROTOCOLS:
        out["protocol"] = _PROTOCOLS[name]
    prof = config.get("profile", "ideal")
    if prof not in builtin_profiles() and prof in PROFILES:
        out["profile"] = PROFILES[prof]
    rules = config.get("rules") or ""
    if rules and rules not in builtin_rules() and rules in RULES:
        out["rules"] = RULES[rules]
    return out


def install_registrations(reg: dict) -> None:
    """Register (replacing) what :func:`runtime_registrations` gave."""
    from barn_eval.rules import register_rules
    from barn_eval.sim.specs import register_profile

    if "rules" in reg:
        register_rules(reg["rules"], overwrite=True)
    if "profile" in reg:
        register_profile(reg["profile"], overwrite=True)
    if "protocol" in reg:
        register_protocol(reg["protocol"], overwrite=True)


# ----------------------------------------------------------------------------
# The built-in protocols
# ----------------------------------------------------------------------------
def every_world(available: Sequence[int]) -> tuple[int, ...]:
    return tuple(sorted(int(i) for i in available))


def paper_world_ids(available: Sequence[int]) -> tuple[int, ...]:
    """The paper's test set: PAPER_SET_SIZE worlds drawn with PAPER_SET_SEED from ``available``."""
    ids = sorted(int(i) for i in available)
    if len(ids) < P.PAPER_SET_SIZE:
        raise BenchmarkError(
            f"the paper protocol draws {P.PAPER_SET_SIZE} worlds but the set has {len(ids)}; "
            f"use the 300-world set (make worlds) or pass --worlds SET:IDS"
        )
    rng = np.random.default_rng(np.random.SeedSequence(P.PAPER_SET_SEED))
    return tuple(sorted(int(i) for i in rng.choice(ids, size=P.PAPER_SET_SIZE, replace=False)))


def challenge_world_ids(available: Sequence[int]) -> tuple[int, ...]:
    missing = sorted(set(P.CHALLENGE_WORLDS) - set(available))
    if missing:
        raise BenchmarkError(f"the challenge protocol needs worlds {missing[:5]}... missing from the set")
    return tuple(P.CHALLENGE_WORLDS)


def dynamic_world_ids(available: Sequence[int]) -> tuple[int, ...]:
    ids = sorted(int(i) for i in available)
    if len(ids) <= DYNAMIC_SET_SIZE:
        return tuple(ids)
    rng = np.random.default_rng(np.random.SeedSequence(DYNAMIC_SET_SEED))
    return tuple(sorted(int(i) for i in rng.choice(ids, size=DYNAMIC_SET_SIZE, replace=False)))


def set_instance(ws, world_id, world, max_speed, seed, phase_s=None):
    """A scenario set's own instance (corner, crowd, a scenario file)."""
    return ws.instance(world_id, max_speed, seed)


def dynamic_scenario(ws, world_id, world, max_speed, seed, phase_s=None):
    from barn_eval.scenarios.dynamic import dynamic_instance

    return dynamic_instance(world, world_id, max_speed, seed)


def dynabarn_scenario(ws, world_id, world, max_speed, seed, phase_s=None):
    from barn_eval.scenarios.dynabarn import dynabarn_instance

    return dynabarn_instance(world, world_id, seed, phase_s)


def dynabarn_runpy_score(success: bool, time_s: float, ref_path_m: float) -> float:
    return P.dynabarn_runpy_score(success, time_s)


def _builtin(p: Protocol) -> None:
    register_protocol(p)
    _BUILTIN.add(p.name)


_builtin(Protocol("paper", paper_world_ids, summary=f"{P.PAPER_SET_SIZE} worlds drawn with seed "
                  f"{P.PAPER_SET_SEED}, 1 run"))
_builtin(Protocol("challenge", challenge_world_ids, runs=P.CHALLENGE_RUNS, rules="challenge",
                  summary=f"worlds 0,6,..,294 x {P.CHALLENGE_RUNS} runs"))
_builtin(Protocol("challenge2022", challenge_world_ids, runs=P.CHALLENGE_RUNS, rules="challenge2022",
                  summary="the same worlds and runs under the March 2022 rules (the Gazebo DWA log's)"))
_builtin(Protocol("all300", every_world, summary="every world, 1 run"))
_builtin(Protocol("corner", every_world, world_set="corner", sets="scenario", scenario=set_instance, report="safety",
                  summary="the closed-corner suite (set 'corner')"))
_builtin(Protocol("crowd", every_world, world_set="crowd", sets="scenario", scenario=set_instance, report="safety",
                  summary="pedestrians in open rooms (set 'crowd')"))
_builtin(Protocol("dynamic", dynamic_world_ids, scenario=dynamic_scenario, report="safety",
                  summary=f"moving cylinders in BARN worlds ({DYNAMIC_SET_SIZE} worlds of the set by default)"))
_builtin(Protocol("dynabarn", every_world, runs=P.DYNABARN_RUNS, rules="dynabarn", world_set="dynabarn",
                  sets="dynabarn", scenario=dynabarn_scenario, report="dynabarn", trace_world=DYNABARN_TRACE_WORLD,
                  phase=True, challenge_score=dynabarn_runpy_score,
                  challenge_score_text=("run.py's own DynaBARN formula, broken: every success "
                                        f"{P.dynabarn_runpy_score(True, 1.0):g}"),
                  summary=f"the challenge's 60 DynaBARN worlds (set 'dynabarn') x {P.DYNABARN_RUNS} runs, the "
                  "movers' phase drawn per run from the seed"))
