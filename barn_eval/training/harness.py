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


def state_copy(module) -> dict:
    """A module's state dict, detached and cloned (a snapshot that later updates do not change)."""
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def crossed(step: int, n: int, every: int) -> bool:
    """Whether the last ``n`` transitions (up to ``step``) crossed a multiple of ``every`` (0: never)."""
    return bool(every) and step // every != (step - n) // every


def window_rates(episodes, last: int = 50, from_start_of: int = 200) -> dict:
    """The logged episode statistics of the E2E and DRL-VO trainers: the mean return and the outcome
    rates of the ``last`` episodes, the success rate of the (at most ``last``) episodes from the world's
    own start among the ``from_start_of`` latest (``episodes``: EpisodeStats; nan without episodes)."""
    import numpy as np

    recent = episodes[-last:]
    fs = [e for e in episodes[-from_start_of:] if e.from_start][-last:]

    def rate(es, s):
        return sum(e.status == s for e in es) / len(es) if es else float("nan")

    return {"return_mean": float(np.mean([e.ret for e in recent])) if recent else float("nan"),
            "success": rate(recent, "success"), "collision": rate(recent, "collision"),
            "timeout": rate(recent, "timeout"), "success_from_start": rate(fs, "success")}


def write_outputs(out: str | os.PathLike, name: str, fmt: str, config, meta: dict, rows: list[dict],
                  title: str, **fields) -> None:
    """A run's outputs: the weights file (:func:`save_weights`), the CSV log of ``rows`` (columns: the
    first row's keys) and its curve (:func:`plot_curve`, titled ``title``)."""
    out = Path(out)
    save_weights(out / f"{name}.pt", fmt, config, meta, **fields)
    if rows:
        with TrainLog(log_path(out, name), list(rows[0])) as log:
            for row in rows:
                log.write(row)
        plot_curve(rows, curve_path(out, name), title)


class Trainer:
    """The trainer object behind ``barn-eval train NAME`` (barn_eval.training.trainers), shared: a trainer
    sets ``name``, ``summary``, ``Config``, ``default_out``, ``steps_section`` (the config section holding
    ``total_steps``) and :meth:`run`; the default :meth:`config` is for a config with ``worlds``
    (barn_eval.training.worlds.WorldsConfig) and ``lidar`` fields."""

    name: str
    summary: str
    Config: type
    default_out: Path | None = None
    steps_section: str = ""

    def config(self, *, profile: str = "ideal", speeds=None):
        """The preset (the shipped weights') under simulator profile ``profile`` (its LiDAR) and ``speeds``."""
        from dataclasses import replace

        from barn_eval.training.sim import profile_lidar
        from barn_eval.training.worlds import WorldsConfig

        worlds = replace(WorldsConfig(), profile=profile, **({"speeds": tuple(speeds)} if speeds else {}))
        return self.Config(worlds=worlds, lidar=profile_lidar(profile))

    def prepared(self, config, *, seed: int, steps: int | None):
        """``config`` with the run's seed and (unless None) its number of transitions."""
        from dataclasses import replace

        cfg = replace(config, seed=seed)
        if steps is not None:
            sec = getattr(cfg, self.steps_section)
            cfg = replace(cfg, **{self.steps_section: replace(sec, total_steps=steps)})
        return cfg

    def train(self, config, out, *, seed: int, steps: int | None, force: bool, quiet: bool) -> dict:
        cfg = self.prepared(config, seed=seed, steps=steps)
        shipped = self.default_out is not None and Path(out).resolve() == Path(self.default_out).resolve()
        prepare_out(out, self.name, force, shipped=shipped)
        return self.report(self.run(cfg, out, quiet=quiet), cfg, out)

    def run(self, cfg, out, *, quiet: bool) -> dict:
        """One training into folder ``out`` -> its summary (``steps``, ``wall_s``, optionally ``updates``)."""
        raise NotImplementedError(f"{type(self).__name__}.run: a trainer implements its training loop")

    def report(self, summary: dict, cfg, out) -> dict:
        """The closing JSON of ``barn-eval train``: the weights file, steps, updates (if any), wall time."""
        rep = {"weights": str(Path(out) / f"{self.name}.pt"), "steps": summary["steps"]}
        if "updates" in summary:
            rep["updates"] = summary["updates"]
        rep["wall_s"] = round(summary["wall_s"], 1)
        return rep
