"""``barn-eval worlds ...``: help on every level, generate, show, stats, export, errors."""

import csv
import io
from pathlib import Path

import numpy as np
import pytest

from barn_eval.cli import main
from barn_eval.worlds.world import WorldSet

ROOT = Path(__file__).resolve().parent.parent
REAL = ROOT / "worlds" / "barn_real_sample"


@pytest.mark.parametrize(
    "argv",
    [["worlds"], ["worlds", "generate"], ["worlds", "import"], ["worlds", "export"], ["worlds", "show"],
     ["worlds", "stats"]],
)  # fmt: skip
def test_help_everywhere(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv + ["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: barn-eval " + " ".join(argv))


def test_generate_is_deterministic_and_refuses_existing_out(tmp_path, capsys):
    a, b = tmp_path / "a" / "set", tmp_path / "b" / "set"  # same set name, so same bytes
    assert main(["worlds", "generate", "--seed", "0", "--count", "4", "--out", str(a)]) == 0
    assert main(["worlds", "generate", "--seed", "0", "--count", "4", "--out", str(b)]) == 0
    for name in ["index.json"] + [f"world_{i:03d}.npz" for i in range(4)]:
        assert (a / name).read_bytes() == (b / name).read_bytes()
    # the first worlds of the committed default set are the same worlds
    committed = WorldSet.open(ROOT / "worlds" / "barn300")
    ws = WorldSet.open(a)
    assert [ws.load(i).content_hash for i in range(4)] == [
        committed.load(i).content_hash for i in range(4)
    ]
    capsys.readouterr()
    assert main(["worlds", "generate", "--count", "2", "--out", str(a)]) == 2
    err = capsys.readouterr().err
    assert str(a) in err and "exists" in err and "--force" in err
    assert (
        main(["worlds", "generate", "--seed", "3", "--count", "2", "--out", str(a), "--force"]) == 0
    )
    assert len(WorldSet.open(a)) == 2 and WorldSet.open(a).index["seed"] == 3


def test_generate_bad_count(tmp_path, capsys):
    assert main(["worlds", "generate", "--count", "0", "--out", str(tmp_path / "z")]) == 2
    assert "--count" in capsys.readouterr().err
    assert not (tmp_path / "z").exists()


def test_show_writes_pngs(tmp_path):
    f = tmp_path / "one.png"
    assert main(["worlds", "show", f"{REAL}:101", "--out", str(f)]) == 0
    data = f.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    d = tmp_path / "many"
    assert main(["worlds", "show", "barn300:0-2", "--out", str(d)]) == 0
    assert sorted(p.name for p in d.iterdir()) == [
        "barn300_000.png",
        "barn300_001.png",
        "barn300_002.png",
    ]


def test_stats_table_and_csv(capsys):
    assert main(["worlds", "stats", str(REAL)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:5] == ["id", "fill", "smooth", "cyl", "path_m"]
    assert [ln.split()[0] for ln in lines[1:7]] == ["1", "51", "101", "151", "201", "251"]
    assert "10.104" in lines[3]  # world 101's reference path length
    assert main(["worlds", "stats", f"{REAL}:101,151", "--csv", "--normalised"]) == 0
    rows = list(csv.reader(io.StringIO(capsys.readouterr().out)))
    assert rows[0][5:] == ["n_dist", "n_vis", "n_disp", "n_chardim", "n_tort"]
    assert [r[0] for r in rows[1:]] == ["101", "151"]
    ws = WorldSet.open(REAL)
    assert float(rows[1][9]) == pytest.approx(ws.load(101).metrics["norm_tortuosity"], abs=1e-3)


def test_export_cli_world_and_mesh(tmp_path, capsys):
    out = tmp_path / "exp"
    assert main(["worlds", "export", "barn300:7", "--out", str(out)]) == 0
    assert (out / "world_7.world").is_file() and (out / "path_files" / "path_7.npy").is_file()
    assert main(["worlds", "export", "barn300:7", "--out", str(out), "--format", "stl"]) == 0
    assert (out / "world_7.stl").stat().st_size > 10_000
    capsys.readouterr()
    assert main(["worlds", "export", "barn300:7", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["worlds", "import", str(out), "--out", str(tmp_path / "back")]) == 0
    back = WorldSet.open(tmp_path / "back").load(7)
    orig = WorldSet.open(ROOT / "worlds" / "barn300").load(7)
    assert np.array_equal(back.cylinders, orig.cylinders) and back.content_hash == orig.content_hash


def test_unknown_set_and_bad_reference(capsys):
    assert main(["worlds", "stats", "no_such_set"]) == 2
    assert "unknown world set 'no_such_set'" in capsys.readouterr().err
    assert main(["worlds", "stats", "barn300:abc"]) == 2
    assert "bad world reference" in capsys.readouterr().err
    assert main(["worlds", "stats", "barn300:300"]) == 2
    assert "unknown world id 300" in capsys.readouterr().err


def test_render_helpers_draw_what_they_are_given():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from barn_eval.results.figures import render
    from barn_eval.worlds.world import World

    w = World(
        name="hand",
        cylinders=[[0.0, 1.0, 0.1], [1.0, 2.0, 0.2]],
        boxes=[[0.0, 3.0, 1.0, 0.5, 0.3]],
        start=[0.0, 0.0, 0.0],
        goal=[0.0, 5.0],
        path=[[0.0, 0.0], [0.0, 5.0]],
    )
    fig, ax = plt.subplots()
    try:
        assert render.draw_world(ax, w) is ax
        cols = ax.collections
        assert len(cols[0].get_paths()) == 2  # the two cylinders
        assert len(cols[1].get_paths()) == 1  # the box
        line = render.draw_trajectory(ax, [[0, 0], [0.5, 1.0], [0.2, 2.0]], label="run")
        assert line.get_label() == "run"
        assert np.array_equal(line.get_xydata(), [[0, 0], [0.5, 1.0], [0.2, 2.0]])
        xmin, xmax = ax.get_xlim()
        ymin, ymax = ax.get_ylim()
        assert xmin <= -0.5 and xmax >= 1.2 and ymin <= -0.5 and ymax >= 6.0
    finally:
        plt.close(fig)


def test_export_range_writes_nothing_when_one_target_exists(tmp_path, capsys):
    out = tmp_path / "exp"
    (out / "path_files").mkdir(parents=True)
    (out / "path_files" / "path_2.npy").write_bytes(b"mine")
    assert main(["worlds", "export", "barn300:0-3", "--out", str(out)]) == 2
    assert "path_2.npy: file exists" in capsys.readouterr().err
    assert sorted(p.name for p in out.rglob("*")) == ["path_2.npy", "path_files"]


def test_generate_negative_seed(tmp_path, capsys):
    assert main(["worlds", "generate", "--seed", "-1", "--out", str(tmp_path / "n")]) == 2
    assert "--seed must be >= 0" in capsys.readouterr().err


def test_force_never_replaces_a_folder_that_is_not_a_world_set(tmp_path, capsys):
    out = tmp_path / "precious"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work")
    assert main(["worlds", "generate", "--count", "1", "--out", str(out), "--force"]) == 2
    assert "not a world set" in capsys.readouterr().err
    assert (out / "thesis.tex").read_text() == "years of work"
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["worlds", "generate", "--count", "1", "--out", str(f), "--force"]) == 2
    assert "not a directory" in capsys.readouterr().err
