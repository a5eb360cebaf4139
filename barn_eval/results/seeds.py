"""The paper's safety claim over training seeds: DRL-NSUO against IPAPRec, every network of each.

    barn-eval seeds results/seeds/runs --out results/seeds      # make seeds writes this

The folder holds one benchmark folder per (agent, training seed, protocol):
``ROOT/<agent>/seed<N>/<protocol>/`` (``barn-eval benchmark --set AGENT.weights=...``), the protocols
being ``corner`` (the closed-corner suite) and ``paper`` (the BARN protocol). ``table.md`` gives

- per agent, seed and speed: the corner suite's moving-obstacle collisions k / n, its SR, the mean
  environment change rate over the corner region, and the paper protocol's SR and CR;
- per agent and speed, aggregated over seeds: the mean of each figure with a 95 % t interval over the
  seeds (n seeds, t with n - 1 degrees of freedom), and the pooled moving-collision rate (every
  instance of every seed) with its Wilson interval;
- DRL-NSUO against IPAPRec per speed: seed i of one against seed i of the other on the same instances,
  pooled over seeds: the discordant moving-collision pairs and the exact McNemar p-value; the mean
  paired difference of the corner change rate with a percentile-bootstrap 95 % interval; and the
  plain answer to "is DRL-NSUO's rate lower?" (lower only if the interval lies below zero / the
  McNemar test rejects at 5 % in DRL-NSUO's favour).

A pure function of the folders (fixed bootstrap state), so a rerun is byte-identical.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from barn_eval.results.paper_table import speed_text
from barn_eval.results.safety import DASH, bootstrap_stat_ci, fmt_num
from barn_eval.results.scoring import Episode, load_results, mcnemar_exact, wilson

AGENTS = ("drl_nsuo", "ipaprec")
PROTOCOLS = ("corner", "paper")
# two-sided 95 % Student t quantiles by degrees of freedom (seeds - 1)
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228}


class SeedsError(ValueError):
    """A seeds folder that cannot be read (names the folder and what is missing)."""


@dataclass(frozen=True)
class SeedRow:
    agent: str
    seed: int
    speed: float
    corner_n: int
    corner_moving: int  # collisions with a moving obstacle
    corner_sr: float
    corner_vc: float  # mean change rate over the corner region (instances where it is defined)
    paper_sr: float
    paper_cr: float


def _moving_hit(e: Episode) -> bool:
    return e.status == "collision" and e.contact == "moving"


def find_runs(root: str | Path) -> dict[tuple[str, int, str], Path]:
    """{(agent, seed, protocol): folder} under ``root`` (SeedsError if none)."""
    root = Path(root)
    out = {}
    for agent in AGENTS:
        for d in sorted((root / agent).glob("seed*")):
            m = re.fullmatch(r"seed(\d+)", d.name)
            if not m:
                continue
            for proto in PROTOCOLS:
                if (d / proto / "episodes.csv").is_file():
                    out[(agent, int(m.group(1)), proto)] = d / proto
    if not out:
        raise SeedsError(f"{root}: no <agent>/seed<N>/<protocol>/episodes.csv folders (agents {', '.join(AGENTS)}, "
                         f"protocols {', '.join(PROTOCOLS)}); run 'make seeds'")
    return out


def load(root: str | Path) -> dict[tuple[str, int, str], list[Episode]]:
    runs = find_runs(root)
    return {k: load_results([p]).episodes for k, p in runs.items()}


def seed_rows(eps: dict[tuple[str, int, str], list[Episode]]) -> list[SeedRow]:
    rows = []
    for agent in AGENTS:
        for seed in sorted({s for a, s, _ in eps if a == agent}):
            corner = eps.get((agent, seed, "corner"), [])
            paper = eps.get((agent, seed, "paper"), [])
            for speed in sorted({e.speed for e in corner + paper}):
                c = [e for e in corner if e.speed == speed]
                p = [e for e in paper if e.speed == speed]
                vc = [e.region_change_rate for e in c if math.isfinite(e.region_change_rate)]
                rows.append(SeedRow(
                    agent, seed, speed, len(c), sum(_moving_hit(e) for e in c),
                    sum(e.status == "success" for e in c) / len(c) if c else float("nan"),
                    float(np.mean(vc)) if vc else float("nan"),
                    sum(e.status == "success" for e in p) / len(p) if p else float("nan"),
                    sum(e.status == "collision" for e in p) / len(p) if p else float("nan")))
    return rows


def mean_t_interval(values) -> tuple[float, float, float]:
    """(mean, low, high): the 95 % t interval of the mean over seeds (nan bounds for one seed)."""
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if len(v) == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(v.mean())
    if len(v) < 2:
        return m, float("nan"), float("nan")
    t = T975.get(len(v) - 1, 1.96)
    half = t * float(v.std(ddof=1)) / math.sqrt(len(v))
    return m, m - half, m + half


def paired_over_seeds(eps, speed: float) -> dict:
    """DRL-NSUO seed i against IPAPRec seed i on the same corner instances, pooled over common seeds."""
    a, b = AGENTS
    seeds = sorted({s for ag, s, p in eps if ag == a and p == "corner"} & {s for ag, s, p in eps if ag == b and p == "corner"})
    only_a = only_b = n = hits_a = hits_b = 0
    diffs = []
    for s in seeds:
        ea = {(e.world_set, e.world, e.run): e for e in eps[(a, s, "corner")] if e.speed == speed}
        eb = {(e.world_set, e.world, e.run): e for e in eps[(b, s, "corner")] if e.speed == speed}
        for k in sorted(set(ea) & set(eb)):
            x, y = ea[k], eb[k]
            n += 1
            hits_a += _moving_hit(x)
            hits_b += _moving_hit(y)
            only_a += _moving_hit(x) and not _moving_hit(y)
            only_b += _moving_hit(y) and not _moving_hit(x)
            d = x.region_change_rate - y.region_change_rate
            if math.isfinite(d):
                diffs.append(d)
    d = np.asarray(diffs, dtype=float)
    ci = bootstrap_stat_ci(d, np.mean) if len(d) > 1 else (float("nan"), float("nan"))
    return {"seeds": seeds, "pairs": n, "hits_a": hits_a, "hits_b": hits_b, "only_a": only_a, "only_b": only_b,
            "p": mcnemar_exact(only_a, only_b), "dvc": float(d.mean()) if len(d) else float("nan"), "dvc_ci": ci}


def _pct(x: float) -> str:
    return DASH if not math.isfinite(x) else f"{100 * x:.1f}"


def _ci_pct(m, lo, hi) -> str:
    """A rate and its interval in %, the interval clipped to [0, 100] (a t interval of a rate can leave it)."""
    if not math.isfinite(m):
        return DASH
    if not math.isfinite(lo):
        return f"{100 * m:.1f}"
    return f"{100 * m:.1f} [{100 * max(0.0, lo):.1f}, {100 * min(1.0, hi):.1f}]"


def table_md(eps) -> str:
    rows = seed_rows(eps)
    speeds = sorted({r.speed for r in rows})
    out = ["# DRL-NSUO and IPAPRec over training seeds", "",
           "Every shipped network of each agent (seed 0: `planners/drl_nsuo/weights/AGENT.pt`; seeds 1 and up: "
           "`planners/drl_nsuo/weights/seeds/seedN/AGENT.pt`), on the closed-corner suite (`--protocol corner`, "
           "ideal profile) and the paper protocol (100 real BARN worlds). Written by `barn-eval seeds` "
           "(`make seeds`).", "",
           "## Per seed", "",
           "| agent | seed | speed | corner instances | moving-obstacle collisions | corner SR % | corner v_c | "
           "paper SR % | paper CR % |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.agent} | {r.seed} | {speed_text(r.speed)} m/s | {r.corner_n} | {r.corner_moving} / "
                   f"{r.corner_n} | {_pct(r.corner_sr)} | {fmt_num(r.corner_vc, nd=3)} | "
                   f"{_pct(r.paper_sr)} | {_pct(r.paper_cr)} |")
    out += ["", "## Aggregated over seeds", "",
            "Mean over seeds with a 95 % t interval over the seeds; the pooled moving-collision rate counts every "
            "instance of every seed (Wilson 95 %).", "",
            "| agent | speed | seeds | moving-collision rate % (mean over seeds) | pooled moving-collision rate % | "
            "corner v_c | corner SR % | paper SR % | paper CR % |", "|---|---|---|---|---|---|---|---|---|"]
    for agent in AGENTS:
        for s in speeds:
            rs = [r for r in rows if r.agent == agent and r.speed == s]
            if not rs:
                continue
            k, n = sum(r.corner_moving for r in rs), sum(r.corner_n for r in rs)
            lo, hi = wilson(k, n) if n else (math.nan, math.nan)
            vc, vc_lo, vc_hi = mean_t_interval([r.corner_vc for r in rs])
            out.append(
                f"| {agent} | {speed_text(s)} m/s | {len(rs)} | "
                f"{_ci_pct(*mean_t_interval([r.corner_moving / r.corner_n for r in rs if r.corner_n]))} | "
                f"{_ci_pct(k / n if n else math.nan, lo, hi)} ({k} / {n}) | "
                f"{fmt_num(vc, (vc_lo, vc_hi), 3)} | "
                f"{_ci_pct(*mean_t_interval([r.corner_sr for r in rs]))} | "
                f"{_ci_pct(*mean_t_interval([r.paper_sr for r in rs]))} | "
                f"{_ci_pct(*mean_t_interval([r.paper_cr for r in rs]))} |")
    a, b = AGENTS
    out += ["", f"## {a} against {b}, seed i against seed i, pooled over seeds", "",
            "Moving-obstacle collisions on the same corner instances, the discordant pairs and the exact "
            "McNemar p-value; the mean paired difference of the corner change rate (A - B) with a bootstrap "
            "95 % interval over the pooled instances. 'Lower' needs the test (p < 0.05 with fewer A-only "
            "collisions) or the interval (below 0).", "",
            f"| speed | seeds | pairs | {a} moving coll. | {b} moving coll. | {a} only | {b} only | McNemar p | "
            f"{a} collides less? | v_c A - B [95% CI] | {a} v_c lower? |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    answers = []
    for s in speeds:
        c = paired_over_seeds(eps, s)
        if not c["pairs"]:
            continue
        less = c["p"] < 0.05 and c["only_a"] < c["only_b"]
        more = c["p"] < 0.05 and c["only_a"] > c["only_b"]
        lower = math.isfinite(c["dvc_ci"][1]) and c["dvc_ci"][1] < 0
        out.append(f"| {speed_text(s)} m/s | {len(c['seeds'])} | {c['pairs']} | {c['hits_a']} | {c['hits_b']} | "
                   f"{c['only_a']} | {c['only_b']} | {c['p']:.3g} | {'yes' if less else 'no'} | "
                   f"{fmt_num(c['dvc'], c['dvc_ci'], 3)} | {'yes' if lower else 'no'} |")
        answers.append(
            f"- At {speed_text(s)} m/s: DRL-NSUO's moving-obstacle collision rate is "
            f"{'lower than' if less else 'higher than' if more else 'not shown lower than'} IPAPRec's ({c['hits_a']} against {c['hits_b']} of "
            f"{c['pairs']} paired instances, McNemar p = {c['p']:.3g}); its corner change rate is "
            f"{'lower' if lower else 'not shown lower'} (A - B = {fmt_num(c['dvc'], c['dvc_ci'], 3)}).")
    if answers:
        out += ["", "In plain words:", "", *answers]
    return "\n".join(out) + "\n"

