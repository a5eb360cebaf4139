"""Real BARN import (the six sample worlds), export round trip, and every bad input of issue 2."""

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from barn_eval import protocol as P
from barn_eval.cli import main
from barn_eval.worlds import barn_io
from barn_eval.worlds import generator as G
from barn_eval.worlds.world import WorldError, WorldSet

SAMPLE = Path(__file__).resolve().parent / "fixtures" / "barn_sample"  # six real BARN worlds (MIT, LICENSE there)
ROOT = Path(__file__).resolve().parent.parent
REAL = ROOT / "worlds" / "barn_real_sample"
IDS = [1, 51, 101, 151, 201, 251]



def _sample_copy(tmp_path, ids=(1,), layout="flat"):
    """A copy of sample worlds in one of the supported layouts."""
    src = SAMPLE
    base = tmp_path / "barn"
    wdir = {
        "flat": base,
        "sample": base / "worlds",
        "challenge": base / "jackal_helper" / "worlds" / "BARN",
    }[layout]
    pdir = base / "path_files" if layout == "sample" else wdir / "path_files"
    wdir.mkdir(parents=True)
    pdir.mkdir(parents=True, exist_ok=True)
    for n in ids:
        shutil.copy(src / "worlds" / f"world_{n}.world", wdir / f"world_{n}.world")
        shutil.copy(src / "path_files" / f"path_{n}.npy", pdir / f"path_{n}.npy")
    return base, wdir, pdir


def _unique_cylinders(text):
    return len(set(re.findall(r"<model name='(unit_cylinder_\d+)'>", text)))


# ----------------------------------------------------------------------------
# Import of the six sample worlds
# ----------------------------------------------------------------------------
def test_import_sample_counts_and_path_lengths():
    worlds = barn_io.import_barn_dir(SAMPLE, set_name="s")
    assert sorted(worlds) == IDS
    for n, w in worlds.items():
        text = (SAMPLE / "worlds" / f"world_{n}.world").read_text()
        assert len(w.cylinders) == _unique_cylinders(
            text
        )  # each model once, <state> copies ignored
        cells = np.load(SAMPLE / "path_files" / f"path_{n}.npy")
        # the challenge's computation written out: start, cells at (0.15 r - 4.575, 0.15 c + 5.075), goal
        pts = (
            [(-2.25, 3.0)]
            + [(0.15 * r - 4.575, 0.15 * c + 5.075) for r, c in cells]
            + [(-2.25, 13.0)]
        )
        hand = sum(math.dist(a, b) for a, b in zip(pts[:-1], pts[1:]))
        assert w.path_length == pytest.approx(hand, abs=1e-9)
        assert w.params["barn_id"] == n
        assert len(w.path) == len(cells) + 2
    # world 101 is a straight row-19 path: closed form
    hand101 = math.hypot(0.525, 2.075) + 29 * 0.15 + math.hypot(0.525, 3.575)
    assert worlds[101].path_length == pytest.approx(hand101, abs=1e-9)
    assert worlds[101].metrics["tortuosity"] == pytest.approx(1.0)


def test_imported_grid_reproduces_the_file_and_the_path_is_free():
    for w in barn_io.import_barn_dir(SAMPLE).values():
        assert np.array_equal(G.world_cylinders(w.grid), w.cylinders)
        assert w.grid[0].all() and w.grid[-1].all()
        cs = G.cspace(w.grid)
        assert not cs[w.path_cells[:, 0], w.path_cells[:, 1]].any()
        region = G.left_right_region(cs)
        assert region[w.path_cells[0, 0], 0] and region[w.path_cells[-1, 0], -1]


def test_committed_fixture_set_matches_a_fresh_import():
    fresh = barn_io.import_barn_dir(SAMPLE, set_name="barn_real_sample")
    ws = WorldSet.open(REAL)
    assert ws.ids == IDS
    for n in IDS:
        assert ws.load(n).content_hash == fresh[n].content_hash


def test_recover_hidden_fills_interior_blocks_only():
    g = np.zeros((30, 30), dtype=bool)
    g[0] = g[-1] = True
    g[5:10, 5:10] = True  # a 5 x 5 block: its 3 x 3 core is hidden in the file
    g[20, 20] = True
    visible = g & ~G.hidden_cells(g)
    assert visible.sum() == g.sum() - 9
    assert np.array_equal(barn_io.recover_hidden(visible), g)
    # a ring around a 3 x 3 hole is ambiguous from the cylinders alone (filling the hole
    # keeps every ring cell visible): the filled reading is chosen, and it reproduces the file
    ring = np.zeros((30, 30), dtype=bool)
    ring[0] = ring[-1] = True
    ring[10:15, 10:15] = True
    ring[11:14, 11:14] = False
    vis = ring & ~G.hidden_cells(ring)
    rec = barn_io.recover_hidden(vis)
    assert np.array_equal(rec & ~G.hidden_cells(rec), vis)
    assert rec[11:14, 11:14].all()


def test_recover_hidden_is_exact_on_every_generated_grid():
    for w in WorldSet.open(ROOT / "worlds" / "barn300"):
        visible = w.grid & ~G.hidden_cells(w.grid)
        assert np.array_equal(barn_io.recover_hidden(visible), w.grid), w.name


@pytest.mark.parametrize("layout", ["flat", "sample", "challenge"])
def test_import_layouts(tmp_path, layout):
    base, _, _ = _sample_copy(tmp_path, ids=(51, 101), layout=layout)
    worlds = barn_io.import_barn_dir(base)
    assert sorted(worlds) == [51, 101]


# ----------------------------------------------------------------------------
# Export round trip
# ----------------------------------------------------------------------------
def test_export_import_round_trip_generated(tmp_path):
    worlds = {i: G.generate_world(0, i) for i in (0, 130, 290)}
    for i, w in worlds.items():
        barn_io.export_world(w, tmp_path / "out", i)
    back = barn_io.import_barn_dir(tmp_path / "out")
    assert sorted(back) == sorted(worlds)
    for i, w in worlds.items():
        b = back[i]
        assert np.array_equal(b.cylinders, w.cylinders)
        assert np.array_equal(b.grid, w.grid)
        assert np.array_equal(b.path_cells, w.path_cells)
        assert b.path_length == w.path_length
        assert b.content_hash == w.content_hash
        for k in ("dispersion", "tortuosity", "average_visibility"):
            assert b.metrics[k] == w.metrics[k]


def test_export_of_a_real_world_reimports_identically(tmp_path):
    w = barn_io.import_barn_dir(SAMPLE)[151]
    barn_io.export_world(w, tmp_path, 151)
    b = barn_io.import_barn_dir(tmp_path)[151]
    assert b.content_hash == w.content_hash


def test_exported_sdf_is_barn_layout(tmp_path):
    import defusedxml.ElementTree as DET

    w = G.generate_world(0, 10)
    barn_io.export_world(w, tmp_path, 10)
    root = DET.parse(tmp_path / "world_10.world").getroot()
    models = [m.get("name") for m in root.find("world").findall("model")]
    cyl = [m for m in models if m.startswith("unit_cylinder_")]
    assert cyl == [f"unit_cylinder_{k}" for k in range(len(w.cylinders))]
    assert np.array_equal(np.load(tmp_path / "path_files" / "path_10.npy"), w.path_cells)


@pytest.mark.parametrize("fmt", ["stl", "glb"])
def test_mesh_export(tmp_path, fmt):
    import trimesh

    w = G.generate_world(0, 4)
    f = barn_io.export_mesh(w, tmp_path / f"w.{fmt}")
    mesh = trimesh.load(f, force="mesh")
    lo, hi = mesh.bounds
    xy = w.cylinders[:, :2]
    r = P.CYLINDER_RADIUS
    assert lo[:2] == pytest.approx(xy.min(0) - r, abs=2e-3)
    assert hi[:2] == pytest.approx(xy.max(0) + r, abs=2e-3)
    assert (lo[2], hi[2]) == pytest.approx((0.0, P.CYLINDER_HEIGHT))
    with pytest.raises(WorldError, match="exists"):
        barn_io.export_mesh(w, f)
    with pytest.raises(WorldError, match="obj"):
        barn_io.export_mesh(w, tmp_path / "w.obj")


# ----------------------------------------------------------------------------
# Bad inputs: one line naming the file and the problem, exit 2, nothing written
# ----------------------------------------------------------------------------
_BOMB = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
]>
<sdf version='1.6'><world name='default'>&lol4;</world></sdf>
"""


def _break(kind, wdir, pdir):
    wf = wdir / "world_1.world"
    pf = pdir / "path_1.npy"
    text = wf.read_text()
    if kind == "truncated":
        wf.write_text(text[: len(text) // 2])
        return wf, "not a valid XML"
    if kind == "not_xml":
        wf.write_text("this is not a world\n")
        return wf, "not a valid XML"
    if kind == "entity_bomb":
        wf.write_text(_BOMB)
        return wf, "unsafe XML"
    if kind == "no_cylinders":
        wf.write_text(
            "<sdf version='1.6'><world name='default'><model name='ground_plane'/></world></sdf>"
        )
        return wf, "no unit_cylinder"
    if kind == "off_grid":
        # move the first field cylinder (index 96) by 5 cm
        poses = list(re.finditer(r"<pose frame=''>(-?[\d.]+) (-?[\d.]+)", text))
        m = poses[96]
        x = float(m.group(1)) + 0.05
        wf.write_text(text[: m.start(1)] + f"{x:f}" + text[m.end(1) :])
        return wf, "off the BARN grid"
    if kind == "path_shape":
        np.save(pf, np.zeros((5, 3), dtype=np.int64))
        return pf, "shape (5, 3)"
    if kind == "path_dtype":
        np.save(pf, np.load(pf).astype(float))
        return pf, "dtype float64"
    if kind == "path_missing":
        pf.unlink()
        return pf, "missing path file"
    if kind == "path_off_grid":
        np.save(pf, np.array([[0, 0], [30, 5]]))
        return pf, "outside"
    if kind == "path_not_npy":
        pf.write_bytes(b"garbage")
        return pf, "not a readable .npy"
    raise AssertionError(kind)


BAD = ["truncated", "not_xml", "entity_bomb", "no_cylinders", "off_grid", "path_shape", "path_dtype",
       "path_missing", "path_off_grid", "path_not_npy"]  # fmt: skip


@pytest.mark.parametrize("kind", BAD)
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys, kind):
    base, wdir, pdir = _sample_copy(tmp_path, ids=(1, 51))
    bad_file, problem = _break(kind, wdir, pdir)
    out = tmp_path / "set"
    rc = main(["worlds", "import", str(base), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1, err
    assert str(bad_file) in err and problem in err, err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["barn"]  # no temporary leftovers


def test_output_directory_exists(tmp_path, capsys):
    base, _, _ = _sample_copy(tmp_path, ids=(1,))
    out = tmp_path / "set"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    rc = main(["worlds", "import", str(base), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and str(out) in err and "exists" in err and len(err.splitlines()) == 1
    assert (out / "keep.txt").read_text() == "mine"


def test_unknown_world_id(capsys, tmp_path):
    rc = main(["worlds", "show", f"{REAL}:7", "--out", str(tmp_path / "w.png")])
    err = capsys.readouterr().err.strip()
    assert (
        rc == 2 and "unknown world id 7" in err and str(REAL) in err and len(err.splitlines()) == 1
    )
    assert not (tmp_path / "w.png").exists()


def test_missing_directory(capsys, tmp_path):
    rc = main(["worlds", "import", str(tmp_path / "nope"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "nope" in err and "no such directory" in err
