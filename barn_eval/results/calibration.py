"""Calibration of a simulator profile against the BARN challenge's Gazebo log.

The data folder (``../shared/gazebo_dwa_calibration``) holds real BARN worlds in the challenge
layout and ``dwa_gazebo_log.txt``: one line per Gazebo run, ``world success collided timeout time
nav_metric``. This module reads and checks it, and scores a simulated run of the same worlds
against it, world by world: the per-world success fraction (mean absolute difference and Pearson
r), SR, CR, TO and the mean time of successful runs.

Only global values are ever fitted (never per world): see barn_eval.results.calibration_search
(``barn-eval calibrate``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

LOG_NAME = "dwa_gazebo_log.txt"
# the coordinate search's candidates when --param is not given (barn-eval calibrate): the timing values no
# source gives, on the gazebo preset's rigid drive (the kinematic drive's: --param lag_s=... turn_slip=...)
DEFAULT_PARAMS = ("plan_latency_s=0,0.05,0.1", "period_jitter_s=0,0.01")


class CalibrationDataError(ValueError):
    """The calibration data folder or its log cannot be used (the message names the line)."""


@dataclass(frozen=True)
class Run:
    """One run of the log (or of the simulator): its world, verdict and navigation time."""

    world: int
    success: bool
    collided: bool
    timeout: bool
    time_s: float


def read_log(folder: str | Path, world_ids: Iterable[int] | None = None) -> list[Run]:
    """The runs of ``folder``/dwa_gazebo_log.txt; each line is checked, and its world must be among
    ``world_ids`` (the worlds of the folder) when given."""
    path = Path(folder) / LOG_NAME
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CalibrationDataError(f"{path}: no such file; the calibration folder needs {LOG_NAME}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CalibrationDataError(f"{path}: cannot read ({e})") from None
    known = None if world_ids is None else set(int(i) for i in world_ids)
    runs = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path}:{n}: {line.strip()!r}"
        parts = line.split()
        if len(parts) != 6:
            raise CalibrationDataError(f"{where}: expected 6 fields 'world success collided timeout time "
                                       f"nav_metric', got {len(parts)}")
        try:
            world = int(parts[0])
            flags = [int(p) for p in parts[1:4]]
            t = float(parts[4])
            float(parts[5])
        except ValueError:
            raise CalibrationDataError(f"{where}: world and flags must be integers, time and metric numbers") from None
        if any(f not in (0, 1) for f in flags) or sum(flags) != 1:
            raise CalibrationDataError(f"{where}: exactly one of success, collided, timeout must be 1")
        if not (math.isfinite(t) and t >= 0):
            raise CalibrationDataError(f"{where}: time must be a finite number of seconds >= 0")
        if known is not None and world not in known:
            raise CalibrationDataError(f"{where}: world {world} is not in the data folder "
                                       f"(worlds there: {sorted(known)[:6]}...)")
        runs.append(Run(world, bool(flags[0]), bool(flags[1]), bool(flags[2]), t))
    if not runs:
        raise CalibrationDataError(f"{path}: the log has no runs")
    return runs


def split_worlds(worlds: Sequence[int]) -> tuple[list[int], list[int]]:
    """The fixed fit / check halves: sorted worlds, alternately (the first, third, ... fit)."""
    w = sorted(set(int(i) for i in worlds))
    return w[0::2], w[1::2]


def success_fractions(runs: Iterable[Run]) -> dict[int, float]:
    by: dict[int, list[bool]] = {}
    for r in runs:
        by.setdefault(r.world, []).append(r.success)
    return {w: float(np.mean(v)) for w, v in sorted(by.items())}


def pearson(a: Sequence[float], b: Sequence[float]) -> float:
    """Pearson r; nan when either side is constant."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    sx, sy = x.std(), y.std()
    if len(x) < 2 or sx == 0 or sy == 0:
        return float("nan")
    return float(np.mean((x - x.mean()) * (y - y.mean())) / (sx * sy))


def summary(runs: Sequence[Run]) -> dict[str, float]:
    n = len(runs)
    succ = [r.time_s for r in runs if r.success]
    return {"n": n, "sr": sum(r.success for r in runs) / n, "cr": sum(r.collided for r in runs) / n,
            "to": sum(r.timeout for r in runs) / n,
            "mean_success_time_s": float(np.mean(succ)) if succ else float("nan")}


def compare(sim: Sequence[Run], ref: Sequence[Run], worlds: Sequence[int]) -> dict[str, float]:
    """Per-world agreement and pooled rates of ``sim`` against ``ref`` on ``worlds``."""
    ws = set(int(w) for w in worlds)
    s_runs = [r for r in sim if r.world in ws]
    r_runs = [r for r in ref if r.world in ws]
    fs, fr = success_fractions(s_runs), success_fractions(r_runs)
    missing = sorted(ws - set(fs))
    if missing:
        raise ValueError(f"the simulated runs lack worlds {missing}")
    keys = sorted(ws)
    a = [fs[k] for k in keys]
    b = [fr[k] for k in keys]
    ss, sr = summary(s_runs), summary(r_runs)
    return {
        "worlds": len(keys), "runs": len(s_runs),
        "mad": float(np.mean(np.abs(np.subtract(a, b)))),
        "mad_constant_guess": float(np.mean(np.abs(1.0 - np.asarray(b)))),
        "pearson_r": pearson(a, b),
        "sr": ss["sr"], "cr": ss["cr"], "to": ss["to"], "mean_success_time_s": ss["mean_success_time_s"],
        "gazebo_sr": sr["sr"], "gazebo_cr": sr["cr"], "gazebo_to": sr["to"],
        "gazebo_mean_success_time_s": sr["mean_success_time_s"],
    }


def perfect_simulator_mad(ref: Sequence[Run], worlds: Sequence[int], runs: int | None = None) -> dict[str, float]:
    """The MAD a simulator would score if each world's success probability were exactly Gazebo's
    observed fraction p, run ``runs`` times a world (default: as many as the log has): the expectation of
    |k / n - p| over k ~ Binomial(n, p) (``against_log``), and of |k / n - j / m| with j ~ Binomial(m, p)
    a fresh Gazebo sample of the log's m runs (``against_new_log``). What chance alone leaves of the MAD;
    beside it, ``deterministic``: the least MAD of a simulator giving each world one outcome in all runs."""
    from math import comb

    ws = set(int(w) for w in worlds)
    by: dict[int, list[bool]] = {}
    for r in ref:
        if r.world in ws:
            by.setdefault(r.world, []).append(r.success)

    def pmf(n, p):
        return [comb(n, k) * p ** k * (1 - p) ** (n - k) for k in range(n + 1)]

    log, new, det = [], [], []
    for w in sorted(by):
        m = len(by[w])
        p = sum(by[w]) / m
        n = runs or m
        a, b = pmf(n, p), pmf(m, p)
        log.append(sum(a[k] * abs(k / n - p) for k in range(n + 1)))
        new.append(sum(a[k] * b[j] * abs(k / n - j / m) for k in range(n + 1) for j in range(m + 1)))
        det.append(min(p, 1 - p))
    return {"worlds": len(log), "against_log": float(np.mean(log)), "against_new_log": float(np.mean(new)),
            "deterministic": float(np.mean(det))}


def loss(c: dict[str, float]) -> float:
    """What the search minimises: per-world disagreement plus the pooled rates' and time's misfit
    (each term on the scale of the issue's tolerances: 0.08 MAD, 5 SR points, 4 CR points, 10 % time)."""
    t_rel = abs(c["mean_success_time_s"] / c["gazebo_mean_success_time_s"] - 1.0) \
        if math.isfinite(c["mean_success_time_s"]) else 1.0
    return (c["mad"] / 0.08 + abs(c["sr"] - c["gazebo_sr"]) / 0.05 + abs(c["cr"] - c["gazebo_cr"]) / 0.04
            + t_rel / 0.10)


def meets_targets(c: dict[str, float]) -> dict[str, bool]:
    """The issue's bar, item by item."""
    return {
        "mad<=0.08": c["mad"] <= 0.08,
        "r>=0.75": c["pearson_r"] >= 0.75,
        "sr_within_5": abs(c["sr"] - c["gazebo_sr"]) <= 0.05,
        "cr_2_to_10": 0.02 <= c["cr"] <= 0.10,
        "time_within_10pct": math.isfinite(c["mean_success_time_s"])
        and abs(c["mean_success_time_s"] / c["gazebo_mean_success_time_s"] - 1.0) <= 0.10,
    }
