"""``index.html`` of a report folder: one self-contained page that opens from disk in any browser.

It holds the tables of ``table.md`` (Table I beside the paper, the measured numbers with intervals,
paired comparisons), the plots (linked relatively, so the folder can be moved or zipped as a whole),
a per-world table whose rows link to the trajectory plots, and links to the CSV and LaTeX files. No
script, no style sheet or font from the network, no timestamp: a pure function of the report folder,
like the tables, so ``make results`` reproduces it byte for byte.
"""

from __future__ import annotations

import html
import re
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from barn_eval.results.scoring import Results, per_world

INDEX = "index.html"
DATA_FILES = ("table.md", "table.tex", "table.csv", "per_world.csv", "paired.csv")
STATUS_CLASS = {"success": "s", "collision": "c", "timeout": "t", "error": "e"}

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 1.5em auto;
       max-width: 1180px; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.6em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right; white-space: nowrap; }
th { background: #f0f0f0; white-space: normal; text-align: center; } td:first-child, th:first-child { text-align: left; }
tr:nth-child(even) td { background: #fafafa; }
code { background: #f3f3f3; padding: 0 3px; border-radius: 3px; font-size: 0.92em; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; }
.scroll { overflow-x: auto; max-width: 100%; }  /* a wide table scrolls in its own box, the page does not */
td.s { color: #1b5e20; } td.c { color: #b71c1c; font-weight: bold; } td.t { color: #a66a00; font-weight: bold; }
td.e { color: #555; font-style: italic; }
nav a { margin-right: 1em; }
"""

# plots: file name pattern -> caption (first match wins)
CAPTIONS = (
    (r"rates\.png", "Success (SR), collision (CR) and timeout (TO) rates per planner and speed with Wilson 95 % "
                    "intervals; the paper's Table I values as marks."),
    (r"trajectories_world_(\d+)\.png", "Every planner's path through world {0}, one map per speed; the robot's "
                                       "footprint where a run ended in contact."),
    (r"success_vs_difficulty_(.+)\.png", "Success rate against each difficulty metric at max speed {0} m/s "
                                         "(worlds in quantile bins, Wilson 95 % intervals)."),
    (r"change_rate_world_(\d+)\.png", "The environment change rate v_c = 1 + 10 (S_t+1 / S_t - 1) of two planners "
                                       "through world {0} (S: the sum of one scan's LiDAR ranges in m; v_c is "
                                       "dimensionless, 1 = scan unchanged)."),
)


def _inline(text: str) -> str:
    """Markdown inline subset of table.md: `code` and **bold**, everything else escaped."""
    parts = re.split(r"(`[^`]*`)", text)
    out = []
    for p in parts:
        if len(p) >= 2 and p.startswith("`") and p.endswith("`"):
            out.append(f"<code>{html.escape(p[1:-1])}</code>")
        else:
            out.append(re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", html.escape(p)))
    return "".join(out)


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def markdown_to_html(md: str) -> str:
    """The Markdown that report.table_md writes (headings, paragraphs, bullet lists, pipe tables) as HTML."""
    out: list[str] = []
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
        elif line.startswith("#"):
            level = min(len(line) - len(line.lstrip("#")), 6)
            level = 2 if level == 1 else level  # the page has its own <h1>
            out.append(f"<h{level}>{_inline(line.lstrip('#').strip())}</h{level}>")
            i += 1
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            body = [r for r in rows[1:] if not all(re.fullmatch(r":?-+:?", c) for c in r)]
            out.append('<div class="scroll"><table>')
            out.append("<tr>" + "".join(f"<th>{_inline(c)}</th>" for c in rows[0]) + "</tr>")
            out += ["<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in body]
            out.append("</table></div>")
        elif line.startswith("- "):
            out.append("<ul>")
            while i < len(lines) and lines[i].startswith("- "):
                out.append(f"<li>{_inline(lines[i][2:])}</li>")
                i += 1
            out.append("</ul>")
        else:
            para = []
            while i < len(lines) and lines[i].strip() and not lines[i].startswith(("#", "|", "- ")):
                para.append(lines[i].strip())
                i += 1
            out.append(f"<p>{_inline(' '.join(para))}</p>")
    return "\n".join(out)


def _caption(name: str) -> str:
    for pat, text in CAPTIONS:
        m = re.fullmatch(pat, name)
        if m:
            return text.format(*m.groups())
    return name


def _plot_order(name: str) -> tuple:
    for k, (pat, _t) in enumerate(CAPTIONS):
        if re.fullmatch(pat, name):
            return (k, name)
    return (len(CAPTIONS), name)


def per_world_html(results: Results, trajectory_pngs: dict[int, str]) -> str:
    """One row per world, one column per planner and speed (outcome and mean score); a world with a
    trajectory plot links to it."""
    from barn_eval.results.figures.plots import display_name, table_order
    from barn_eval.results.paper_table import speed_text

    rows = per_world(results)
    planners = table_order(results.planner_names)
    speeds = results.speeds
    cells: dict[tuple, dict] = defaultdict(dict)
    for r in rows:
        cells[(r.world_set, r.world)][(r.planner, r.speed)] = r
    out = ['<div class="scroll"><table id="per-world">',
           '<tr><th rowspan="2">world</th><th rowspan="2">ref. path [m]</th>'
           + "".join(f'<th colspan="{len(planners)}">max speed {speed_text(s)} m/s</th>' for s in speeds) + "</tr>",
           "<tr>" + "".join(f"<th>{html.escape(display_name(p))}</th>" for _s in speeds for p in planners) + "</tr>"]
    for (ws, w) in sorted(cells):
        ref = results.world_metrics.get((ws, w), {}).get("ref_path_m")
        png = trajectory_pngs.get(w)
        name = f"{html.escape(ws)}:{w}"
        tds = [f'<td>{name} <a href="{html.escape(png)}">trajectories</a></td>' if png else f"<td>{name}</td>",
               f"<td>{ref:.2f}</td>" if isinstance(ref, float) else "<td></td>"]
        for s in speeds:
            for p in planners:
                r = cells[(ws, w)].get((p, s))
                if r is None:
                    tds.append("<td></td>")
                    continue
                counts = {"success": r.successes, "collision": r.collisions, "timeout": r.timeouts,
                          "error": r.errors}
                main = max(counts, key=lambda k: (counts[k], k == "success"))
                if r.runs > 1:
                    text = f"{r.successes}/{r.runs} ({r.mean_score:.3f})"
                else:
                    text = f"{r.mean_score:.3f}" if main == "success" else main
                tds.append(f'<td class="{STATUS_CLASS[main]}" title="{main}, mean score {r.mean_score:.3f}">'
                           f"{html.escape(text)}</td>")
        out.append("<tr>" + "".join(tds) + "</tr>")
    out.append("</table></div>")
    return "\n".join(out)


def index_html(results: Results, out: Path, written: Sequence[Path]) -> str:
    out = Path(out)
    names = {Path(p).name for p in written if Path(p).parent.resolve() == out.resolve()}
    pngs = sorted((n for n in names if n.endswith(".png")), key=_plot_order)
    traj = {}
    for n in pngs:
        m = re.fullmatch(r"trajectories_world_(\d+)\.png", n)
        if m:
            traj[int(m.group(1))] = n
    parts = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             "<title>barn-eval report</title>", f"<style>{CSS}</style>", "</head>", "<body>",
             "<h1>barn-eval report</h1>"]
    nav = [("#tables", "tables"), ("#plots", "plots"), ("#per-world-results", "per-world results"),
           ("#files", "files")]
    parts.append("<nav>" + "".join(f'<a href="{h}">{t}</a>' for h, t in nav if pngs or h != "#plots") + "</nav>")
    md = out / "table.md"
    parts.append('<section id="tables">')
    if md.is_file():
        parts.append(markdown_to_html(md.read_text(encoding="utf-8")))
    parts.append("</section>")
    if pngs:
        parts.append('<section id="plots"><h2>Plots</h2>')
        for n in pngs:
            cap = html.escape(_caption(n))
            parts.append(f'<figure><a href="{html.escape(n)}"><img src="{html.escape(n)}" alt="{cap}"></a>'
                         f"<figcaption>{cap} <code>{html.escape(n)}</code></figcaption></figure>")
        parts.append("</section>")
    parts.append('<section id="per-world-results"><h2>Per-world results</h2>')
    parts.append("<p>Each planner in each world: the score of a success, else the outcome (collision, timeout, "
                 "error); with several runs, successes / runs and the mean score. A world with a trajectory plot "
                 "links to it.</p>")
    parts.append(per_world_html(results, traj))
    parts.append("</section>")
    files = [n for n in DATA_FILES if n in names or (out / n).is_file()]
    parts.append('<section id="files"><h2>Files</h2><ul>')
    parts += [f'<li><a href="{html.escape(n)}">{html.escape(n)}</a></li>' for n in files]
    parts.append("</ul></section>")
    parts += ["</body>", "</html>", ""]
    return "\n".join(parts)


def write_index_html(results: Results, out: str | Path, written: Sequence[Path]) -> Path:
    """Write ``out/index.html`` for the files of the report just ``written`` into ``out``; returns its path."""
    from barn_eval.worlds.world import atomic_write_text

    path = Path(out) / INDEX
    atomic_write_text(path, index_html(results, Path(out), written))
    return path
