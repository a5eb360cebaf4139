"""Issue 17, what a new user trips over: --force that deletes a user's file, an import that half-writes,
a weights error cut mid-word, a report's vague note about missing rows."""

import os
import shutil
from pathlib import Path

import pytest

from barn_eval.cli import main
from barn_eval.worlds.world import WorldSet

TESTS = Path(__file__).resolve().parent
SAMPLE = TESTS / "fixtures" / "barn_sample"


def _err(capsys, argv) -> list[str]:
    """Run the CLI, expect exit 2; the lines on stderr."""
    assert main(argv) == 2
    return capsys.readouterr().err.strip().splitlines()


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


# --------------------------------------------------------------------------- worlds generate --force
def test_generate_force_refuses_a_set_holding_a_foreign_file(tmp_path, capsys):
    out = tmp_path / "set"
    assert main(["worlds", "generate", "--count", "2", "--seed", "1", "--out", str(out)]) == 0
    (out / "notes.txt").write_text("my notes")
    before = _snapshot(out)
    lines = _err(capsys, ["worlds", "generate", "--count", "3", "--out", str(out), "--force"])
    assert len(lines) == 1 and "notes.txt" in lines[0] and "not part of the world set" in lines[0], lines
    assert _snapshot(out) == before  # the user's file kept, the set unchanged (2 worlds, seed 1)
    assert len(WorldSet.open(out)) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]  # no temporary folder left beside it
    (out / "notes.txt").unlink()  # a set holding only its own files is replaced
    assert main(["worlds", "generate", "--count", "3", "--out", str(out), "--force"]) == 0
    assert len(WorldSet.open(out)) == 3


def test_generate_force_refuses_a_subfolder_inside_a_set(tmp_path, capsys):
    out = tmp_path / "set"
    assert main(["worlds", "generate", "--count", "1", "--out", str(out)]) == 0
    (out / "plots").mkdir()
    lines = _err(capsys, ["worlds", "generate", "--count", "1", "--out", str(out), "--force"])
    assert len(lines) == 1 and "plots" in lines[0]
    assert (out / "plots").is_dir()


# --------------------------------------------------------------------------- worlds import: file names
def _copy_sample(dest: bytes) -> bytes:
    shutil.copytree(os.fsencode(SAMPLE), dest)
    return dest


def test_import_from_a_folder_whose_name_is_not_utf8_writes_nothing(tmp_path, capsys):
    src = _copy_sample(os.path.join(os.fsencode(tmp_path), b"\xff\xfe"))
    out = tmp_path / "imported"
    lines = _err(capsys, ["worlds", "import", os.fsdecode(src), "--out", str(out)])
    assert len(lines) == 1 and "\\xff\\xfe" in lines[0] and "not UTF-8" in lines[0], lines
    assert not out.exists()
    assert sorted(os.listdir(os.fsencode(tmp_path))) == [b"\xff\xfe"]  # no temporary folder either


def test_import_names_a_world_file_whose_name_is_not_utf8(tmp_path, capsys):
    src = _copy_sample(os.path.join(os.fsencode(tmp_path), b"src"))
    (Path(os.fsdecode(src)) / "worlds" / os.fsdecode(b"world_7\xff.world")).write_text("<sdf/>")
    out = tmp_path / "imported"
    lines = _err(capsys, ["worlds", "import", os.fsdecode(src), "--out", str(out)])
    assert len(lines) == 1 and "world_7\\xff.world" in lines[0] and "not UTF-8" in lines[0], lines
    assert not out.exists()


def test_import_warns_about_a_non_utf8_name_that_is_no_world_file(tmp_path, capsys):
    src = _copy_sample(os.path.join(os.fsencode(tmp_path), b"src"))
    (Path(os.fsdecode(src)) / "worlds" / os.fsdecode(b"notes\xff.txt")).write_text("x")
    out = tmp_path / "imported"
    assert main(["worlds", "import", os.fsdecode(src), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: skipped" in err and "notes\\xff.txt" in err
    assert len(WorldSet.open(out)) == 6 and (out / "PROVENANCE.md").is_file() and (out / "LICENSE").is_file()


def test_import_force_over_an_imported_set_keeps_its_notes(tmp_path, capsys):
    out = tmp_path / "imported"
    assert main(["worlds", "import", str(SAMPLE), "--out", str(out)]) == 0
    assert main(["worlds", "import", str(SAMPLE), "--out", str(out), "--force"]) == 0
    assert {"LICENSE", "PROVENANCE.md", "index.json"} <= {p.name for p in out.iterdir()}


# --------------------------------------------------------------------------- weights files
@pytest.fixture
def random_weights(tmp_path) -> Path:
    bad = tmp_path / "drl_nsuo.pt"
    bad.write_bytes(bytes(range(256)) * 4)  # random-looking bytes: no torch archive
    return bad


RUN = ["run", "--planner", "drl_nsuo", "--world", "barn300:0", "--speed", "1.0"]


def test_a_corrupt_weights_file_is_one_clear_line(random_weights, capsys):
    lines = _err(capsys, [*RUN, "--set", f"weights={random_weights}"])
    assert len(lines) == 1, lines
    assert f"not a barn-eval weights file: {random_weights} (not a PyTorch file" in lines[0]
    assert "barn-eval train drl_nsuo" in lines[0] and "weights_only" not in lines[0]


@pytest.mark.parametrize("where", ["before", "after"])
def test_verbose_adds_torchs_full_reason(random_weights, capsys, where):
    argv = [*RUN, "--set", f"weights={random_weights}"]
    lines = _err(capsys, ["--verbose", *argv] if where == "before" else [*argv, "--verbose"])
    assert len(lines) == 2, lines
    assert lines[0].startswith("barn-eval: error: not a barn-eval weights file:")
    assert lines[1].startswith("barn-eval: reason: UnpicklingError") and "weights_only" in lines[1]
    assert lines[1].rstrip().endswith(".html.")  # torch's text in full, not cut


def test_a_corrupt_gazebo_weights_file_names_the_gazebo_training(tmp_path, capsys):
    bad = tmp_path / "weights" / "gazebo" / "drl_nsuo.pt"
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"PK\x03\x04 cut short")
    lines = _err(capsys, [*RUN, "--set", f"weights={bad}"])
    assert len(lines) == 1 and "a damaged PyTorch archive" in lines[0], lines
    assert "barn-eval train drl_nsuo --profile gazebo" in lines[0]


def test_another_planners_weights_say_so(capsys):
    e2e = TESTS.parent / "planners" / "e2e" / "weights" / "e2e.pt"
    lines = _err(capsys, [*RUN, "--set", f"weights={e2e}"])
    assert len(lines) == 1 and "'barn-eval-e2e-weights-v1'" in lines[0] and "another planner" in lines[0]


# --------------------------------------------------------------------------- report of a truncated run
def test_report_names_the_planners_and_speeds_a_truncated_run_lacks(tmp_path, capsys):
    src = TESTS / "fixtures" / "results_small"  # dwa and fast_dwa at 0.5 and 1.0 m/s on 8 worlds, 1 run
    run = tmp_path / "run"
    run.mkdir()
    for name in ("run.json", "worlds.csv"):
        shutil.copy(src / name, run / name)
    lines = (src / "episodes.csv").read_text().splitlines(keepends=True)
    dwa = [ln for ln in lines[1:] if ln.startswith("dwa,")]  # planner, speed, ... are the first columns
    kept = [ln for ln in dwa if ln.split(",")[1] == "0.5"] + [ln for ln in dwa if ln.split(",")[1] == "1.0"][:3]
    (run / "episodes.csv").write_text(lines[0] + "".join(kept))  # only dwa survives, 1.0 m/s in part
    assert main(["report", str(run), "--out", str(tmp_path / "rep"), "--no-plots"]) == 0
    table = (tmp_path / "rep" / "table.md").read_text()
    note = next(ln for ln in table.splitlines() if "**Incomplete" in ln)
    assert "**Incomplete: 11 of 32 episodes**" in note
    missing = "missing: dwa at 1 m/s (5 of 8 missing); fast_dwa at 0.5 m/s (all 8 missing) and 1 m/s (all 8 missing)."
    assert missing in note and "(8 per planner and speed: 8 worlds x 1 run(s))" in note, note
    assert "cover about the same worlds" not in table  # the old generic sentence
    assert missing in (tmp_path / "rep" / "index.html").read_text()
    assert missing[9:-1] in capsys.readouterr().err  # the warning on stderr names them too
