"""One output-exists rule (issue 12): report, worlds show and run --png refuse an existing output and
--force replaces it; report never writes into the repository's results/ without --force."""

from pathlib import Path

import pytest

from barn_eval.cli import main

ROOT = Path(__file__).resolve().parent.parent
FIXTURE = ROOT / "tests" / "fixtures" / "results_small"


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_report_refuses_a_folder_holding_a_report_and_force_replaces_it(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["report", str(FIXTURE), "--out", str(out), "--no-plots"]) == 0
    before = (out / "table.md").read_bytes()
    (out / "table.md").write_text("stale")
    assert main(["report", str(FIXTURE), "--out", str(out), "--no-plots"]) == 2
    assert "already holds a report" in _one_line_error(capsys) and (out / "table.md").read_text() == "stale"
    assert main(["report", str(FIXTURE), "--out", str(out), "--no-plots", "--force"]) == 0
    assert (out / "table.md").read_bytes() == before
    # --compare-profiles: its own file (profiles.md) is the marker
    (tmp_path / "p").mkdir()
    (tmp_path / "p" / "profiles.md").write_text("old")
    assert main(["report", "--compare-profiles", str(FIXTURE), str(FIXTURE), "--out", str(tmp_path / "p")]) == 2
    assert "profiles.md); pass --force" in _one_line_error(capsys)


@pytest.mark.parametrize("out", ["results", "results/gazebo", "results/../results/new_folder"])
def test_report_never_writes_into_the_repository_results_without_force(out, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    before = sorted((ROOT / "results").rglob("*"))
    assert main(["report", str(FIXTURE), "--out", out, "--no-plots"]) == 2
    assert "repository's results folder" in _one_line_error(capsys)
    assert main(["report", str(FIXTURE), "--no-plots"]) == 2  # the default --out is results
    assert sorted((ROOT / "results").rglob("*")) == before


def test_make_results_passes_force_to_every_report():
    text = (ROOT / "Makefile").read_text()
    recipe = text.split("\nresults:", 1)[1].split("\n\n", 1)[0]
    lines = [ln for ln in recipe.splitlines() if "barn-eval report" in ln]
    assert len(lines) == 5 and all(ln.rstrip().endswith("--force") for ln in lines)


def test_worlds_show_refuses_existing_pngs_and_force_replaces(tmp_path, capsys):
    f = tmp_path / "w.png"
    f.write_bytes(b"old")
    assert main(["worlds", "show", "barn300:0", "--out", str(f)]) == 2
    assert "file exists; use --force" in _one_line_error(capsys) and f.read_bytes() == b"old"
    assert main(["worlds", "show", "--world", "barn300:0", "--out", str(f), "--force"]) == 0
    assert f.read_bytes()[:4] == b"\x89PNG"
    d = tmp_path / "many"
    d.mkdir()
    (d / "barn300_001.png").write_bytes(b"old")
    assert main(["worlds", "show", "barn300:0-1", "--out", str(d)]) == 2  # nothing written: checked first
    assert "barn300_001.png: file exists" in _one_line_error(capsys) and not (d / "barn300_000.png").exists()


def test_run_png_refuses_an_existing_file_before_running(tmp_path, capsys):
    f = tmp_path / "run.png"
    f.write_bytes(b"old")
    assert main(["run", "--planner", "dwa", "--world", "barn_real_sample:1", "--speed", "0.5",
                 "--png", str(f)]) == 2
    assert "file exists; use --force" in _one_line_error(capsys) and f.read_bytes() == b"old"
