"""index.html: written by every report, parses, holds the tables, the plots and a per-world table whose
links (all relative, to files that exist) reach the trajectory plots."""

from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import urlparse

import pytest

from barn_eval.results.html_report import markdown_to_html
from barn_eval.results.report import write_report

ROOT = Path(__file__).resolve().parent.parent
FIXTURE = ROOT / "tests" / "fixtures" / "results_small"


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tables: list[dict] = []  # {"id", "rows": [[cell text]], "links": [href]}
        self.links, self.imgs, self.external = [], [], []
        self._stack: list[dict] = []
        self._row = None
        self._cell = None
        self.open_tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag not in ("meta", "img", "br", "link"):
            self.open_tags.append(tag)
        if tag == "table":
            self._stack.append({"id": a.get("id"), "rows": [], "links": []})
        elif tag == "tr" and self._stack:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        elif tag == "a" and a.get("href"):
            self.links.append(a["href"])
            if self._stack:
                self._stack[-1]["links"].append(a["href"])
        elif tag == "img":
            self.imgs.append(a.get("src"))
        for k in ("src", "href"):
            if k in a and urlparse(a[k]).scheme:
                self.external.append(a[k])

    def handle_endtag(self, tag):
        assert self.open_tags and self.open_tags[-1] == tag, (tag, self.open_tags[-3:])
        self.open_tags.pop()
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self._stack[-1]["rows"].append(self._row)
            self._row = None
        elif tag == "table":
            self.tables.append(self._stack.pop())

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    assert page.open_tags == []
    return page


@pytest.mark.slow
def test_report_writes_an_index_that_links_tables_plots_and_trajectories(tmp_path):
    written = write_report([FIXTURE], tmp_path, plots=True)
    index = tmp_path / "index.html"
    assert index in written
    page = _parse(index)
    assert page.external == []  # nothing from the network: opens from disk
    for ref in page.links + page.imgs:
        if ref.startswith("#"):
            continue
        assert not Path(ref).is_absolute() and (tmp_path / ref).is_file(), ref
    assert {"rates.png", "trajectories_world_207.png", "success_vs_difficulty_0.5.png"} <= set(page.imgs)
    heads = [t["rows"][0] for t in page.tables]
    table1 = page.tables[[h[0] for h in heads].index("Method")]
    assert ["DWA (paper)", "0.2354", "55.0%", "9.0%", "36.0%"] == table1["rows"][1][:5]
    assert any(r[0] == "DWA (barn-eval)" for r in table1["rows"])
    assert any(h[:3] == ["Planner", "Speed", "Episodes"] for h in heads)  # the measured numbers
    pw = next(t for t in page.tables if t["id"] == "per-world")
    assert pw["rows"][1] == ["DWA", "Fast-DWA", "DWA", "Fast-DWA"]
    body = pw["rows"][2:]
    assert len(body) == 8 and all(len(r) == 2 + 4 for r in body)
    row207 = next(r for r in body if r[0].startswith("barn300:207"))
    assert "trajectories" in row207[0]
    assert pw["links"] == ["trajectories_world_207.png"]
    for f in ("table.md", "table.csv", "per_world.csv"):
        assert f in page.links
    first = index.read_bytes()
    write_report([FIXTURE], tmp_path, plots=True)
    assert index.read_bytes() == first  # no timestamp: reports reproduce byte for byte


def test_index_without_plots_still_has_the_tables(tmp_path):
    write_report([FIXTURE], tmp_path, plots=False)
    page = _parse(tmp_path / "index.html")
    assert page.imgs == [] and len(page.tables) >= 3
    assert not any(h.endswith(".png") for h in page.links)


def test_markdown_subset():
    html = markdown_to_html("# T\n\ntext `a<b` **bold**\nmore\n\n- one\n- two\n\n| a | b |\n|---|---|\n| 1 | 2 |\n")
    assert "<h2>T</h2>" in html and "<code>a&lt;b</code>" in html and "<strong>bold</strong>" in html
    assert "<p>text <code>a&lt;b</code> <strong>bold</strong> more</p>" in html
    assert "<ul>\n<li>one</li>\n<li>two</li>\n</ul>" in html
    assert "<tr><th>a</th><th>b</th></tr>\n<tr><td>1</td><td>2</td></tr>" in html


@pytest.mark.slow
def test_make_results_reproduces_the_committed_index(tmp_path):
    src, committed = ROOT / "results" / "paper", ROOT / "results" / "index.html"
    if not (src / "episodes.csv").is_file() or not committed.is_file():
        pytest.skip("no committed results/index.html yet")
    write_report([src], tmp_path, plots=True)
    assert (tmp_path / "index.html").read_bytes() == committed.read_bytes()


def test_every_table_scrolls_inside_its_own_box(tmp_path):
    """A wide table (the measured numbers) scrolls in its box instead of widening the page."""
    import re

    from barn_eval.results.html_report import CSS

    write_report([FIXTURE], tmp_path, plots=False)
    text = (tmp_path / "index.html").read_text(encoding="utf-8")
    tables = re.findall(r"<table[ >]", text)
    assert len(tables) >= 4
    assert len(re.findall(r'<div class="scroll"><table[ >]', text)) == len(tables)
    rule = re.search(r"\.scroll \{([^}]*)\}", CSS).group(1)
    assert "overflow-x: auto" in rule and "max-width: 100%" in rule
