"""The scorer: per-episode scores, rates with Wilson intervals, mean scores with bootstrap
intervals, per-world breakdowns and paired comparisons between planners.

The score formula itself lives in :mod:`barn_eval.protocol` (``paper_score`` and
``challenge_score``); this module only applies it. Results of different metric
versions are never mixed: loading refuses them.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations
from pathlib import Path

import numpy as np

from barn_eval import protocol as P
from barn_eval.bench.config import BenchmarkError  # results that cannot be scored as asked
from barn_eval.bench.files import (
    EPISODES_NAME,
    RUN_JSON_NAME,
    WORLDS_NAME,
    missing_cells,
    read_episode_file,
    row_key,
)
from barn_eval.bench.protocols import episode_scores
from barn_eval.results.intervals import (  # noqa: F401 - re-exported: the scorer's intervals
    BOOTSTRAP_SEED,
    N_BOOTSTRAP,
    Z95,
    bootstrap_ci,
    effective_n,
    mcnemar_exact,
    wilson,
)

STATUSES = tuple(s.value for s in P.Status)


# ----------------------------------------------------------------------------
# Loading
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Episode:
    planner: str
    speed: float
    world_set: str
    world: int
    run: int
    seed: int
    status: str
    time_s: float
    ref_path_m: float
    ot_s: float
    score: float
    score_challenge: float
    distance_m: float
    min_clearance_m: float
    mean_change_rate: float
    planner_ms_mean: float
    error: str
    # the scenario columns (barn_eval.bench.files.SCENARIO_COLUMNS): "" / nan in static protocols' rows
    scenario: str = ""
    contact: str = ""
    min_moving_dist_m: float = float("nan")
    speed_at_nearest_mps: float = float("nan")
    region_change_rate: float = float("nan")
    # the move_base columns (barn_eval.bench.files.NAV_COLUMNS): nan for the other planners
    recoveries: float = float("nan")
    reversal_m: float = float("nan")
    wiped_cells: float = float("nan")
    aborted: float = float("nan")


_INT = {"world", "run", "seed"}
_STR = {"planner", "world_set", "status", "error", "scenario", "contact"}
_OPTIONAL = {"min_moving_dist_m", "speed_at_nearest_mps", "region_change_rate",
             "recoveries", "reversal_m", "wiped_cells", "aborted"}  # empty = nan


def _parse_row(row: dict[str, str], where: str, protocol: str = "") -> Episode:
    vals = {}
    for k, v in row.items():
        try:
            if k in _OPTIONAL and v == "":
                vals[k] = float("nan")
                continue
            vals[k] = v if k in _STR else int(v) if k in _INT else float(v)
        except ValueError:
            raise BenchmarkError(f"{where}: column {k} holds {v!r}, not a number") from None
    if vals["status"] not in STATUSES:
        raise BenchmarkError(f"{where}: unknown status {vals['status']!r}; valid: {', '.join(STATUSES)}")
    ep = Episode(**vals)
    score, score_ch = episode_scores(ep.status, ep.time_s, ep.ref_path_m, ep.speed, protocol)
    if not (math.isclose(score, ep.score, abs_tol=1e-12) and math.isclose(score_ch, ep.score_challenge, abs_tol=1e-12)):
        raise BenchmarkError(
            f"{where}: stored score {ep.score!r} / {ep.score_challenge!r} differs from the formula of "
            f"{P.METRIC_VERSION} ({score!r} / {score_ch!r}); the formula changed without a new METRIC_VERSION"
        )
    return ep


@dataclass
class Results:
    """Episodes of one or more benchmark folders, with their run.json and world metrics."""

    episodes: list[Episode]
    runs: list[dict]  # run.json of each folder
    planners: dict[str, dict]  # planner metadata (learned, uses_global_path, ...)
    world_metrics: dict[tuple[str, int], dict[str, float]] = field(default_factory=dict)
    dirs: list[Path] = field(default_factory=list)
    counts: list[tuple[int, int, list[str]]] = field(default_factory=list)  # per folder: have, want, missing_cells

    @property
    def speeds(self) -> list[float]:
        return sorted({e.speed for e in self.episodes})

    @property
    def planner_names(self) -> list[str]:
        return sorted({e.planner for e in self.episodes})


def write_texts(out: str | Path, files: dict[str, str]) -> list[Path]:
    """Write each ``name: text`` of ``files`` into folder ``out`` (made if missing), atomically; the paths."""
    from barn_eval.worlds.world import atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        atomic_write_text(out / name, text)
    return [out / name for name in files]


def load_results(dirs: Sequence[str | Path]) -> Results:
    """Read DIR/episodes.csv, DIR/run.json and DIR/worlds.csv of each folder; refuse mixing."""
    episodes, runs, planners, wm, counts = [], [], {}, {}, []
    seen: dict = {}
    versions: dict[str, str] = {}
    for d in map(Path, dirs):
        ep_path, run_path = d / EPISODES_NAME, d / RUN_JSON_NAME
        if not ep_path.is_file():
            raise BenchmarkError(f"{d}: no {EPISODES_NAME}; run 'barn-eval benchmark --out {d}' first")
        if not run_path.is_file():
            raise BenchmarkError(f"{d}: no {RUN_JSON_NAME} beside {EPISODES_NAME}; cannot tell its metric version")
        meta = json.loads(run_path.read_text())
        mv = meta.get("metric_version")
        versions[str(d)] = mv
        if mv != P.METRIC_VERSION:
            raise BenchmarkError(
                f"{d} was scored with metric version {mv!r}, this barn-eval scores with "
                f"{P.METRIC_VERSION!r}; re-run the benchmark instead of mixing versions"
            )
        if len(set(versions.values())) > 1:
            raise BenchmarkError(f"refusing to mix metric versions: {versions}")
        runs.append(meta)
        for name, pm in meta.get("planners", {}).items():
            planners.setdefault(name, pm)
        rows = read_episode_file(ep_path)
        c = meta.get("config", {})
        expected = len(c.get("planners", [])) * len(c.get("speeds", [])) * len(c.get("worlds", [])) * c.get("runs", 0)
        counts.append((len(rows), expected, missing_cells(rows, c)))
        if expected and len(rows) < expected:
            print(f"barn-eval report: warning: {d} is incomplete ({len(rows)} of {expected} episodes; missing "
                  f"{'; '.join(counts[-1][2]) or '?'}); finish it with 'barn-eval benchmark ... --out {d} --resume'", file=sys.stderr)
        for n, row in enumerate(rows, start=2):
            k = row_key(row)
            if k in seen:
                raise BenchmarkError(f"episode {k.as_tuple()} is in both {seen[k]} and {d}; "
                                   f"report each planner's episodes once")
            seen[k] = d
            episodes.append(_parse_row(row, f"{ep_path}:{n}", c.get("protocol", "")))
        wpath = d / WORLDS_NAME
        if wpath.is_file():
            with open(wpath, newline="") as f:
                for r in csv.DictReader(f):
                    m = {k: float(v) for k, v in r.items() if k not in ("world_set", "world", "content_hash")}
                    wm[(r["world_set"], int(r["world"]))] = m
    episodes.sort(key=lambda e: (e.planner, e.speed, e.world_set, e.world, e.run))
    return Results(episodes, runs, planners, wm, [Path(d) for d in dirs], counts)


# ----------------------------------------------------------------------------
# Summaries
# ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Rate:
    """k of n episodes; ``n_eff``: the world-level effective sample size when runs repeat worlds."""

    k: int
    n: int
    n_eff: float | None = None

    @property
    def value(self) -> float:
        return self.k / self.n if self.n else float("nan")

    @property
    def ci(self) -> tuple[float, float]:
        """Wilson interval; with several runs per world, on the effective n (runs of one world are
        not independent: a world that always fails fails every run)."""
        if self.n_eff is None or not self.n:
            return wilson(self.k, self.n)
        return wilson(self.value * self.n_eff, self.n_eff)


@dataclass(frozen=True)
class Summary:
    planner: str
    speed: float
    n: int  # episodes
    n_worlds: int
    runs_per_world: int
    rates: dict[str, Rate]  # success, collision, timeout, error
    score: float  # mean paper score
    score_ci: tuple[float, float]
    score_challenge: float
    score_challenge_ci: tuple[float, float]
    mean_time_success_s: float  # mean time of the successful episodes
    mean_at_ot_success: float  # mean AT / OT of the successful episodes (how fast the successes were)
    successes_at_clip: int  # successes with AT <= SCORE_CLIP_LOW x OT: each scores the most, 1 / SCORE_CLIP_LOW
    planner_ms_mean: float  # mean act() wall time over episodes that report one
    error_examples: tuple[str, ...]  # distinct error reasons (first few)

    @property
    def saturated(self) -> bool:
        """Every success at most SCORE_CLIP_LOW x OT: the score cannot tell them apart, Metric = SR / 2."""
        k = self.rates["success"].k
        return k > 0 and self.successes_at_clip == k


def _matrix(eps: list[Episode], attr: str) -> np.ndarray:
    """(runs x worlds) matrix of ``attr``; a ragged set falls back to one row of episodes."""
    by_world: dict[tuple, list[float]] = defaultdict(list)
    for e in sorted(eps, key=lambda e: (e.world_set, e.world, e.run)):
        by_world[(e.world_set, e.world)].append(getattr(e, attr))
    lens = {len(v) for v in by_world.values()}
    if len(lens) == 1:
        return np.array(list(by_world.values()), dtype=float).T
    return np.array([getattr(e, attr) for e in eps], dtype=float)[None, :]


def group(results: Results) -> dict[tuple[str, float], list[Episode]]:
    g: dict[tuple[str, float], list[Episode]] = defaultdict(list)
    for e in results.episodes:
        g[(e.planner, e.speed)].append(e)
    return dict(sorted(g.items()))


def _rate(eps: list[Episode], status: str, k: int, n: int, runs_per_world: int) -> Rate:
    if runs_per_world <= 1:
        return Rate(k, n)
    flags = _matrix([_Flag(e.world_set, e.world, e.run, float(e.status == status)) for e in eps], "d")
    return Rate(k, n, effective_n(flags) if flags.shape[0] > 1 else None)


def at_over_ot(e: Episode) -> float:
    """AT / OT of one episode: its time over the paper's optimal time (reference path / maximal speed)."""
    return e.time_s / e.ot_s if e.ot_s > 0 else float("nan")


def summarize(results: Results) -> list[Summary]:
    out = []
    for (planner, speed), eps in group(results).items():
        n = len(eps)
        counts = {s: sum(e.status == s for e in eps) for s in STATUSES}
        sm, cm = _matrix(eps, "score"), _matrix(eps, "score_challenge")
        succ = [e for e in eps if e.status == "success"]
        succ_t = [e.time_s for e in succ]
        at_ot = [at_over_ot(e) for e in succ]
        ms = [e.planner_ms_mean for e in eps if math.isfinite(e.planner_ms_mean)]
        errs = tuple(dict.fromkeys(e.error for e in eps if e.status == "error" and e.error))[:3]
        out.append(Summary(
            planner=planner, speed=speed, n=n,
            n_worlds=len({(e.world_set, e.world) for e in eps}),
            runs_per_world=sm.shape[0],
            rates={s: _rate(eps, s, counts[s], n, sm.shape[0]) for s in STATUSES},
            score=float(sm.mean()), score_ci=bootstrap_ci(sm),
            score_challenge=float(cm.mean()), score_challenge_ci=bootstrap_ci(cm),
            mean_time_success_s=float(np.mean(succ_t)) if succ_t else float("nan"),
            mean_at_ot_success=float(np.mean(at_ot)) if at_ot else float("nan"),
            successes_at_clip=sum(e.time_s <= P.SCORE_CLIP_LOW * e.ot_s for e in succ),
            planner_ms_mean=float(np.mean(ms)) if ms else float("nan"),
            error_examples=errs,
        ))
    return out


@dataclass(frozen=True)
class WorldRow:
    planner: str
    speed: float
    world_set: str
    world: int
    runs: int
    successes: int
    collisions: int
    timeouts: int
    errors: int
    mean_score: float


def per_world(results: Results) -> list[WorldRow]:
    g: dict[tuple, list[Episode]] = defaultdict(list)
    for e in results.episodes:
        g[(e.planner, e.speed, e.world_set, e.world)].append(e)
    rows = []
    for (p, s, ws, w), eps in sorted(g.items()):
        c = {st: sum(e.status == st for e in eps) for st in STATUSES}
        rows.append(WorldRow(p, s, ws, w, len(eps), c["success"], c["collision"], c["timeout"], c["error"],
                             float(np.mean([e.score for e in eps]))))
    return rows


@dataclass(frozen=True)
class Paired:
    """Planner a against planner b on the episodes both ran (same world, run and speed)."""

    a: str
    b: str
    speed: float
    n: int  # common episodes
    mean_diff: float  # mean score of a minus b
    diff_ci: tuple[float, float]  # bootstrap over worlds
    a_only_success: int  # a succeeded where b did not
    b_only_success: int
    p_mcnemar: float  # exact two-sided, on the discordant successes


def paired(results: Results) -> list[Paired]:
    g = group(results)
    out = []
    for speed in results.speeds:
        names = sorted(p for p, s in g if s == speed)
        for a, b in combinations(names, 2):
            ea = {(e.world_set, e.world, e.run): e for e in g[(a, speed)]}
            eb = {(e.world_set, e.world, e.run): e for e in g[(b, speed)]}
            common = sorted(set(ea) & set(eb))
            if not common:
                continue
            diff = [_Diff(k[0], k[1], k[2], ea[k].score - eb[k].score) for k in common]
            dm = _matrix(diff, "d")
            a_only = sum(ea[k].status == "success" and eb[k].status != "success" for k in common)
            b_only = sum(eb[k].status == "success" and ea[k].status != "success" for k in common)
            out.append(Paired(a, b, speed, len(common), float(dm.mean()), bootstrap_ci(dm),
                              a_only, b_only, mcnemar_exact(a_only, b_only)))
    return out


@dataclass(frozen=True)
class _Diff:
    world_set: str
    world: int
    run: int
    d: float


_Flag = _Diff  # (world_set, world, run, d): a per-episode value for _matrix
