"""Loading the weights files of learned planners: one checked loader, one error class.

torch is imported only inside :func:`load_weights_blob`, so importing this module
(and listing planners) stays cheap.
"""

from __future__ import annotations

import hashlib
from contextlib import contextmanager
from pathlib import Path

_TRACKERS: list[dict[str, str]] = []  # the open tracking_loads() collections


class WeightsError(RuntimeError):
    """A weights file is missing, unreadable or made for another planner, sensor or speed."""


def load_weights_blob(path: Path, fmt: str, keys: tuple[str, ...], regen: str) -> dict:
    """The dict saved at ``path`` (``torch.load(weights_only=True)``), checked for format ``fmt`` and ``keys``.

    Every failure is a :class:`WeightsError` naming the file, the problem and ``regen``, the
    command that regenerates the file.
    """
    import io

    import torch

    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: no such weights file; regenerate it with {regen}")
    try:
        data = path.read_bytes()
        record_loaded_file(path, data)
        blob = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - any unreadable file gets the same clear message
        first = (str(e).splitlines() or [""])[0][:120]
        raise WeightsError(f"{path}: not a readable weights file ({type(e).__name__}: {first}); "
                           f"regenerate it with {regen}") from None
    if not isinstance(blob, dict) or blob.get("format") != fmt:
        got = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise WeightsError(f"{path}: weights format {got!r}, expected {fmt!r}; regenerate it with {regen}")
    for key in keys:
        if key not in blob:
            raise WeightsError(f"{path}: weights file lacks {key!r}; regenerate it with {regen}")
    return blob


def save_weights_blob(path: Path, blob: dict) -> None:
    """Write ``blob`` with ``torch.save`` atomically (a temporary name, then rename): no half-written weights."""
    import os

    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name("." + path.name + ".tmp")
    torch.save(blob, tmp)
    os.replace(tmp, path)


def record_loaded_file(path, data: bytes) -> None:
    """Note that a planner loaded ``data`` from ``path`` (weights, or any config file it reads): the
    benchmark records the content hash of every such file in run.json and checks it on --resume."""
    digest = hashlib.sha256(data).hexdigest()
    for files in _TRACKERS:
        files[str(Path(path).resolve())] = digest


@contextmanager
def tracking_loads():
    """``with tracking_loads() as files:`` collects {resolved path: sha256} of the files loaded inside."""
    files: dict[str, str] = {}
    _TRACKERS.append(files)
    try:
        yield files
    finally:
        _TRACKERS.remove(files)


def shipped_weights(folder: Path, agent: str, profile: str = "ideal") -> Path:
    """Where a learned planner's shipped weights live: ``folder/AGENT.pt`` for the ``ideal`` training
    profile (the original weights), ``folder/PROFILE/AGENT.pt`` for weights trained under another."""
    folder = Path(folder)
    return folder / f"{agent}.pt" if profile == "ideal" else folder / profile / f"{agent}.pt"


def train_command(agent: str, profile: str = "ideal") -> str:
    """The command that regenerates the shipped weights of ``agent`` trained under ``profile``."""
    if profile == "ideal":
        return f"'barn-eval train {agent}' (or 'make train')"
    return f"'barn-eval train {agent} --profile {profile} --out <weights folder>/{profile}' (or 'make train-{profile}')"
