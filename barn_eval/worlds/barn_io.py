"""Real BARN worlds in and out: import ``world_N.world`` + ``path_N.npy``, export SDF and meshes.

Import reads the Gazebo SDF of a BARN world (parsed with defusedxml: no
entities, no external resources), keeps every ``unit_cylinder_K`` model once
(the ``<state>`` copies are ignored), checks that each cylinder is either one
of the 96 containment-box cylinders or sits on the 30 x 30 field grid, and
recovers the occupancy grid: the visible cells plus the interior cells the
file leaves out (filled cells whose 8 neighbours are all filled). The
reference path is the challenge's: path-file cells mapped with
``protocol.reference_path_world`` (start prepended, goal appended), its length
``protocol.path_length``. An imported world's ``params["fill"]`` is measured: the
share of filled cells of its recovered 30 x 30 grid (``metrics.grid_fill``),
rounded to 4 decimals; a generated world's ``params["fill"]`` is its generator's
initial fill parameter, a different quantity.

Layouts found by :func:`find_barn_files`: ``DIR/world_N.world``,
``DIR/worlds/world_N.world`` (the project's sample) and the challenge
repository's ``DIR/jackal_helper/worlds/BARN/world_N.world``; path files in
``path_files/`` next to the worlds or directly under ``DIR``. A file name there that is not UTF-8 is
never skipped in silence (:func:`check_names`): an error when it looks like a world or path file, else a
warning.

Export writes the BARN layout back: ``world_N.world`` with ``unit_cylinder_K``
models (coordinates printed like the real files, so re-import is exact) and
``path_files/path_N.npy``; or one mesh of all obstacles through trimesh.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.worlds import generator as G
from barn_eval.worlds import metrics as M
from barn_eval.worlds import world as W
from barn_eval.worlds.world import World, WorldError

_WORLD_RE = re.compile(r"^world_(\d+)\.world$")
_CYL_RE = re.compile(r"^unit_cylinder_\d+$")
GRID_TOL = 1e-3  # m: a cylinder counts as on a grid point within this distance
MAX_WORLD_BYTES = 50_000_000  # refuse absurdly large .world files before parsing


# ----------------------------------------------------------------------------
# Finding files
# ----------------------------------------------------------------------------
def find_barn_files(root: str | os.PathLike) -> tuple[Path, dict[int, Path]]:
    """(worlds folder, {N: world_N.world}) for the first layout under ``root`` that has worlds."""
    root = Path(root)
    if not root.is_dir():
        raise WorldError(f"{root}: no such directory of BARN worlds")
    for cand in (root, root / "worlds", root / "jackal_helper" / "worlds" / "BARN", root / "BARN"):
        if cand.is_dir():
            found = {}
            for f in cand.iterdir():
                m = _WORLD_RE.match(f.name)
                if m and f.is_file():
                    found[int(m.group(1))] = f
            if found:
                return cand, dict(sorted(found.items()))
    raise WorldError(
        f"{root}: no world_N.world files (looked in {root}, {root}/worlds and "
        f"{root}/jackal_helper/worlds/BARN)"
    )


def path_file_for(worlds_dir: Path, root: Path, n: int) -> Path:
    """The path file of world ``n``: ``path_files/path_N.npy`` next to the worlds or under ``root``."""
    cands = [worlds_dir / "path_files" / f"path_{n}.npy"]
    if root / "path_files" != worlds_dir / "path_files":
        cands.append(root / "path_files" / f"path_{n}.npy")
    for c in cands:
        if c.is_file():
            return c
    also = f" (also looked for {cands[1]})" if len(cands) > 1 else ""
    raise WorldError(f"{cands[0]}: missing path file of world_{n}.world{also}")


def shown(path) -> str:
    """``path`` as text; bytes of its name that are not UTF-8 shown as \\xNN escapes."""
    return os.fsencode(path).decode("utf-8", "backslashreplace")


def _utf8(name: str) -> bool:  # os.fsdecode turns bytes that are not UTF-8 into U+DC80..U+DCFF
    return not any("\udc80" <= c <= "\udcff" for c in name)


def check_utf8_path(path, role: str) -> None:
    """WorldError naming the first folder of ``path`` whose name is not UTF-8 (PROVENANCE.md records it)."""
    path = Path(os.path.abspath(path))
    bad = next((p for p in [*reversed(path.parents), path] if not _utf8(p.name)), None)
    if bad is not None:
        raise WorldError(f"{shown(bad)}: name is not UTF-8 ({role}); rename it or give a link with a UTF-8 name")


def check_names(folder: Path, notes: list[str] | None) -> None:
    """A name in ``folder`` that is not UTF-8 and looks like a world or path file (has "world", "path" or
    ".npy" in it) is a WorldError naming it; any other is skipped with a warning naming it in ``notes``."""
    for f in sorted(folder.iterdir()) if folder.is_dir() else ():
        if _utf8(f.name):
            continue
        if any(k in f.name.lower() for k in ("world", "path", ".npy")):
            raise WorldError(f"{shown(f)}: file name is not UTF-8; rename it (world_N.world, "
                             "path_files/path_N.npy) and import again")
        if notes is not None:
            notes.append(f"warning: skipped {shown(f)}: its name is not UTF-8 and not a world or path file")


# ----------------------------------------------------------------------------
# Parsing
# ----------------------------------------------------------------------------
def parse_world_file(path: str | os.PathLike, notes: list[str] | None = None) -> np.ndarray:
    """(n, 3) x, y, radius of the ``unit_cylinder_*`` models of a BARN ``.world``, in file order; a radius
    outside (0, 5] m is refused, exact duplicates are merged into one (noted in ``notes``)."""
    import defusedxml.ElementTree as DET
    from defusedxml import DefusedXmlException

    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_WORLD_BYTES:
            raise WorldError(f"{path}: {size} bytes is too large for a BARN .world file")
        data = path.read_bytes()
    except OSError as e:
        raise WorldError(f"{path}: cannot read ({e.strerror})") from None
    try:
        root = DET.fromstring(data, forbid_dtd=False, forbid_entities=True, forbid_external=True)
    except DefusedXmlException as e:
        raise WorldError(
            f"{path}: refused unsafe XML ({type(e).__name__}: entities or external references)"
        ) from None
    except DET.ParseError as e:
        raise WorldError(f"{path}: not a valid XML .world file ({e})") from None
    if root.tag != "sdf":
        raise WorldError(f"{path}: root element <{root.tag}>, expected <sdf> (a Gazebo .world)")
    world = root.find("world")
    if world is None:
        raise WorldError(f"{path}: no <world> element in the SDF")
    out = []
    seen = set()
    for model in world.findall("model"):
        name = model.get("name", "")
        if not _CYL_RE.match(name) or name in seen:
            continue
        seen.add(name)
        pose = model.find("pose")
        radius = model.find("link/collision/geometry/cylinder/radius")
        try:
            vals = [float(v) for v in (pose.text or "").split()] if pose is not None else []
            if len(vals) < 2:
                raise ValueError("no x y in <pose>")
            r = float(radius.text) if radius is not None and radius.text else P.CYLINDER_RADIUS
            if not (np.isfinite(vals[:2]).all() and max(map(abs, vals[:2])) <= 1e4 and 0 < r <= W.MAX_CYLINDER_RADIUS):
                raise ValueError(f"x, y = {vals[0]:g}, {vals[1]:g} m, radius {r:g} m: x, y must lie within 10 km, "
                                 f"the radius in (0, {W.MAX_CYLINDER_RADIUS:g}] m")
        except ValueError as e:
            raise WorldError(f"{path}: model {name}: bad pose or radius ({e})") from None
        out.append((vals[0], vals[1], r))
    if not out:
        raise WorldError(f"{path}: no unit_cylinder_* models; not a BARN world")
    unique = list(dict.fromkeys(out))  # file order, exact duplicates merged
    if len(unique) < len(out) and notes is not None:
        notes.append(f"{path.name}: {len(out) - len(unique)} exact duplicate cylinder(s) merged "
                     f"({len(unique)} cylinders kept)")
    return np.array(unique, dtype=float)


def grid_from_cylinders(cyl: np.ndarray, source: str = "<cylinders>") -> np.ndarray:
    """Recover the 30 x 30 occupancy grid from BARN cylinder centres (box cylinders skipped).

    Raises WorldError naming the first cylinder that is neither a containment-box
    cylinder nor on the field grid, and if no grid reproduces the visible cells.
    """
    box = G.containment_box()
    n = P.GRID_SIZE
    visible = np.zeros((n, n), dtype=bool)
    for k, (x, y, _r) in enumerate(np.asarray(cyl, dtype=float)):
        if np.min(np.hypot(box[:, 0] - x, box[:, 1] - y)) <= GRID_TOL:
            continue
        fr = (x - P.FIELD_X0) / P.CELL_SIZE
        fc = (y - P.FIELD_Y0) / P.CELL_SIZE
        r, c = int(round(fr)), int(round(fc))
        off = P.CELL_SIZE * max(abs(fr - r), abs(fc - c))
        if not (0 <= r < n and 0 <= c < n) or off > GRID_TOL:
            raise WorldError(
                f"{source}: cylinder {k} at ({x:.4f}, {y:.4f}) is off the BARN grid "
                f"(field cells at x = {P.FIELD_X0} + {P.CELL_SIZE} r, y = {P.FIELD_Y0} + {P.CELL_SIZE} c, "
                f"r, c in 0..{n - 1}, or the containment box)"
            )
        visible[r, c] = True
    return recover_hidden(visible, source)


def recover_hidden(visible: np.ndarray, source: str = "<grid>") -> np.ndarray:
    """The grid whose visible cells (filled, not all 8 neighbours filled) are ``visible``.

    Hidden cells form 8-connected groups of non-visible interior cells; a group
    is filled when filling it keeps every visible cell visible (an enclosed empty
    pocket bordered by a cell that would otherwise be hidden stays empty).
    """
    visible = np.asarray(visible, dtype=bool)
    n_r, n_c = visible.shape
    labels = G.label_regions(~visible, connectivity=8)
    grid = visible.copy()
    for lab in range(1, labels.max() + 1):
        group = labels == lab
        cells = np.argwhere(group)
        if cells[:, 0].min() == 0 or cells[:, 0].max() == n_r - 1:
            continue
        if cells[:, 1].min() == 0 or cells[:, 1].max() == n_c - 1:
            continue
        trial = grid | group
        hid = G.hidden_cells(trial)
        if hid[group].all() and not hid[visible].any():
            grid = trial
    if not np.array_equal(grid & ~G.hidden_cells(grid), visible):
        raise WorldError(f"{source}: no occupancy grid reproduces these cylinders")
    return grid


def load_path_file(path: str | os.PathLike) -> np.ndarray:
    """(n, 2) int64 grid cells of a BARN ``path_N.npy`` (validated: shape, integer dtype, on the grid)."""
    path = Path(path)
    if not path.is_file():
        raise WorldError(f"{path}: missing path file")
    try:
        a = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as e:
        raise WorldError(f"{path}: not a readable .npy path file ({e})") from None
    if not isinstance(a, np.ndarray):
        raise WorldError(f"{path}: not a single .npy array")
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 2:
        raise WorldError(f"{path}: path array of shape {a.shape}, expected (n >= 2, 2) grid cells")
    if not np.issubdtype(a.dtype, np.integer):
        raise WorldError(
            f"{path}: path array of dtype {a.dtype}, expected integer (row, col) cells"
        )
    a = a.astype(np.int64)
    if a.min() < 0 or a.max() >= P.GRID_SIZE:
        raise WorldError(f"{path}: path cells outside the {P.GRID_SIZE} x {P.GRID_SIZE} grid")
    return a


# ----------------------------------------------------------------------------
# Import
# ----------------------------------------------------------------------------
def import_world(world_file: str | os.PathLike, path_file, name: str, barn_id: int,
                 notes: list[str] | None = None) -> World:
    """One real BARN world (raw metrics only).

    ``path_file`` is a path, or a callable returning it (looked up after the
    world file parsed, so a broken world is reported before a missing path file).
    """
    world_file = Path(world_file)
    cyl = parse_world_file(world_file, notes)
    grid = grid_from_cylinders(cyl, str(world_file))
    cells = load_path_file(path_file() if callable(path_file) else path_file)
    path = P.reference_path_world(cells)
    cs = G.cspace(grid)
    return World(
        name=name,
        cylinders=cyl,
        grid=grid,
        path=path,
        path_cells=cells,
        path_length=P.path_length(path),
        params={
            "source": "barn",
            "barn_id": int(barn_id),
            "file": world_file.name,
            # measured, not guessed from the number: the real worlds' fill does not follow their
            # number (world 120, in the fill-0.20 block by number, has fill 0.299); their
            # generator's smoothing is not recoverable, so there is no "smooth" label
            "fill": round(M.grid_fill(grid), 4),
        },
        metrics=M.path_metrics(cs, cells),
    )


def import_barn_dir(root: str | os.PathLike, set_name: str = "barn_real",
                    notes: list[str] | None = None) -> dict[int, World]:
    """All worlds of a BARN directory, keyed by their BARN number, with set-normalised metrics."""
    root = Path(root)
    wdir, files = find_barn_files(root)
    for folder in dict.fromkeys((wdir, wdir / "path_files", root / "path_files")):
        check_names(folder, notes)
    worlds = {}
    for n, f in files.items():
        worlds[n] = import_world(f, lambda n=n: path_file_for(wdir, root, n), f"{set_name}/{n}", n, notes)
    full = M.with_normalised([w.metrics for w in worlds.values()])
    out = {}
    for (n, w), m in zip(worlds.items(), full):
        out[n] = World(
            name=w.name, cylinders=w.cylinders, grid=w.grid, path=w.path, path_cells=w.path_cells,
            path_length=w.path_length, params=w.params, metrics=m,
        )  # fmt: skip
    return out


BARN_DATASET_SIZE = 300  # the published dataset: world_0 .. world_299
_LICENSE_NAMES = ("LICENSE", "LICENSE.txt", "LICENSE.md", "LICENCE")


def check_full_dataset(root: str | os.PathLike, count: int = BARN_DATASET_SIZE) -> None:
    """Raise WorldError unless ``root`` holds worlds 0..count-1 and every path file (nothing read yet)."""
    root = Path(root)
    wdir, files = find_barn_files(root)
    no_world = [f"world_{n}.world" for n in range(count) if n not in files]
    no_path = []
    for n in range(count):
        try:
            path_file_for(wdir, root, n)
        except WorldError:
            no_path.append(f"path_files/path_{n}.npy")
    extra = sorted(n for n in files if not 0 <= n < count)
    if no_world or no_path or extra:
        what = []
        for kind, missing in (("world", no_world), ("path", no_path)):
            if missing:
                shown = ", ".join(missing[:4]) + (", ..." if len(missing) > 4 else "")
                what.append(f"missing {len(missing)} of the {count} {kind} files ({shown})")
        if extra:
            what.append(f"worlds outside 0..{count - 1}: {extra[:6]}")
        raise WorldError(
            f"{root}: not the full BARN dataset in {wdir}: {'; '.join(what)}; expected "
            f"world_N.world and path_files/path_N.npy for N = 0..{count - 1} (the challenge "
            "repository's jackal_helper/worlds/BARN)"
        )


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def source_notes(root: str | os.PathLike, command: str, set_hash: str) -> dict[str, bytes]:
    """LICENSE (copied from the source) and PROVENANCE.md for an imported set.

    PROVENANCE.md records the command, the source folder as given, its git commit
    when it is a git checkout, a sha256 over the raw files (sorted ``name sha256``
    lines of every world and path file imported), the set hash, and the source's
    own README.md verbatim (which names the repository and commit it was taken from).
    """
    import subprocess

    root = Path(root)
    wdir, files = find_barn_files(root)
    lines = []
    for n, f in files.items():
        pf = path_file_for(wdir, root, n)
        lines.append(f"{f.relative_to(root).as_posix()} {_sha256(f)}\n")
        lines.append(f"{pf.relative_to(root).as_posix()} {_sha256(pf)}\n")
    import hashlib

    manifest = hashlib.sha256("".join(sorted(lines)).encode()).hexdigest()
    out: dict[str, bytes] = {}
    lic = next((root / n for n in _LICENSE_NAMES if (root / n).is_file()), None)
    if lic is not None:
        out["LICENSE"] = lic.read_bytes()
    commit = ""
    if (root / ".git").exists():
        r = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True)
        commit = r.stdout.strip() if r.returncode == 0 else ""
    readme = root / "README.md"
    body = readme.read_text(errors="replace") if readme.is_file() else ""
    repo = re.search(r"github\.com/[\w.-]+/[\w.-]+", body)
    stated = re.search(r"\bcommit\s+([0-9a-f]{7,40})\b", body)
    text = [
        "# Provenance of this world set\n\n",
        "Imported with barn-eval's own importer (`barn_eval/worlds/barn_io.py`):\n\n",
        f"    {command}\n\n",
        f"- source folder, as given: `{root}` (worlds in `{wdir.relative_to(root).as_posix() or '.'}`)\n",
        f"- source repository, as its README states: {repo.group(0) if repo else 'not stated'}, "
        f"commit {stated.group(1) if stated else 'not stated'}\n",
        f"- source git commit: {commit or 'not a git checkout'}\n",
        f"- raw files: {len(files)} `world_N.world` + {len(files)} `path_N.npy`; sha256 over their sorted "
        f"`path sha256` lines: `{manifest}`\n",
        f"- set hash (sha256 over the worlds' content hashes, `WorldSet.set_hash`): `{set_hash}`\n",
        f"- licence: {'`LICENSE`, copied from the source' if lic is not None else 'none found in the source'}\n",
    ]
    text.append(readme_verbatim(body))
    out["PROVENANCE.md"] = "".join(text).encode()
    return out


# Export lives in barn_eval/worlds/barn_export.py; its names stay importable from here.
from barn_eval.worlds.barn_export import export_mesh, export_world, obstacle_mesh, world_sdf  # noqa: E402, F401


def readme_verbatim(body: str) -> str:
    """A source README quoted into PROVENANCE.md as an indented block ('' for no README)."""
    if not body:
        return ""
    quoted = "".join("    " + ln if ln.strip() else "\n" for ln in body.splitlines(keepends=True))
    return "\n## The source's README.md, verbatim\n\n" + quoted + ("" if body.endswith("\n") else "\n")
