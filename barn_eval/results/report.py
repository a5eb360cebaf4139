"""Results tables: table.md, table.tex (the paper's Table I layout), table.csv, and the
per-world and paired breakdowns, each measured planner beside the paper's reported row.

Numbers come from :mod:`barn_eval.results.scoring`; the paper's numbers from
:mod:`barn_eval.results.paper_table`. Everything written is a pure function of the
episode files (no timestamps), so ``make results`` reproduces it byte for byte.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

from barn_eval import protocol as P
from barn_eval.bench.config import profile_text
from barn_eval.results.paper_table import (  # speed_text: also used by plots.py
    PAPER_ROWS,
    PAPER_SPEEDS,
    method_name,
    paper_note,
    paper_row,
    speed_text,
)
from barn_eval.results.planner_meta import planner_meta
from barn_eval.results.scoring import (
    Results,
    Summary,
    load_results,
    paired,
    per_world,
    summarize,
    write_texts,
)

NOT_RUN = "not run"
FOCUS_PLANNER = "drl_nsuo"  # table.md lists its paired comparisons (the paper's method); paired.csv has all
PAPER_ONLY = "paper (not run here)"
DASH = "—"


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%" if math.isfinite(x) else DASH


def _num(x: float, nd: int = 4) -> str:
    return f"{x:.{nd}f}" if math.isfinite(x) else DASH


def _ci(lo_hi, pct=False) -> str:
    lo, hi = lo_hi
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return ""
    return f" [{100 * lo:.1f}, {100 * hi:.1f}]" if pct else f" [{lo:.3f}, {hi:.3f}]"


def _yn(v) -> str:
    return DASH if v is None else ("Yes" if v else "No")


def _speed_label(s: float) -> str:
    return f"{speed_text(s)} m/s"


class _Table:
    """The rows of Table I: per method, the paper row and the measured row (or 'not run')."""

    def __init__(self, results: Results):
        self.results = results
        self.summ = {(s.planner, s.speed): s for s in summarize(results)}
        self.speeds = sorted(set(PAPER_SPEEDS) | set(results.speeds))
        measured = results.planner_names
        by_method: dict[str, list[str]] = {}
        for p in measured:
            by_method.setdefault(method_name(p), []).append(p)
        self.rows = []  # (method, source, planner or None)
        for pr in PAPER_ROWS:
            planners = by_method.pop(pr.method, [])
            # a paper method not run here is one paper-only row, marked "not run"
            self.rows.append((pr.method, "paper" if planners else PAPER_ONLY, None))
            self.rows += [(pr.method, "barn-eval", p) for p in planners]
        for method, planners in sorted(by_method.items()):
            self.rows += [(method, "barn-eval", p) for p in planners]

    def flags(self, method: str, planner: str | None) -> tuple:
        if planner is not None:
            m = self.results.planners.get(planner, {})
            if "learned" in m:  # class attributes, known even when the planner failed to load
                return m.get("learned"), m.get("uses_global_path")
        pr = paper_row(method)
        return (pr.drl, pr.global_path) if pr else (None, None)

    def cell(self, method: str, source: str, planner: str | None, speed: float):
        """(metric, sr, cr, to, err, mean AT / OT of the successes) as fractions, or None; err and AT / OT
        are None in a paper row (the paper reports neither)."""
        if source in ("paper", PAPER_ONLY):
            c = paper_row(method).cells.get(speed)
            return None if c is None else (c.metric, c.sr / 100, c.cr / 100, c.to / 100, None, None)
        if planner is None:
            return None
        s = self.summ.get((planner, speed))
        if s is None:
            return None
        r = s.rates
        return (s.score, r["success"].value, r["collision"].value, r["timeout"].value, r["error"].value,
                s.mean_at_ot_success)

    def saturated(self) -> list[str]:
        """The measured rows whose every success is at most SCORE_CLIP_LOW x OT, as 'label at S m/s'."""
        out = []
        for method, source, planner in self.rows:
            for s in self.speeds:
                m = self.summ.get((planner, s)) if source == "barn-eval" else None
                if m is not None and m.saturated:
                    out.append(f"{self.label(method, source, planner)} at {_speed_label(s)}")
        return out

    def label(self, method: str, source: str, planner: str | None) -> str:
        if source == "paper":
            return f"{method} (paper)"
        if source == PAPER_ONLY:
            return f"{method} (paper; {NOT_RUN} here)"
        if planner is not None and (trained := planner_meta(planner).trained_profile):
            return f"{method} (barn-eval, {trained}-trained)"
        return f"{method} (barn-eval)" if method != planner else f"{planner} (barn-eval)"


def saturation_note(t: _Table) -> str:
    """The note under Table I: what AT / OT is, and when (and where here) the Metric saturates at SR / 2."""
    lo, hi = P.SCORE_CLIP_LOW, P.SCORE_CLIP_HIGH
    sat = t.saturated()
    return (f"AT / OT: the mean, over the successes, of the episode time AT over the optimal time OT (reference "
            f"path / maximal speed); not in the paper. It can be below 1: a run succeeds on entering the "
            f"{P.SUCCESS_RADIUS:g} m goal radius, short of the reference path's end. The Metric saturates at "
            f"SR / {lo:g}: the score clips AT to [{lo:g} OT, {hi:g} OT], so every success faster than {lo:g} OT scores {1 / lo:g}, and when all "
            f"successes are that fast Metric = SR / {lo:g} exactly, however fast they were. "
            + (f"Saturated here (every success within {lo:g} OT): {'; '.join(sat)}." if sat
               else f"No measured row here is saturated (each has a success slower than {lo:g} OT)."))


def _provenance(results: Results) -> list[str]:
    """One line per benchmark folder: its protocol, worlds and runs, and how it was set up (from run.json).

    Only what decides the numbers: when, where, at which commit and how fast it ran is in the folder's
    sessions.json, not here, so a rerun of the same configuration writes the same table byte for byte."""
    lines = []
    counts = results.counts or [(0, 0, [])] * len(results.runs)
    for d, meta, (have, want, missing) in zip(results.dirs, results.runs, counts):
        c = meta["config"]
        ws = meta["world_set"]
        line = (
            f"- `{Path(d).name}`: protocol `{c['protocol']}`, {len(c['worlds'])} worlds of `{ws['name']}` "
            f"(set hash `{ws['hash'][:12]}`), {c['runs']} run(s), speeds {', '.join(map(str, c['speeds']))} m/s, "
            f"simulator profile `{profile_text(c)}`, rules `{c.get('rules') or 'paper'}`, LiDAR `{c['lidar']}`, "
            f"clock `{c['clock_start']}`, seed {c['seed']}; "
            f"how and when it ran: `{Path(d).name}/sessions.json`."
        )
        if want and have < want:  # which planners and speeds, against run.json's planners x speeds x worlds x runs
            per = len(c["worlds"]) * c["runs"]
            what = "; ".join(missing) if missing else "the counts per planner and speed add up (duplicates?)"
            line += (f" **Incomplete: {have} of {want} episodes** ({per} per planner and speed: "
                     f"{len(c['worlds'])} worlds x {c['runs']} run(s)); missing: {what}. Finish it with "
                     f"`barn-eval benchmark ... --out {Path(d).name} --resume`.")
        lines.append(line)
    return lines


def table_md(results: Results) -> str:
    t = _Table(results)
    profiles = sorted({profile_text(m["config"]) for m in results.runs})
    out = [f"# BARN benchmark results (simulator profile {', '.join(f'`{p}`' for p in profiles)})", ""]
    out += [
        f"Score: the paper's, mean over episodes of 1[success] OT / clip(AT, {P.SCORE_CLIP_LOW:g} OT, "
        f"{P.SCORE_CLIP_HIGH:g} OT) with OT = reference path / the run's maximal speed "
        f"(metric version `{P.METRIC_VERSION}`). SR, CR, TO: success, collision, timeout rates; "
        "Err: episodes ended by a planner error (raised, NaN, over budget, failed to load).",
        "",
        *_provenance(results),
        "",
        "## Table I (the paper's layout; paper rows as reported, barn-eval rows measured here)",
        "",
    ]
    head = ["Method"]
    for s in t.speeds:
        lab = _speed_label(s)
        head += [f"{lab} Metric", "SR", "CR", "TO", "Err", "AT/OT"]
    head += ["DRL-based", "Global path"]
    out.append("| " + " | ".join(head) + " |")
    out.append("|" + "---|" * len(head))
    for method, source, planner in t.rows:
        cells = [t.label(method, source, planner)]
        for s in t.speeds:
            c = t.cell(method, source, planner, s)
            if c is None:
                cells += [DASH] * 6
            else:
                cells += [_num(c[0]), _pct(c[1]), _pct(c[2]), _pct(c[3]), DASH if c[4] is None else _pct(c[4]),
                          DASH if c[5] is None else _num(c[5], 2)]
        drl, gp = t.flags(method, planner)
        cells += [_yn(drl), _yn(gp)]
        out.append("| " + " | ".join(cells) + " |")
    out += ["", saturation_note(t), "", paper_note(m["world_set"]["name"] for m in results.runs), ""]

    out += ["## Measured, with 95 % intervals", "",
            "Metric: bootstrap over worlds (10,000 resamples, fixed random state); rates: Wilson (with several "
            "runs per world, on the worlds' effective sample size: runs of one world are not independent). "
            f"Challenge score: OT = path / {P.CHALLENGE_OPTIMAL_SPEED:g} m/s.", "",
            "| Planner | Speed | Episodes | Metric [95% CI] | SR [95% CI] | CR [95% CI] | TO [95% CI] | Errors | "
            "Challenge score [95% CI] | Mean success time (s) | Mean AT / OT of successes | act() ms |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summarize(results):
        r = s.rates
        out.append(
            f"| {s.planner} | {_speed_label(s.speed)} | {s.n} ({s.n_worlds} worlds x {s.runs_per_world}) | "
            f"{_num(s.score)}{_ci(s.score_ci)} | {_pct(r['success'].value)}{_ci(r['success'].ci, True)} | "
            f"{_pct(r['collision'].value)}{_ci(r['collision'].ci, True)} | "
            f"{_pct(r['timeout'].value)}{_ci(r['timeout'].ci, True)} | {r['error'].k} | "
            f"{_num(s.score_challenge)}{_ci(s.score_challenge_ci)} | {_num(s.mean_time_success_s, 1)} | "
            f"{_num(s.mean_at_ot_success, 2)} | {_num(s.planner_ms_mean, 2)} |"
        )
    pairs = paired(results)
    focus = [p for p in pairs if FOCUS_PLANNER in (p.a, p.b)]
    if pairs:
        scope = (f"{FOCUS_PLANNER} against each other planner (every pair: `paired.csv`)"
                 if focus and len(focus) < len(pairs) else "every pair")
        out += ["", "## Paired comparisons (same worlds, runs and speed)", "",
                f"{scope[0].upper()}{scope[1:]}: score difference A - B with a bootstrap 95 % interval over worlds; "
                "successes of one planner where the other failed; exact McNemar p-value on those discordant pairs.",
                "",
                "| Speed | A | B | Episodes | Score A - B [95% CI] | A only succeeded | B only succeeded | McNemar p |",
                "|---|---|---|---|---|---|---|---|"]
        for p in focus or pairs:
            out.append(f"| {_speed_label(p.speed)} | {p.a} | {p.b} | {p.n} | {p.mean_diff:+.4f}{_ci(p.diff_ci)} | "
                       f"{p.a_only_success} | {p.b_only_success} | {p.p_mcnemar:.3g} |")
    errs = [s for s in summarize(results) if s.rates["error"].k]
    if errs:
        out += ["", "## Errors", ""]
        for s in errs:
            out.append(f"- {s.planner} at {_speed_label(s.speed)}: {s.rates['error'].k} episodes; "
                       + "; ".join(f"`{e}`" for e in s.error_examples))
    out += ["", "Per-world results: `per_world.csv`; paired comparisons: `paired.csv`.", ""]
    return "\n".join(out)


def _tex_escape(s: str) -> str:
    return s.replace("\\", "\\textbackslash{}").replace("%", "\\%").replace("_", "\\_").replace("&", "\\&")


def table_tex(results: Results) -> str:
    t = _Table(results)
    ns = len(t.speeds)
    cols = "l|" + "|".join(["ccccc"] * ns) + "|c|c"
    lines = [
        "% Generated by barn-eval report; the paper's Table I layout, paper rows as reported.",
        "\\begin{table*}[tb]",
        "\\centering",
        "\\caption{Comparison of different methods on BARN worlds at two speed settings "
        "(paper: as reported; barn-eval: measured).}",
        f"\\begin{{tabular}}{{{cols}}}",
        "\\hline",
        "Method & " + " & ".join(f"\\multicolumn{{5}}{{c|}}{{Speed: {speed_text(s)} m/s}}" for s in t.speeds)
        + " & DRL-based & Use Global Path \\\\",
        " & " + " & ".join(["Metric($\\uparrow$) & SR ($\\uparrow$) & CR ($\\downarrow$) & TO ($\\downarrow$) & AT/OT"] * ns)
        + " & & \\\\",
        "\\hline",
    ]
    errors = []
    for method, source, planner in t.rows:
        cells = [_tex_escape(t.label(method, source, planner))]
        for s in t.speeds:
            c = t.cell(method, source, planner, s)
            if c is None:
                cells += ["--"] * 5
            else:
                cells += [_num(c[0]), _tex_escape(_pct(c[1])), _tex_escape(_pct(c[2])), _tex_escape(_pct(c[3])),
                          "--" if c[5] is None else _num(c[5], 2).replace(DASH, "--")]
                if c[4]:
                    errors.append(f"{_tex_escape(method)} at {speed_text(s)} m/s: {_tex_escape(_pct(c[4]))}")
        drl, gp = t.flags(method, planner)
        cells += [_yn(drl).replace(DASH, "--"), _yn(gp).replace(DASH, "--")]
        lines.append(" & ".join(cells) + " \\\\")
    lines += ["\\hline", "\\end{tabular}", "", "\\begin{minipage}{\\linewidth}", "\\vspace{3pt}", "\\footnotesize",
              _tex_escape(saturation_note(t)), "",
              _tex_escape(paper_note(m["world_set"]["name"] for m in results.runs))]
    if errors:
        lines.append(" Episodes ended by planner errors (counted in none of SR, CR, TO): " + "; ".join(errors) + ".")
    lines += ["\\end{minipage}", "\\end{table*}", ""]
    return "\n".join(lines)


CSV_COLUMNS = ("method", "planner", "source", "speed", "episodes", "metric", "metric_lo", "metric_hi", "sr", "sr_lo",
               "sr_hi", "cr", "cr_lo", "cr_hi", "to", "to_lo", "to_hi", "err", "score_challenge", "at_ot_success",
               "drl_based", "global_path")


def _f(x) -> str:
    if x is None:
        return ""
    return "" if isinstance(x, float) and not math.isfinite(x) else f"{x:.6g}" if isinstance(x, float) else str(x)


def table_csv(results: Results) -> str:
    t = _Table(results)
    summ: dict[tuple, Summary] = t.summ
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for method, source, planner in t.rows:
        drl, gp = t.flags(method, planner)
        for s in t.speeds:
            row = {"method": method, "planner": planner or "", "source": source, "speed": speed_text(s),
                   "drl_based": _yn(drl), "global_path": _yn(gp)}
            if source in ("paper", PAPER_ONLY):
                c = t.cell(method, source, planner, s)
                if c is None:
                    continue
                row.update(metric=c[0], sr=c[1], cr=c[2], to=c[3])
            elif planner is not None and (planner, s) in summ:
                m = summ[(planner, s)]
                r = m.rates
                row.update(episodes=m.n, metric=m.score, metric_lo=m.score_ci[0], metric_hi=m.score_ci[1],
                           sr=r["success"].value, sr_lo=r["success"].ci[0], sr_hi=r["success"].ci[1],
                           cr=r["collision"].value, cr_lo=r["collision"].ci[0], cr_hi=r["collision"].ci[1],
                           to=r["timeout"].value, to_lo=r["timeout"].ci[0], to_hi=r["timeout"].ci[1],
                           err=r["error"].value, score_challenge=m.score_challenge,
                           at_ot_success=m.mean_at_ot_success)
            else:
                continue
            w.writerow([_f(row.get(c)) for c in CSV_COLUMNS])
    return buf.getvalue()


def per_world_csv(results: Results) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["planner", "speed", "world_set", "world", "runs", "successes", "collisions", "timeouts", "errors",
                "mean_score"])
    for r in per_world(results):
        w.writerow([r.planner, speed_text(r.speed), r.world_set, r.world, r.runs, r.successes, r.collisions, r.timeouts,
                    r.errors, f"{r.mean_score:.6g}"])
    return buf.getvalue()


def paired_csv(results: Results) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["speed", "a", "b", "episodes", "score_diff", "score_diff_lo", "score_diff_hi", "a_only_success",
                "b_only_success", "p_mcnemar"])
    for p in paired(results):
        w.writerow([speed_text(p.speed), p.a, p.b, p.n, f"{p.mean_diff:.6g}", f"{p.diff_ci[0]:.6g}",
                    f"{p.diff_ci[1]:.6g}", p.a_only_success, p.b_only_success, f"{p.p_mcnemar:.6g}"])
    return buf.getvalue()


def write_report(dirs: Sequence[str | Path], out: str | Path = "results", *, plots: bool = True) -> list[Path]:
    """Score the benchmark folders ``dirs`` and write tables (and plots) into ``out``."""
    results = load_results(dirs)
    out = Path(out)
    written = write_texts(out, {
        "table.md": table_md(results),
        "table.tex": table_tex(results),
        "table.csv": table_csv(results),
        "per_world.csv": per_world_csv(results),
        "paired.csv": paired_csv(results),
    })
    if plots:
        from barn_eval.results.figures.plots import make_plots

        written += make_plots(results, out)
    from barn_eval.results.html_report import write_index_html

    written.append(write_index_html(results, out, written))
    return written
