"""The world model: one ``World`` value for generated and imported worlds alike.

A world is an immutable value: static obstacles (cylinders and oriented boxes),
the BARN occupancy grid when it has one, the start pose and goal, the
reference path and its length, where it came from, its difficulty metrics and a
content hash. On disk a world is one ``.npz`` (no pickles) and a set is a folder
of them with an ``index.json``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from barn_eval import protocol as P

FORMAT_VERSION = 1
INDEX_NAME = "index.json"
MAX_CYLINDER_RADIUS = 5.0  # m; a larger (or non-positive) radius is an input error, not an obstacle


class WorldError(ValueError):
    """Bad world input: the message names the file and the problem."""


def _ro(a, dtype, shape_tail):
    a = np.array(a, dtype=dtype, copy=True)
    if a.size == 0:
        a = a.reshape((0, *shape_tail))
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
        raise WorldError(f"array of shape {a.shape} where (n, {', '.join(map(str, shape_tail))}) was expected")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class World:
    """A navigation world.

    Attributes:
        name: identifier, e.g. ``"barn300/17"`` or ``"barn_real/1"``.
        cylinders: (n, 3) x, y, radius in metres (world frame).
        boxes: (m, 5) cx, cy, length, width, yaw: oriented rectangles.
        grid: (30, 30) bool BARN occupancy (True = filled) or None.
        start: (3,) x, y, yaw of the start pose.
        goal: (2,) x, y.
        path: (k, 2) reference path in world coordinates (start first, goal last).
        path_cells: (k', 2) int grid path (row, col), or empty.
        path_length: metres; the OT of the score is path_length / speed.
        params: generator parameters / provenance (JSON-serialisable).
        metrics: difficulty metrics (raw, and normalised over the set when known).
    """

    name: str
    cylinders: np.ndarray
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    grid: np.ndarray | None = None
    start: np.ndarray = field(default_factory=lambda: np.array(P.START_POSE))
    goal: np.ndarray = field(default_factory=lambda: np.array(P.GOAL_XY))
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    path_cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    path_length: float = float("nan")
    params: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "cylinders", _ro(self.cylinders, np.float64, (3,)))
        bad = ~((self.cylinders[:, 2] > 0) & (self.cylinders[:, 2] <= MAX_CYLINDER_RADIUS))
        if bad.any():
            raise WorldError(f"{self.name}: cylinder radius {self.cylinders[bad][0, 2]!r} m outside "
                             f"(0, {MAX_CYLINDER_RADIUS:g}] m")
        set_(self, "boxes", _ro(self.boxes, np.float64, (5,)))
        set_(self, "path", _ro(self.path, np.float64, (2,)))
        set_(self, "path_cells", _ro(self.path_cells, np.int64, (2,)))
        start = np.array(self.start, dtype=np.float64).reshape(3)
        goal = np.array(self.goal, dtype=np.float64).reshape(2)
        start.setflags(write=False)
        goal.setflags(write=False)
        set_(self, "start", start)
        set_(self, "goal", goal)
        if self.grid is not None:
            g = np.array(self.grid, dtype=bool)
            if g.shape != (P.GRID_SIZE, P.GRID_SIZE):
                raise WorldError(f"grid of shape {g.shape}, expected ({P.GRID_SIZE}, {P.GRID_SIZE})")
            g.setflags(write=False)
            set_(self, "grid", g)
        if not np.isfinite(self.path_length) and len(self.path) >= 2:
            set_(self, "path_length", P.path_length(self.path))
        set_(self, "path_length", float(self.path_length))

    # ------------------------------------------------------------------
    @property
    def content_hash(self) -> str:
        """sha256 over the geometry, start, goal and reference path (and the movers, when it has any)."""
        h = hashlib.sha256()
        for a in (self.cylinders, self.boxes, self.start, self.goal, self.path):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
            h.update(b"|")
        if self.grid is not None:
            h.update(np.packbits(self.grid).tobytes())
        movers = self.params.get("movers") if isinstance(self.params, dict) else None
        if movers:  # a DynaBARN world's keyframed movers (barn_eval.worlds.dynabarn_io); other worlds have none
            h.update(b"movers|" + json.dumps(movers, sort_keys=True).encode())
        return h.hexdigest()

    def path_centers(self) -> np.ndarray:
        """The reference path through the true field-cell centres (start first, goal last).

        ``path`` follows the challenge's mapping of path cells (x = 0.15 r - 4.575,
        y = 0.15 c + 5.075), which sits one cell in x and 0.1 m in y off the cell
        centres (x = -4.425 + 0.15 r, y = 5.175 + 0.15 c) the C-space was planned on.
        Use ``path`` for the score's path length; this one as a collision-free
        global guide. Worlds without grid cells return ``path``.
        """
        if len(self.path_cells) == 0:
            return self.path
        x, y = P.field_cell_center(self.path_cells[:, 0], self.path_cells[:, 1])
        pts = np.vstack([self.start[None, :2], np.column_stack([x, y]), self.goal[None, :]])
        pts.setflags(write=False)
        return pts

    def bounds(self, margin: float = 0.0) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of obstacles, start and goal."""
        pts = [self.start[None, :2], self.goal[None, :]]
        if len(self.cylinders):
            c = self.cylinders
            pts += [c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3]]
        if len(self.boxes):
            b = self.boxes
            r = 0.5 * np.hypot(b[:, 2], b[:, 3])[:, None]
            pts += [b[:, :2] - r, b[:, :2] + r]
        allp = np.vstack(pts)
        lo, hi = allp.min(0) - margin, allp.max(0) + margin
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    # ------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        meta = {"format_version": FORMAT_VERSION, "name": self.name, "path_length": self.path_length,
                "params": self.params, "metrics": self.metrics}
        arrays = {"cylinders": self.cylinders, "boxes": self.boxes, "start": self.start, "goal": self.goal,
                  "path": self.path, "path_cells": self.path_cells,
                  "meta": np.array(json.dumps(meta, sort_keys=True))}
        if self.grid is not None:
            arrays["grid"] = self.grid
        return arrays

    @classmethod
    def from_arrays(cls, arrays, source: str = "<memory>") -> World:
        try:
            meta = json.loads(str(arrays["meta"]))
            if meta.get("format_version") != FORMAT_VERSION:
                raise WorldError(
                    f"{source}: world format version {meta.get('format_version')!r}, "
                    f"this barn-eval reads version {FORMAT_VERSION}; regenerate it with "
                    f"'barn-eval worlds generate'"
                )
            return cls(
                name=meta["name"],
                cylinders=arrays["cylinders"],
                boxes=arrays["boxes"],
                grid=arrays["grid"] if "grid" in arrays else None,
                start=arrays["start"],
                goal=arrays["goal"],
                path=arrays["path"],
                path_cells=arrays["path_cells"],
                path_length=meta["path_length"],
                params=meta.get("params", {}),
                metrics=meta.get("metrics", {}),
            )
        except WorldError:
            raise
        except (KeyError, ValueError, TypeError) as e:
            raise WorldError(f"{source}: not a barn-eval world file ({e})") from None

    def save(self, path: str | os.PathLike) -> None:
        """Write atomically (temporary name, then rename) and deterministically."""
        path = Path(path)
        _atomic_write_bytes(path, npz_bytes(self.to_arrays()))

    @classmethod
    def load(cls, path: str | os.PathLike) -> World:
        path = Path(path)
        if not path.is_file():
            raise WorldError(f"{path}: no such world file")
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError) as e:
            raise WorldError(f"{path}: not a readable .npz world ({e})") from None
        return cls.from_arrays(arrays, source=str(path))


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """A byte-deterministic .npz (fixed zip timestamps, sorted member order)."""
    import io
    import zipfile

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(arrays[key]), allow_pickle=False)
            info = zipfile.ZipInfo(key + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; give the usual file mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    _atomic_write_bytes(Path(path), text.encode())


# ----------------------------------------------------------------------------
# World sets: a folder of world_NNN.npz plus index.json
# ----------------------------------------------------------------------------
def world_filename(index: int) -> str:
    return f"world_{index:03d}.npz"


SET_FILES = (INDEX_NAME, "LICENSE", "PROVENANCE.md")  # a set's own files besides its worlds (import's notes)


def _own_file(f: Path) -> bool:  # one of a world set's own files: what --force may replace
    name = f.name
    own = name in SET_FILES or (name.startswith("world_") and name.endswith(".npz") and name[6:-4].isdigit())
    return own and f.is_file() and not f.is_symlink()


@dataclass(frozen=True)
class WorldSet:
    """A folder of worlds. ``index.json`` lists ids, files, hashes and set metadata."""

    root: Path
    index: dict

    @classmethod
    def open(cls, root: str | os.PathLike) -> WorldSet:
        root = Path(root)
        idx = root / INDEX_NAME
        if not idx.is_file():
            raise WorldError(
                f"{root}: not a world set (no {INDEX_NAME}); create one with "
                f"'barn-eval worlds generate --out {root}' or 'barn-eval worlds import'"
            )
        try:
            index = json.loads(idx.read_text())
            index["worlds"]
        except (ValueError, KeyError) as e:
            raise WorldError(f"{idx}: unreadable world-set index ({e})") from None
        return cls(root, index)

    @property
    def name(self) -> str:
        return self.index.get("name", self.root.name)

    @property
    def ids(self) -> list[int]:
        return [int(w["id"]) for w in self.index["worlds"]]

    @property
    def set_hash(self) -> str:
        """sha256 over the per-world content hashes, in id order."""
        h = hashlib.sha256()
        for w in sorted(self.index["worlds"], key=lambda w: int(w["id"])):
            h.update(f"{w['id']}:{w['hash']};".encode())
        return h.hexdigest()

    def load(self, world_id: int) -> World:
        for w in self.index["worlds"]:
            if int(w["id"]) == int(world_id):
                return World.load(self.root / w["file"])
        ids = self.ids
        raise WorldError(
            f"{self.root}: unknown world id {world_id}; this set has ids "
            f"{ids[0]}..{ids[-1]} ({len(ids)} worlds)" if ids else f"{self.root}: empty world set"
        )

    def __len__(self) -> int:
        return len(self.index["worlds"])

    def __iter__(self):
        for i in self.ids:
            yield self.load(i)


def check_set_target(root: str | os.PathLike, overwrite: bool = False) -> Path:
    """``root`` as an absolute path, or WorldError when a set cannot be written there: it exists (without
    ``overwrite``), is a link or a file, or holds anything but a set's own files (SET_FILES, world_N.npz)."""
    if Path(root).is_symlink():
        raise WorldError(f"{root}: is a symbolic link; give the folder it points to as --out")
    root = Path(os.path.abspath(root))  # so that the temporary folder is beside it (--out . included)
    if root.exists() and not overwrite:
        raise WorldError(f"{root}: output directory exists; choose another --out or remove it first")
    if root.exists() and not root.is_dir():
        raise WorldError(f"{root}: exists and is not a directory; choose another --out")
    if root.exists() and not (root / INDEX_NAME).is_file() and any(root.iterdir()):
        # --force only ever replaces a world set (or an empty folder), never other data
        raise WorldError(f"{root}: not a world set (no {INDEX_NAME}); refusing to replace it, choose another --out")
    foreign = next((f for f in sorted(root.iterdir()) if not _own_file(f)), None) if root.exists() else None
    if foreign is not None:
        raise WorldError(f"{foreign}: not part of the world set {root}; --force replaces only a set's own files "
                         f"({', '.join(SET_FILES)}, world_N.npz): move it out first or choose another --out")
    return root


def write_world_set(root: str | os.PathLike, worlds: dict[int, World], meta: dict, *, overwrite=False,
                    files: dict[str, bytes] | None = None) -> WorldSet:
    """Write a set (and ``files``: an import's LICENSE, PROVENANCE.md) into ``root`` atomically: built in a
    temporary sibling folder, then renamed; what it may replace: :func:`check_set_target`."""
    import shutil

    root = check_set_target(root, overwrite)
    root.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="." + root.name + ".", dir=root.parent))
    try:
        os.chmod(tmp, 0o755)  # mkdtemp creates 0700
        entries = []
        for wid in sorted(worlds):
            w = worlds[wid]
            fname = world_filename(wid)
            w.save(tmp / fname)
            entries.append({"id": int(wid), "file": fname, "hash": w.content_hash, "name": w.name})
        index = dict(meta)
        index["worlds"] = entries
        index["format_version"] = FORMAT_VERSION
        (tmp / INDEX_NAME).write_text(json.dumps(index, indent=1, sort_keys=True) + "\n")
        for name, data in (files or {}).items():
            (tmp / name).write_bytes(data)
        if root.exists():  # swap: the old set moves aside, the new one in, then the old one goes
            old = Path(tempfile.mkdtemp(prefix="." + root.name + ".old.", dir=root.parent))
            os.replace(root, old)
            try:
                os.replace(tmp, root)
            except BaseException:
                os.replace(old, root)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return WorldSet.open(root)


def resolve_world_set(name_or_path: str, base: str | os.PathLike | None = None) -> WorldSet:
    """A set by folder path, or by name under ``worlds/`` of the repository (or $BARN_EVAL_WORLDS)."""
    p = Path(name_or_path)
    if p.is_dir():
        return WorldSet.open(p)
    base = Path(base or os.environ.get("BARN_EVAL_WORLDS") or Path(__file__).resolve().parents[2] / "worlds")
    if (base / name_or_path).is_dir():
        return WorldSet.open(base / name_or_path)
    known = sorted(d.name for d in base.iterdir() if (d / INDEX_NAME).is_file()) if base.is_dir() else []
    raise WorldError(
        f"unknown world set {name_or_path!r}; known sets under {base}: {known or 'none'} "
        f"(run 'make worlds' to generate the default sets)"
    )


def parse_world_ref(ref: str) -> tuple[str, list[int] | None]:
    """'SET' -> (SET, None); 'SET:17' -> (SET, [17]); 'SET:0-9,20' -> (SET, [0..9, 20])."""
    if ":" not in ref:
        return ref, None
    name, spec = ref.rsplit(":", 1)
    ids: list[int] = []
    try:
        for part in spec.split(","):
            part = part.strip()
            if "-" in part:
                a, b = part.split("-", 1)
                ids.extend(range(int(a), int(b) + 1))
            elif part:
                ids.append(int(part))
    except ValueError:
        raise WorldError(f"bad world reference {ref!r}; use SET, SET:ID or SET:A-B,C") from None
    return name, ids
