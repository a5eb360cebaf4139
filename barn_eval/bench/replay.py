"""Replay episodes of a finished benchmark folder and tell how its collisions began.

An episode is a pure function of its identity and the run's config (run.json), so the worker that ran
it (:func:`barn_eval.bench.worker._episode`, the same construction) runs it again here. Each replay is
checked against its row (status and time to the row's precision): a replay that differs means the
code or the planners' files changed since the run, and is refused rather than explained.

What a replay adds to the row is the body's true velocity at contact (``contact_velocity`` of the
episode record): a collision while reversing (v < 0, e.g. base_local_planner's blind escape rollout),
while turning in place (v = 0) or while driving forward.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path

from barn_eval.bench.config import EpisodeKey
from barn_eval.bench.errors import BenchmarkError
from barn_eval.bench.files import EPISODES_NAME, RUN_JSON_NAME, fmt_value, read_episode_file

MOTIONS = ("reversing", "turning in place", "driving forward")


def motion_of(contact_velocity) -> str:
    """How a collision began from the body's (v, w) at contact."""
    v = float(contact_velocity[0])
    return MOTIONS[0] if v < 0 else MOTIONS[1] if v == 0 else MOTIONS[2]


def _payload(folder: Path, meta: dict) -> dict:
    from barn_eval.bench.protocols import runtime_registrations
    from barn_eval.scenarios import ScenarioError, open_set

    config = meta["config"]
    try:
        ws = open_set(config["world_set"])
    except ScenarioError as e:
        raise BenchmarkError(f"{folder}: its world set cannot be opened: {e}") from None
    return {"id": f"replay-{os.getpid()}-{folder.resolve()}", "config": config,
            "world_root": str(ws.root) if ws.root is not None else None,
            "scenario_set": getattr(ws, "ref", None), "episode_fn": meta["episode_fn"], "timing": False,
            "trace_worlds": [], "path_lengths": {}, "planner_files": {}, "sys_path": [],
            "runtime_planners": {}, "registered": runtime_registrations(config)}


def replayed(folder: str | os.PathLike, select, planners: tuple[str, ...] = ()):
    """(row, episode) for the rows of ``folder`` that ``select(row)`` keeps (of ``planners``, default all),
    in file order, each replayed as its worker ran it and checked against its row. BenchmarkError when the
    folder is not a finished run or a replay does not reproduce its row."""
    from barn_eval.bench.worker import _episode

    folder = Path(folder)
    try:
        meta = json.loads((folder / RUN_JSON_NAME).read_text())
        rows = read_episode_file(folder / EPISODES_NAME)
    except FileNotFoundError as e:
        raise BenchmarkError(f"{folder}: not a benchmark folder ({Path(e.filename).name} is missing); "
                             f"give a folder written by 'barn-eval benchmark --out'") from None
    unknown = sorted(set(planners) - {r["planner"] for r in rows})
    if unknown:
        raise BenchmarkError(f"--planners {','.join(unknown)}: no episode of theirs in {folder} "
                             f"(its planners: {','.join(sorted({r['planner'] for r in rows}))})")
    chosen = [r for r in rows if select(r) and (not planners or r["planner"] in planners)]
    payload = _payload(folder, meta) if chosen else None
    for r in chosen:
        key = EpisodeKey(r["planner"], float(r["speed"]), r["world_set"], int(r["world"]), int(r["run"]))
        ep = _episode(payload, key.as_tuple(), record=False)
        where = f"{folder}/{EPISODES_NAME}: {key.planner} at {r['speed']} m/s, world {key.world}, run {key.run}"
        if ep.result is None:
            raise BenchmarkError(f"{where}: the replay failed ({ep.error})")
        got = (ep.result.status.value, fmt_value(float(ep.result.time_s)))
        if got != (r["status"], r["time_s"]) or str(ep.seed) != r["seed"]:
            raise BenchmarkError(f"{where}: the replay gives {got[0]} at {got[1]} s, the row {r['status']} at "
                                 f"{r['time_s']} s: the code or the planner's files changed since the run "
                                 f"(run it again, or replay at the commit in sessions.json)")
        yield r, ep


def replay(folder: str | os.PathLike, *, status: str = "collision", planners: tuple[str, ...] = ()) -> list[dict]:
    """Replay the rows of ``folder`` with ``status`` (of ``planners``, default all), in file order: one dict
    per episode with its identity, status, time and (a collision) contact velocity and motion.
    BenchmarkError when the folder is not a finished run or a replay does not reproduce its row."""
    out = []
    for r, ep in replayed(folder, lambda row: row["status"] == status, planners):
        res = ep.result
        rec = {"planner": r["planner"], "speed": float(r["speed"]), "world": int(r["world"]), "run": int(r["run"]),
               "seed": ep.seed, "status": res.status.value, "time_s": float(res.time_s)}
        cv = (res.info or {}).get("contact_velocity")
        if cv is not None:
            rec["contact_velocity"] = [float(cv[0]), float(cv[1])]
            rec["motion"] = motion_of(cv)
        out.append(rec)
    return out


def motion_counts(records: list[dict]) -> dict[tuple[str, float], Counter]:
    """(planner, speed) -> how many of its replayed collisions began in each motion."""
    counts: dict[tuple[str, float], Counter] = {}
    for rec in records:
        if "motion" in rec:
            counts.setdefault((rec["planner"], rec["speed"]), Counter())[rec["motion"]] += 1
    return counts
