"""A benchmark folder: its layout, the episode file format, and the lock that gives it one writer.

``DIR/episodes.csv`` has one row per finished episode, appended and flushed one by one; a run killed
at any moment (even ``kill -9``) leaves at worst a partial last line, which a resume cuts off. When
the matrix is complete the file is rewritten sorted by identity, so two runs of one configuration
give identical files whatever the number of workers or the executor. Cells have a fixed text form
(:func:`fmt_value`), so reruns are byte-identical.

``DIR/.lock`` is held (``flock``) by the one run writing into ``DIR``; a second run on the same
folder stops at once, naming the holder's pid. The lock dies with its process, even on ``kill -9``.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from barn_eval.bench.config import BenchmarkError, EpisodeKey
from barn_eval.worlds.world import atomic_write_text

EPISODES_NAME = "episodes.csv"
RUN_JSON_NAME = "run.json"  # what decides the numbers: the same bytes on every rerun of a configuration
SESSIONS_NAME = "sessions.json"  # how and when it ran: git commit, packages, paths, one entry per session
WORLDS_NAME = "worlds.csv"
TRACES_DIR = "traces"
LOCK_NAME = ".lock"

COLUMNS = (
    "planner", "speed", "world_set", "world", "run", "seed", "status", "time_s", "ref_path_m",
    "ot_s", "score", "score_challenge", "distance_m", "min_clearance_m", "mean_change_rate",
    "scenario", "contact", "min_moving_dist_m", "speed_at_nearest_mps", "region_change_rate",
    "recoveries", "reversal_m", "wiped_cells", "aborted",
    "planner_ms_mean", "error",
)
# The move_base columns (empty for planners that are not move_base planners), from the planner's
# episode_info(): recovery behaviours run, distance driven backwards (m, odom), obstacle cells the
# footprint clearing wiped from the local costmap, and 1 when move_base aborted the goal.
NAV_COLUMNS = ("recoveries", "reversal_m", "wiped_cells", "aborted")
# The columns of an episode file from before the move_base columns: still read (those cells empty)
SCENARIO_ERA_COLUMNS = tuple(c for c in COLUMNS if c not in NAV_COLUMNS)
# The scenario columns (empty in rows of the static protocols):
#   scenario              the instance's name, e.g. corner/env2/lane7.0/f+0.15
#   contact               what a collision touched: moving | static; none when it did not collide
#   min_moving_dist_m     smallest distance from the robot's body to any moving obstacle (m)
#   speed_at_nearest_mps  the robot's true speed |v| at that moment (m/s)
#   region_change_rate    mean environment change rate v_c over the scenario's marked region (nan: never in it)
SCENARIO_COLUMNS = ("scenario", "contact", "min_moving_dist_m", "speed_at_nearest_mps", "region_change_rate")
# The columns of an episode file from before the scenario protocols: still read (the scenario cells empty)
LEGACY_COLUMNS = tuple(c for c in SCENARIO_ERA_COLUMNS if c not in SCENARIO_COLUMNS)
MAX_ERROR_CHARS = 400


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


def one_line(msg: str) -> str:
    msg = " | ".join(part.strip() for part in str(msg).splitlines() if part.strip())
    return msg if len(msg) <= MAX_ERROR_CHARS else msg[: MAX_ERROR_CHARS - 3] + "..."


def row_key(row: dict[str, str]) -> EpisodeKey:
    return EpisodeKey(row["planner"], float(row["speed"]), row["world_set"], int(row["world"]), int(row["run"]))


def csv_line(row: dict[str, str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row[c] for c in COLUMNS])
    return buf.getvalue()


def trace_filename(key: EpisodeKey) -> str:
    return f"{key.planner}__{fmt_value(key.speed)}__{key.world_set}__{key.world:03d}__{key.run}.npz"


def trace_world_filename(world: int) -> str:
    return f"world_{world:03d}.npz"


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
    try:
        text = data.decode()
    except UnicodeDecodeError as e:
        raise BenchmarkError(f"{path}: not a barn-eval episode file (not UTF-8 text at byte {e.start})") from None
    lines = text.splitlines()
    if not lines:
        return []
    header = tuple(next(csv.reader([lines[0]])))
    if header not in (COLUMNS, SCENARIO_ERA_COLUMNS, LEGACY_COLUMNS):
        raise BenchmarkError(
            f"{path}: not a barn-eval episode file (columns {list(header[:4])}...); expected {', '.join(COLUMNS)}"
        )
    rows = []
    for n, fields in enumerate(csv.reader(lines[1:]), start=2):
        if len(fields) != len(header):
            raise BenchmarkError(f"{path}:{n}: {len(fields)} cells where {len(header)} were expected")
        row = dict(zip(header, fields))
        rows.append({c: row.get(c, "") for c in COLUMNS})
    return rows


def missing_cells(rows: Iterable[dict[str, str]], config: dict) -> list[str]:
    """What a folder's episodes lack against its run.json matrix (planners x speeds x worlds x runs), one
    entry per planner short of episodes, e.g. "e2e at 0.5 m/s (all 300 missing) and 1 m/s (180 of 300 missing)"."""
    per = len(config.get("worlds", [])) * int(config.get("runs", 0) or 0)
    have: dict[tuple[str, float], int] = {}
    for r in rows:
        try:
            k = (r["planner"], float(r["speed"]))
        except (KeyError, ValueError):
            continue
        have[k] = have.get(k, 0) + 1
    out = []
    for planner in config.get("planners", []):
        short = [(float(s), per - have.get((planner, float(s)), 0)) for s in config.get("speeds", [])]
        short = [f"{s:g} m/s ({f'{m} of {per}' if m < per else f'all {per}'} missing)" for s, m in short if m > 0]
        if short:
            out.append(f"{planner} at {' and '.join(short)}")
    return out


def episode_file_is_legacy(path: Path) -> bool:
    """True when ``path`` has the columns of an earlier version (before the scenario or move_base columns)."""
    with open(path, newline="") as f:
        first = f.readline()
    return bool(first) and tuple(next(csv.reader([first]))) in (LEGACY_COLUMNS, SCENARIO_ERA_COLUMNS)


def write_episode_file(path: Path, rows: Iterable[dict[str, str]]) -> None:
    """Rewrite the file sorted by episode identity, atomically."""
    rows = sorted(rows, key=lambda r: row_key(r).as_tuple())
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([r[c] for c in COLUMNS])
    atomic_write_text(path, buf.getvalue())


class FolderLock:
    """An exclusive ``flock`` on ``folder/.lock`` (created with the folder), holding the pid.

    ``acquire()`` raises BenchmarkError naming the holder's pid when another process has it.
    ``release()`` removes the file; a killed holder leaves a stale file whose lock is free.
    """

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.fd: int | None = None
        self.created = False

    def acquire(self) -> FolderLock:
        import fcntl

        if self.folder.exists() and not self.folder.is_dir():
            raise BenchmarkError(f"--out {self.folder}: exists and is not a folder; choose another --out")
        self.created = not self.folder.exists()
        self.folder.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 64).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                raise BenchmarkError(
                    f"{self.folder} is in use by another barn-eval run (pid {holder}); wait for it to "
                    f"finish, or stop it, or choose another --out"
                ) from None
            try:  # the file may have been removed (and re-created) by the holder we waited on
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            self.fd = fd
            return self

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass
        os.close(self.fd)
        self.fd = None
        if self.created:  # a run refused before writing anything leaves no empty folder behind
            try:
                self.folder.rmdir()
            except OSError:
                pass

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
