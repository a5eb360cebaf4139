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
    """A weights file is missing, unreadable or made for another planner, sensor or speed.

    ``detail`` (may be empty) is the underlying library's full explanation: ``barn-eval --verbose``
    prints it on a second line."""

    def __init__(self, message: str, detail: str = ""):
        super().__init__(message)
        self.detail = detail

    def __reduce__(self):  # keeps ``detail`` across processes (a benchmark's workers)
        return (type(self), (str(self), self.detail))


_ZIP_MAGIC = b"PK\x03\x04"  # torch.save's format (a zip archive) since PyTorch 1.6


def _why_unreadable(data: bytes, e: BaseException) -> str:
    """A short reason, in barn-eval's words, why torch.load refused ``data`` with ``e``."""
    text = str(e)
    if not data:
        return "an empty file"
    if not data.startswith(_ZIP_MAGIC):
        return "not a PyTorch file: no torch.save archive header"
    if "Unsupported global" in text:
        glob = text.split("GLOBAL", 1)[1].split()[0] if "GLOBAL " in text else "a Python class"
        return f"a PyTorch file that stores Python objects ({glob}), not a weights dict"
    if "zip archive" in text or "central directory" in text:
        return "a damaged PyTorch archive (truncated or corrupted)"
    return f"PyTorch could not read it ({type(e).__name__})"


def full_reason(e: BaseException) -> str:
    """``e``'s whole text on one line (terminal escapes and blank lines dropped): ``--verbose``'s detail."""
    import re

    text = re.sub(r"\x1b\[[0-9;]*m", "", str(e))
    return f"{type(e).__name__}: " + " ".join(part.strip() for part in text.splitlines() if part.strip())


def load_weights_blob(path: Path, fmt: str, keys: tuple[str, ...], regen: str) -> dict:
    """The dict saved at ``path`` (``torch.load(weights_only=True)``), checked for format ``fmt`` and ``keys``.

    Every failure is a :class:`WeightsError` naming the file, the problem and ``regen``, the
    command that regenerates the file; a file torch cannot read is "not a barn-eval weights file:
    PATH (short reason)", torch's own full text in the error's ``detail``.
    """
    import io
    import warnings

    import torch

    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: no such weights file; regenerate it with {regen}")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise WeightsError(f"{path}: cannot be read ({e.strerror or e}); regenerate it with {regen}") from None
    record_loaded_file(path, data)
    try:
        with warnings.catch_warnings():  # torch's warnings about a foreign pickle: the error says it
            warnings.simplefilter("ignore")
            blob = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - any unreadable file gets the same clear message
        raise WeightsError(f"not a barn-eval weights file: {path} ({_why_unreadable(data, e)}); "
                           f"regenerate it with {regen}", detail=full_reason(e)) from None
    if not isinstance(blob, dict) or "format" not in blob:
        what = "a dict without barn-eval's 'format' key" if isinstance(blob, dict) else f"a {type(blob).__name__}"
        raise WeightsError(f"not a barn-eval weights file: {path} (a PyTorch file holding {what}); "
                           f"regenerate it with {regen}")
    if blob.get("format") != fmt:
        raise WeightsError(f"{path}: weights format {blob.get('format')!r}, expected {fmt!r} (another planner's "
                           f"weights?); regenerate it with {regen}")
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


def weights_profile(path, default: str = "ideal") -> str:
    """The training profile a weights file belongs to: its folder's name when that names a non-ideal
    simulator profile (``weights/gazebo/AGENT.pt``), else ``default`` (the planner's own)."""
    from barn_eval.sim.specs import PROFILES

    folder = Path(path).parent.name
    return folder if folder in PROFILES and folder != "ideal" else default


def train_command(agent: str, profile: str = "ideal") -> str:
    """The command that regenerates the shipped weights of ``agent`` trained under ``profile``."""
    if profile == "ideal":
        return f"'barn-eval train {agent}' (or 'make train')"
    return f"'barn-eval train {agent} --profile {profile} --out <weights folder>/{profile}' (or 'make train-{profile}')"


def trained_config(blob: dict) -> dict:
    """The training config stored in a weights blob: ``train_config`` (JSON text, the one schema written by
    barn_eval.training.harness.save_weights), or, in e2e/drl_vo files written before it, ``meta``'s
    ``config``; {} when the blob has neither."""
    import json

    for raw, key in ((blob.get("train_config"), None), (blob.get("meta"), "config")):
        try:
            cfg = json.loads(raw) if isinstance(raw, str) else raw
            cfg = cfg[key] if key else cfg
        except (TypeError, ValueError, KeyError):
            continue
        if isinstance(cfg, dict):
            return cfg
    return {}


def trained_lidar_preset(blob: dict) -> str | None:
    """The LiDAR preset the weights were trained with (its config's ``lidar`` or ``env.lidar``; None if
    it names none: the paper's)."""
    cfg = trained_config(blob)
    env = cfg.get("env")
    preset = cfg.get("lidar", env.get("lidar") if isinstance(env, dict) else None)
    return preset if isinstance(preset, str) else None
