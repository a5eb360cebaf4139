"""Reports: tables reproduced from a committed episode file, paper rows beside measured ones, plots."""

import csv
import json
import struct
from pathlib import Path

import pytest

from barn_eval import protocol as P
from barn_eval.bench.config import EpisodeKey
from barn_eval.bench.files import write_episode_file
from barn_eval.bench.worker import make_row
from barn_eval.results.paper_table import PAPER_ROWS
from barn_eval.results.report import write_report

ROOT = Path(__file__).resolve().parent.parent
FIXTURE = ROOT / "tests" / "fixtures" / "results_small"
TABLES = ("table.md", "table.tex", "table.csv", "per_world.csv", "paired.csv")


def test_committed_fixture_reproduces_its_tables_byte_for_byte(tmp_path):
    write_report([FIXTURE], tmp_path, plots=False)
    for name in TABLES:
        assert (tmp_path / name).read_bytes() == (FIXTURE / "expected" / name).read_bytes(), name


def test_fixture_table_numbers_equal_a_hand_count(tmp_path):
    write_report([FIXTURE], tmp_path, plots=False)
    with open(FIXTURE / "episodes.csv", newline="") as f:
        eps = list(csv.DictReader(f))
    with open(tmp_path / "table.csv", newline="") as f:
        table = {(r["planner"], r["speed"]): r for r in csv.DictReader(f) if r["source"] == "barn-eval"}
    for (planner, speed), row in table.items():
        mine = [e for e in eps if e["planner"] == planner and e["speed"] == speed]
        n = len(mine)
        assert int(row["episodes"]) == n
        for status, col in (("success", "sr"), ("collision", "cr"), ("timeout", "to")):
            assert float(row[col]) == pytest.approx(sum(e["status"] == status for e in mine) / n, abs=1e-6)
        # the paper score recomputed by hand: OT / clip(AT, 2 OT, 8 OT) for successes
        hand = 0.0
        for e in mine:
            if e["status"] == "success":
                ot = float(e["ref_path_m"]) / float(e["speed"])
                hand += ot / min(max(float(e["time_s"]), 2 * ot), 8 * ot)
        assert float(row["metric"]) == pytest.approx(hand / n, abs=1e-6)


def _hand_dir(d: Path):
    """dwa and ipaprec on 4 worlds at 0.5 m/s: dwa 2 successes (AT = 2 OT and 4 OT), 1 collision, 1 timeout."""
    rows = []
    spec = {"dwa": [("success", 20.0), ("success", 40.0), ("collision", 5.0), ("timeout", 100.0)],
            "ipaprec": [("success", 80.0), ("collision", 3.0), ("collision", 3.0), ("error", float("nan"))]}
    for planner, outcomes in spec.items():
        for w, (status, t) in enumerate(outcomes):
            rows.append(make_row(EpisodeKey(planner, 0.5, "hand", w, 0), w, 5.0, status=status, time_s=t,
                                 distance_m=1.0, min_clearance_m=0.1, mean_change_rate=1.0, planner_ms_mean=1.0,
                                 error="boom" if status == "error" else ""))
    d.mkdir()
    write_episode_file(d / "episodes.csv", rows)
    meta = {"metric_version": P.METRIC_VERSION,
            "config": {"protocol": "paper", "worlds": [0, 1, 2, 3], "runs": 1, "speeds": [0.5], "lidar": "paper",
                       "clock_start": "zero", "seed": 0},
            "world_set": {"name": "hand", "hash": "0" * 64},
            "planners": {"dwa": {"ok": True, "learned": False, "uses_global_path": True},
                         "ipaprec": {"ok": True, "learned": True, "uses_global_path": False}},
            "history": [{"git_commit": "abc"}]}
    (d / "run.json").write_text(json.dumps(meta))


def test_paper_rows_beside_measured_ones_and_paper_only_rows(tmp_path):
    _hand_dir(tmp_path / "hand")
    write_report([tmp_path / "hand"], tmp_path / "out", plots=False)
    with open(tmp_path / "out" / "table.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    order = [(r["method"], r["source"], r["speed"]) for r in rows]
    i = order.index(("DWA", "paper", "0.5"))
    assert order[i + 2] == ("DWA", "barn-eval", "0.5")  # paper 0.5, paper 1.0, then measured
    dwa = rows[i + 2]
    # OT = 10 s; scores 10/20, 10/40, 0, 0 -> mean 0.1875; SR 50 %, CR 25 %, TO 25 %
    assert (float(dwa["metric"]), float(dwa["sr"]), float(dwa["cr"]), float(dwa["to"])) == (0.1875, 0.5, 0.25, 0.25)
    assert dwa["drl_based"] == "No" and dwa["global_path"] == "Yes"
    sources = {(r["method"], r["source"]) for r in rows}
    assert ("E2E", "paper (not run here)") in sources and ("DRL-VO", "paper (not run here)") in sources
    assert ("IPAPRec", "barn-eval") in sources and not any(m == "IPAPRec" and s != "barn-eval" for m, s in sources)
    ip = next(r for r in rows if r["method"] == "IPAPRec")
    assert float(ip["err"]) == 0.25 and float(ip["metric"]) == pytest.approx(10 / 80 / 4)
    for pr in PAPER_ROWS:  # every paper number appears exactly as printed
        for speed, c in pr.cells.items():
            r = next(r for r in rows if r["method"] == pr.method and r["source"].startswith("paper")
                     and float(r["speed"]) == speed)
            assert (float(r["metric"]), 100 * float(r["sr"]), 100 * float(r["cr"]), 100 * float(r["to"])) == \
                pytest.approx((c.metric, c.sr, c.cr, c.to))
    md = (tmp_path / "out" / "table.md").read_text()
    assert "| DWA (barn-eval) | 0.1875 | 50.0% | 25.0% | 25.0% | 0.0% |" in md
    assert "| E2E (paper; not run here) | 0.2520 | 53.0% | 42.0% | 5.0% |" in md
    tex = (tmp_path / "out" / "table.tex").read_text()
    assert "DWA (paper) & 0.2354 & 55.0\\% & 9.0\\% & 36.0\\% & -- & 0.2070 & 43.0\\% & 26.0\\% & 31.0\\% & -- & No & Yes" in tex
    assert "IPAPRec at 0.5 m/s: 25.0\\%" in tex  # errors named in the footnote


def test_mean_at_over_ot_column_and_the_saturation_note(tmp_path):
    _hand_dir(tmp_path / "hand")
    write_report([tmp_path / "hand"], tmp_path / "out", plots=False)
    with open(tmp_path / "out" / "table.csv", newline="") as f:
        rows = {r["planner"]: r for r in csv.DictReader(f) if r["source"] == "barn-eval"}
    # OT = 5 m / 0.5 m/s = 10 s. dwa: successes at 20 s and 40 s -> AT / OT (2 + 4) / 2 = 3; ipaprec: 80 s -> 8
    assert float(rows["dwa"]["at_ot_success"]) == 3.0 and float(rows["ipaprec"]["at_ot_success"]) == 8.0
    with open(tmp_path / "out" / "table.csv", newline="") as f:
        assert all(r["at_ot_success"] == "" for r in csv.DictReader(f) if r["source"] != "barn-eval")  # paper rows
    md = (tmp_path / "out" / "table.md").read_text()
    assert "| DWA (barn-eval) | 0.1875 | 50.0% | 25.0% | 25.0% | 0.0% | 3.00 |" in md
    assert "| dwa | 0.5 m/s | 4 (4 worlds x 1) |" in md and "| 30.0 | 3.00 |" in md  # the measured table
    table1 = md.split("## Table I", 1)[1].split("## Measured", 1)[0]
    assert "The Metric saturates at SR / 2" in table1 and "every success faster than 2 OT scores 0.5" in table1
    assert "No measured row here is saturated" in table1  # dwa's 40 s success is slower than 2 OT
    tex = (tmp_path / "out" / "table.tex").read_text()
    assert "DWA (barn-eval) & 0.1875 & 50.0\\% & 25.0\\% & 25.0\\% & 3.00" in tex and "saturates at SR / 2" in tex
    # the fixture: every DWA success is within 2 OT, so its Metric is exactly SR / 2 and the note names it
    write_report([FIXTURE], tmp_path / "fx", plots=False)
    fx = (tmp_path / "fx" / "table.md").read_text()
    assert "Saturated here (every success within 2 OT): DWA (barn-eval) at 0.5 m/s; DWA (barn-eval) at 1.0 m/s." in fx


def _png_size(p: Path) -> tuple[int, int]:
    data = p.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", p
    return struct.unpack(">II", data[16:24])


@pytest.mark.slow
def test_plots_from_the_fixture(tmp_path):
    written = write_report([FIXTURE], tmp_path, plots=True)
    names = {p.name for p in written}
    expect = {"rates.png", "success_vs_difficulty_0.5.png", "success_vs_difficulty_1.0.png",
              "trajectories_world_207.png", "change_rate_world_207.png"}
    assert expect <= names
    for n in expect:
        w, h = _png_size(tmp_path / n)
        assert w > 300 and h > 200


@pytest.mark.parametrize("src,out", [("results/paper", "results"), ("results/gazebo/paper", "results/gazebo"),
                                     ("results/generated/paper", "results/generated"),
                                     ("results/generated/all300", "results/generated/all300/report")])
@pytest.mark.slow
def test_make_results_reproduces_the_committed_tables(tmp_path, src, out):
    """`make results` (barn-eval report SRC --out OUT for each committed run): the committed tables follow
    from the committed episode files."""
    src, out = ROOT / src, ROOT / out
    if not (src / "episodes.csv").is_file() or not (out / "table.md").is_file():
        pytest.skip(f"no committed {src.relative_to(ROOT)} yet")
    write_report([src], tmp_path, plots=False)
    for name in ("table.md", "table.tex", "table.csv"):
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes(), name
