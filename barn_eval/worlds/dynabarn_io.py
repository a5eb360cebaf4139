"""Import of DynaBARN (the challenge's 60 dynamic worlds) into a barn-eval world set.

Layout (``../shared/dynabarn``): ``trajectories.json`` (per plugin: ``loop_s`` and ``keyframes``
``[[t, x, y], ...]``) beside ``worlds/world_K.world`` (or ``world_K.world`` directly). Each world file is
read with defusedxml (no entities, no external references) after repairing exactly the malformed wall
pose the files carry, ``<static>1</static>\\   <pose frame=>`` (a stray backslash and an attribute without
a value): the backslash is dropped and the attribute becomes ``frame=''``. Nothing else is relaxed: any
other fault (a truncated file, a model that is neither a wall nor a mover) is an error.

A world keeps its three walls as static boxes, and its cylinder models as movers: each model's plugin
name joins it to its trajectory. The movers are stored in the world's ``params["movers"]`` (name, radius,
loop_s, keyframes), which :attr:`barn_eval.worlds.world.World.content_hash` covers, so the set hash pins them.
Start, goal and the straight 20 m reference path are run.py's (barn_eval.protocol DYNABARN_*).

Nothing is written until every world and every trajectory is read and checked (then one rename, as
``worlds import`` of real BARN): a world whose plugin has no trajectory, keyframe times that decrease,
fewer than 2 keyframes or a non-finite value are a WorldError (exit 2) naming the file and the entry.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.worlds.barn_io import readme_verbatim
from barn_eval.worlds.keyframes import KeyframeError, check_keyframes
from barn_eval.worlds.world import World, WorldError

TRAJECTORIES_NAME = "trajectories.json"
_WORLD_RE = re.compile(r"^world_(\d+)\.world$")
# the walls' malformed pose, exactly: `<static>1</static>` then an optional stray backslash, then
# `<pose frame=>` (no attribute value)
_BAD_POSE = re.compile(rb"(<static>1</static>)\\?(\s*)<pose frame=>")
MAX_WORLD_BYTES = 5_000_000


def is_dynabarn_dir(root) -> bool:
    """True when ``root`` has the DynaBARN layout (trajectories.json beside the world files)."""
    return (Path(root) / TRAJECTORIES_NAME).is_file()


def world_files(root) -> tuple[Path, dict[int, Path]]:
    root = Path(root)
    wdir = root / "worlds" if (root / "worlds").is_dir() else root
    files = {}
    for f in sorted(wdir.iterdir()):
        m = _WORLD_RE.match(f.name)
        if m and f.is_file():
            files[int(m.group(1))] = f
    if not files:
        raise WorldError(f"{root}: no world_K.world files (looked in {wdir}); give the DynaBARN folder "
                         f"holding {TRAJECTORIES_NAME} and worlds/")
    return wdir, dict(sorted(files.items()))


def read_trajectories(path) -> dict[str, dict]:
    """The trajectories of ``trajectories.json``, every entry checked (WorldError naming the entry)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise WorldError(f"{path}: not a readable JSON trajectory file ({e})") from None
    if not isinstance(data, dict) or not data:
        raise WorldError(f"{path}: expected an object of plugin name -> {{loop_s, keyframes}}")
    out = {}
    for name, entry in data.items():
        if not isinstance(entry, dict) or "loop_s" not in entry or "keyframes" not in entry:
            raise WorldError(f"{path}: entry {name!r} needs loop_s and keyframes; fix or remove it")
        try:
            kf = check_keyframes(name, entry["keyframes"], entry["loop_s"])
        except KeyframeError as e:
            raise WorldError(f"{path}: {e}; fix the entry in the trajectory file") from None
        out[name] = {"loop_s": float(entry["loop_s"]), "keyframes": [list(r) for r in kf]}
    return out


def _floats(text, n, what, where):
    try:
        vals = [float(v) for v in (text or "").split()]
    except ValueError:
        vals = []
    if len(vals) < n or not all(math.isfinite(v) for v in vals[:n]):
        raise WorldError(f"{where}: {what} {text!r} is not {n} finite numbers")
    return vals


def parse_world(path, trajectories: dict[str, dict]) -> tuple[np.ndarray, list[dict]]:
    """(boxes (k, 5), movers) of one DynaBARN world file."""
    import defusedxml.ElementTree as DET
    from defusedxml import DefusedXmlException

    path = Path(path)
    try:
        if path.stat().st_size > MAX_WORLD_BYTES:
            raise WorldError(f"{path}: too large for a DynaBARN .world file")
        data = path.read_bytes()
    except OSError as e:
        raise WorldError(f"{path}: cannot read ({e.strerror})") from None
    data = _BAD_POSE.sub(rb"\1\2<pose frame=''>", data)
    try:
        root = DET.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except DefusedXmlException as e:
        raise WorldError(f"{path}: refused unsafe XML ({type(e).__name__})") from None
    except DET.ParseError as e:
        raise WorldError(f"{path}: not a valid .world file after repairing the wall poses ({e}); "
                         f"is it truncated?") from None
    world = root.find("world") if root.tag == "sdf" else None
    if world is None:
        raise WorldError(f"{path}: no <sdf><world>; not a Gazebo world file")
    boxes, movers = [], []
    for model in world.findall("model"):
        name = model.get("name", "")
        where = f"{path}: model {name!r}"
        plugin = model.find("plugin")
        size = model.find("link/collision/geometry/box/size")
        radius = model.find("link/collision/geometry/cylinder/radius")
        if plugin is not None and radius is not None:
            pname = plugin.get("name", "")
            tr = trajectories.get(pname)
            if tr is None:
                raise WorldError(f"{where}: its plugin {pname!r} has no trajectory in {TRAJECTORIES_NAME}; "
                                 f"add the plugin's keyframes there")
            r = _floats(radius.text, 1, "cylinder radius", where)[0]
            if not r > 0:
                raise WorldError(f"{where}: cylinder radius {r!r} must be > 0 m")
            movers.append({"name": pname, "radius": r, "loop_s": tr["loop_s"], "keyframes": tr["keyframes"]})
        elif plugin is None and size is not None:
            pose = _floats(model.findtext("pose"), 6, "pose", where)
            sx, sy = _floats(size.text, 3, "box size", where)[:2]
            boxes.append((pose[0], pose[1], sx, sy, pose[5]))
        else:
            raise WorldError(f"{where}: neither a wall (a static box without a plugin) nor a mover (a cylinder "
                             f"with a plugin); not a DynaBARN world")
    if not movers:
        raise WorldError(f"{path}: no moving obstacles; not a DynaBARN world")
    return np.array(boxes, dtype=float).reshape(-1, 5), movers


def import_dynabarn_dir(root, set_name: str = "dynabarn") -> dict[int, World]:
    root = Path(root)
    trajectories = read_trajectories(root / TRAJECTORIES_NAME)
    _wdir, files = world_files(root)
    start = np.array(P.DYNABARN_START_POSE)
    goal = np.array(P.DYNABARN_GOAL_XY)
    path = np.array([start[:2], goal])
    worlds = {}
    for k, f in files.items():
        boxes, movers = parse_world(f, trajectories)
        params = {"source": "dynabarn", "file": f.name, "challenge_index": P.DYNABARN_INDEX0 + k,
                  "level": P.dynabarn_level(k) if k < P.DYNABARN_N_WORLDS else "", "movers": movers}
        worlds[k] = World(name=f"{set_name}/{k}", cylinders=np.zeros((0, 3)), boxes=boxes, start=start, goal=goal,
                          path=path, path_length=P.DYNABARN_PATH_M, params=params,
                          metrics={"n_movers": float(len(movers))})
    return worlds


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def source_notes(root, command: str, set_hash: str) -> dict[str, bytes]:
    """LICENSE (copied) and PROVENANCE.md (command, raw files' sha256, set hash, the source README)."""
    root = Path(root)
    wdir, files = world_files(root)
    raw = [root / TRAJECTORIES_NAME, *files.values()]
    lines = sorted(f"{f.relative_to(root).as_posix()} {_sha256(f)}\n" for f in raw)
    manifest = hashlib.sha256("".join(lines).encode()).hexdigest()
    out = {}
    lic = root / "LICENSE"
    if lic.is_file():
        out["LICENSE"] = lic.read_bytes()
    readme = root / "README.md"
    body = readme.read_text(errors="replace") if readme.is_file() else ""
    text = [
        "# Provenance of this world set\n\n",
        "Imported with barn-eval's DynaBARN importer (`barn_eval/worlds/dynabarn_io.py`):\n\n",
        f"    {command}\n\n",
        f"- source folder, as given: `{root}` (worlds in `{wdir.relative_to(root).as_posix() or '.'}`)\n",
        f"- raw files: `{TRAJECTORIES_NAME}` + {len(files)} `world_K.world`; sha256 over their sorted "
        f"`path sha256` lines: `{manifest}`\n",
        "- repaired before parsing: the walls' `<static>1</static>\\   <pose frame=>` (stray backslash dropped, "
        "`frame=''`); nothing else\n",
        f"- set hash (sha256 over the worlds' content hashes, movers included): `{set_hash}`\n",
        f"- licence: {'`LICENSE`, copied from the source' if lic.is_file() else 'none found in the source'}\n",
    ]
    text.append(readme_verbatim(body))
    out["PROVENANCE.md"] = "".join(text).encode()
    return out


def movers_of(world: World) -> list[dict]:
    """The movers stored with a DynaBARN world (empty for any other world)."""
    return list(world.params.get("movers", ())) if isinstance(world.params, dict) else []


__all__ = ["TRAJECTORIES_NAME", "import_dynabarn_dir", "is_dynabarn_dir", "movers_of", "read_trajectories",
           "source_notes", "world_files"]
