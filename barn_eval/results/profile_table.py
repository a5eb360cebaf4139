"""One table of the same benchmark under several simulator profiles, beside the paper's Table I.

``barn-eval report --compare-profiles DIR DIR ... --out OUT`` writes OUT/profiles.md and
OUT/profiles.csv: per planner (Table I order) and speed, SR / CR / TO as the paper reports them and
as measured under each profile, with each profile's SR interval (Wilson, over worlds' effective n
when runs repeat worlds), and the SR change of every profile against ``ideal``.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

from barn_eval.bench.config import BenchmarkError, profile_text
from barn_eval.results.paper_table import PAPER_ROWS, method_name, paper_row, speed_text
from barn_eval.results.scoring import load_results, summarize
from barn_eval.worlds.world import atomic_write_text

SR_DROP_FLAG = 5.0  # percentage points: a learned planner losing more than this under a profile is flagged


def _order(planners) -> list[str]:
    methods = [r.method for r in PAPER_ROWS]
    return sorted(planners, key=lambda p: (methods.index(method_name(p)) if method_name(p) in methods
                                           else len(methods), p))


def compare_profiles(dirs: Sequence[str | Path]) -> tuple[list[str], dict, list[str]]:
    """(profiles in the order given, {(profile, planner, speed): Summary}, planners in Table I order)."""
    profiles, cells, planners = [], {}, set()
    for d in dirs:
        res = load_results([d])
        names = {profile_text(m["config"]) for m in res.runs}
        prof = names.pop()
        if prof in profiles:
            raise BenchmarkError(f"{d}: profile {prof!r} is given twice; pass one folder per profile")
        profiles.append(prof)
        for s in summarize(res):
            cells[(prof, s.planner, s.speed)] = s
            planners.add(s.planner)
    if len(profiles) < 2:
        raise BenchmarkError("--compare-profiles needs folders of at least two profiles (e.g. a run with "
                             "--profile ideal and one with --profile gazebo)")
    return profiles, cells, _order(planners)


def _pct(x: float) -> str:
    return f"{100 * x:.1f}" if math.isfinite(x) else "-"


def profiles_md(dirs: Sequence[str | Path]) -> tuple[str, str]:
    profiles, cells, planners = compare_profiles(dirs)
    speeds = sorted({k[2] for k in cells})
    base = "ideal" if "ideal" in profiles else profiles[0]
    lines = ["# The benchmark under each simulator profile", "",
             f"SR / CR / TO in %, per planner and maximal speed; the paper's Table I (Gazebo) first. SR's 95 % "
             f"interval in brackets (Wilson). dSR: the profile's SR minus `{base}`'s, percentage points; "
             f"**bold** where a learned planner loses more than {SR_DROP_FLAG:g} points.", "",
             "Folders: " + ", ".join(f"`{p}` = `{d}`" for p, d in zip(profiles, dirs)), ""]
    head = ["Planner", "Speed", "Paper SR/CR/TO"] + [f"{p} SR/CR/TO [SR CI]" for p in profiles] + \
        [f"dSR {p}" for p in profiles if p != base]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["planner", "speed", "profile", "episodes", "sr", "cr", "to", "sr_lo", "sr_hi", "score"])
    for planner in planners:
        row = paper_row(method_name(planner))
        for speed in speeds:
            pc = row.cells.get(speed) if row else None
            paper = f"{pc.sr:g}/{pc.cr:g}/{pc.to:g}" if pc else "-"
            out = [planner, f"{speed_text(speed)} m/s", paper]
            srs = {}
            for p in profiles:
                s = cells.get((p, planner, speed))
                if s is None:
                    out.append("-")
                    continue
                r = s.rates
                lo, hi = r["success"].ci
                srs[p] = r["success"].value
                out.append(f"{_pct(r['success'].value)}/{_pct(r['collision'].value)}/{_pct(r['timeout'].value)} "
                           f"[{_pct(lo)}-{_pct(hi)}]")
                w.writerow([planner, speed, p, s.n, r["success"].value, r["collision"].value, r["timeout"].value,
                            lo, hi, s.score])
            for p in profiles:
                if p == base:
                    continue
                if p in srs and base in srs:
                    d = 100 * (srs[p] - srs[base])
                    txt = f"{d:+.1f}"
                    out.append(f"**{txt}**" if d < -SR_DROP_FLAG and _is_learned(planner) else txt)
                else:
                    out.append("-")
            lines.append("| " + " | ".join(out) + " |")
    lines.append("")
    return "\n".join(lines), buf.getvalue()


def _is_learned(planner: str) -> bool:
    from barn_eval import registry

    try:
        return bool(registry.get(planner).learned)
    except KeyError:
        return False


def write_profiles(dirs: Sequence[str | Path], out: str | Path) -> list[Path]:
    md, csv_text = profiles_md(dirs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "profiles.md", md)
    atomic_write_text(out / "profiles.csv", csv_text)
    return [out / "profiles.md", out / "profiles.csv"]
