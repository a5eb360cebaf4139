"""What every trainer shares: seeds, the output folder, the training log and its curve, the weights file.

- :func:`seed_int`: a 32-bit seed derived from a key of integers (numpy's SeedSequence).
- :func:`prepare_out`: the one output-exists rule (weights already in the folder need ``force``).
- :class:`TrainLog`: the CSV training log ``<name>_log.csv``, a row per logged step, flushed as it goes;
  :func:`plot_curve` its figure ``<name>_curve.png`` (return and rates over transitions).
- :func:`save_weights`: the one weights schema (``format``, the tensors and fields the planner loads,
  ``train_config``, ``versions``, ``meta``; the last three JSON text), written atomically.

torch and matplotlib are imported only by the functions that need them.
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import asdict, is_dataclass
from pathlib import Path


class TrainError(ValueError):
    """Bad training input (an output folder that would be overwritten, an unknown trainer): one line
    naming the problem and the fix (the CLI ends with exit status 2)."""


def seed_int(*key: int) -> int:
    """A 32-bit seed derived from ``key`` (numpy's SeedSequence): independent streams per purpose."""
    import numpy as np

    return int(np.random.SeedSequence(list(key)).generate_state(1, np.uint32)[0])


def log_path(out: str | os.PathLike, name: str) -> Path:
    return Path(out) / f"{name}_log.csv"


def curve_path(out: str | os.PathLike, name: str) -> Path:
    return Path(out) / f"{name}_curve.png"


def prepare_out(out: str | os.PathLike, name: str, force: bool, *, shipped: bool = False) -> Path:
    """``out`` created; refused (TrainError) when it already holds ``name``.pt and not ``force``."""
    out = Path(out)
    target = out / f"{name}.pt"
    if target.exists() and not force:
        what = " (the shipped weights)" if shipped else ""
        raise TrainError(f"{target} exists{what}; pass --force to replace it, or --out DIR to train elsewhere")
    out.mkdir(parents=True, exist_ok=True)
    return out


class TrainLog:
    """The CSV training log: a header of ``fields`` and a row per :meth:`write`, flushed each time.

    ``float_format``: how floats are written (None: Python's shortest repr; e.g. ".6g")."""

    def __init__(self, path: str | os.PathLike, fields, float_format: str | None = None):
        self.path, self.fields, self.float_format = Path(path), tuple(fields), float_format
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "w", newline="")
        self._w = csv.writer(self._f)
        self._w.writerow(self.fields)
        self._f.flush()

    def _cell(self, v):
        return format(v, self.float_format) if self.float_format and isinstance(v, float) else v

    def write(self, row: dict) -> None:
        self._w.writerow([self._cell(row[k]) for k in self.fields])
        self._f.flush()

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_log(path: str | os.PathLike) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def plot_curve(rows: list[dict], png: str | os.PathLike, title: str, *, ret: str = "return_mean",
               rates=("success", "collision", "timeout", "success_from_start")) -> None:
    """The training curve: the episode return and the outcome rates over transitions (``rows``: dicts,
    numbers or their CSV text)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def col(k):
        return [float(r[k]) for r in rows]

    s = col("step")
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    ax[0].plot(s, col(ret))
    ax[0].set_xlabel("transitions")
    ax[0].set_ylabel("episode return (last 50)")
    for key in rates:
        ax[1].plot(s, col(key), label=key)
    ax[1].set_xlabel("transitions")
    ax[1].set_ylabel("rate (last 50 episodes)")
    ax[1].set_ylim(-0.02, 1.02)
    ax[1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png, dpi=80)
    plt.close(fig)


def config_json(config) -> dict:
    """A config dataclass as JSON-ready data (tuples as lists)."""
    return json.loads(json.dumps(asdict(config) if is_dataclass(config) else config))


def save_weights(path: str | os.PathLike, fmt: str, config, meta: dict, **fields) -> None:
    """The one weights schema: ``format``, ``fields`` (the tensors and values the planner loads),
    ``train_config`` (the training config, JSON), ``versions`` (the package versions, JSON), ``meta``
    (the run: steps, updates, wall time, command, ..., JSON). Loadable by barn_eval.agents.weights."""
    from barn_eval.agents.weights import save_weights_blob
    from barn_eval.versions import package_versions

    blob = {"format": fmt, **fields,
            "train_config": json.dumps(config_json(config), sort_keys=True),
            "versions": json.dumps(package_versions(), sort_keys=True),
            "meta": json.dumps(meta, sort_keys=True, default=str)}
    save_weights_blob(Path(path), blob)
