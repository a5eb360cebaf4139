"""The benchmark run: the episode matrix of a configuration, run (or continued) into one folder.

``run_benchmark`` checks everything it can before writing (config, worlds, planners, trace worlds),
then holds the folder's lock (:class:`barn_eval.bench.files.FolderLock`) for the whole run: a second
run on the same folder stops at once. On ``--resume`` it refuses another configuration, and weights
or config files whose content changed (unless ``allow_changed_weights``). Finished episodes are
appended one by one to ``DIR/episodes.csv``; when the matrix is complete the file is rewritten
sorted, byte for byte the same whatever the workers or the executor, apart from
``planner_ms_mean`` (measured wall time; ``timing=False`` writes it as nan).

A run that ends before its first episode is saved (say, the Ray cluster did not start) takes back
the files it wrote, and the folder if it made it; a folder left holding a benchmark of no episodes
(a run killed in its start-up) is started afresh by a plain rerun.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from barn_eval import protocol as P
from barn_eval.bench.config import (
    DEFAULT_EPISODE_FN,
    BenchmarkConfig,
    BenchmarkError,
    EpisodeKey,
    episode_keys,
    jsonable,
    resolve_config,
    rules_of,
)
from barn_eval.bench.files import (
    EPISODES_NAME,
    RUN_JSON_NAME,
    SESSIONS_NAME,
    TRACES_DIR,
    WORLDS_NAME,
    FolderLock,
    csv_line,
    episode_file_is_legacy,
    fmt_value,
    read_episode_file,
    row_key,
    trace_filename,
    trace_world_filename,
    write_episode_file,
)
from barn_eval.bench.progress import Progress
from barn_eval.bench.protocols import instances_for, protocol, runtime_registrations
from barn_eval.bench.provenance import (
    check_files,
    comparable,
    differences,
    planner_metadata,
)
from barn_eval.versions import git_commit, package_versions
from barn_eval.worlds.world import WorldSet, atomic_write_text, npz_bytes


@dataclass(frozen=True)
class RunSummary:
    out: Path
    total: int  # episodes of the matrix
    ran: int  # episodes run now
    resumed_from: int  # episodes already in the file
    wall_s: float
    status_counts: dict


def _flatten_metrics(m: dict, prefix: str = "") -> dict[str, float]:
    out = {}
    for k, v in sorted(m.items()):
        if isinstance(v, dict):
            out.update(_flatten_metrics(v, f"{prefix}{k}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{prefix}{k}"] = float(v)
    return out


def _worlds_table(ws: WorldSet, ids: Sequence[int]) -> tuple[dict[str, float], str]:
    """({world id: reference path length}, the text of DIR/worlds.csv); a world without a path is refused."""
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
    return lengths, buf.getvalue()


def _check_scenarios(cfg: BenchmarkConfig, ws) -> None:
    from barn_eval.bench.config import episode_seed
    from barn_eval.scenarios import ScenarioError

    if not protocol(cfg.protocol).moving:
        return
    try:
        instances_for(cfg.protocol, ws, cfg.worlds, cfg.speeds,
                      lambda w, s: episode_seed(cfg.seed, ws.name, w, 0, s), cfg.phase_s)
    except ScenarioError as e:
        raise BenchmarkError(str(e)) from None


def run_benchmark(cfg: BenchmarkConfig, out: str | os.PathLike, *, resume: bool = False, workers: int | None = None,
                  executor: str = "local", ray_address: str | None = None, episode_wall_s: float = 900.0,
                  episode_fn: str = DEFAULT_EPISODE_FN, progress: bool = True, stream=None,
                  retry_errors: bool = False, timing: bool = True,
                  allow_changed_weights: bool = False, rerun: tuple[str, ...] = ()) -> RunSummary:
    """Run (or continue) the benchmark ``cfg`` into folder ``out``.

    With ``resume``, only episodes missing from ``out/episodes.csv`` run; with ``retry_errors`` as
    well, episodes that ended in status ``error`` are run again (e.g. after a planner's weights
    were trained). A resume whose planners loaded files of another content than the run being
    continued is refused, unless ``allow_changed_weights`` (run.json then records both). ``rerun``
    (with ``resume``): the episodes of these planners run again and their configs and files may have
    changed (one planner's change, every other row kept).

    ``planner_ms_mean`` is the one measured (wall-clock) column: it varies with the machine's load.
    With ``timing=False`` it is written as nan, and then two runs are byte-identical in every column
    (with timing on, every other column is)."""
    from barn_eval import registry
    from barn_eval.bench.config import episode_options

    t0 = time.monotonic()
    out = Path(out)
    if isinstance(workers, bool) or not (workers is None or (isinstance(workers, int) and workers >= 1)):
        raise BenchmarkError(f"--workers must be an integer >= 1, got {workers!r}")
    if not (isinstance(episode_wall_s, (int, float)) and math.isfinite(episode_wall_s) and episode_wall_s > 0):
        raise BenchmarkError(f"--episode-wall-limit must be a finite positive number of seconds, got {episode_wall_s!r}")
    if executor not in ("local", "ray"):
        raise BenchmarkError(f"unknown executor {executor!r}; valid: local, ray")
    cfg, ws = resolve_config(cfg)
    for name in cfg.planners:
        if name not in registry.names():
            raise registry._unknown(name)
    rerun = tuple(rerun)
    bad = [n for n in rerun if n not in cfg.planners]
    if bad:
        raise BenchmarkError(f"--rerun {','.join(bad)}: not a planner of this run (its planners: "
                             f"{','.join(cfg.planners)})")
    if rerun and not resume:
        raise BenchmarkError("--rerun re-runs planners of an existing benchmark: pass --resume as well")
    workers = int(workers or os.cpu_count() or 1)
    path_lengths, worlds_csv = _worlds_table(ws, cfg.worlds)  # every world has a reference path
    _check_scenarios(cfg, ws)  # every instance of a scenario protocol is valid, before anything is written
    options = episode_options(cfg.to_dict(), record_trajectory=False)
    with FolderLock(out):  # one run per folder, from here to the end
        if not resume and ((out / EPISODES_NAME).exists() or (out / RUN_JSON_NAME).exists()):
            n_old = len(read_episode_file(out / EPISODES_NAME)) if (out / EPISODES_NAME).exists() else 0
            if n_old:
                raise BenchmarkError(f"{out} already holds a benchmark ({n_old} episodes); pass --resume to "
                                     f"continue it or choose another --out")
            _discard_files(out, (EPISODES_NAME, RUN_JSON_NAME, SESSIONS_NAME))  # a run killed before its first episode
        meta = {
            "config": cfg.to_dict(),
            "planners": planner_metadata(cfg.planners, cfg, world=ws.load(cfg.worlds[0]), options=options),
            "world_set": {"name": ws.name, "hash": ws.set_hash, "n_worlds": len(ws)},
            "profile": dataclasses.asdict(cfg.sim_profile()),  # the simulator profile, every field
            "rules": jsonable(dataclasses.asdict(rules_of(cfg.to_dict()))),  # the rule set, every field
            "metric_version": P.METRIC_VERSION,
            "score": {"default": "paper (OT = path / the run's maximal speed)",
                      "challenge": protocol(cfg.protocol).score_text,
                      "clip": [P.SCORE_CLIP_LOW, P.SCORE_CLIP_HIGH]},
            "episode_fn": episode_fn,
        }
        # what changes from machine to machine and run to run lives in sessions.json, not in run.json
        session = {"git_commit": git_commit(), "packages": package_versions(),
                   "world_root": str(ws.root) if ws.root is not None else getattr(ws, "ref", ws.name)}
        return _run_locked(cfg, ws, out, meta, session, t0=t0, resume=resume, workers=workers, executor=executor,
                           ray_address=ray_address, episode_wall_s=episode_wall_s, episode_fn=episode_fn,
                           progress=progress, stream=stream, retry_errors=retry_errors, timing=timing,
                           allow_changed_weights=allow_changed_weights, path_lengths=path_lengths,
                           worlds_csv=worlds_csv, rerun=rerun)


def _old_sessions(out: Path, old_meta: dict) -> dict:
    """The sessions of the benchmark in ``out`` (sessions.json; a folder from before it kept them in run.json)."""
    path = out / SESSIONS_NAME
    if path.is_file():
        try:
            return json.loads(path.read_text())
        except ValueError:
            return {"history": []}  # lost provenance, not lost episodes: the run goes on
    return {"git_commit": old_meta.get("git_commit"), "history": old_meta.get("history", [])}


def _resume_rows(out: Path, meta: dict, session: dict, *, resume: bool, retry_errors: bool,
                 allow_changed_weights: bool, progress: bool, stream,
                 rerun: tuple[str, ...] = ()) -> tuple[list[dict[str, str]], list[dict], dict]:
    """(rows already there, run history, changed files) of the benchmark in ``out``, checked against ``meta``."""
    from barn_eval.config import ConfigError

    ep_path, run_path = out / EPISODES_NAME, out / RUN_JSON_NAME
    if not (ep_path.exists() or run_path.exists()):
        return [], [], {}
    n_old = len(read_episode_file(ep_path)) if ep_path.exists() else 0
    if not resume:
        raise BenchmarkError(
            f"{out} already holds a benchmark ({n_old} episodes); pass --resume to continue it "
            f"or choose another --out"
        )
    if not run_path.exists():
        raise BenchmarkError(f"{out}: {EPISODES_NAME} without {RUN_JSON_NAME}; cannot check its configuration")
    try:
        old = json.loads(run_path.read_text())
        old["planners"], old["config"], old["world_set"]["hash"], old["metric_version"]  # noqa: B018
    except (ValueError, KeyError, TypeError) as e:
        raise ConfigError(f"{run_path}: not a readable barn-eval run.json ({type(e).__name__}: {e}); "
                          f"use another --out") from None
    changed = [n for n in meta["planners"]
               if bool(old["planners"].get(n, {}).get("ok")) != bool(meta["planners"][n].get("ok"))]
    skip = (*(changed if retry_errors else ()), *rerun)
    diff = differences(comparable(old, skip), comparable(meta, skip))
    if diff:
        hint = (" (a planner that failed to load there loads now: pass --retry-errors to re-run its "
                "error episodes)" if any(d.startswith("planner_loaded.") for d in diff) else "")
        raise BenchmarkError(
            f"{out} holds a benchmark of another configuration ({'; '.join(diff)}){hint}; "
            f"use another --out, or the same options to resume it"
        )
    checked = {k: v for k, v in meta["planners"].items() if k not in rerun}
    changed_files = check_files(out, {**old, "planners": {k: v for k, v in old["planners"].items()
                                                         if k not in rerun}},
                                {**meta, "planners": checked}, allow_changed=allow_changed_weights)
    sessions = _old_sessions(out, old)
    history = sessions.get("history", [])
    started = history[0].get("git_commit") if history else sessions.get("git_commit")
    if started != session["git_commit"] and progress:
        print(f"barn-eval benchmark: warning: {out} was started at commit {started}, this is "
              f"{session['git_commit']}; the episodes already there are kept (start a fresh --out if planner "
              f"code changed)", file=stream or sys.stderr)
    existing = read_episode_file(ep_path, repair=True) if ep_path.exists() else []
    if ep_path.exists() and episode_file_is_legacy(ep_path):
        write_episode_file(ep_path, existing)  # to today's columns before any row is appended
    if retry_errors or rerun:
        kept = [r for r in existing if not ((retry_errors and r["status"] == "error") or r["planner"] in rerun)]
        if len(kept) != len(existing):
            write_episode_file(ep_path, kept)  # atomic: a kill now loses nothing but the errors
        existing = kept
    return existing, history, changed_files


def _run_locked(cfg: BenchmarkConfig, ws: WorldSet, out: Path, meta: dict, session: dict, *, t0: float, resume: bool,
                workers: int, executor: str, ray_address, episode_wall_s: float, episode_fn: str, progress: bool,
                stream, retry_errors: bool, timing: bool, allow_changed_weights: bool, path_lengths: dict,
                worlds_csv: str, rerun: tuple[str, ...] = ()) -> RunSummary:
    ep_path = out / EPISODES_NAME
    existing, history, changed_files = _resume_rows(out, meta, session, resume=resume, retry_errors=retry_errors,
                                                    allow_changed_weights=allow_changed_weights,
                                                    progress=progress, stream=stream, rerun=rerun)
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
    # what this session writes into a folder without a benchmark goes again if no episode is saved
    written = [] if existing or history else [n for n in (EPISODES_NAME, RUN_JSON_NAME, SESSIONS_NAME, WORLDS_NAME,
                                                           TRACES_DIR) if not (out / n).exists()]
    try:
        return _run_episodes(cfg, ws, out, meta, session, existing, history, changed_files, keys, todo, t0=t0,
                             workers=workers, executor=executor, ray_address=ray_address,
                             episode_wall_s=episode_wall_s, episode_fn=episode_fn, progress=progress, stream=stream,
                             timing=timing, path_lengths=path_lengths, worlds_csv=worlds_csv)
    except BaseException:
        if written and not (ep_path.exists() and read_episode_file(ep_path)):
            _discard_files(out, written)
        raise


def _discard_files(out: Path, names) -> None:
    import shutil

    for n in names:
        p = out / n
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)


def _run_episodes(cfg: BenchmarkConfig, ws: WorldSet, out: Path, meta: dict, session: dict, existing: list,
                  history: list, changed_files: dict, keys: list, todo: list, *, t0: float, workers: int,
                  executor: str, ray_address, episode_wall_s: float, episode_fn: str, progress: bool, stream,
                  timing: bool, path_lengths: dict, worlds_csv: str) -> RunSummary:
    from barn_eval import registry

    ep_path, run_path = out / EPISODES_NAME, out / RUN_JSON_NAME
    key_set = set(keys)
    atomic_write_text(out / WORLDS_NAME, worlds_csv)
    (out / TRACES_DIR).mkdir(exist_ok=True)
    for tw in cfg.trace_worlds:  # the traced worlds themselves, so plots never depend on worlds/ staying put
        ws.load(tw).save(out / TRACES_DIR / trace_world_filename(tw))
    entry = {"started_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"), "workers": workers,
             "timing": bool(timing),
             "executor": executor, "resumed_from": len(existing), "to_run": len(todo),
             "git_commit": session["git_commit"], "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])}
    if changed_files:
        entry["changed_files"] = changed_files
    history.append(entry)
    session["history"] = history
    sessions_path = out / SESSIONS_NAME
    atomic_write_text(run_path, json.dumps(meta, indent=1, sort_keys=True) + "\n")
    atomic_write_text(sessions_path, json.dumps(session, indent=1, sort_keys=True) + "\n")

    payload = {
        "id": hashlib.sha256(json.dumps(meta["config"], sort_keys=True).encode()).hexdigest()[:16]
        + f"-{os.getpid()}-{time.time_ns()}",
        "config": meta["config"],
        "world_root": str(ws.root) if ws.root is not None else None,
        "scenario_set": getattr(ws, "ref", None),  # a scenario set (made in code or from a file): opened by ref
        "episode_fn": episode_fn,
        "timing": bool(timing),
        "trace_worlds": list(cfg.trace_worlds),
        "path_lengths": path_lengths,
        "planner_files": {n: m["files"] for n, m in meta["planners"].items() if "files" in m},
        "sys_path": [p for p in sys.path if p],
        "runtime_planners": {n: e.target for n, e in registry.entries().items()
                             if e.source == "runtime" and n in cfg.planners},
        "registered": runtime_registrations(meta["config"]),  # a plugin's protocol, profile, rule set
    }
    counts: dict[str, int] = {}
    for r in existing:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    remaining: dict[str, int] = {}
    for k in todo:
        remaining[k.planner] = remaining.get(k.planner, 0) + 1
    bar = Progress(len(keys), len(existing), stream=stream, enabled=progress, remaining=remaining)
    if todo:
        new_file = not ep_path.exists() or ep_path.stat().st_size == 0
        if new_file:
            write_episode_file(ep_path, [])
        # world-major order: every planner progresses together (a fair ETA); the file is sorted at the end
        tasks = [k.as_tuple() for k in sorted(todo, key=lambda k: (k.world, k.run, k.speed, k.planner))]
        if executor == "ray":
            from barn_eval.bench.ray_tasks import run_ray

            payload["world_npz"] = {str(w): npz_bytes(ws.load(w).to_arrays()) for w in cfg.worlds}
            results = run_ray(payload, tasks, workers, episode_wall_s, ray_address)
        else:
            from barn_eval.bench.local_pool import run_local

            results = run_local(payload, tasks, workers, episode_wall_s)
        saved = len(existing)
        try:
            with open(ep_path, "a", newline="") as f:
                for key_tuple, row, trace, cost_s in results:
                    key = EpisodeKey(*key_tuple)
                    if trace is not None:
                        p = out / TRACES_DIR / trace_filename(key)
                        tmp = p.with_suffix(".tmp")
                        tmp.write_bytes(npz_bytes(trace))
                        os.replace(tmp, p)
                    f.write(csv_line(row))
                    f.flush()
                    saved += 1
                    counts[row["status"]] = counts.get(row["status"], 0) + 1
                    bar.update(row["status"], planner=key.planner, cost_s=cost_s)
        except KeyboardInterrupt:
            bar.close()
            raise KeyboardInterrupt(f"{saved} of {len(keys)} episodes are saved in {out}; the same command "
                                    f"with --resume continues from there") from None
    bar.close()
    # complete: rewrite sorted, so the file does not depend on completion order
    rows = read_episode_file(ep_path)
    if len(rows) != len(keys) or {row_key(r) for r in rows} != key_set:
        raise BenchmarkError(f"{ep_path}: {len(rows)} episodes after the run, expected {len(keys)}")
    write_episode_file(ep_path, rows)
    wall = time.monotonic() - t0
    session["history"][-1].update({"finished_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
                                   "wall_s": round(wall, 3), "ran": len(todo)})
    atomic_write_text(sessions_path, json.dumps(session, indent=1, sort_keys=True) + "\n")
    return RunSummary(out, len(keys), len(todo), len(existing), wall, dict(sorted(counts.items())))
