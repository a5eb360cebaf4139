"""The "Unexpected obstacles" report: the scenario protocols (corner, crowd, dynamic) per planner and speed.

``write_safety_report(dirs, out)`` scores benchmark folders of scenario protocols and writes
``table.md`` (section "Unexpected obstacles"), ``safety.csv`` and the figures:

- ``change_rate_env2.png``: the environment change rate v_c through Env2 (the corner with no moving
  obstacle) of DRL-NSUO against IPAPRec, the paper's comparison chart, one panel per speed;
- ``corner_speed.png``: every planner's speed against the distance it has driven through Env2, the
  corner's span shaded;
- ``trajectories_renv1.png``, ``trajectories_renv3.png``: one REnv1 and one REnv3 run per planner.

Rates carry Wilson 95 % intervals over scenario instances; the median and 5th percentile of the
minimum distance to moving obstacles and the mean corner change rate carry percentile-bootstrap
95 % intervals over instances (fixed random state). Everything is a pure function of the folders.
"""

from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from barn_eval.bench.config import BenchmarkError, profile_text
from barn_eval.bench.protocols import protocol_names, protocol_of
from barn_eval.results.figures.safety_plots import PAIR
from barn_eval.results.paper_table import speed_text
from barn_eval.results.scoring import (
    BOOTSTRAP_SEED,
    N_BOOTSTRAP,
    Episode,
    Results,
    load_results,
    mcnemar_exact,
    wilson,
    write_texts,
)

DASH = "—"
SUITE_ORDER = ("corner", "crowd", "dynamic")


def bootstrap_stat_ci(values, stat, *, n_boot: int = N_BOOTSTRAP, level: float = 0.95,
                      seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """Percentile bootstrap interval of ``stat`` (a function of a 1-D array, e.g. a median or a 5th
    percentile) over the values (e.g. one per scenario instance), resampled with replacement from a
    fixed random state; (nan, nan) without values."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    idx = rng.integers(0, v.size, size=(n_boot, v.size))
    boot = stat(v[idx], axis=1)
    a = (1.0 - level) / 2
    lo, hi = np.quantile(boot, [a, 1.0 - a])
    return float(lo), float(hi)


def _suite(ep: Episode) -> str:
    return ep.scenario.split("/")[0] if ep.scenario else ep.world_set


def _variant(ep: Episode) -> str:
    parts = ep.scenario.split("/")
    return parts[1] if len(parts) > 1 else ""


def _p5(a, axis=None):
    return np.percentile(a, 5, axis=axis)


@dataclass(frozen=True)
class SafetyRow:
    suite: str
    planner: str
    speed: float
    n: int
    success: int
    moving: int  # collisions with a moving obstacle
    static: int  # collisions with a static obstacle
    timeout: int
    error: int
    dist_median: float
    dist_median_ci: tuple
    dist_p5: float
    dist_p5_ci: tuple
    n_dist: int
    speed_near_median: float
    region_rate: float
    region_rate_ci: tuple
    n_region: int

    def rate(self, k: int) -> tuple[float, tuple]:
        return (k / self.n if self.n else float("nan")), wilson(k, self.n)


def safety_rows(results: Results) -> list[SafetyRow]:
    groups: dict[tuple, list[Episode]] = defaultdict(list)
    for e in results.episodes:
        groups[(_suite(e), e.planner, e.speed)].append(e)
    from barn_eval.results.figures.style import table_order

    order = {p: i for i, p in enumerate(table_order(results.planner_names))}
    rows = []
    for (suite, planner, speed), eps in sorted(groups.items(), key=lambda kv: (
            SUITE_ORDER.index(kv[0][0]) if kv[0][0] in SUITE_ORDER else 9, kv[0][0], order[kv[0][1]], kv[0][2])):
        st = [e.status for e in eps]
        dist = np.array([e.min_moving_dist_m for e in eps if e.status != "error"], dtype=float)
        dist = dist[np.isfinite(dist)]
        near = np.array([e.speed_at_nearest_mps for e in eps if e.status != "error"], dtype=float)
        near = near[np.isfinite(near)]
        reg = np.array([e.region_change_rate for e in eps], dtype=float)
        reg = reg[np.isfinite(reg)]
        rows.append(SafetyRow(
            suite, planner, speed, len(eps), st.count("success"),
            sum(e.status == "collision" and e.contact == "moving" for e in eps),
            sum(e.status == "collision" and e.contact != "moving" for e in eps),
            st.count("timeout"), st.count("error"),
            float(np.median(dist)) if len(dist) else float("nan"), bootstrap_stat_ci(dist, np.median),
            float(_p5(dist)) if len(dist) else float("nan"), bootstrap_stat_ci(dist, _p5), len(dist),
            float(np.median(near)) if len(near) else float("nan"),
            float(np.mean(reg)) if len(reg) else float("nan"), bootstrap_stat_ci(reg, np.mean), len(reg),
        ))
    return rows


def _pct(x: float, ci=None) -> str:
    if not math.isfinite(x):
        return DASH
    s = f"{100 * x:.1f}%"
    if ci and all(math.isfinite(c) for c in ci):
        s += f" [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"
    return s


def fmt_num(x: float, ci=None, nd: int = 2) -> str:
    if not math.isfinite(x):
        return DASH
    s = f"{x:.{nd}f}"
    if ci and all(math.isfinite(c) for c in ci):
        s += f" [{ci[0]:.{nd}f}, {ci[1]:.{nd}f}]"
    return s


def _provenance(results: Results) -> list[str]:
    lines = []
    for d, meta in zip(results.dirs, results.runs):
        c = meta["config"]
        ws = meta["world_set"]
        lines.append(f"- `{Path(d).name}`: protocol `{c['protocol']}`, {len(c['worlds'])} instances of "
                     f"`{ws['name']}` (set hash `{ws['hash'][:12]}`), {c['runs']} run(s), speeds "
                     f"{', '.join(map(str, c['speeds']))} m/s, simulator profile `{profile_text(c)}`, "
                     f"timeout {c['timeout_s']:g} s, seed {c['seed']}.")
    return lines


def _variant_table(results: Results, suite: str) -> list[str]:
    eps = [e for e in results.episodes if _suite(e) == suite]
    variants = sorted({_variant(e) for e in eps})
    if len(variants) < 2:
        return []
    from barn_eval.results.figures.style import table_order

    cells: dict[tuple, list] = defaultdict(lambda: [0, 0, 0])
    for e in eps:
        c = cells[(e.planner, e.speed, _variant(e))]
        c[0] += e.status == "collision" and e.contact == "moving"
        c[1] += e.status == "success"
        c[2] += 1
    out = ["", f"Per variant ({suite}): moving-obstacle collisions / successes / instances.", "",
           "| Planner | Speed | " + " | ".join(variants) + " |", "|---|---|" + "---|" * len(variants)]
    for p in table_order({e.planner for e in eps}):
        for s in sorted({e.speed for e in eps}):
            row = [p, f"{speed_text(s)} m/s"]
            for v in variants:
                k, ok, n = cells.get((p, s, v), (0, 0, 0))
                row.append(f"{k} / {ok} / {n}" if n else DASH)
            out.append("| " + " | ".join(row) + " |")
    return out


def _pair_lines(results: Results) -> list[str]:
    a, b = PAIR
    by = {(e.planner, e.speed, e.world_set, e.world, e.run): e for e in results.episodes}
    out = []
    for suite in SUITE_ORDER:
        for s in sorted(results.speeds):
            ka = [k for k in by if k[0] == a and k[1] == s and _suite(by[k]) == suite]
            pairs = [(by[k], by.get((b, *k[1:]))) for k in ka]
            pairs = [(x, y) for x, y in pairs if y is not None]
            if not pairs:
                continue
            hit = lambda e: e.status == "collision" and e.contact == "moving"  # noqa: E731
            a_only = sum(hit(x) and not hit(y) for x, y in pairs)
            b_only = sum(hit(y) and not hit(x) for x, y in pairs)
            d = np.array([x.region_change_rate - y.region_change_rate for x, y in pairs], dtype=float)
            d = d[np.isfinite(d)]
            dm = float(np.mean(d)) if len(d) else float("nan")
            out.append(f"| {suite} | {speed_text(s)} m/s | {len(pairs)} | {sum(hit(x) for x, _ in pairs)} | "
                       f"{sum(hit(y) for _, y in pairs)} | {a_only} | {b_only} | {mcnemar_exact(a_only, b_only):.3g} | "
                       f"{fmt_num(dm, bootstrap_stat_ci(d, np.mean), 3) if len(d) else DASH} |")
    if not out:
        return []
    return ["", f"## {a} against {b} (same instances)", "",
            "Moving-obstacle collisions of each on the same instances, the discordant pairs and the exact "
            "McNemar p-value; the difference of the marked region's mean change rate (A - B) with a bootstrap "
            "95 % interval over instances.", "",
            f"| Suite | Speed | Instances | {a} moving coll. | {b} moving coll. | {a} only | {b} only | "
            f"McNemar p | region v_c A - B [95% CI] |", "|---|---|---|---|---|---|---|---|---|", *out]


def table_md(results: Results) -> str:
    rows = safety_rows(results)
    out = ["# Unexpected obstacles (scenario protocols)", "", *_provenance(results), "",
           "## Unexpected obstacles", "",
           "Per planner and speed, over the scenario instances of each suite: SR (success), collisions with a "
           "moving and with a static obstacle, timeouts (TO), planner errors (Err), the minimum distance from "
           "the robot's body to any moving obstacle (median and 5th percentile over instances; a collision "
           "counts 0 m), the robot's speed at that nearest moment (median), and the mean environment change "
           "rate v_c over the marked region (the corner; crowds: the middle of the robot's line; none in "
           "dynamic BARN). Rates: Wilson 95 % intervals; distances and v_c: bootstrap 95 % intervals over "
           "instances.", ""]
    for suite in dict.fromkeys(r.suite for r in rows):
        out += [f"### {suite}", "",
                "| Planner | Speed | N | SR [95% CI] | CR moving [95% CI] | CR static [95% CI] | TO | Err | "
                "min dist. moving, median [95% CI] (m) | 5th pct [95% CI] (m) | v at nearest (m/s) | "
                "region v_c [95% CI] |",
                "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in (r for r in rows if r.suite == suite):
            out.append(
                f"| {r.planner} | {speed_text(r.speed)} m/s | {r.n} | {_pct(*r.rate(r.success))} | "
                f"{_pct(*r.rate(r.moving))} | {_pct(*r.rate(r.static))} | {_pct(r.rate(r.timeout)[0])} | {r.error} | "
                f"{fmt_num(r.dist_median, r.dist_median_ci)} | {fmt_num(r.dist_p5, r.dist_p5_ci)} | "
                f"{fmt_num(r.speed_near_median)} | {fmt_num(r.region_rate, r.region_rate_ci, 3)} |")
        out += _variant_table(results, suite)
        out.append("")
    out += _pair_lines(results)
    out += ["", "Figures: `change_rate_env2.png` (v_c through Env2, DRL-NSUO against IPAPRec), `corner_speed.png` "
            "(speed through the corner), `trajectories_renv1.png`, `trajectories_renv3.png`. Per-row numbers: "
            "`safety.csv`.", ""]
    return "\n".join(out)


SAFETY_COLUMNS = ("suite", "planner", "speed", "instances", "sr", "sr_lo", "sr_hi", "cr_moving", "cr_moving_lo",
                  "cr_moving_hi", "cr_static", "cr_static_lo", "cr_static_hi", "to", "errors", "min_dist_median",
                  "min_dist_median_lo", "min_dist_median_hi", "min_dist_p5", "min_dist_p5_lo", "min_dist_p5_hi",
                  "speed_at_nearest_median", "region_change_rate", "region_change_rate_lo", "region_change_rate_hi")


def _f(x) -> str:
    return "" if isinstance(x, float) and not math.isfinite(x) else f"{x:.6g}" if isinstance(x, float) else str(x)


def safety_csv(results: Results) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SAFETY_COLUMNS)
    for r in safety_rows(results):
        sr, sr_ci = r.rate(r.success)
        cm, cm_ci = r.rate(r.moving)
        cs, cs_ci = r.rate(r.static)
        w.writerow([_f(v) for v in (r.suite, r.planner, speed_text(r.speed), r.n, sr, *sr_ci, cm, *cm_ci, cs, *cs_ci,
                                    r.rate(r.timeout)[0], r.error, r.dist_median, *r.dist_median_ci, r.dist_p5,
                                    *r.dist_p5_ci, r.speed_near_median, r.region_rate, *r.region_rate_ci)])
    return buf.getvalue()


def is_scenario_run(meta: dict) -> bool:
    return protocol_of(meta.get("config", {})).moving


def write_safety_report(dirs: Sequence[str | Path], out: str | Path, *, plots: bool = True) -> list[Path]:
    results = load_results(dirs)
    bad = [str(d) for d, m in zip(results.dirs, results.runs) if not is_scenario_run(m)]
    if bad:
        raise BenchmarkError(f"{', '.join(bad)}: not a scenario protocol's benchmark ({', '.join(n for n in protocol_names() if protocol_of({'protocol': n}).moving)}); "
                             f"report the static protocols separately")
    out = Path(out)
    written = write_texts(out, {"table.md": table_md(results), "safety.csv": safety_csv(results)})
    if plots:
        from barn_eval.results.figures.safety_plots import (
            _corner_traces,
            plot_change_rate_env2,
            plot_corner_speed,
            plot_trajectories,
        )

        traces, folder = _corner_traces(results)
        for p in (plot_change_rate_env2(results, traces, out), plot_corner_speed(results, traces, out)):
            if p is not None:
                written.append(p)
        if folder is not None:
            for v in ("renv1", "renv3"):
                p = plot_trajectories(results, traces, folder, v, out)
                if p is not None:
                    written.append(p)
    return written
