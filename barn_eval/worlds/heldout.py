"""The test sets no learned planner may train on, recognised by content, not by name.

``TEST_SET_HASHES`` pins the set hash (``WorldSet.set_hash``: sha256 over the
worlds' content hashes) of each committed test set. :func:`refuse_test_worlds`
refuses a training set whose hash is one of them, and any set holding even one
world whose content hash belongs to a committed test set (a renamed copy, a
subset such as ``barn_real_sample``, or a mix with other worlds), so a trainer
cannot be pointed at test worlds under another name.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from barn_eval.worlds.world import World, WorldError, WorldSet

# set name -> WorldSet.set_hash of the committed set (also pinned in tests/test_heldout.py)
TEST_SET_HASHES = {
    "barn_real": "f30dd0cd56ed91b9d2fbe2d17431d703e6f1ab57d9e0b243d058e4a915408c19",  # the 300 real BARN worlds
    "barn300": "b041bc2ddb62a5c7fef6c687c55c8950f26c698a84ccc7abdcfe50577a6199d6",  # generated, seed 0
}


def _worlds_dir() -> Path:
    return Path(os.environ.get("BARN_EVAL_WORLDS") or Path(__file__).resolve().parents[2] / "worlds")


def committed_test_world_hashes(base: str | os.PathLike | None = None) -> dict[str, str]:
    """{world content hash: test set name} of the committed test sets whose set hash matches its pin."""
    base = Path(base) if base is not None else _worlds_dir()
    out: dict[str, str] = {}
    for name, pinned in TEST_SET_HASHES.items():
        try:
            ws = WorldSet.open(base / name)
        except WorldError:
            continue  # not on this machine: the set-hash check still holds
        if ws.set_hash != pinned:
            continue  # an edited copy: its per-world hashes are not the test set's
        for w in ws.index["worlds"]:
            out[str(w["hash"])] = name
    return out


def refuse_test_worlds(ws: WorldSet, worlds: Iterable[World] | None = None) -> None:
    """Raise WorldError if ``ws`` (or the loaded ``worlds`` of it) is or contains test worlds."""
    h = ws.set_hash
    for name, pinned in TEST_SET_HASHES.items():
        if h == pinned:
            raise WorldError(
                f"{ws.root}: this is the test set {name!r} (set hash {h[:16]}); never train on it, "
                "train on worlds/train"
            )
    known = committed_test_world_hashes()
    if worlds is not None:
        named = [(w.name, w.content_hash) for w in worlds]
    else:
        named = [(f"id {e['id']}", str(e["hash"])) for e in ws.index["worlds"]]
    hits = [(n, known[x]) for n, x in named if x in known]
    if hits:
        sets = sorted({s for _, s in hits})
        raise WorldError(
            f"{ws.root}: {len(hits)} of its {len(named)} worlds are test worlds of {', '.join(sets)} "
            f"by content hash (first: {hits[0][0]}); never train on them, train on worlds/train"
        )
