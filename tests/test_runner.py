"""The benchmark runner: seeds, byte-identical and worker-independent files, resume after kill -9,
configuration refusal, planner failures recorded as errors, the Ray executor."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import runner_fakes as fakes
from runner_fakes import registered_fakes  # noqa: F401 - autouse: the fakes registered per test

from barn_eval import protocol as P
from barn_eval.bench.config import BenchmarkConfig, BenchmarkError, episode_seed, paper_world_ids
from barn_eval.bench.files import COLUMNS, read_episode_file
from barn_eval.bench.run import run_benchmark

FAKE = "runner_fakes:fake_episode"
TESTS = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fakes.tiny_world_set(tmp_path_factory.mktemp("worlds") / "tiny")


def _cfg(tiny, **kw):
    base = dict(world_set=str(tiny.root), worlds=(0, 1, 2, 3), planners=("fake_good", "fake_bad"), runs=2)
    base.update(kw)
    return BenchmarkConfig(**base)


def _rows(d):
    return read_episode_file(Path(d) / "episodes.csv")


# --------------------------------------------------------------------------- identities and seeds
def test_seeds_derive_from_identity():
    s = episode_seed(0, "barn300", 5, 1, 0.5)
    assert s == episode_seed(0, "barn300", 5, 1, 0.5)
    others = {episode_seed(0, "barn300", 6, 1, 0.5), episode_seed(0, "barn300", 5, 2, 0.5),
              episode_seed(0, "barn300", 5, 1, 1.0), episode_seed(1, "barn300", 5, 1, 0.5),
              episode_seed(0, "other", 5, 1, 0.5)}
    assert s not in others and len(others) == 5


def test_paper_world_draw_is_fixed_and_valid():
    ids = paper_world_ids(range(300))
    assert len(ids) == P.PAPER_SET_SIZE == len(set(ids)) and list(ids) == sorted(ids)
    assert 0 <= min(ids) and max(ids) < 300
    assert ids == paper_world_ids(list(reversed(range(300))))  # order of the set does not matter
    with pytest.raises(BenchmarkError, match="draws 100 worlds"):
        paper_world_ids(range(10))


# --------------------------------------------------------------------------- determinism
@pytest.mark.slow
def test_rerun_is_byte_identical_and_worker_count_changes_nothing(tmp_path, tiny):
    cfg = _cfg(tiny)
    a = run_benchmark(cfg, tmp_path / "a", workers=1, episode_fn=FAKE, progress=False)
    run_benchmark(cfg, tmp_path / "b", workers=2, episode_fn=FAKE, progress=False)
    run_benchmark(cfg, tmp_path / "c", workers=2, episode_fn=FAKE, progress=False)
    data = [(tmp_path / d / "episodes.csv").read_bytes() for d in "abc"]
    assert data[0] == data[1] == data[2]
    rows = _rows(tmp_path / "a")
    assert a.total == len(rows) == 2 * 2 * 4 * 2  # planners x speeds x worlds x runs
    keys = [(r["planner"], float(r["speed"]), int(r["world"]), int(r["run"])) for r in rows]
    assert keys == sorted(keys)  # sorted by identity
    # the planner is not part of the seed: both planners meet the same draw
    by = {}
    for r in rows:
        by.setdefault((r["speed"], r["world"], r["run"]), set()).add(r["seed"])
    assert all(len(s) == 1 for s in by.values())
    assert (tmp_path / "a" / "episodes.csv").read_text().splitlines()[0] == ",".join(COLUMNS)


@pytest.mark.slow
def test_real_episodes_are_byte_identical_with_1_and_2_workers(tmp_path):
    cfg = BenchmarkConfig(world_set="barn300", worlds=(0, 75, 207), planners=("fake_seeker", "fake_cautious"),
                          speeds=(1.0,), runs=1)
    run_benchmark(cfg, tmp_path / "one", workers=1, progress=False, timing=False)
    run_benchmark(cfg, tmp_path / "two", workers=2, progress=False, timing=False)
    run_benchmark(cfg, tmp_path / "timed", workers=2, progress=False)  # planner_ms_mean measured
    a, b = (tmp_path / "one" / "episodes.csv").read_bytes(), (tmp_path / "two" / "episodes.csv").read_bytes()
    assert a == b and a.count(b"\n") == 7
    trace = "fake_seeker__1.0__barn300__207__0.npz"
    assert (tmp_path / "one" / "traces" / trace).read_bytes() == (tmp_path / "two" / "traces" / trace).read_bytes()
    timed, untimed = _rows(tmp_path / "timed"), _rows(tmp_path / "one")
    assert all(float(r["planner_ms_mean"]) > 0 for r in timed)
    assert [{**r, "planner_ms_mean": "nan"} for r in timed] == untimed  # every other column identical


def test_run_json_records_provenance(tmp_path, tiny):
    run_benchmark(_cfg(tiny), tmp_path / "a", workers=1, episode_fn=FAKE, progress=False)
    meta = json.loads((tmp_path / "a" / "run.json").read_text())
    assert meta["metric_version"] == P.METRIC_VERSION
    assert meta["world_set"]["hash"] == tiny.set_hash
    assert meta["config"]["planners"] == ["fake_good", "fake_bad"] and meta["config"]["runs"] == 2
    assert meta["planners"]["fake_bad"]["config"] == {"skill": 0.2}
    # how and when it ran is in sessions.json: run.json is the same bytes on every rerun
    assert not {"packages", "git_commit", "history"} & set(meta) and "root" not in meta["world_set"]
    sessions = json.loads((tmp_path / "a" / "sessions.json").read_text())
    assert sessions["packages"]["numpy"] and sessions["git_commit"] and sessions["world_root"] == str(tiny.root)
    assert sessions["history"][-1]["ran"] == 32


@pytest.mark.slow
def test_reruns_write_the_same_run_json_and_tables(tmp_path, tiny):
    """Committed results come out byte-identical: a fresh run of the same configuration, and a resume of a
    complete one, leave run.json and the report's tables as they were."""
    from barn_eval.results.report import write_report

    for d in ("a", "b"):
        run_benchmark(_cfg(tiny), tmp_path / d, workers=1, episode_fn=FAKE, progress=False, timing=False)
        write_report([tmp_path / d], tmp_path / d / "report", plots=False)
    first = (tmp_path / "a" / "run.json").read_bytes()
    assert first == (tmp_path / "b" / "run.json").read_bytes()
    table = (tmp_path / "a" / "report" / "table.md").read_text()
    assert table.replace("`a`", "`b`").replace("a/sessions", "b/sessions") == \
        (tmp_path / "b" / "report" / "table.md").read_text()
    run_benchmark(_cfg(tiny), tmp_path / "a", resume=True, workers=1, episode_fn=FAKE, progress=False, timing=False)
    assert (tmp_path / "a" / "run.json").read_bytes() == first
    assert len(json.loads((tmp_path / "a" / "sessions.json").read_text())["history"]) == 2


# --------------------------------------------------------------------------- resume and refusal
def test_refuses_existing_results_without_resume_and_other_configs_with(tmp_path, tiny):
    run_benchmark(_cfg(tiny), tmp_path / "a", workers=1, episode_fn=FAKE, progress=False)
    with pytest.raises(BenchmarkError, match="--resume"):
        run_benchmark(_cfg(tiny), tmp_path / "a", workers=1, episode_fn=FAKE, progress=False)
    with pytest.raises(BenchmarkError, match=r"config\.speeds: \[0\.5, 1\.0\] there, \[0\.5\] now"):
        run_benchmark(_cfg(tiny, speeds=(0.5,)), tmp_path / "a", resume=True, episode_fn=FAKE, progress=False)
    with pytest.raises(BenchmarkError, match=r"config\.seed: 0 there, 3 now"):
        run_benchmark(_cfg(tiny, seed=3), tmp_path / "a", resume=True, episode_fn=FAKE, progress=False)
    with pytest.raises(BenchmarkError, match=r"planner_configs\.fake_good\.skill: 0\.5 there, 0\.9 now"):
        run_benchmark(_cfg(tiny, planner_overrides=(("fake_good", (("skill", "0.9"),)),)), tmp_path / "a",
                      resume=True, episode_fn=FAKE, progress=False)
    # resuming a complete run with the same config runs nothing and changes nothing
    before = (tmp_path / "a" / "episodes.csv").read_bytes()
    s = run_benchmark(_cfg(tiny), tmp_path / "a", resume=True, workers=1, episode_fn=FAKE, progress=False)
    assert s.ran == 0 and (tmp_path / "a" / "episodes.csv").read_bytes() == before


@pytest.mark.slow
def test_resume_drops_a_partial_last_line_and_runs_only_missing(tmp_path, tiny):
    cfg = _cfg(tiny)
    run_benchmark(cfg, tmp_path / "ref", workers=2, episode_fn=FAKE, progress=False)
    ref = (tmp_path / "ref" / "episodes.csv").read_bytes()
    lines = ref.decode().splitlines(keepends=True)
    d = tmp_path / "cut"
    run_benchmark(cfg, d, workers=1, episode_fn=FAKE, progress=False)
    (d / "episodes.csv").write_text("".join(lines[:11]) + lines[11][:25])  # 10 rows + a torn one
    s = run_benchmark(cfg, d, resume=True, workers=2, episode_fn=FAKE, progress=False)
    assert (s.resumed_from, s.ran) == (10, 22)
    assert (d / "episodes.csv").read_bytes() == ref


@pytest.mark.slow
def test_kill_9_mid_run_then_resume_loses_and_doubles_nothing(tmp_path, tiny):
    cfg_py = (f"BenchmarkConfig(world_set={str(tiny.root)!r}, worlds=(0, 1, 2, 3), "
              f"planners=('fake_good', 'fake_bad'), runs=6)")
    script = (
        "import runner_fakes as f; f.register_fakes()\n"
        "from barn_eval.bench.config import BenchmarkConfig\n"
        "from barn_eval.bench.run import run_benchmark\n"
        f"run_benchmark({cfg_py}, {str(tmp_path / 'k')!r}, resume=True, workers=2, episode_fn={FAKE!r},"
        " progress=False)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(TESTS), FAKE_EPISODE_SLEEP="0.1")
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, start_new_session=True)
    ep = tmp_path / "k" / "episodes.csv"
    deadline = time.monotonic() + 60
    n = 0
    while time.monotonic() < deadline:
        if ep.exists():
            n = ep.read_bytes().count(b"\n") - 1
            if n >= 15:
                break
        time.sleep(0.02)
    workers = _children(proc.pid)
    assert len(workers) >= 2  # the two workers (and multiprocessing's resource tracker)
    os.kill(proc.pid, signal.SIGKILL)  # kill -9 of the runner, mid-run
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
        time.sleep(0.1)
    orphans = [w for w in workers if Path(f"/proc/{w}").exists()]
    if orphans:
        os.killpg(proc.pid, signal.SIGKILL)
    assert not orphans, "workers outlived their killed runner"
    done_before = len(read_episode_file(ep))
    assert 15 <= done_before < 96  # killed mid-run
    cfg = BenchmarkConfig(world_set=str(tiny.root), worlds=(0, 1, 2, 3), planners=("fake_good", "fake_bad"), runs=6)
    s = run_benchmark(cfg, tmp_path / "k", resume=True, workers=2, episode_fn=FAKE, progress=False)
    assert s.resumed_from == done_before and s.resumed_from + s.ran == 96
    run_benchmark(cfg, tmp_path / "ref", workers=2, episode_fn=FAKE, progress=False)
    assert ep.read_bytes() == (tmp_path / "ref" / "episodes.csv").read_bytes()


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


# --------------------------------------------------------------------------- planner failures
def test_raising_nan_and_unloadable_planners_become_errors(tmp_path, tiny):
    cfg = _cfg(tiny, planners=("fake_good", "fake_raising", "fake_nan", "fake_broken"), runs=1, speeds=(0.5,))
    s = run_benchmark(cfg, tmp_path / "e", workers=2, episode_fn=FAKE, progress=False)
    rows = _rows(tmp_path / "e")
    err = {r["planner"]: r["error"] for r in rows if r["status"] == "error"}
    assert s.status_counts["error"] == 12 and "fake_good" not in err
    assert err["fake_raising"] == "episode failed: RuntimeError: boom in act"
    assert "non-finite" in err["fake_nan"]
    assert err["fake_broken"].startswith("planner 'fake_broken' failed to load: ImportError")
    assert all(r["score"] == "0.0" for r in rows if r["status"] == "error")


@pytest.mark.slow
def test_real_episode_loop_records_raising_and_hanging_planners(tmp_path):
    """With barn_eval.episode.loop.run_episode: act() raising, and act() sleeping past its budget."""
    cfg = BenchmarkConfig(world_set="barn300", worlds=(0,), planners=("fake_raising", "fake_sleepy", "fake_seeker"),
                          speeds=(1.0,), runs=1, act_budget_s=0.3)
    t0 = time.monotonic()
    run_benchmark(cfg, tmp_path / "r", workers=2, progress=False)
    assert time.monotonic() - t0 < 30
    rows = {r["planner"]: r for r in _rows(tmp_path / "r")}
    assert rows["fake_raising"]["status"] == "error"
    assert "raised RuntimeError: boom in act" in rows["fake_raising"]["error"]
    assert rows["fake_sleepy"]["status"] == "error" and "budget of 0.3 s" in rows["fake_sleepy"]["error"]
    assert rows["fake_seeker"]["status"] in ("success", "collision", "timeout")
    assert float(rows["fake_seeker"]["distance_m"]) > 1.0


def test_stuck_and_dying_workers_are_recorded_and_the_run_goes_on(tmp_path, tiny):
    _stuck_and_dying_run(tmp_path / "w", tiny)


@pytest.mark.slow
def test_stuck_and_dying_workers_are_recorded_the_same_on_a_busy_machine(tmp_path, tiny):
    """The same run while spinning processes keep every core busy: no verdict depends on the load
    (the wall clock of an episode starts when a ready worker gets it, not when a worker is started)."""
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(os.cpu_count() or 2)]
    try:
        _stuck_and_dying_run(tmp_path / "w", tiny)
        assert all(p.poll() is None for p in busy), "the busy processes ended before the run did"
    finally:
        for p in busy:
            p.kill()
            p.wait()


def _stuck_and_dying_run(out, tiny):
    cfg = _cfg(tiny, planners=("fake_good", "fake_stuck", "fake_dying"), worlds=(0, 1), runs=1, speeds=(0.5,))
    s = run_benchmark(cfg, out, workers=2, episode_wall_s=2.0, episode_fn=FAKE, progress=False)
    rows = _rows(out)
    assert s.total == len(rows) == 6
    by = {(r["planner"], r["world"]): r for r in rows}
    for w in ("0", "1"):
        assert by[("fake_good", w)]["status"] != "error", by[("fake_good", w)]["error"]
        assert by[("fake_stuck", w)]["status"] == "error" and by[("fake_dying", w)]["status"] == "error"
        assert "wall-clock limit of 2 s" in by[("fake_stuck", w)]["error"]
        assert "worker process died (exit code 3)" in by[("fake_dying", w)]["error"]


# --------------------------------------------------------------------------- CLI
@pytest.mark.slow
def test_cli_benchmark_then_report(tmp_path, capsys):
    from barn_eval.cli import main

    out = tmp_path / "cli"
    rc = main(["benchmark", "--worlds", "barn300:0,15", "--planners", "fake_seeker,fake_raising", "--speeds",
               "0.5,1.0", "--out", str(out), "--workers", "2", "--quiet"])
    assert rc == 0
    assert "8 episodes" in capsys.readouterr().out
    assert len(_rows(out)) == 8
    assert main(["benchmark", "--worlds", "barn300:0", "--planners", "fake_seeker", "--out", str(out)]) == 2
    assert "already holds a benchmark (8 episodes); pass --resume" in capsys.readouterr().err
    assert main(["report", str(out), "--out", str(tmp_path / "res"), "--no-plots"]) == 0
    md = (tmp_path / "res" / "table.md").read_text()
    assert "| DWA (paper; not run here) | 0.2354 | 55.0% | 9.0% | 36.0% |" in md and "fake_seeker (barn-eval)" in md


def test_cli_bad_input_is_a_one_line_error(tmp_path, capsys):
    from barn_eval.cli import main

    assert main(["benchmark", "--worlds", "barn300:0", "--planners", "fake_goood", "--out", str(tmp_path)]) == 2
    assert "Did you mean 'fake_good'" in capsys.readouterr().err
    assert main(["benchmark", "--worlds", "barn300:999", "--planners", "fake_good", "--out", str(tmp_path)]) == 2
    assert "not in set 'barn300'" in capsys.readouterr().err


# The Ray executor: tests/test_bench_safety.py (a real planner, and no Ray process outliving its runner).


def test_a_world_without_reference_path_is_refused(tmp_path):
    import numpy as np

    from barn_eval.worlds.world import World, write_world_set

    ws = write_world_set(tmp_path / "nopath", {0: World(name="x/0", cylinders=np.zeros((0, 3)))}, {"name": "nopath"})
    cfg = BenchmarkConfig(world_set=str(ws.root), worlds=(0,), planners=("fake_good",), runs=1)
    with pytest.raises(BenchmarkError, match="world 0 of set 'nopath' has no reference path"):
        run_benchmark(cfg, tmp_path / "o", episode_fn=FAKE, progress=False)


@pytest.mark.slow
def test_retry_errors_reruns_a_planner_that_loads_now(tmp_path, tiny, monkeypatch):
    cfg = _cfg(tiny, planners=("fake_good", "fake_weights"), runs=1)
    monkeypatch.delenv("FAKE_WEIGHTS", raising=False)
    run_benchmark(cfg, tmp_path / "a", workers=2, episode_fn=FAKE, progress=False)
    rows = _rows(tmp_path / "a")
    assert {r["status"] for r in rows if r["planner"] == "fake_weights"} == {"error"}
    assert "no weights for fake_weights" in rows[-1]["error"]
    monkeypatch.setenv("FAKE_WEIGHTS", "1")
    with pytest.raises(BenchmarkError, match=r"planner_loaded\.fake_weights: false there, true now.*--retry-errors"):
        run_benchmark(cfg, tmp_path / "a", resume=True, workers=2, episode_fn=FAKE, progress=False)
    s = run_benchmark(cfg, tmp_path / "a", resume=True, retry_errors=True, workers=2, episode_fn=FAKE,
                      progress=False)
    assert (s.resumed_from, s.ran) == (8, 8)
    run_benchmark(cfg, tmp_path / "fresh", workers=2, episode_fn=FAKE, progress=False)
    assert (tmp_path / "a" / "episodes.csv").read_bytes() == (tmp_path / "fresh" / "episodes.csv").read_bytes()


def test_progress_is_a_bar_on_a_terminal_and_plain_lines_in_logs():
    import io

    from barn_eval.bench.progress import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty, log = Tty(), io.StringIO()
    bar, plain = Progress(40, 0, stream=tty), Progress(40, 0, stream=log)
    for i in range(40):
        bar.update("error" if i == 0 else "success")
        plain.update("success")
    bar.close()
    assert tty.getvalue().startswith("\r[") and "40/40 episodes" in tty.getvalue() and "1 errors" in tty.getvalue()
    lines = log.getvalue().splitlines()
    assert len(lines) == 20 and all(line.startswith("benchmark: ") for line in lines)  # every 2 of 40
    assert lines[-1].startswith("benchmark: 40/40 episodes") and "left" in lines[-1]


def test_cli_set_overrides_a_planner_config_and_rejects_typos(tmp_path, capsys):
    from barn_eval.cli import main

    out = tmp_path / "s"
    assert main(["benchmark", "--worlds", "barn300:0", "--planners", "fake_seeker", "--speeds", "1.0", "--out",
                 str(out), "--workers", "1", "--quiet", "--set", "fake_seeker.skill=0.9"]) == 0
    meta = json.loads((out / "run.json").read_text())
    assert meta["planners"]["fake_seeker"]["config"] == {"skill": 0.9}
    assert meta["config"]["planner_overrides"] == {"fake_seeker": {"skill": "0.9"}}
    assert main(["benchmark", "--worlds", "barn300:0", "--planners", "fake_seeker", "--out", str(tmp_path / "t"),
                 "--set", "fake_seeker.skil=0.9"]) == 2
    assert "unknown key 'skil' (did you mean 'skill'?)" in capsys.readouterr().err


def test_worlds_shipped_in_the_payload_need_no_world_folder(tiny):
    """What a Ray task on another node does: the world comes from the payload, not from worlds/."""
    from barn_eval.bench.worker import run_one
    from barn_eval.worlds.world import npz_bytes

    cfg = _cfg(tiny).to_dict()
    base = {"config": cfg, "episode_fn": FAKE, "trace_worlds": [], "path_lengths": {},
            "runtime_planners": {"fake_good": "runner_fakes:GoodPlanner"}}
    key = ("fake_good", 0.5, "tiny", 2, 0)
    ref = run_one(dict(base, id="from-disk", world_root=str(tiny.root)), key)
    shipped = run_one(dict(base, id="shipped", world_root="/nonexistent",
                           world_npz={"2": npz_bytes(tiny.load(2).to_arrays())}), key)
    assert shipped[1] == ref[1] and ref[1]["ref_path_m"] == repr(tiny.load(2).path_length)


# --------------------------------------------------------------------------- --rerun
def _lines(path, planner):
    return [ln for ln in path.read_text().splitlines()[1:] if ln.startswith(planner + ",")]


def test_rerun_replaces_one_planners_rows_and_keeps_the_others(tmp_path, tiny):
    out = tmp_path / "a"
    run_benchmark(_cfg(tiny), out, workers=1, episode_fn=FAKE, progress=False, timing=False)
    ep = out / "episodes.csv"
    bad_before, good_before = _lines(ep, "fake_bad"), _lines(ep, "fake_good")
    changed = _cfg(tiny, planner_overrides=(("fake_good", (("skill", "0.95"),)),))
    with pytest.raises(BenchmarkError, match=r"planner_configs\.fake_good\.skill"):  # without --rerun: refused
        run_benchmark(changed, out, resume=True, workers=1, episode_fn=FAKE, progress=False, timing=False)
    s = run_benchmark(changed, out, resume=True, workers=1, episode_fn=FAKE, progress=False, timing=False,
                      rerun=("fake_good",))
    assert s.ran == len(good_before) == 16 and s.resumed_from == 16
    assert _lines(ep, "fake_bad") == bad_before  # untouched, byte for byte
    good_after = _lines(ep, "fake_good")
    assert len(good_after) == 16 and good_after != good_before  # the new skill changed its episodes
    fresh = tmp_path / "fresh"  # and they are what a fresh run of the new config writes
    run_benchmark(changed, fresh, workers=1, episode_fn=FAKE, progress=False, timing=False)
    assert ep.read_bytes() == (fresh / "episodes.csv").read_bytes()
    meta = json.loads((out / "run.json").read_text())
    assert meta["planners"]["fake_good"]["config"]["skill"] == 0.95
    assert len(read_episode_file(ep)) == 32


def test_rerun_names_an_unknown_planner_and_needs_resume(tmp_path, tiny):
    run_benchmark(_cfg(tiny), tmp_path / "a", workers=1, episode_fn=FAKE, progress=False)
    with pytest.raises(BenchmarkError, match="--rerun fake_seeker: not a planner of this run"):
        run_benchmark(_cfg(tiny), tmp_path / "a", resume=True, episode_fn=FAKE, progress=False,
                      rerun=("fake_seeker",))
    with pytest.raises(BenchmarkError, match="pass --resume"):
        run_benchmark(_cfg(tiny), tmp_path / "b", episode_fn=FAKE, progress=False, rerun=("fake_good",))
