"""worlds/barn_real: the 300 real BARN worlds, their hash, labels, provenance and re-import."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from barn_eval.cli import main
from barn_eval.worlds import barn_io
from barn_eval.worlds import metrics as M
from barn_eval.worlds.heldout import TEST_SET_HASHES
from barn_eval.worlds.world import WorldSet

ROOT = Path(__file__).resolve().parent.parent
BARN_REAL = ROOT / "worlds" / "barn_real"
SHARED = ROOT.parent / "shared" / "barn_real"  # the raw files (not in the project)

# sha256 over the content hashes of worlds/barn_real (WorldSet.set_hash). The real dataset
# does not change: a different value means the importer changed what it reads.
BARN_REAL_SET_HASH = "f30dd0cd56ed91b9d2fbe2d17431d703e6f1ab57d9e0b243d058e4a915408c19"

needs_raw = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"the raw BARN files are not on this machine ({SHARED})"
)


def test_committed_set_hash_is_pinned():
    ws = WorldSet.open(BARN_REAL)
    assert ws.set_hash == BARN_REAL_SET_HASH == TEST_SET_HASHES["barn_real"]
    assert ws.ids == list(range(300)) and ws.name == "barn_real"
    assert ws.index["source"] == "barn"
    # the index lists the hash each file really has
    for i in (0, 120, 299):
        assert ws.load(i).content_hash == ws.index["worlds"][i]["hash"]


def test_set_matches_the_datasets_stated_facts():
    # ../shared/barn_real/README.md: 96 box cylinders + 85-269 field cylinders (median 164),
    # radius 0.075 m, reference path 10.05-13.74 m (median 11.23 m)
    ws = WorldSet.open(BARN_REAL)
    field, lengths = [], []
    for w in ws:
        assert np.all(w.cylinders[:, 2] == 0.075)
        field.append(len(w.cylinders) - 96)
        lengths.append(w.path_length)
    assert (min(field), int(np.median(field)), max(field)) == (85, 164, 269)
    assert round(min(lengths), 2) == 10.05 and round(max(lengths), 2) == 13.74
    assert round(float(np.median(lengths)), 2) == 11.23


def test_labels_are_measured_not_guessed():
    ws = WorldSet.open(BARN_REAL)
    w = ws.load(120)  # by its number in the fill-0.20 block, but measured 0.299
    assert w.params["fill"] == pytest.approx(0.2989, abs=1e-4)
    assert w.params["fill"] == round(float(w.grid.mean()), 4) == round(M.grid_fill(w.grid), 4)
    assert "smooth" not in w.params  # the real generator's smoothing is not recoverable
    fills = [ws.load(i).params["fill"] for i in range(0, 25)]
    assert max(fills) - min(fills) > 0.1  # one block of 25 spans a wide range of fill
    sample = WorldSet.open(ROOT / "worlds" / "barn_real_sample")
    for i in sample.ids:
        s = sample.load(i)
        assert s.params["fill"] == round(M.grid_fill(s.grid), 4) and "smooth" not in s.params


def test_licence_and_provenance_are_committed():
    lic = (BARN_REAL / "LICENSE").read_text()
    assert lic.startswith("MIT License") and "Zifan Xu" in lic
    prov = (BARN_REAL / "PROVENANCE.md").read_text()
    assert "barn-eval worlds import ../shared/barn_real --out worlds/barn_real --full" in prov
    assert "github.com/Daffan/the-barn-challenge, commit bf5a226" in prov
    assert BARN_REAL_SET_HASH in prov


@needs_raw
@pytest.mark.slow
def test_reimport_reproduces_the_committed_set(tmp_path, capsys):
    out = tmp_path / "barn_real"
    assert main(["worlds", "import", str(SHARED), "--out", str(out), "--full"]) == 0
    ws = WorldSet.open(out)
    assert ws.set_hash == BARN_REAL_SET_HASH
    committed = json.loads((BARN_REAL / "index.json").read_text())
    fresh = json.loads((out / "index.json").read_text())
    assert fresh["worlds"] == committed["worlds"]
    for name in ("world_000.npz", "world_120.npz", "world_299.npz", "LICENSE"):
        assert (out / name).read_bytes() == (BARN_REAL / name).read_bytes()


@needs_raw
def test_full_import_of_a_partial_dataset_exits_2_and_replaces_nothing(tmp_path, capsys):
    part = tmp_path / "partial"
    shutil.copytree(SHARED, part)
    (part / "world_7.world").unlink()
    (part / "path_files" / "path_12.npy").unlink()
    out = tmp_path / "set"
    out.mkdir()
    (out / "index.json").write_text('{"worlds": []}')  # an existing set that must survive
    assert main(["worlds", "import", str(part), "--out", str(out), "--full", "--force"]) == 2
    err = capsys.readouterr().err
    assert "not the full BARN dataset" in err
    assert "missing 1 of the 300 world files (world_7.world)" in err
    assert "missing 1 of the 300 path files (path_files/path_12.npy)" in err
    assert sorted(p.name for p in out.iterdir()) == ["index.json"]


def test_full_import_of_a_folder_without_worlds_exits_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "set"
    assert main(["worlds", "import", str(tmp_path / "empty"), "--out", str(out), "--full"]) == 2
    assert "no world_N.world files" in capsys.readouterr().err
    assert not out.exists()
    assert main(["worlds", "import", str(tmp_path / "nope"), "--out", str(out), "--full"]) == 2
    assert "no such directory" in capsys.readouterr().err


def test_check_full_dataset_names_missing_files(tmp_path):
    # a fake layout: world files are only looked at by name before the import reads them
    base = tmp_path / "jackal_helper" / "worlds" / "BARN"
    (base / "path_files").mkdir(parents=True)
    for n in range(300):
        (base / f"world_{n}.world").write_text("")
        if n != 299:
            (base / "path_files" / f"path_{n}.npy").write_bytes(b"")
    with pytest.raises(barn_io.WorldError, match=r"missing 1 of the 300 path files \(path_files/path_299\.npy\)"):
        barn_io.check_full_dataset(tmp_path)
    (base / "path_files" / "path_299.npy").write_bytes(b"")
    barn_io.check_full_dataset(tmp_path)  # complete by name
    (base / "world_300.world").write_text("")
    with pytest.raises(barn_io.WorldError, match="outside 0..299"):
        barn_io.check_full_dataset(tmp_path)


def _fake_venv(tmp_path) -> Path:
    """A VENV for the Makefile whose barn-eval runs this checkout's code with this interpreter."""
    import sys

    venv = tmp_path / "venv"
    (venv / "bin").mkdir(parents=True)
    exe = venv / "bin" / "barn-eval"
    exe.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m barn_eval "$@"\n')
    exe.chmod(0o755)
    (venv / ".installed").touch()  # newer than pyproject.toml: make installs nothing
    return venv


@pytest.mark.skipif(shutil.which("make") is None, reason="no make on this machine")
def test_make_worlds_with_a_bad_barn_dir_exits_2_and_replaces_nothing(tmp_path):
    import subprocess

    venv = _fake_venv(tmp_path)
    bad = tmp_path / "not_barn"
    bad.mkdir()
    (bad / "world_0.world").write_text("<sdf/>")
    before = {p.name: p.stat().st_mtime_ns for p in (ROOT / "worlds").glob("*/index.json")}
    before |= {p.parent.name: p.stat().st_mtime_ns for p in (ROOT / "worlds").glob("*/world_000.npz")}
    r = subprocess.run(["make", "-s", "worlds", f"VENV={venv}", f"BARN={bad}"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "not the full BARN dataset" in r.stderr and "missing 299 of the 300 world files" in r.stderr
    assert "path_files/path_0.npy" in r.stderr
    after = {p.name: p.stat().st_mtime_ns for p in (ROOT / "worlds").glob("*/index.json")}
    after |= {p.parent.name: p.stat().st_mtime_ns for p in (ROOT / "worlds").glob("*/world_000.npz")}
    assert after == before  # nothing replaced, generated sets included
    assert WorldSet.open(BARN_REAL).set_hash == BARN_REAL_SET_HASH


@pytest.mark.skipif(shutil.which("make") is None, reason="no make on this machine")
def test_make_worlds_reimports_from_barn_or_the_shared_folder(tmp_path):
    import subprocess

    venv = _fake_venv(tmp_path)

    def plan(*extra):
        r = subprocess.run(["make", "-n", "worlds", f"VENV={venv}", *extra], cwd=ROOT,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        return r.stdout

    assert "worlds import /some/clone --out worlds/barn_real --full --force" in plan("BARN=/some/clone")
    default = plan()
    assert ("worlds import ../shared/barn_real --out worlds/barn_real --full" in default) == SHARED.is_dir()
    assert "generate --seed 0 --out worlds/barn300" in default and "--seed 1 --out worlds/train" in default
    assert "worlds import" not in plan("BARN=")  # no real set given: only the generated ones


@needs_raw
@pytest.mark.skipif(shutil.which("git") is None, reason="no git on this machine")
def test_import_from_a_challenge_clone_records_its_commit(tmp_path, capsys):
    import subprocess

    clone = tmp_path / "the-barn-challenge"
    barn = clone / "jackal_helper" / "worlds" / "BARN"
    (barn / "path_files").mkdir(parents=True)
    for n in (0, 6):
        shutil.copy(SHARED / f"world_{n}.world", barn)
        shutil.copy(SHARED / "path_files" / f"path_{n}.npy", barn / "path_files")
    shutil.copy(SHARED / "LICENSE", clone / "LICENSE")
    git = ["git", "-C", str(clone), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(git[:3] + ["init", "-q"], check=True)
    subprocess.run(git + ["add", "."], check=True)
    subprocess.run(git + ["commit", "-qm", "x"], check=True)
    head = subprocess.run(git[:3] + ["rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    out = tmp_path / "set"
    assert main(["worlds", "import", str(clone), "--out", str(out)]) == 0
    prov = (out / "PROVENANCE.md").read_text()
    assert f"source git commit: {head}" in prov and "worlds in `jackal_helper/worlds/BARN`" in prov
    assert "raw files: 2 `world_N.world` + 2 `path_N.npy`" in prov
    assert (out / "LICENSE").read_bytes() == (SHARED / "LICENSE").read_bytes()
    ws = WorldSet.open(out)
    assert ws.ids == [0, 6]
    real = WorldSet.open(BARN_REAL)
    assert ws.load(6).content_hash == real.load(6).content_hash
    # and --full refuses it, naming what is missing
    assert main(["worlds", "import", str(clone), "--out", str(tmp_path / "full"), "--full"]) == 2
    assert "missing 298 of the 300 world files (world_1.world" in capsys.readouterr().err
