"""One episode in a worker (a process of the local pool, or a Ray task): never raises for a planner's fault.

Each worker loads a world once and constructs (and warms up) a planner once per (planner, config),
and reuses them for all its episodes. A planner that raises, returns NaN or exceeds its per-call
budget is handled by the episode loop (status ``error`` with the reason).
"""

from __future__ import annotations

import dataclasses
import importlib
import io
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from barn_eval import protocol as P
from barn_eval.bench.config import EpisodeKey, episode_seed
from barn_eval.bench.files import COLUMNS, NAV_COLUMNS, SCENARIO_COLUMNS, fmt_value, one_line
from barn_eval.bench.protocols import install_registrations, protocol_of
from barn_eval.worlds.world import WorldSet


def score_fields(status: str, time_s: float, ref_path_m: float, speed: float,
                 protocol: str = "") -> dict[str, float]:
    """ref_path_m, ot_s, score and score_challenge of one episode, as episodes.csv (and run --json) hold them
    (score_challenge under dynabarn: run.py's broken DynaBARN formula, see protocols.episode_scores)."""
    from barn_eval.bench.protocols import episode_scores

    score, score_ch = episode_scores(P.Status(status).value, time_s, ref_path_m, speed, protocol)
    return {"ref_path_m": float(ref_path_m),
            "ot_s": P.optimal_time(ref_path_m, speed) if ref_path_m > 0 else float("nan"),
            "score": score, "score_challenge": score_ch}


def make_row(key: EpisodeKey, seed: int, ref_path_m: float, *, status: str, time_s: float,
             distance_m: float, min_clearance_m: float, mean_change_rate: float,
             planner_ms_mean: float, error: str = "", scenario: dict | None = None,
             nav: dict | None = None, protocol: str = "") -> dict[str, str]:
    """One episodes.csv row (all cells as text) with both scores. ``scenario``: the scenario columns
    (barn_eval.bench.files.SCENARIO_COLUMNS) of a scenario protocol's episode; empty otherwise."""
    status = P.Status(status).value
    sc = {c: "" for c in SCENARIO_COLUMNS}
    if scenario is not None:
        sc.update({k: fmt_value(v) for k, v in scenario.items() if k in sc})
    for c in NAV_COLUMNS:  # move_base planners' episode_info(); empty for the others
        sc[c] = fmt_value((nav or {})[c]) if c in (nav or {}) else ""
    values = {
        "planner": key.planner, "speed": float(key.speed), "world_set": key.world_set,
        "world": int(key.world), "run": int(key.run), "seed": int(seed), "status": status,
        "time_s": float(time_s), **score_fields(status, time_s, ref_path_m, key.speed, protocol),
        "distance_m": float(distance_m),
        "min_clearance_m": float(min_clearance_m), "mean_change_rate": float(mean_change_rate),
        "planner_ms_mean": float(planner_ms_mean), "error": one_line(error), **sc,
    }
    return {k: fmt_value(values[k]) for k in COLUMNS}


def error_row(key: EpisodeKey, seed: int, ref_path_m: float, why: str, scenario: dict | None = None) -> dict[str, str]:
    nan = float("nan")
    return make_row(key, seed, ref_path_m, status="error", time_s=nan, distance_m=nan, min_clearance_m=nan,
                    mean_change_rate=nan, planner_ms_mean=nan, error=why, scenario=scenario)


def died_row(payload: dict, key_tuple: tuple, why: str) -> dict[str, str]:
    """The row of an episode whose worker died or hung (written by the executor, not the worker)."""
    key = EpisodeKey(*key_tuple)
    c = payload["config"]
    seed = episode_seed(c["seed"], key.world_set, key.world, key.run, key.speed)
    return error_row(key, seed, float(payload["path_lengths"][str(key.world)]), why)


@dataclass
class _WorkerState:
    payload: dict
    worlds: dict = field(default_factory=dict)
    planners: dict = field(default_factory=dict)
    episode_fn: Callable | None = None
    scenario_set: object = None  # the opened scenario set of a scenario protocol (built-in or file)


_STATE: dict[str, _WorkerState] = {}  # per worker process, keyed by payload id


def _resolve(target: str):
    mod, _, attr = target.partition(":")
    obj = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _worker_state(payload: dict) -> _WorkerState:
    st = _STATE.get(payload["id"])
    if st is None:
        for p in reversed(payload.get("sys_path", [])):
            if p not in sys.path:
                sys.path.insert(0, p)
        from barn_eval import registry

        for name, target in payload.get("runtime_planners", {}).items():
            registry.register(name, target, overwrite=True)
        install_registrations(payload.get("registered", {}))
        st = _WorkerState(payload)
        _STATE.clear()
        _STATE[payload["id"]] = st
    return st


def _episode_options(payload: dict, record_trajectory: bool):
    from barn_eval.bench.config import episode_options

    return episode_options(payload["config"], record_trajectory)


def _load_world(st: _WorkerState, world_id: int):
    world = st.worlds.get(world_id)
    if world is None:
        shipped = st.payload.get("world_npz", {}).get(str(world_id))
        if shipped is not None:  # Ray: the worlds travel with the payload (other nodes lack worlds/)
            from barn_eval.worlds.world import World

            with np.load(io.BytesIO(shipped), allow_pickle=False) as z:
                world = World.from_arrays({k: z[k] for k in z.files}, source=f"world {world_id} (shipped)")
        elif st.payload.get("scenario_set"):
            world = _scenario_set(st).load(world_id)
        else:
            world = WorldSet.open(st.payload["world_root"]).load(world_id)
        from barn_eval.bench.config import rules_of

        world = rules_of(st.payload["config"]).apply(world)  # the rule set's start, goal and reference path
        st.worlds[world_id] = world
    return world


def _scenario_set(st: _WorkerState):
    if st.scenario_set is None and st.payload.get("scenario_set"):
        from barn_eval.scenarios import open_set

        st.scenario_set = open_set(st.payload["scenario_set"])
    return st.scenario_set


def scenario_columns(inst, res) -> dict:
    """The scenario columns of one finished episode of ``inst`` (barn_eval.scenarios.ScenarioInstance)."""
    from barn_eval.scenarios import region_change_rate

    info = res.info or {}
    status = P.Status(res.status)
    contact = info.get("contact", "static") if status == P.Status.COLLISION else "none"
    return {"scenario": inst.name, "contact": contact,
            "min_moving_dist_m": float(info.get("min_moving_distance_m", float("nan"))),
            "speed_at_nearest_mps": float(info.get("speed_at_nearest_mps", float("nan"))),
            "region_change_rate": region_change_rate(res, inst.region)}


def _load_planner(st: _WorkerState, key: EpisodeKey, world):
    """The worker's planner of ``key`` (constructed and warmed up once), or the text of why it cannot load."""
    planner = st.planners.get(key.planner)
    if planner is None:
        from barn_eval.bench.provenance import load_planner

        c = st.payload["config"]
        try:
            planner, files = load_planner(key.planner, dict(c["planner_overrides"].get(key.planner, {})),
                                          world=world, max_speed=key.speed,
                                          options=_episode_options(st.payload, False))
            expected = st.payload.get("planner_files", {}).get(key.planner, {})
            changed = sorted(p for p in set(files) & set(expected) if files[p] != expected[p])
            if changed:
                planner.close()
                planner = (f"planner {key.planner!r} failed to load: {changed[0]} is not the file the run "
                           f"started with (its sha256 changed during the run)")
        except Exception as e:
            planner = f"planner {key.planner!r} failed to load: {type(e).__name__}: {e}"
        st.planners[key.planner] = planner
        if "torch" in sys.modules:  # one thread per worker: the workers are the parallelism
            sys.modules["torch"].set_num_threads(1)
    return planner


@dataclass
class _Episode:
    """One episode of a run once run: what run_one and replay need of it."""

    key: EpisodeKey
    seed: int
    ref: float  # m, the reference path's length
    inst: object = None  # the scenario instance of a scenario protocol's episode
    result: object = None  # its EpisodeResult once run
    error: str = ""  # why it has no result (then its row is an error row)


def _episode(payload: dict, key_tuple: tuple, record: bool | None = None) -> _Episode:
    """Build and run one episode of ``payload`` as the benchmark does; a planner's or a scenario's fault
    becomes ``error``, never an exception. ``record``: keep its trajectory (default: a traced world)."""
    st = _worker_state(payload)
    key = EpisodeKey(*key_tuple)
    c = payload["config"]
    seed = episode_seed(c["seed"], key.world_set, key.world, key.run, key.speed)
    world = _load_world(st, key.world)
    ep = _Episode(key, seed, float(world.path_length))
    planner = _load_planner(st, key, world)
    if isinstance(planner, str):
        ep.error = planner
        return ep
    record = key.world in payload["trace_worlds"] if record is None else record
    options = _episode_options(payload, record)
    if protocol_of(c).moving:
        from barn_eval.bench.protocols import scenario_instance

        try:
            ep.inst = scenario_instance(c["protocol"], _scenario_set(st), key.world, world, key.speed, seed,
                                        c.get("phase_s"))
        except Exception as e:
            ep.error = f"scenario failed: {type(e).__name__}: {e}"
            return ep
        # the trajectory is needed for the marked region's change rate
        options = dataclasses.replace(options, moving=ep.inst.moving, record_trajectory=True)
    try:
        if st.episode_fn is None:
            st.episode_fn = _resolve(payload["episode_fn"])
        ep.result = st.episode_fn(world, planner, max_speed=key.speed, seed=seed, options=options)
        P.Status(ep.result.status)
    except Exception as e:
        ep.result = None
        ep.error = f"episode failed: {type(e).__name__}: {e}"
    return ep


def run_one(payload: dict, key_tuple: tuple) -> tuple[tuple, dict[str, str], dict | None]:
    """Run one episode in this worker: (key, row, trace arrays or None). Never raises for a
    planner's fault: those become status ``error`` with the reason."""
    ep = _episode(payload, key_tuple)
    key, seed, ref, inst = ep.key, ep.seed, ep.ref, ep.inst
    if ep.result is None:
        return key_tuple, error_row(key, seed, ref, ep.error,
                                    {"scenario": inst.name} if inst is not None else None), None
    c = payload["config"]
    res = ep.result
    status = P.Status(res.status).value
    cr = np.asarray(res.change_rate, dtype=float)
    finite_cr = cr[np.isfinite(cr)]
    mean_cr = float(np.mean(finite_cr)) if len(finite_cr) else float("nan")
    try:
        row = make_row(key, seed, ref, status=status, time_s=res.time_s, distance_m=res.distance_m,
                       min_clearance_m=res.min_clearance_m, mean_change_rate=mean_cr,
                       planner_ms_mean=res.planner_ms_mean if payload.get("timing", True) else float("nan"),
                       error=res.error, scenario=None if inst is None else scenario_columns(inst, res),
                       nav=(res.info or {}).get("planner_info"), protocol=c.get("protocol", ""))
    except Exception as e:  # e.g. a "success" without a finite time: the record itself is broken
        return key_tuple, error_row(key, seed, ref, f"bad episode record: {type(e).__name__}: {e}"), None
    trace = None
    if key.world in payload["trace_worlds"] and res.trajectory is not None:
        tr = res.trajectory
        trace = {
            "t": np.asarray(tr.t, dtype=float), "pose": np.asarray(tr.pose, dtype=float),
            "cmd": np.asarray(tr.cmd, dtype=float), "vel": np.asarray(tr.vel, dtype=float),
            "change_rate": cr, "status": np.array(status),
        }
        mt = (res.info or {}).get("moving_trajectory")
        if mt is not None:
            trace["moving"] = np.asarray(mt, dtype=float)  # (rows, n_moving, 5) x, y, yaw, vx, vy
        if inst is not None:
            trace["scenario"] = np.array(inst.name)
            trace["moving_size"] = np.array([[0.0 if m.shape == "circle" else 1.0, *m.size] for m in inst.moving],
                                            dtype=float).reshape(-1, 3)  # kind (0 circle, 1 rectangle), size
    return key_tuple, row, trace


READY = "ready"  # what a local pool worker sends once prepared, before it is given any episode


def prepare(payload: dict) -> None:
    """Import what every episode of ``payload`` needs (the episode loop and simulator, numba, the
    planner loader, the episode function), so that none of it is charged to an episode's wall clock.
    A failure here is left to the episodes, which record it."""
    try:
        st = _worker_state(payload)
        _episode_options(payload, False)
        from barn_eval.bench import provenance  # noqa: F401

        if st.episode_fn is None:
            st.episode_fn = _resolve(payload["episode_fn"])
    except Exception:
        pass


def worker_main(conn, payload: dict) -> None:
    """A local pool worker: get ready (:func:`prepare`, then READY), then receive episode keys and send
    back results, until None."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # before any planner imports torch
    exit_with_parent()
    prepare(payload)
    try:
        conn.send(READY)
    except (BrokenPipeError, OSError):
        return
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        result = run_one(payload, task)
        try:
            conn.send(result)
        except (BrokenPipeError, OSError):
            return


def exit_with_parent() -> None:
    """A worker whose runner was killed (kill -9) exits within a second instead of finishing its episode."""
    import threading

    parent = os.getppid()

    def watch():
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(0)

    threading.Thread(target=watch, name="barn-eval-parent-watch", daemon=True).start()
