"""Issue 10's probes through the command line: every bad input is one line on stderr and exit 2,
with nothing half-written; a bug still shows its traceback. And the layout rules of barn_eval/."""

import ast
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import runner_fakes as fakes

from barn_eval.cli import main
from barn_eval.worlds.world import WorldSet

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
SAMPLE = TESTS / "fixtures" / "barn_sample"


@pytest.fixture(autouse=True)
def _fakes():
    fakes.register_fakes()
    yield
    fakes.unregister_fakes()


def _err(capsys, argv) -> str:
    """Run the CLI, expect exit 2 and exactly one line on stderr; return it."""
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own checks
        code = e.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def _sample(tmp_path, edit=None, n=1) -> Path:
    d = tmp_path / "barn"
    (d / "path_files").mkdir(parents=True)
    text = (SAMPLE / "worlds" / f"world_{n}.world").read_text()
    (d / f"world_{n}.world").write_text(edit(text) if edit else text)
    shutil.copy(SAMPLE / "path_files" / f"path_{n}.npy", d / "path_files")
    return d


def _first_model(text: str) -> str:
    i = text.index("<model name='unit_cylinder_0'>")
    return text[i:text.index("</model>", i) + len("</model>")]


# --------------------------------------------------------------------------- worlds
def test_import_then_replace_the_set_from_inside_it(tmp_path, monkeypatch, capsys):
    assert main(["worlds", "import", str(SAMPLE), "--out", str(tmp_path / "set")]) == 0
    monkeypatch.chdir(tmp_path / "set")
    assert main(["worlds", "import", str(SAMPLE), "--out", ".", "--force"]) == 0
    ws = WorldSet.open(tmp_path / "set")
    assert len(ws) == 6 and ws.name == "set"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"]  # no temporary folder left beside it
    monkeypatch.chdir(tmp_path / "set")  # the shell's `cd .` after its folder was replaced
    assert main(["worlds", "generate", "--seed", "3", "--count", "2", "--out", ".", "--force"]) == 0
    assert len(WorldSet.open(tmp_path / "set")) == 2 and sorted(p.name for p in tmp_path.iterdir()) == ["set"]
    capsys.readouterr()
    (tmp_path / "link").symlink_to(tmp_path / "set")
    assert "symbolic link" in _err(capsys, ["worlds", "import", str(SAMPLE), "--out", str(tmp_path / "link"), "--force"])
    assert len(WorldSet.open(tmp_path / "set")) == 2


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("-0.075000 0.075000 0.000000", "1e308 0.075000 0.000000", 1), "x, y must lie within 10 km"),
    (lambda t: t.replace("<radius>0.075000</radius>", "<radius>1e6</radius>", 1), r"radius 1e\+06 m: .*the radius in \(0, 5\] m"),
])
def test_absurd_poses_and_radii_are_refused(tmp_path, capsys, edit, message):
    line = _err(capsys, ["worlds", "import", str(_sample(tmp_path, edit)), "--out", str(tmp_path / "o")])
    assert re.search(message, line) and not (tmp_path / "o").exists()


def test_exact_duplicate_cylinders_are_merged_with_a_note(tmp_path, capsys):
    def dup(text):
        model = _first_model(text)
        copies = "".join(model.replace("unit_cylinder_0'", f"unit_cylinder_{9000 + k}'") for k in range(2000))
        return text.replace(model, model + copies, 1)

    assert main(["worlds", "import", str(_sample(tmp_path, dup)), "--out", str(tmp_path / "o")]) == 0
    assert "2000 exact duplicate cylinder(s) merged" in capsys.readouterr().err
    plain = WorldSet.open(ROOT / "worlds" / "barn_real_sample").load(1)
    assert np.array_equal(WorldSet.open(tmp_path / "o").load(1).cylinders, plain.cylinders)


# --------------------------------------------------------------------------- outputs and inputs
def test_bad_output_folders_are_one_line_errors(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    bench = ["benchmark", "--worlds", "barn300:0", "--planners", "fake_good", "--speeds", "1.0", "--quiet"]
    assert "exists and is not a folder" in _err(capsys, [*bench, "--out", str(tmp_path / "file")])
    assert "Not a directory" in _err(capsys, [*bench, "--out", str(tmp_path / "file" / "sub")])
    assert "file: File exists" in _err(capsys, ["worlds", "generate", "--count", "1", "--out", str(tmp_path / "file" / "s")])
    line = _err(capsys, ["worlds", "show", "barn300:0", "--out", str(tmp_path / "file" / "w.png")])
    assert "barn-eval: error:" in line
    assert (tmp_path / "file").read_text() == "x"


@pytest.mark.slow
def test_bad_config_files_and_run_json_are_one_line_errors(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(b"vx_samples = \xff\xfe\n")
    run = ["run", "--planner", "dwa", "--world", "barn300:0", "--speed", "0.5"]
    assert "not a UTF-8 text file" in _err(capsys, [*run, "--planner-config", str(cfg)])
    cfg.write_text("vx_samples = 3\n[dwa]\nsim_time = 1.5\n")
    assert "keys ['vx_samples'] beside the [dwa] table" in _err(capsys, [*run, "--planner-config", str(cfg)])
    out = tmp_path / "b"
    bench = ["benchmark", "--worlds", "barn300:0", "--planners", "fake_good", "--speeds", "1.0", "--quiet",
             "--out", str(out)]
    assert main(bench) == 0
    (out / "run.json").write_text('{"config": ')
    capsys.readouterr()
    assert "not a readable barn-eval run.json" in _err(capsys, [*bench, "--resume"])
    assert f"{out / 'run.json'}: not a readable run.json" in _err(capsys, ["report", str(out), "--out", str(tmp_path / "r")])


@pytest.mark.parametrize("option, value, message", [
    ("--workers", "0", "must be >= 1"), ("--runs", "0", "must be >= 1"),
    ("--act-budget", "inf", "finite positive"), ("--episode-wall-limit", "-1", "finite positive"),
    ("--seed", "-3", "must be >= 0"),
])
def test_numeric_options_are_checked(tmp_path, capsys, option, value, message):
    line = _err(capsys, ["benchmark", "--worlds", "barn300:0", "--planners", "fake_good", "--out",
                         str(tmp_path / "o"), option, value])
    assert option in line and message in line and not (tmp_path / "o").exists()


def test_trace_worlds_not_run_leave_no_files(tmp_path, capsys):
    line = _err(capsys, ["benchmark", "--worlds", "barn300:0", "--planners", "fake_good", "--out", str(tmp_path / "o"),
                         "--trace-worlds", "999"])
    assert "--trace-worlds [999]" in line and not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- planners and weights
@pytest.mark.slow
def test_unusable_weights_exit_2_in_run_and_fail_to_load_in_benchmark(tmp_path, capsys):
    bad = tmp_path / "e2e.pt"
    bad.write_bytes((ROOT / "planners" / "e2e" / "weights" / "e2e.pt").read_bytes()[:300])  # truncated
    line = _err(capsys, ["run", "--planner", "e2e", "--world", "barn300:0", "--speed", "0.5", "--set", f"weights={bad}"])
    assert "not a barn-eval weights file" in line
    out = tmp_path / "b"
    assert main(["benchmark", "--worlds", "barn300:0", "--planners", "e2e,fake_good", "--speeds", "0.5", "--quiet",
                 "--out", str(out), "--set", f"e2e.weights={bad}"]) == 0
    meta = json.loads((out / "run.json").read_text())["planners"]
    assert not meta["e2e"]["ok"] and "not a barn-eval weights file" in meta["e2e"]["error"]
    assert meta["fake_good"]["ok"]


def test_run_json_is_strict_json(capsys):
    assert main(["run", "--planner", "fake_raising", "--world", "barn300:0", "--speed", "1.0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"bare {c} in JSON"))
    assert out["status"] == "error" and out["planner_ms_mean"] is None


def test_a_bug_still_shows_its_traceback(monkeypatch):
    from barn_eval.cli import planners

    monkeypatch.setattr(planners.registry, "describe", lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        main(["planners"])


# --------------------------------------------------------------------------- layout
def _modules() -> dict[str, Path]:
    mods = {}
    for p in [*(ROOT / "barn_eval").rglob("*.py"), *(ROOT / "planners").rglob("*.py")]:
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


def test_no_module_of_barn_eval_or_planners_is_over_400_lines():
    long = {m: n for m, p in _modules().items() if (n := len(p.read_text().splitlines())) > 400}
    assert not long, long


def test_no_import_circle_in_barn_eval_or_planners():
    """Every import counts, also those inside functions; a module also imports its packages."""
    mods = _modules()

    def resolve(name):
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for m, p in mods.items():
        pkg = m if p.name == "__init__.py" else m.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(p.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(pkg.split(".")[: len(pkg.split(".")) - node.level + 1] + ([base] if base else []))
                names = [f"{base}.{a.name}" for a in node.names]
            for n in names:
                target = resolve(n)
                while target:  # the module and every package above it (their __init__ runs first)
                    deps.add(target)
                    target = resolve(target.rpartition(".")[0]) if "." in target else None
        deps.discard(m)
        graph[m] = {d for d in deps if not m.startswith(d + ".")}  # a module's own packages run before it

    def cycle_from(start):
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for d in graph.get(node, ()):
                if d == start:
                    return path + [d]
                if d not in seen:
                    seen.add(d)
                    stack.append((d, path + [d]))
        return None

    circles = [c for m in graph if (c := cycle_from(m))]
    assert not circles, " ; ".join(" -> ".join(c) for c in circles[:5])
