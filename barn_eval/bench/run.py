"""The benchmark runner: the episode matrix, parallel workers, resumable episode files.

An episode's identity is ``(planner, speed, world_set, world, run)``; its seed
derives from that identity (minus the planner, see :func:`episode_seed`), so the
result of an episode never depends on which worker ran it, on the executor or on
the order. Finished episodes are appended to ``DIR/episodes.csv`` and flushed one
by one; a run killed at any moment (even ``kill -9``) continues with
``--resume``: a partial last line is dropped and only the missing episodes run.
When the matrix is complete the file is rewritten sorted by identity, so two runs
with the same configuration give identical files whatever the number of workers
or the executor: byte for byte, apart from ``planner_ms_mean`` (measured wall
time; ``timing=False`` writes it as nan and makes the files byte-identical).

Workers are processes (``spawn``); each loads a world once and constructs a
planner once per (planner, config) and reuses them for all its episodes. A
planner that raises, returns NaN or exceeds its per-call budget is handled by the
episode loop (status ``error`` with the reason); the runner also guards against a
worker process that dies or hangs past ``episode_wall_s`` (it is killed, the
episode recorded as ``error`` and a new worker started).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import importlib
import io
import json
import math
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.world import WorldSet, atomic_write_text, npz_bytes, resolve_world_set

EPISODES_NAME = "episodes.csv"
RUN_JSON_NAME = "run.json"
WORLDS_NAME = "worlds.csv"
TRACES_DIR = "traces"

COLUMNS = (
    "planner", "speed", "world_set", "world", "run", "seed", "status", "time_s", "ref_path_m",
    "ot_s", "score", "score_challenge", "distance_m", "min_clearance_m", "mean_change_rate",
    "planner_ms_mean", "error",
)

PROTOCOLS = ("paper", "challenge", "all300")
DEFAULT_WORLD_SET = "barn300"
DEFAULT_EPISODE_FN = "barn_eval.episode:run_episode"
TRACE_WORLD_DEFAULT = 207  # the paper's trajectory figure shows BARN world 207
MAX_ERROR_CHARS = 400


class BenchmarkError(ValueError):
    """A benchmark that cannot run or resume as asked; the message names the fix."""


# ----------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class BenchmarkConfig:
    """Everything that decides the numbers of a benchmark (compared on --resume)."""

    world_set: str = DEFAULT_WORLD_SET  # world set name under worlds/ or a folder path
    worlds: tuple[int, ...] = ()  # world ids of the matrix (empty = the protocol's)
    planners: tuple[str, ...] = ()  # registry names
    speeds: tuple[float, ...] = P.BENCHMARK_SPEEDS  # m/s, the runs' maximal speeds
    runs: int = 0  # runs per (planner, speed, world); 0 = the protocol's (1, or 10 for the challenge)
    seed: int = 0  # base seed; every episode seed derives from it and the episode identity
    protocol: str = "paper"  # paper | challenge | all300 (how the default worlds/runs were chosen)
    lidar: str = "paper"  # LiDAR preset name (barn_eval.specs.LIDAR_PRESETS)
    clock_start: str = P.DEFAULT_CLOCK_START.value  # zero | moved (the challenge's rule)
    timeout_s: float = P.TIMEOUT_S  # s, episode time limit
    act_budget_s: float = 2.0  # s, wall-clock budget of one planner act() call
    planner_overrides: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ()  # (planner, ((key, value), ...))
    trace_worlds: tuple[int, ...] = ()  # worlds whose trajectories are stored under DIR/traces

    def __post_init__(self):
        if self.protocol not in PROTOCOLS:
            raise BenchmarkError(f"unknown protocol {self.protocol!r}; valid: {', '.join(PROTOCOLS)}")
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
        if self.clock_start not in {c.value for c in P.ClockStart}:
            raise BenchmarkError(
                f"unknown clock start {self.clock_start!r}; valid: {', '.join(c.value for c in P.ClockStart)}"
            )
        if not (self.timeout_s > 0 and self.act_budget_s > 0):
            raise BenchmarkError("timeout_s and act_budget_s must be positive seconds")

    def overrides_for(self, planner: str) -> dict[str, str]:
        return dict(dict(self.planner_overrides).get(planner, ()))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["planner_overrides"] = {p: dict(kv) for p, kv in self.planner_overrides}
        return _jsonable(d)


def _jsonable(x):
    return json.loads(json.dumps(x, sort_keys=True, default=str))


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


def protocol_defaults(protocol: str, available: Sequence[int]) -> tuple[tuple[int, ...], int]:
    """(world ids, runs) of a named protocol on a set with ids ``available``."""
    if protocol == "paper":
        return paper_world_ids(available), 1
    if protocol == "challenge":
        missing = sorted(set(P.CHALLENGE_WORLDS) - set(available))
        if missing:
            raise BenchmarkError(f"the challenge protocol needs worlds {missing[:5]}... missing from the set")
        return tuple(P.CHALLENGE_WORLDS), P.CHALLENGE_RUNS
    if protocol == "all300":
        return tuple(sorted(int(i) for i in available)), 1
    raise BenchmarkError(f"unknown protocol {protocol!r}; valid: {', '.join(PROTOCOLS)}")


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


# ----------------------------------------------------------------------------
# Rows: fixed formatting so reruns are byte-identical
# ----------------------------------------------------------------------------
def fmt_value(v) -> str:
    """The text of one cell: ints as digits, floats as their shortest round-trip repr."""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    return str(v)


def _one_line(msg: str) -> str:
    msg = " | ".join(part.strip() for part in str(msg).splitlines() if part.strip())
    return msg if len(msg) <= MAX_ERROR_CHARS else msg[: MAX_ERROR_CHARS - 3] + "..."


def make_row(key: EpisodeKey, seed: int, ref_path_m: float, *, status: str, time_s: float,
             distance_m: float, min_clearance_m: float, mean_change_rate: float,
             planner_ms_mean: float, error: str = "") -> dict[str, str]:
    """One episodes.csv row (all cells as text) with both scores."""
    from barn_eval.scoring import episode_scores

    status = P.Status(status).value
    score, score_ch = episode_scores(status, time_s, ref_path_m, key.speed)
    values = {
        "planner": key.planner, "speed": float(key.speed), "world_set": key.world_set,
        "world": int(key.world), "run": int(key.run), "seed": int(seed), "status": status,
        "time_s": float(time_s), "ref_path_m": float(ref_path_m),
        "ot_s": P.optimal_time(ref_path_m, key.speed) if ref_path_m > 0 else float("nan"),
        "score": score, "score_challenge": score_ch, "distance_m": float(distance_m),
        "min_clearance_m": float(min_clearance_m), "mean_change_rate": float(mean_change_rate),
        "planner_ms_mean": float(planner_ms_mean), "error": _one_line(error),
    }
    return {k: fmt_value(values[k]) for k in COLUMNS}


def row_key(row: dict[str, str]) -> EpisodeKey:
    return EpisodeKey(row["planner"], float(row["speed"]), row["world_set"], int(row["world"]), int(row["run"]))


def _csv_line(row: dict[str, str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in COLUMNS])
    return buf.getvalue()


def read_episode_file(path: Path, *, repair: bool = False) -> list[dict[str, str]]:
    """The rows of an episodes.csv. With ``repair``, a partial last line (a run killed while
    writing) is cut off the file; without, it is ignored."""
    data = path.read_bytes()
    if not data:
        return []
    if not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        if repair:
            with open(path, "r+b") as f:
                f.truncate(cut)
        data = data[:cut]
    text = data.decode()
    lines = text.splitlines()
    if not lines:
        return []
    header = next(csv.reader([lines[0]]))
    if tuple(header) != COLUMNS:
        raise BenchmarkError(
            f"{path}: not a barn-eval episode file (columns {header[:4]}...); expected {', '.join(COLUMNS)}"
        )
    rows = []
    for n, fields in enumerate(csv.reader(lines[1:]), start=2):
        if len(fields) != len(COLUMNS):
            raise BenchmarkError(f"{path}:{n}: {len(fields)} cells where {len(COLUMNS)} were expected")
        rows.append(dict(zip(COLUMNS, fields)))
    return rows


def write_episode_file(path: Path, rows: Iterable[dict[str, str]]) -> None:
    """Rewrite the file sorted by episode identity, atomically."""
    rows = sorted(rows, key=lambda r: row_key(r).as_tuple())
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([r[c] for c in COLUMNS])
    atomic_write_text(path, buf.getvalue())


# ----------------------------------------------------------------------------
# Provenance
# ----------------------------------------------------------------------------
def git_commit(cwd: Path | None = None) -> str:
    root = cwd or Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        commit = out.stdout.strip() if out.returncode == 0 else "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10)
        if commit != "unknown" and dirty.returncode == 0 and dirty.stdout.strip():
            commit += "-dirty"
        return commit
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def package_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("barn-eval", "numpy", "python-fcl", "trimesh", "numba", "gymnasium", "torch", "matplotlib", "ray"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def planner_metadata(names: Sequence[str], cfg: BenchmarkConfig) -> dict[str, dict]:
    """Per planner: its class attributes, full resolved config, and whether it can be constructed
    (a planner that fails to import or load, e.g. missing weights, is recorded with the error: its
    episodes become error rows and the run goes on). Bad ``--set`` overrides raise ConfigError."""
    from barn_eval import registry
    from barn_eval.config import build

    meta = {}
    for name in names:
        try:
            cls = registry.get(name)
        except Exception as e:
            meta[name] = {"ok": False, "config": None, "error": _one_line(f"{type(e).__name__}: {e}")}
            continue
        config = build(cls.Config, cfg.overrides_for(name))
        entry = {
            "ok": True,
            "target": registry.entries()[name].target,
            "learned": bool(cls.learned),
            "uses_global_path": bool(cls.uses_global_path),
            "config": _jsonable(dataclasses.asdict(config)),
        }
        try:
            cls(config).close()
        except Exception as e:
            entry.update(ok=False, error=_one_line(f"{type(e).__name__}: {e}"))
        meta[name] = entry
    return meta


def _comparable(run_meta: dict, skip: Sequence[str] = ()) -> dict:
    """The parts of run.json that must match for a resume (planners in ``skip`` not compared)."""
    planners = {n: m for n, m in run_meta["planners"].items() if n not in skip}
    return {
        "config": run_meta["config"],
        "planner_configs": {n: m.get("config") for n, m in planners.items()},
        "planner_loaded": {n: bool(m.get("ok")) for n, m in planners.items()},
        "world_set_hash": run_meta["world_set"]["hash"],
        "metric_version": run_meta["metric_version"],
    }


def _differences(old, new, prefix="") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new)):
            out += _differences(old.get(k, "<absent>"), new.get(k, "<absent>"), f"{prefix}{k}.")
        return out
    if old != new:
        o, n = json.dumps(old), json.dumps(new)
        o = o if len(o) < 80 else o[:77] + "..."
        n = n if len(n) < 80 else n[:77] + "..."
        return [f"{prefix[:-1]}: {o} there, {n} now"]
    return []


# ----------------------------------------------------------------------------
# The work done in a worker (a process of the local pool, or a Ray task)
# ----------------------------------------------------------------------------
@dataclass
class _WorkerState:
    payload: dict
    worlds: dict = field(default_factory=dict)
    planners: dict = field(default_factory=dict)
    episode_fn: Callable | None = None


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
        st = _WorkerState(payload)
        _STATE.clear()
        _STATE[payload["id"]] = st
    return st


def _episode_options(payload: dict, record_trajectory: bool):
    from barn_eval.episode import EpisodeOptions
    from barn_eval.specs import lidar_preset

    c = payload["config"]
    return EpisodeOptions(
        lidar=lidar_preset(c["lidar"]),
        clock_start=P.ClockStart(c["clock_start"]),
        timeout_s=float(c["timeout_s"]),
        act_budget_s=float(c["act_budget_s"]),
        record_trajectory=record_trajectory,
    )


def run_one(payload: dict, key_tuple: tuple) -> tuple[tuple, dict[str, str], dict | None]:
    """Run one episode in this worker: (key, row, trace arrays or None). Never raises for a
    planner's fault: those become status ``error`` with the reason."""
    st = _worker_state(payload)
    key = EpisodeKey(*key_tuple)
    c = payload["config"]
    seed = episode_seed(c["seed"], key.world_set, key.world, key.run, key.speed)
    world = st.worlds.get(key.world)
    if world is None:
        shipped = payload.get("world_npz", {}).get(str(key.world))
        if shipped is not None:  # Ray: the worlds travel with the payload (other nodes lack worlds/)
            from barn_eval.world import World

            with np.load(io.BytesIO(shipped), allow_pickle=False) as z:
                world = World.from_arrays({k: z[k] for k in z.files}, source=f"world {key.world} (shipped)")
        else:
            world = WorldSet.open(payload["world_root"]).load(key.world)
        st.worlds[key.world] = world
    ref = float(world.path_length)

    def error_row(msg: str) -> dict[str, str]:
        nan = float("nan")
        return make_row(key, seed, ref, status="error", time_s=nan, distance_m=nan, min_clearance_m=nan,
                        mean_change_rate=nan, planner_ms_mean=nan, error=msg)

    planner = st.planners.get(key.planner)
    if planner is None:
        try:
            from barn_eval import registry

            planner = registry.make(key.planner, dict(c["planner_overrides"].get(key.planner, {})))
        except Exception as e:
            planner = f"planner {key.planner!r} failed to load: {type(e).__name__}: {e}"
        st.planners[key.planner] = planner
        if "torch" in sys.modules:  # one thread per worker: the workers are the parallelism
            sys.modules["torch"].set_num_threads(1)
    if isinstance(planner, str):
        return key_tuple, error_row(planner), None

    try:
        if st.episode_fn is None:
            st.episode_fn = _resolve(payload["episode_fn"])
        record = key.world in payload["trace_worlds"]
        options = _episode_options(payload, record)
        res = st.episode_fn(world, planner, max_speed=key.speed, seed=seed, options=options)
        status = P.Status(res.status).value
    except Exception as e:
        return key_tuple, error_row(f"episode failed: {type(e).__name__}: {e}"), None
    cr = np.asarray(res.change_rate, dtype=float)
    finite_cr = cr[np.isfinite(cr)]
    mean_cr = float(np.mean(finite_cr)) if len(finite_cr) else float("nan")
    try:
        row = make_row(key, seed, ref, status=status, time_s=res.time_s, distance_m=res.distance_m,
                       min_clearance_m=res.min_clearance_m, mean_change_rate=mean_cr,
                       planner_ms_mean=res.planner_ms_mean if payload.get("timing", True) else float("nan"),
                       error=res.error)
    except Exception as e:  # e.g. a "success" without a finite time: the record itself is broken
        return key_tuple, error_row(f"bad episode record: {type(e).__name__}: {e}"), None
    trace = None
    if key.world in payload["trace_worlds"] and res.trajectory is not None:
        tr = res.trajectory
        trace = {
            "t": np.asarray(tr.t, dtype=float), "pose": np.asarray(tr.pose, dtype=float),
            "cmd": np.asarray(tr.cmd, dtype=float), "vel": np.asarray(tr.vel, dtype=float),
            "change_rate": cr, "status": np.array(status),
        }
    return key_tuple, row, trace


def _worker_main(conn, payload: dict) -> None:
    """A local pool worker: receive episode keys, send back results, until None."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops us
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # before any planner imports torch
    _exit_with_parent()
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


def _exit_with_parent() -> None:
    """A worker whose runner was killed (kill -9) exits within a second instead of finishing its episode."""
    import threading

    parent = os.getppid()

    def watch():
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(0)

    threading.Thread(target=watch, name="barn-eval-parent-watch", daemon=True).start()


# ----------------------------------------------------------------------------
# Executors: both yield (key, row, trace) as episodes finish
# ----------------------------------------------------------------------------
def _died_row(payload: dict, key_tuple: tuple, why: str) -> dict[str, str]:
    key = EpisodeKey(*key_tuple)
    c = payload["config"]
    seed = episode_seed(c["seed"], key.world_set, key.world, key.run, key.speed)
    ref = float(payload["path_lengths"][str(key.world)])
    nan = float("nan")
    return make_row(key, seed, ref, status="error", time_s=nan, distance_m=nan, min_clearance_m=nan,
                    mean_change_rate=nan, planner_ms_mean=nan, error=why)


def run_local(payload: dict, tasks: list[tuple], workers: int, episode_wall_s: float):
    """A pool of ``workers`` spawned processes, one episode at a time each."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("spawn")
    pending = list(reversed(tasks))  # pop() from the end = in key order
    slots: list[dict] = []

    def start():
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_worker_main, args=(child, payload), daemon=True)
        proc.start()
        child.close()
        return {"proc": proc, "conn": parent, "task": None, "since": 0.0}

    def stop(slot, kill=False):
        try:
            if kill:
                slot["proc"].kill()
            else:
                slot["conn"].send(None)
        except (OSError, BrokenPipeError):
            pass
        slot["proc"].join(timeout=5)
        if slot["proc"].is_alive():
            slot["proc"].kill()
            slot["proc"].join(timeout=5)
        slot["conn"].close()

    def feed(slot):
        if pending and slot["task"] is None:
            slot["task"] = pending.pop()
            slot["since"] = time.monotonic()
            slot["conn"].send(slot["task"])

    try:
        slots = [start() for _ in range(max(1, min(workers, len(tasks))))]
        for s in slots:
            feed(s)
        while any(s["task"] is not None for s in slots):
            objs = [s["conn"] for s in slots if s["task"] is not None]
            objs += [s["proc"].sentinel for s in slots if s["task"] is not None]
            ready = set(wait(objs, timeout=1.0))
            now = time.monotonic()
            for i, s in enumerate(slots):
                if s["task"] is None:
                    continue
                result = None
                if s["conn"] in ready:
                    try:
                        result = s["conn"].recv()
                    except (EOFError, OSError):
                        result = None
                if result is not None:
                    s["task"] = None
                    yield result
                    feed(s)
                    continue
                dead = s["proc"].sentinel in ready or not s["proc"].is_alive()
                overdue = now - s["since"] > episode_wall_s
                if dead or overdue:
                    task = s["task"]
                    if dead:
                        s["proc"].join(timeout=5)
                        why = f"worker process died (exit code {s['proc'].exitcode}) while running this episode"
                    else:
                        why = f"episode exceeded the runner's wall-clock limit of {episode_wall_s:g} s; worker killed"
                    stop(s, kill=True)
                    slots[i] = start()
                    yield task, _died_row(payload, task, why), None
                    feed(slots[i])
    finally:
        for s in slots:
            stop(s, kill=s["task"] is not None)


def _ray_task(payload, key_tuple):
    return run_one(payload, key_tuple)


def run_ray(payload: dict, tasks: list[tuple], workers: int, episode_wall_s: float, address: str | None):
    """The same episodes as Ray tasks, on an existing cluster (address / RAY_ADDRESS) or a local one."""
    try:
        import ray
    except ImportError:
        raise BenchmarkError("--executor ray needs Ray: pip install 'barn-eval[ray]'") from None
    started_here = False
    if not ray.is_initialized():
        if address or os.environ.get("RAY_ADDRESS"):
            ray.init(address=address or os.environ["RAY_ADDRESS"], log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started_here = True
    try:
        cpus = int(ray.cluster_resources().get("CPU", workers))
        remote = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
        pref = ray.put(payload)
        pending = list(reversed(tasks))
        inflight: dict = {}  # ref -> (task, submitted)
        while pending or inflight:
            while pending and len(inflight) < max(1, cpus):
                t = pending.pop()
                inflight[remote.remote(pref, t)] = (t, time.monotonic())
            done, _ = ray.wait(list(inflight), num_returns=1, timeout=1.0)
            for ref in done:
                task, _since = inflight.pop(ref)
                try:
                    yield ray.get(ref)
                except Exception as e:  # a worker that crashed or was killed
                    yield task, _died_row(payload, task, f"ray task failed: {type(e).__name__}: {e}"), None
            now = time.monotonic()
            for ref, (task, since) in list(inflight.items()):
                if now - since > episode_wall_s:
                    ray.cancel(ref, force=True)
                    inflight.pop(ref)
                    why = f"episode exceeded the runner's wall-clock limit of {episode_wall_s:g} s; ray task cancelled"
                    yield task, _died_row(payload, task, why), None
    finally:
        if started_here:
            ray.shutdown()


# ----------------------------------------------------------------------------
# Progress
# ----------------------------------------------------------------------------
class Progress:
    """Episodes done, rate and time left: a bar on a terminal, plain lines in CI logs."""

    def __init__(self, total: int, already: int, stream=None, enabled: bool = True):
        self.total, self.done, self.new = total, already, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.monotonic()
        self.last = self.t0
        self.errors = 0
        self.every = max(1, (total - already) // 20)

    def _text(self) -> str:
        el = time.monotonic() - self.t0
        rate = self.new / el if el > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        eta = f"{int(left // 60)}m{int(left % 60):02d}s" if math.isfinite(left) else "?"
        err = f", {self.errors} errors" if self.errors else ""
        return f"{self.done}/{self.total} episodes, {rate:.2f}/s, {eta} left{err}"

    def update(self, status: str) -> None:
        self.done += 1
        self.new += 1
        self.errors += status == "error"
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            if now - self.last > 0.2 or self.done == self.total:
                frac = self.done / self.total if self.total else 1.0
                bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
                self.stream.write(f"\r[{bar}] {self._text()}   ")
                self.stream.flush()
                self.last = now
        elif self.new % self.every == 0 or self.done == self.total or now - self.last > 30:
            self.stream.write(f"benchmark: {self._text()}\n")
            self.stream.flush()
            self.last = now

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


# ----------------------------------------------------------------------------
# The benchmark
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class RunSummary:
    out: Path
    total: int  # episodes of the matrix
    ran: int  # episodes run now
    resumed_from: int  # episodes already in the file
    wall_s: float
    status_counts: dict


def trace_filename(key: EpisodeKey) -> str:
    return f"{key.planner}__{fmt_value(key.speed)}__{key.world_set}__{key.world:03d}__{key.run}.npz"


def trace_world_filename(world: int) -> str:
    return f"world_{world:03d}.npz"


def _flatten_metrics(m: dict, prefix: str = "") -> dict[str, float]:
    out = {}
    for k, v in sorted(m.items()):
        if isinstance(v, dict):
            out.update(_flatten_metrics(v, f"{prefix}{k}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{prefix}{k}"] = float(v)
    return out


def _write_worlds_csv(path: Path, ws: WorldSet, ids: Sequence[int]) -> dict[str, float]:
    rows, lengths = [], {}
    for wid in ids:
        w = ws.load(wid)
        if not (math.isfinite(w.path_length) and w.path_length > 0):
            raise BenchmarkError(
                f"world {wid} of set {ws.name!r} has no reference path (length {w.path_length!r}); "
                f"the score's OT needs one: regenerate or re-import the set"
            )
        lengths[str(wid)] = float(w.path_length)
        rows.append((wid, float(w.path_length), w.content_hash, _flatten_metrics(w.metrics)))
    names = sorted({k for r in rows for k in r[3]})
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(["world_set", "world", "ref_path_m", "content_hash", *names])
    for wid, pl, h, m in rows:
        wr.writerow([ws.name, wid, fmt_value(pl), h, *[fmt_value(m.get(n, float("nan"))) for n in names]])
    atomic_write_text(path, buf.getvalue())
    return lengths


def resolve_config(cfg: BenchmarkConfig) -> tuple[BenchmarkConfig, WorldSet]:
    """Fill the protocol's worlds and trace worlds; check ids against the set."""
    ws = resolve_world_set(cfg.world_set)
    if not cfg.worlds:
        cfg = dataclasses.replace(cfg, worlds=protocol_defaults(cfg.protocol, ws.ids)[0])
    if not cfg.runs:
        cfg = dataclasses.replace(cfg, runs=P.CHALLENGE_RUNS if cfg.protocol == "challenge" else 1)
    unknown = sorted(set(cfg.worlds) - set(ws.ids))
    if unknown:
        raise BenchmarkError(
            f"world ids {unknown[:10]} are not in set {ws.name!r} (ids {min(ws.ids)}..{max(ws.ids)})"
        )
    if not cfg.trace_worlds:
        tw = TRACE_WORLD_DEFAULT if TRACE_WORLD_DEFAULT in cfg.worlds else min(cfg.worlds)
        cfg = dataclasses.replace(cfg, trace_worlds=(tw,))
    return cfg, ws


def run_benchmark(cfg: BenchmarkConfig, out: str | os.PathLike, *, resume: bool = False, workers: int | None = None,
                  executor: str = "local", ray_address: str | None = None, episode_wall_s: float = 900.0,
                  episode_fn: str = DEFAULT_EPISODE_FN, progress: bool = True, stream=None,
                  retry_errors: bool = False, timing: bool = True) -> RunSummary:
    """Run (or continue) the benchmark ``cfg`` into folder ``out``.

    With ``resume``, only episodes missing from ``out/episodes.csv`` run; with ``retry_errors`` as
    well, episodes that ended in status ``error`` are run again (e.g. after a planner's weights
    were trained).

    ``planner_ms_mean`` is the one measured (wall-clock) column: it varies with the machine's load.
    With ``timing=False`` it is written as nan, and then two runs are byte-identical in every column
    (with timing on, every other column is)."""
    from barn_eval import registry
    from barn_eval.specs import lidar_preset

    t0 = time.monotonic()
    out = Path(out)
    lidar_preset(cfg.lidar)  # an unknown preset: KeyError naming the valid ones
    cfg, ws = resolve_config(cfg)
    for name in cfg.planners:
        if name not in registry.names():
            raise registry._unknown(name)
    workers = int(workers or os.cpu_count() or 1)
    if workers < 1:
        raise BenchmarkError(f"--workers must be >= 1, got {workers}")
    if executor not in ("local", "ray"):
        raise BenchmarkError(f"unknown executor {executor!r}; valid: local, ray")

    meta = {
        "config": cfg.to_dict(),
        "planners": planner_metadata(cfg.planners, cfg),
        "world_set": {"name": ws.name, "root": str(ws.root), "hash": ws.set_hash, "n_worlds": len(ws)},
        "metric_version": P.METRIC_VERSION,
        "score": {"default": "paper (OT = path / the run's maximal speed)",
                  "challenge": f"OT = path / {P.CHALLENGE_OPTIMAL_SPEED} m/s",
                  "clip": [P.SCORE_CLIP_LOW, P.SCORE_CLIP_HIGH]},
        "git_commit": git_commit(),
        "packages": package_versions(),
        "episode_fn": episode_fn,
    }
    ep_path, run_path = out / EPISODES_NAME, out / RUN_JSON_NAME
    existing: list[dict[str, str]] = []
    history: list[dict] = []
    if ep_path.exists() or run_path.exists():
        n_old = len(read_episode_file(ep_path)) if ep_path.exists() else 0
        if not resume:
            raise BenchmarkError(
                f"{out} already holds a benchmark ({n_old} episodes); pass --resume to continue it "
                f"or choose another --out"
            )
        if not run_path.exists():
            raise BenchmarkError(f"{out}: {EPISODES_NAME} without {RUN_JSON_NAME}; cannot check its configuration")
        old = json.loads(run_path.read_text())
        changed = [n for n in meta["planners"]
                   if bool(old["planners"].get(n, {}).get("ok")) != bool(meta["planners"][n].get("ok"))]
        diff = _differences(_comparable(old, changed if retry_errors else ()),
                            _comparable(meta, changed if retry_errors else ()))
        if diff:
            hint = (" (a planner that failed to load there loads now: pass --retry-errors to re-run its "
                    "error episodes)" if any(d.startswith("planner_loaded.") for d in diff) else "")
            raise BenchmarkError(
                f"{out} holds a benchmark of another configuration ({'; '.join(diff)}){hint}; "
                f"use another --out, or the same options to resume it"
            )
        history = old.get("history", [])
        if old.get("git_commit") != meta["git_commit"] and progress:
            print(f"barn-eval benchmark: warning: {out} was started at commit {old.get('git_commit')}, this is "
                  f"{meta['git_commit']}; the episodes already there are kept (start a fresh --out if planner "
                  f"code changed)", file=stream or sys.stderr)
        existing = read_episode_file(ep_path, repair=True) if ep_path.exists() else []
        if retry_errors:
            kept = [r for r in existing if r["status"] != "error"]
            if len(kept) != len(existing):
                write_episode_file(ep_path, kept)  # atomic: a kill now loses nothing but the errors
            existing = kept
    out.mkdir(parents=True, exist_ok=True)

    keys = episode_keys(cfg, ws.name)
    key_set = set(keys)
    done: set[EpisodeKey] = set()
    for r in existing:
        k = row_key(r)
        if k not in key_set:
            raise BenchmarkError(f"{ep_path}: episode {k.as_tuple()} is not in this configuration's matrix")
        if k in done:
            raise BenchmarkError(f"{ep_path}: episode {k.as_tuple()} appears twice; the file was edited by hand")
        done.add(k)
    todo = [k for k in keys if k not in done]

    path_lengths = _write_worlds_csv(out / WORLDS_NAME, ws, cfg.worlds)
    (out / TRACES_DIR).mkdir(exist_ok=True)
    for tw in cfg.trace_worlds:  # the traced worlds themselves, so plots never depend on worlds/ staying put
        ws.load(tw).save(out / TRACES_DIR / trace_world_filename(tw))
    history.append({"started_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"), "workers": workers,
                    "timing": bool(timing),
                    "executor": executor, "resumed_from": len(existing), "to_run": len(todo),
                    "git_commit": meta["git_commit"], "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])})
    meta["history"] = history
    atomic_write_text(run_path, json.dumps(meta, indent=1, sort_keys=True) + "\n")

    payload = {
        "id": hashlib.sha256(json.dumps(meta["config"], sort_keys=True).encode()).hexdigest()[:16]
        + f"-{os.getpid()}-{time.time_ns()}",
        "config": meta["config"],
        "world_root": str(ws.root),
        "episode_fn": episode_fn,
        "timing": bool(timing),
        "trace_worlds": list(cfg.trace_worlds),
        "path_lengths": path_lengths,
        "sys_path": [p for p in sys.path if p],
        "runtime_planners": {n: e.target for n, e in registry.entries().items()
                             if e.source == "runtime" and n in cfg.planners},
    }
    counts: dict[str, int] = {}
    for r in existing:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    bar = Progress(len(keys), len(existing), stream=stream, enabled=progress)
    if todo:
        new_file = not ep_path.exists() or ep_path.stat().st_size == 0
        if new_file:
            write_episode_file(ep_path, [])
        # world-major order: every planner progresses together (a fair ETA); the file is sorted at the end
        tasks = [k.as_tuple() for k in sorted(todo, key=lambda k: (k.world, k.run, k.speed, k.planner))]
        if executor == "ray":
            payload["world_npz"] = {str(w): npz_bytes(ws.load(w).to_arrays()) for w in cfg.worlds}
            results = run_ray(payload, tasks, workers, episode_wall_s, ray_address)
        else:
            results = run_local(payload, tasks, workers, episode_wall_s)
        with open(ep_path, "a", newline="") as f:
            for key_tuple, row, trace in results:
                key = EpisodeKey(*key_tuple)
                if trace is not None:
                    p = out / TRACES_DIR / trace_filename(key)
                    tmp = p.with_suffix(".tmp")
                    tmp.write_bytes(npz_bytes(trace))
                    os.replace(tmp, p)
                f.write(_csv_line(row))
                f.flush()
                counts[row["status"]] = counts.get(row["status"], 0) + 1
                bar.update(row["status"])
    bar.close()
    # complete: rewrite sorted, so the file does not depend on completion order
    rows = read_episode_file(ep_path)
    if len(rows) != len(keys) or {row_key(r) for r in rows} != key_set:
        raise BenchmarkError(f"{ep_path}: {len(rows)} episodes after the run, expected {len(keys)}")
    write_episode_file(ep_path, rows)
    wall = time.monotonic() - t0
    meta["history"][-1].update({"finished_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
                                "wall_s": round(wall, 3), "ran": len(todo)})
    atomic_write_text(run_path, json.dumps(meta, indent=1, sort_keys=True) + "\n")
    return RunSummary(out, len(keys), len(todo), len(existing), wall, dict(sorted(counts.items())))
